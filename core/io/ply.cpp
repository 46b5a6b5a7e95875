// PLY: ascii, binary_little_endian and binary_big_endian, version 1.0.
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <locale>
#include <sstream>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {
namespace {

enum class Type { I8, U8, I16, U16, I32, U32, F32, F64 };

size_t type_size(Type t) {
  switch (t) {
    case Type::I8:
    case Type::U8:
      return 1;
    case Type::I16:
    case Type::U16:
      return 2;
    case Type::I32:
    case Type::U32:
    case Type::F32:
      return 4;
    case Type::F64:
      return 8;
  }
  return 0;
}

bool parse_type(const std::string& s, Type& t) {
  static const std::pair<const char*, Type> names[] = {
      {"char", Type::I8},   {"int8", Type::I8},     {"uchar", Type::U8},   {"uint8", Type::U8},
      {"short", Type::I16}, {"int16", Type::I16},   {"ushort", Type::U16}, {"uint16", Type::U16},
      {"int", Type::I32},   {"int32", Type::I32},   {"uint", Type::U32},   {"uint32", Type::U32},
      {"float", Type::F32}, {"float32", Type::F32}, {"double", Type::F64}, {"float64", Type::F64}};
  for (auto& [n, v] : names)
    if (s == n) {
      t = v;
      return true;
    }
  return false;
}

struct Property {
  std::string name;
  Type type = Type::F32;
  bool is_list = false;
  Type count_type = Type::U8;
};

struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Property> props;
};

enum class Encoding { Ascii, LittleEndian, BigEndian };

// Reads values one at a time from the body, in whichever encoding the header declared.
class BodyReader {
 public:
  BodyReader(const std::string& data, size_t pos, Encoding enc, const std::string& file) : d_(data), pos_(pos), enc_(enc), file_(file) {}

