#include "core/report/svg.h"

#include <algorithm>
#include <cmath>
#include <locale>
#include <sstream>

namespace facerig {

namespace {

const char* kColors[] = {"#3b6fd8", "#e0582f", "#2a9d6f", "#a04fc7", "#c9a227"};
constexpr double W = 760, H = 420, L = 70, R = 170, T = 40, B = 60;

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else
      o += c;
  }
  return o;
}

double nice_max(const std::vector<Series>& series) {
  double m = 0;
  for (const auto& s : series)
    for (double v : s.values)
      if (std::isfinite(v)) m = std::max(m, v);
  if (m <= 0) return 1;
  const double p = std::pow(10, std::floor(std::log10(m)));
  for (double k : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (k * p >= m) return k * p;
  return 10 * p;
}

void frame(std::ostringstream& o, const std::string& title, const std::string& xlabel, const std::string& ylabel, double ymax) {
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='12'>\n"
    << "<rect width='100%' height='100%' fill='white'/>\n"
    << "<text x='" << W / 2 << "' y='22' text-anchor='middle' font-size='15'>" << esc(title) << "</text>\n"
    << "<text x='" << (L + W - R) / 2 << "' y='" << H - 14 << "' text-anchor='middle'>" << esc(xlabel) << "</text>\n"
    << "<text transform='translate(18," << (T + H - B) / 2 << ") rotate(-90)' text-anchor='middle'>" << esc(ylabel) << "</text>\n";
  for (int k = 0; k <= 5; ++k) {
    const double v = ymax * k / 5, y = H - B - (H - B - T) * k / 5;
    o << "<line x1='" << L << "' x2='" << W - R << "' y1='" << y << "' y2='" << y << "' stroke='#ddd'/>\n"
      << "<text x='" << L - 6 << "' y='" << y + 4 << "' text-anchor='end'>" << v << "</text>\n";
  }
  o << "<line x1='" << L << "' x2='" << L << "' y1='" << T << "' y2='" << H - B << "' stroke='black'/>\n"
    << "<line x1='" << L << "' x2='" << W - R << "' y1='" << H - B << "' y2='" << H - B << "' stroke='black'/>\n";
}

void legend(std::ostringstream& o, const std::vector<Series>& series) {
  for (size_t s = 0; s < series.size(); ++s) {
    const double y = T + 10 + 20 * s;
    o << "<rect x='" << W - R + 15 << "' y='" << y - 9 << "' width='12' height='12' fill='" << kColors[s % 5] << "'/>\n"
      << "<text x='" << W - R + 32 << "' y='" << y + 2 << "'>" << esc(series[s].name) << "</text>\n";
  }
}

}  // namespace

std::string line_chart_svg(const std::string& title, const std::string& xlabel, const std::string& ylabel, const std::vector<double>& x,
                           const std::vector<Series>& series) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  const double ymax = nice_max(series);
  frame(o, title, xlabel, ylabel, ymax);
  const double xmin = x.empty() ? 0 : *std::min_element(x.begin(), x.end()), xmax = x.empty() ? 1 : *std::max_element(x.begin(), x.end());
  auto px = [&](double v) { return L + (W - R - L) * (xmax > xmin ? (v - xmin) / (xmax - xmin) : 0.5); };
  auto py = [&](double v) { return H - B - (H - B - T) * v / ymax; };
  for (double v : x) o << "<text x='" << px(v) << "' y='" << H - B + 16 << "' text-anchor='middle'>" << v << "</text>\n";
  for (size_t s = 0; s < series.size(); ++s) {
    o << "<polyline fill='none' stroke='" << kColors[s % 5] << "' stroke-width='2' points='";
    for (size_t i = 0; i < x.size() && i < series[s].values.size(); ++i)
      if (std::isfinite(series[s].values[i])) o << px(x[i]) << "," << py(series[s].values[i]) << " ";
    o << "'/>\n";
    for (size_t i = 0; i < x.size() && i < series[s].values.size(); ++i)
      if (std::isfinite(series[s].values[i]))
        o << "<circle cx='" << px(x[i]) << "' cy='" << py(series[s].values[i]) << "' r='3' fill='" << kColors[s % 5] << "'/>\n";
  }
  legend(o, series);
  o << "</svg>\n";
  return o.str();
}

std::string bar_chart_svg(const std::string& title, const std::string& ylabel, const std::vector<std::string>& cats,
                          const std::vector<Series>& series) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  const double ymax = nice_max(series);
  frame(o, title, "", ylabel, ymax);
  const double gw = (W - R - L) / std::max<size_t>(1, cats.size()), bw = gw * 0.8 / std::max<size_t>(1, series.size());
  for (size_t c = 0; c < cats.size(); ++c) {
    const double x0 = L + gw * c + gw * 0.1;
    o << "<text transform='translate(" << x0 + gw * 0.4 << "," << H - B + 12 << ") rotate(20)' font-size='10'>" << esc(cats[c])
      << "</text>\n";
    for (size_t s = 0; s < series.size(); ++s) {
      const double v = c < series[s].values.size() ? series[s].values[c] : NAN;
      if (!std::isfinite(v)) continue;
      const double h = (H - B - T) * v / ymax;
      o << "<rect x='" << x0 + bw * s << "' y='" << H - B - h << "' width='" << bw * 0.95 << "' height='" << h << "' fill='"
        << kColors[s % 5] << "'/>\n";
    }
  }
  legend(o, series);
  o << "</svg>\n";
  return o.str();
}

}  // namespace facerig
