// Wavefront OBJ: v, vn and f records (v, v/t, v//n, v/t/n; negative indices); polygons
// are fanned into triangles; other records are ignored.
#include <charconv>
#include <cmath>
#include <sstream>
#include <string_view>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {
namespace {

std::vector<std::string_view> split_ws(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

double to_double(std::string_view t, const std::string& file, const std::string& where) {
  double v = 0;
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc() || p != t.data() + t.size()) {
    if (t == "nan" || t == "-nan") return std::nan("");
    if (t == "inf") return INFINITY;
    if (t == "-inf") return -INFINITY;
    throw Error(file, where, "'" + std::string(t) + "' is not a number");
  }
  return v;
}

// Resolves a 1-based or negative OBJ index against `count` elements seen so far.
int resolve(std::string_view t, size_t count, const char* kind, const std::string& file, const std::string& where) {
  long v = 0;
  auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (ec != std::errc() || p != t.data() + t.size()) throw Error(file, where, "'" + std::string(t) + "' is not an index");
  if (v == 0) throw Error(file, where, "index 0 (OBJ indices start at 1)");
  const long i = v > 0 ? v - 1 : static_cast<long>(count) + v;
  if (i < 0 || i >= static_cast<long>(count))
    throw Error(file, where,
                std::string("refers to ") + kind + " " + std::string(t) + " but only " + std::to_string(count) + " are defined before it");
  return static_cast<int>(i);
}

}  // namespace

Mesh read_obj(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string data = read_text_file(path);
  if (data.find('\0') != std::string::npos) throw Error(file, "", "not a text OBJ file (binary data)");
  std::vector<Vec3> v, vn;
  std::vector<Eigen::Vector3i> tris;
  std::vector<std::pair<int, int>> corner_normals;  // (vertex, normal)
  bool all_corners_have_normals = true;
  int undefined_normal_line = 0;  // first face naming a normal the file never defined
  size_t pos = 0;
  int line_no = 0;
  std::vector<std::pair<int, int>> poly;
  while (pos < data.size()) {
    size_t end = data.find('\n', pos);
    if (end == std::string::npos) end = data.size();
    std::string_view line(data.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const auto tok = split_ws(line);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string where = "line " + std::to_string(line_no);
    if (tok[0] == "v" || tok[0] == "vn") {
      if (tok.size() < 4) throw Error(file, where, "needs 3 coordinates");
      const Vec3 p(to_double(tok[1], file, where), to_double(tok[2], file, where), to_double(tok[3], file, where));
      if (!p.allFinite()) throw Error(file, where, "non-finite coordinate (NaN or Inf)");
      (tok[0] == "v" ? v : vn).push_back(p);
    } else if (tok[0] == "f") {
      if (tok.size() < 4) throw Error(file, where, "a face needs at least 3 vertices");
      poly.clear();
      for (size_t k = 1; k < tok.size(); ++k) {
        const std::string_view c = tok[k];
        const size_t s1 = c.find('/');
        const int vi = resolve(c.substr(0, s1), v.size(), "vertex", file, where);
        int ni = -1;
        if (s1 != std::string_view::npos) {
          const size_t s2 = c.find('/', s1 + 1);
          if (s2 != std::string_view::npos && s2 + 1 < c.size()) {
            // Pipelines write `f 4/1/4` with no vn records at all: the positions stand on
            // their own, so the normals are left out (with a note), not the file.
            try {
              ni = resolve(c.substr(s2 + 1), vn.size(), "normal", file, where);
            } catch (const Error&) {
              if (!undefined_normal_line) undefined_normal_line = line_no;
              ni = -1;
            }
          }
        }
        if (ni < 0) all_corners_have_normals = false;
        poly.emplace_back(vi, ni);
      }
      for (size_t j = 1; j + 1 < poly.size(); ++j) tris.emplace_back(poly[0].first, poly[j].first, poly[j + 1].first);
      for (auto& c : poly) corner_normals.push_back(c);
    }
  }
  if (v.empty()) throw Error(file, "", "no vertices ('v' records)");
  Mesh mesh;
  mesh.V.resize(v.size(), 3);
  for (size_t i = 0; i < v.size(); ++i) mesh.V.row(i) = v[i].transpose();
  mesh.F.resize(tris.size(), 3);
  for (size_t t = 0; t < tris.size(); ++t) mesh.F.row(t) = tris[t].transpose();
  if (undefined_normal_line)
    mesh.notes.push_back("faces name normals the file does not define (first at line " + std::to_string(undefined_normal_line) +
                         "): positions read, normals left out");
  if (!vn.empty() && !tris.empty() && all_corners_have_normals) {
    mesh.N = MatX3::Zero(v.size(), 3);
    for (auto [vi, ni] : corner_normals) mesh.N.row(vi) = vn[ni].transpose();
  }
  validate_mesh(mesh, path);
  return mesh;
}

void write_obj(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts) {
  const bool normals = opts.write_normals && (mesh.N.rows() == mesh.V.rows() || !mesh.is_point_cloud());
  const MatX3 N = !normals ? MatX3() : (mesh.N.rows() == mesh.V.rows() ? mesh.N : vertex_normals(mesh.V, mesh.F));
  std::string out = "# written by facerig\n";
  {
    std::istringstream lines(opts.comment);
    for (std::string l; std::getline(lines, l);) out += "# " + l + "\n";
  }
  out.reserve(mesh.V.rows() * 80 + mesh.F.rows() * 40);
  const CNumbersInThisThread c_numbers;
  char buf[128];
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
    const int n = std::snprintf(buf, sizeof buf, "v %.9g %.9g %.9g\n", mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2));
    out.append(buf, n);
  }
  if (normals)
    for (Eigen::Index i = 0; i < N.rows(); ++i) {
      const int n = std::snprintf(buf, sizeof buf, "vn %.7g %.7g %.7g\n", N(i, 0), N(i, 1), N(i, 2));
      out.append(buf, n);
    }
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const int a = mesh.F(f, 0) + 1, b = mesh.F(f, 1) + 1, c = mesh.F(f, 2) + 1;
    const int n = normals ? std::snprintf(buf, sizeof buf, "f %d//%d %d//%d %d//%d\n", a, a, b, b, c, c)
                          : std::snprintf(buf, sizeof buf, "f %d %d %d\n", a, b, c);
    out.append(buf, n);
  }
  write_file_atomically(path, out);
}

}  // namespace facerig