  double read(Type t, const std::string& where) {
    if (enc_ == Encoding::Ascii) return read_ascii(where);
    const size_t n = type_size(t);
    if (pos_ + n > d_.size()) throw Error(file_, where, "file ends early (truncated body)");
    unsigned char b[8];
    std::memcpy(b, d_.data() + pos_, n);
    pos_ += n;
    const bool swap = (enc_ == Encoding::BigEndian) == (std::endian::native == std::endian::little);
    if (swap) std::reverse(b, b + n);
    switch (t) {
      case Type::I8: {
        int8_t v;
        std::memcpy(&v, b, 1);
        return v;
      }
      case Type::U8:
        return b[0];
      case Type::I16: {
        int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::U16: {
        uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::I32: {
        int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::U32: {
        uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::F32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::F64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }

  // A list's length: a whole number, not negative, and no more entries than bytes left
  // (a float length of 1e30 must be refused, not cast).
  long read_count(Type t, const std::string& where) {
    const double n = read(t, where);
    if (!(n >= 0) || n != std::floor(n) || n > static_cast<double>(remaining()) + 1)
      throw Error(file_, where, "bad list length " + std::to_string(n));
    return static_cast<long>(n);
  }

  size_t remaining() const { return d_.size() - pos_; }

  // What is left after the last element: must be nothing (binary) or whitespace (ascii).
  bool only_whitespace_left() const {
    for (size_t i = pos_; i < d_.size(); ++i)
      if (!std::isspace(static_cast<unsigned char>(d_[i]))) return false;
    return true;
  }

 private:
  double read_ascii(const std::string& where) {
    while (pos_ < d_.size() && std::isspace(static_cast<unsigned char>(d_[pos_]))) ++pos_;
    if (pos_ >= d_.size()) throw Error(file_, where, "file ends early (truncated body)");
    size_t end = pos_;
    while (end < d_.size() && !std::isspace(static_cast<unsigned char>(d_[end]))) ++end;
    const std::string_view tok(d_.data() + pos_, end - pos_);
    double v = 0;
    // from_chars rejects "nan"/"inf" spelled some ways; accept them so the finite check
    // below can name the vertex instead of reporting a parse error.
    auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (ec != std::errc() || p != tok.data() + tok.size()) {
      const std::string low = ascii_lower(std::string(tok));
      if (low == "nan" || low == "-nan")
        v = std::nan("");
      else if (low == "inf" || low == "+inf")
        v = INFINITY;
      else if (low == "-inf")
        v = -INFINITY;
      else
        throw Error(file_, where, "'" + std::string(tok) + "' is not a number");
    }
    pos_ = end;
    return v;
  }

  const std::string& d_;
  size_t pos_;
  Encoding enc_;
  const std::string& file_;
};

int find_prop(const Element& e, std::initializer_list<const char*> names) {
  for (size_t i = 0; i < e.props.size(); ++i)
    for (const char* n : names)
      if (e.props[i].name == n) return static_cast<int>(i);
  return -1;
}

struct Header {
  Encoding enc = Encoding::Ascii;
  std::vector<Element> elements;
  std::vector<std::string> notes;  // lines skipped, for Mesh::notes
  size_t body_start = 0;           // byte offset of the first body byte
};

// Splits the file into lines, one at a time, from a byte offset; drops a trailing '\r'.
class LineCursor {
 public:
  explicit LineCursor(const std::string& data) : d_(data) {}
  bool next(std::string& line) {
    if (pos_ >= d_.size()) return false;
    size_t end = d_.find('\n', pos_);
    if (end == std::string::npos) end = d_.size();
    line = d_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos_ = std::min(end + 1, d_.size());
    return true;
  }
  size_t pos() const { return pos_; }

 private:
  const std::string& d_;
  size_t pos_ = 0;
};

Encoding parse_format(std::istringstream& ls, const std::string& file, const std::string& where) {
  std::string f, ver;
  ls >> f >> ver;
  Encoding enc;
  if (f == "ascii")
    enc = Encoding::Ascii;
  else if (f == "binary_little_endian")
    enc = Encoding::LittleEndian;
  else if (f == "binary_big_endian")
    enc = Encoding::BigEndian;
  else
    throw Error(file, where, "unknown PLY format '" + f + "'");
  if (ver != "1.0") throw Error(file, where, "unsupported PLY version '" + ver + "' (1.0 is known)");
  return enc;
}

Property parse_property(std::istringstream& ls, const std::string& line, const std::string& file, const std::string& where) {
  Property p;
  std::string t;
  ls >> t;
  if (t == "list") {
    std::string ct, it;
    ls >> ct >> it >> p.name;
    if (!parse_type(ct, p.count_type) || !parse_type(it, p.type)) throw Error(file, where, "unknown list type in '" + line + "'");
    p.is_list = true;
  } else {
    if (!parse_type(t, p.type)) throw Error(file, where, "unknown property type '" + t + "'");
    ls >> p.name;
  }
  if (p.name.empty()) throw Error(file, where, "property without a name");
  return p;
}

Header parse_header(const std::string& data, const std::string& file) {
  if (data.size() < 3 || data.compare(0, 3, "ply") != 0) throw Error(file, "header", "not a PLY file (missing 'ply' magic)");
  Header h;
  LineCursor lines(data);
  std::string line;
  lines.next(line);
  bool have_format = false, have_end = false;
  for (int line_no = 2; lines.next(line); ++line_no) {
    const std::string where = "header line " + std::to_string(line_no);
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "end_header") {
      have_end = true;
      break;
    }
    if (kw == "format") {
      h.enc = parse_format(ls, file, where);
      have_format = true;
    } else if (kw == "element") {
      Element e;
      long long count = -1;
      ls >> e.name >> count;
      if (e.name.empty() || count < 0 || ls.fail()) throw Error(file, where, "malformed element line '" + line + "'");
      e.count = static_cast<size_t>(count);
      h.elements.push_back(std::move(e));
    } else if (kw == "property") {
      if (h.elements.empty()) throw Error(file, where, "property before any element");
      h.elements.back().props.push_back(parse_property(ls, line, file, where));
    } else {
      // Old exporters write free text without `comment` (Blender 2.47: "Created by
      // Blender3D 247 ..."); other readers skip such lines, and so do we, saying so.
      h.notes.push_back(where + ": skipped a line that is not PLY ('" + line.substr(0, 60) + "')");
    }
  }
  if (!have_end) throw Error(file, "header", "no end_header (truncated or not a PLY file)");
  if (!have_format) throw Error(file, "header", "no format line");
  h.body_start = lines.pos();
  return h;
}

// Refuses row counts that cannot fit in the file, before allocating for them.
void check_row_counts(const Header& h, const BodyReader& body, const std::string& file) {
  for (const auto& e : h.elements) {
    size_t min_row = 0;
    for (const auto& p : e.props) min_row += h.enc == Encoding::Ascii ? 2 : type_size(p.is_list ? p.count_type : p.type);
    if (min_row > 0 && e.count > body.remaining() / min_row + 1)
      throw Error(file, "element " + e.name,
                  "header declares " + std::to_string(e.count) + " rows but the file is too short for them (truncated?)");
  }
}

// Reads one property value, or past a list; a list reads as 0.
double read_scalar_or_skip(BodyReader& body, const Property& p, const std::string& where) {
  if (!p.is_list) return body.read(p.type, where);
  const long n = body.read_count(p.count_type, where);
  for (long j = 0; j < n; ++j) body.read(p.type, where);
  return 0;
}

void read_vertices(const Element& e, BodyReader& body, Mesh& mesh, const std::string& file) {
  const int ix = find_prop(e, {"x"}), iy = find_prop(e, {"y"}), iz = find_prop(e, {"z"});
  if (ix < 0 || iy < 0 || iz < 0) throw Error(file, "element vertex", "needs properties x, y and z");
  const int inx = find_prop(e, {"nx"}), iny = find_prop(e, {"ny"}), inz = find_prop(e, {"nz"});
  const bool normals = inx >= 0 && iny >= 0 && inz >= 0;
  mesh.V.resize(e.count, 3);
  if (normals) mesh.N.resize(e.count, 3);
  std::vector<double> row(e.props.size());
  for (size_t r = 0; r < e.count; ++r) {
    const std::string where = "vertex " + std::to_string(r);
    for (size_t k = 0; k < e.props.size(); ++k) row[k] = read_scalar_or_skip(body, e.props[k], where);
    mesh.V.row(r) << row[ix], row[iy], row[iz];
    if (normals) mesh.N.row(r) << row[inx], row[iny], row[inz];
  }
}

// Reads one face's index list and appends it to `tris` as a triangle fan.
void read_polygon(BodyReader& body, const Property& p, const std::string& file, const std::string& where, std::vector<int>& poly,
                  std::vector<Eigen::Vector3i>& tris) {
  const long n = body.read_count(p.count_type, where);
  if (n > 1000000) throw Error(file, where, "bad list length");
  poly.clear();
  for (long j = 0; j < n; ++j) {
    const double v = body.read(p.type, where);
    if (v != std::floor(v) || v < -2147483648.0 || v > 2147483647.0) throw Error(file, where, "vertex index is not an integer");
    poly.push_back(static_cast<int>(v));
  }
  if (poly.size() < 3) throw Error(file, where, "has " + std::to_string(poly.size()) + " vertices (at least 3 needed)");
  for (size_t j = 1; j + 1 < poly.size(); ++j) tris.emplace_back(poly[0], poly[j], poly[j + 1]);
}

void read_faces(const Element& e, BodyReader& body, Mesh& mesh, const std::string& file) {
  const int il = find_prop(e, {"vertex_indices", "vertex_index"});
  if (il < 0 || !e.props[il].is_list) throw Error(file, "element face", "needs a list property vertex_indices");
  std::vector<Eigen::Vector3i> tris;
  tris.reserve(e.count);
  std::vector<int> poly;
  for (size_t r = 0; r < e.count; ++r) {
    const std::string where = "face " + std::to_string(r);
    for (size_t k = 0; k < e.props.size(); ++k) {
      if (static_cast<int>(k) == il)
        read_polygon(body, e.props[k], file, where, poly, tris);
      else
        read_scalar_or_skip(body, e.props[k], where);
    }
  }
  mesh.F.resize(tris.size(), 3);
  for (size_t t = 0; t < tris.size(); ++t) mesh.F.row(t) = tris[t].transpose();
}

// Other elements (edges, materials, ...) are read past and dropped.
void skip_element(const Element& e, BodyReader& body) {
  for (size_t r = 0; r < e.count; ++r) {
    const std::string where = e.name + " " + std::to_string(r);
    for (const auto& p : e.props) read_scalar_or_skip(body, p, where);
  }
}

}  // namespace

Mesh read_ply(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string data = read_text_file(path);
  Header header = parse_header(data, file);
  BodyReader body(data, header.body_start, header.enc, file);
  check_row_counts(header, body, file);

  Mesh mesh;
  mesh.notes = std::move(header.notes);
  bool have_vertex = false;
  for (const auto& e : header.elements) {
    if (e.name == "vertex") {
      have_vertex = true;
      read_vertices(e, body, mesh, file);
    } else if (e.name == "face") {
      read_faces(e, body, mesh, file);
    } else {
      skip_element(e, body);
    }
  }
  if (!have_vertex) throw Error(file, "header", "no vertex element");
  if (header.enc == Encoding::Ascii ? !body.only_whitespace_left() : body.remaining() != 0)
    throw Error(file, "body",
                "the header's element counts disagree with the body: " + std::to_string(body.remaining()) +
                    " bytes are left after the last element");
  validate_mesh(mesh, path);
  return mesh;
}

void write_ply(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts) {
  const bool normals = opts.write_normals && (mesh.N.rows() == mesh.V.rows() || !mesh.is_point_cloud());
  const MatX3 N = !normals ? MatX3() : (mesh.N.rows() == mesh.V.rows() ? mesh.N : vertex_normals(mesh.V, mesh.F));
  const char* ptype = opts.double_precision ? "double" : "float";
  const CNumbersInThisThread c_numbers;
  std::ostringstream h;
  h.imbue(std::locale::classic());
  h << "ply\nformat " << (opts.binary ? "binary_little_endian" : "ascii") << " 1.0\n"
    << "comment written by facerig\n";
  {
    std::istringstream lines(opts.comment);
    for (std::string l; std::getline(lines, l);) h << "comment " << l << "\n";
  }
  h << "element vertex " << mesh.V.rows() << "\n"
    << "property " << ptype << " x\nproperty " << ptype << " y\nproperty " << ptype << " z\n";
  if (normals) h << "property float nx\nproperty float ny\nproperty float nz\n";
  if (!mesh.is_point_cloud()) h << "element face " << mesh.F.rows() << "\nproperty list uchar int vertex_indices\n";
  h << "end_header\n";
  std::string out = h.str();

  if (opts.binary) {
    static_assert(std::endian::native == std::endian::little, "PLY writer assumes a little-endian host");
    auto put = [&out](const void* p, size_t n) { out.append(static_cast<const char*>(p), n); };
    out.reserve(out.size() + mesh.V.rows() * (opts.double_precision ? 24 : 12) + mesh.F.rows() * 13);
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      for (int c = 0; c < 3; ++c) {
        if (opts.double_precision) {
          double v = mesh.V(i, c);
          put(&v, 8);
        } else {
          float v = static_cast<float>(mesh.V(i, c));
          put(&v, 4);
        }
      }
      if (normals)
        for (int c = 0; c < 3; ++c) {
          float v = static_cast<float>(N(i, c));
          put(&v, 4);
        }
    }
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const unsigned char n = 3;
      put(&n, 1);
      for (int c = 0; c < 3; ++c) {
        int32_t v = mesh.F(f, c);
        put(&v, 4);
      }
    }
  } else {
    char buf[160];
    for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) {
      int len = std::snprintf(buf, sizeof buf, opts.double_precision ? "%.17g %.17g %.17g" : "%.9g %.9g %.9g", mesh.V(i, 0), mesh.V(i, 1),
                              mesh.V(i, 2));
      out.append(buf, len);
      if (normals) {
        len = std::snprintf(buf, sizeof buf, " %.7g %.7g %.7g", N(i, 0), N(i, 1), N(i, 2));
        out.append(buf, len);
      }
      out += '\n';
    }
    for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
      const int len = std::snprintf(buf, sizeof buf, "3 %d %d %d\n", mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2));
      out.append(buf, len);
    }
  }
  write_file_atomically(path, out);
}

}  // namespace facerig
