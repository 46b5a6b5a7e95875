// Small SVG charts for reports (the search's error against number of points, the
// evaluation's error per label), readable in any browser.
#pragma once
#include <string>
#include <vector>

namespace facerig {

struct Series {
  std::string name;
  std::vector<double> values;  // NaN = no value
};

// A line chart of series over x positions.
std::string line_chart_svg(const std::string& title, const std::string& xlabel, const std::string& ylabel, const std::vector<double>& x,
                           const std::vector<Series>& series);
// Grouped bars: one group per category, one bar per series.
std::string bar_chart_svg(const std::string& title, const std::string& ylabel, const std::vector<std::string>& categories,
                          const std::vector<Series>& series);

}  // namespace facerig
