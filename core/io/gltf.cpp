// glTF 2.0 through tinygltf (Debian's libtinygltf): .glb and .gltf in, .glb out.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <tiny_gltf.h>

#include "core/error.h"
#include "core/io/mesh_io.h"

namespace facerig {
namespace {

// Images are never needed: skip decoding them.
bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) { return true; }

// Buffers a .gltf names by URI are read only from the file's own folder: a URI that leads
// out of it (`..`, an absolute path, a symbolic link elsewhere) is refused, and nothing in
// a URI is expanded (`~`, `$VAR` and backticks are plain characters of a file name).
// tinygltf also looks in the working directory; that lookup is refused the same way.
struct ConfinedFs {
  std::filesystem::path folder;  // canonical
  std::vector<std::string> refused;
};

bool inside(const ConfinedFs& fs, const std::string& p) {
  std::error_code ec;
  const auto c = std::filesystem::weakly_canonical(std::filesystem::absolute(p), ec);
  if (ec) return false;
  auto f = fs.folder.begin();
  auto q = c.begin();
  for (; f != fs.folder.end(); ++f, ++q)
    if (q == c.end() || *f != *q) return false;
  return true;
}

bool confined_exists(const std::string& p, void* user) {
  auto& fs = *static_cast<ConfinedFs*>(user);
  // tinygltf joins the folder and the URI: an absolute URI comes as "FOLDER//abs".
  for (const std::string& prefix : {fs.folder.string() + "/", std::string("./")})
    if (p.size() > prefix.size() && p.compare(0, prefix.size(), prefix) == 0 && p[prefix.size()] == '/') {
      fs.refused.push_back(p.substr(prefix.size()));
      return false;
    }
  if (!inside(fs, p)) {
    if (std::filesystem::exists(p)) fs.refused.push_back(p);
    return false;
  }
  return std::filesystem::is_regular_file(p);
}

std::string unexpanded(const std::string& p, void*) { return p; }

bool confined_read(std::vector<unsigned char>* out, std::string* err, const std::string& p, void* user) {
  if (!inside(*static_cast<ConfinedFs*>(user), p)) {
    if (err) *err = "outside the file's folder";
    return false;
  }
  return tinygltf::ReadWholeFile(out, err, p, nullptr);
}

bool no_write(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err = "facerig's glTF reader writes nothing";
  return false;
}

double read_component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      int8_t v;
      std::memcpy(&v, p, 1);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
  }
  return 0;
}

// Reads `count` elements of `ncomp` components starting in a buffer view, with bounds checks.
void read_view(const tinygltf::Model& m, int view_index, size_t offset, size_t count, int ncomp, int ctype, bool normalized,
               size_t stride_hint, double* out, const std::string& file, const std::string& where) {
  if (view_index < 0 || view_index >= static_cast<int>(m.bufferViews.size())) throw Error(file, where, "refers to a missing bufferView");
  const auto& view = m.bufferViews[view_index];
  if (view.buffer < 0 || view.buffer >= static_cast<int>(m.buffers.size()))
    throw Error(file, where, "bufferView refers to a missing buffer");
  const auto& buf = m.buffers[view.buffer].data;
  const size_t csize = tinygltf::GetComponentSizeInBytes(ctype);
  if (csize == 0 || csize > 8) throw Error(file, where, "unknown component type " + std::to_string(ctype));
  const size_t elem = csize * ncomp;
  const size_t stride = view.byteStride ? view.byteStride : (stride_hint ? stride_hint : elem);
  if (view.byteStride && view.byteStride < elem)
    throw Error(file, where,
                "bufferView byteStride " + std::to_string(view.byteStride) + " is smaller than its element (" + std::to_string(elem) +
                    " bytes): the elements would overlap");
  if (view.byteOffset > buf.size() || view.byteLength > buf.size() - view.byteOffset)
    throw Error(file, where, "bufferView runs past the end of its buffer (truncated?)");
  // count x stride checked by division first: a huge count must not wrap around.
  if (count > 0 &&
      (offset > view.byteLength || elem > view.byteLength - offset || (count - 1) > (view.byteLength - offset - elem) / stride))
    throw Error(file, where, "accessor runs past the end of its bufferView (counts disagree with the data)");
  const unsigned char* base = buf.data() + view.byteOffset + offset;
  for (size_t i = 0; i < count; ++i)
    for (int c = 0; c < ncomp; ++c) out[i * ncomp + c] = read_component(base + i * stride + c * csize, ctype, normalized);
}

// An accessor as doubles, #count by #components, sparse substitution included.
std::vector<double> read_accessor(const tinygltf::Model& m, int index, int want_components, const std::string& file,
                                  const std::string& where) {
  if (index < 0 || index >= static_cast<int>(m.accessors.size())) throw Error(file, where, "refers to a missing accessor");
  const auto& a = m.accessors[index];
  const int ncomp = tinygltf::GetNumComponentsInType(a.type);
  if (want_components > 0 && ncomp != want_components)
    throw Error(file, where, "accessor has " + std::to_string(ncomp) + " components, expected " + std::to_string(want_components));
  // An accessor without a bufferView is all zeros (plus sparse values): its count is not
  // backed by any data, so it is held to what a face mesh could need.
  if (a.count > (size_t{1} << 28) || (a.bufferView < 0 && a.count > (size_t{1} << 26)))
    throw Error(file, where, "accessor count " + std::to_string(a.count) + " is more than the file's data can hold");
  std::vector<double> out(a.count * ncomp, 0.0);
  if (a.bufferView >= 0)
    read_view(m, a.bufferView, a.byteOffset, a.count, ncomp, a.componentType, a.normalized, 0, out.data(), file, where);
  if (a.sparse.isSparse) {
    const size_t n = a.sparse.count;
    std::vector<double> idx(n), val(n * ncomp);
    read_view(m, a.sparse.indices.bufferView, a.sparse.indices.byteOffset, n, 1, a.sparse.indices.componentType, false, 0, idx.data(), file,
              where + " sparse indices");
    read_view(m, a.sparse.values.bufferView, a.sparse.values.byteOffset, n, ncomp, a.componentType, a.normalized, 0, val.data(), file,
              where + " sparse values");
    for (size_t k = 0; k < n; ++k) {
      if (!(idx[k] >= 0) || idx[k] >= static_cast<double>(a.count)) throw Error(file, where, "sparse index out of range");
      for (int c = 0; c < ncomp; ++c) out[static_cast<size_t>(idx[k]) * ncomp + c] = val[k * ncomp + c];
    }
  }
  return out;
}

std::vector<std::string> target_names(const tinygltf::Mesh& mesh) {
  std::vector<std::string> names;
  if (mesh.extras.IsObject() && mesh.extras.Has("targetNames")) {
    const auto& arr = mesh.extras.Get("targetNames");
    if (arr.IsArray())
      for (size_t i = 0; i < arr.ArrayLen(); ++i)
        names.push_back(arr.Get(static_cast<int>(i)).IsString() ? arr.Get(static_cast<int>(i)).Get<std::string>() : "");
  }
  return names;
}

// GLB container checks tinygltf leaves out: version 2 only (glTF 1.0 binaries differ),
// lengths that agree with the file, chunks that fit.
void check_glb_header(const std::string& data, const std::string& file) {
  auto u32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, data.data() + at, 4);
    return v;
  };
  if (data.size() < 20) throw Error(file, "header", "GLB shorter than its 12-byte header and first chunk header");
  const uint32_t version = u32(4), length = u32(8);
  if (version != 2)
    throw Error(file, "header",
                "GLB version " + std::to_string(version) + " (facerig reads glTF 2.0; version 1 is the older, incompatible binary glTF)");
  if (length != data.size())
    throw Error(file, "header",
                "GLB header says " + std::to_string(length) + " bytes but the file has " + std::to_string(data.size()) +
                    (length > data.size() ? " (truncated?)" : ""));
  size_t at = 12;
  for (int chunk = 0; at < data.size(); ++chunk) {
    if (data.size() - at < 8) throw Error(file, "chunk " + std::to_string(chunk), "chunk header cut short");
    const uint32_t clen = u32(at), ctype = u32(at + 4);
    if (clen > data.size() - at - 8)
      throw Error(file, "chunk " + std::to_string(chunk), "chunk length " + std::to_string(clen) + " runs past the end of the file");
    if (chunk == 0 && ctype != 0x4E4F534Au) throw Error(file, "chunk 0", "the first chunk is not JSON");
    at += 8 + clen;
  }
}

// The node transform of glTF: matrix, or translation · rotation · scale.
Eigen::Matrix4d node_matrix(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[c * 4 + r];  // column-major
    return M;
  }
  if (n.scale.size() == 3) M.topLeftCorner<3, 3>() = Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]).asDiagonal();
  if (n.rotation.size() == 4) {
    const Eigen::Quaterniond q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);  // glTF: x, y, z, w
    M.topLeftCorner<3, 3>() = q.normalized().toRotationMatrix() * M.topLeftCorner<3, 3>();
  }
  if (n.translation.size() == 3) M.topRightCorner<3, 1>() = Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
  return M;
}

// The world transform of the first node (depth first from the default scene's roots)
// that instantiates mesh 0; false when no node does.
bool mesh_world_matrix(const tinygltf::Model& m, Eigen::Matrix4d& world, std::string& node_name) {
  std::vector<int> roots;
  const int scene = m.defaultScene >= 0 && m.defaultScene < static_cast<int>(m.scenes.size()) ? m.defaultScene : 0;
  if (!m.scenes.empty())
    roots = m.scenes[scene].nodes;
  else {
    std::vector<uint8_t> child(m.nodes.size(), 0);
    for (const auto& n : m.nodes)
      for (int c : n.children)
        if (c >= 0 && c < static_cast<int>(child.size())) child[c] = 1;
    for (size_t i = 0; i < m.nodes.size(); ++i)
      if (!child[i]) roots.push_back(static_cast<int>(i));
  }
  std::vector<std::pair<int, Eigen::Matrix4d>> stack;
  for (auto it = roots.rbegin(); it != roots.rend(); ++it) stack.emplace_back(*it, Eigen::Matrix4d::Identity());
  std::vector<uint8_t> seen(m.nodes.size(), 0);  // a cycle in a broken file ends here
  while (!stack.empty()) {
    auto [i, parent] = stack.back();
    stack.pop_back();
    if (i < 0 || i >= static_cast<int>(m.nodes.size()) || seen[i]) continue;
    seen[i] = 1;
    const Eigen::Matrix4d M = parent * node_matrix(m.nodes[i]);
    if (m.nodes[i].mesh == 0) {
      world = M;
      node_name = m.nodes[i].name;
      return true;
    }
    for (auto c = m.nodes[i].children.rbegin(); c != m.nodes[i].children.rend(); ++c) stack.emplace_back(*c, M);
  }
  return false;
}

// Parses the file with tinygltf, buffer URIs confined to the file's folder.
tinygltf::Model load_model(const std::filesystem::path& path, const std::string& data) {
  const std::string file = path.string();
  const bool binary = data.size() >= 4 && data.compare(0, 4, "glTF") == 0;
  if (mesh_format_from_path(path) == MeshFormat::Glb && !binary) throw Error(file, "header", "not a GLB file (missing 'glTF' magic)");
  if (binary) check_glb_header(data, file);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(ignore_image, nullptr);
  std::error_code ec;
  ConfinedFs confined{std::filesystem::weakly_canonical(std::filesystem::absolute(path.has_parent_path() ? path.parent_path() : "."), ec),
                      {}};
  loader.SetFsCallbacks({confined_exists, unexpanded, confined_read, no_write, &confined});
  tinygltf::Model model;
  std::string err, warn;
  const std::string base_dir = confined.folder.string();
  const bool ok = binary ? loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(data.data()),
                                                       static_cast<unsigned>(data.size()), base_dir)
                         : loader.LoadASCIIFromString(&model, &err, &warn, data.data(), static_cast<unsigned>(data.size()), base_dir);
  if (!ok) {
    if (!confined.refused.empty())
      throw Error(file, "buffers",
                  "a buffer URI leads outside the file's folder (" + confined.refused.front() +
                      "); facerig reads only files in the folder of the glTF");
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    throw Error(file, "", "invalid glTF: " + (err.empty() ? std::string("unreadable") : err));
  }
  return model;
}

// The primitives of mesh 0, concatenated: flat arrays, as read.
struct Gathered {
  std::vector<double> V, N;
  std::vector<int> F;
  std::vector<std::vector<double>> T;  // per morph target, like V
  bool normals = true;                 // every primitive had NORMAL
  size_t ntargets = 0;
};

// Appends the triangles of a primitive whose `nverts` vertices start at `offset`.
void append_indices(const tinygltf::Model& model, const tinygltf::Primitive& prim, size_t offset, size_t nverts, const std::string& file,
                    const std::string& where, std::vector<int>& F) {
  if (prim.indices < 0) {
    for (size_t i = 0; i < nverts; ++i) F.push_back(static_cast<int>(offset + i));
    return;
  }
  const auto idx = read_accessor(model, prim.indices, 1, file, where + ".indices");
  if (idx.size() % 3) throw Error(file, where + ".indices", "count is not a multiple of 3");
  // Checked before any cast: an index past the vertices (or past int) is refused.
  for (double i : idx)
    if (!(i >= 0) || i >= static_cast<double>(nverts)) {
      char buf[48];
      std::snprintf(buf, sizeof buf, "%.0f", i);  // as stored: also NaN or past int
      throw Error(file, where + ".indices", std::string("index ") + buf + " out of range (" + std::to_string(nverts) + " vertices)");
    }
  for (double i : idx) F.push_back(static_cast<int>(i) + static_cast<int>(offset));
}

void append_primitive(const tinygltf::Model& model, size_t pi, const std::string& file, Gathered& g) {
  const auto& prim = model.meshes[0].primitives[pi];
  const std::string where = "meshes[0].primitives[" + std::to_string(pi) + "]";
  if (prim.mode != TINYGLTF_MODE_TRIANGLES && prim.mode != TINYGLTF_MODE_POINTS && prim.mode != -1) return;
  auto pos_it = prim.attributes.find("POSITION");
  if (pos_it == prim.attributes.end()) throw Error(file, where, "no POSITION attribute");
  const size_t offset = g.V.size() / 3;
  const auto p = read_accessor(model, pos_it->second, 3, file, where + ".POSITION");
  g.V.insert(g.V.end(), p.begin(), p.end());
  auto n_it = prim.attributes.find("NORMAL");
  if (n_it != prim.attributes.end() && g.normals) {
    const auto n = read_accessor(model, n_it->second, 3, file, where + ".NORMAL");
    if (n.size() != p.size()) throw Error(file, where + ".NORMAL", "count differs from POSITION");
    g.N.insert(g.N.end(), n.begin(), n.end());
  } else {
    g.normals = false;
  }
  if (prim.mode != TINYGLTF_MODE_POINTS) append_indices(model, prim, offset, p.size() / 3, file, where, g.F);
  if (pi == 0) {
    g.ntargets = prim.targets.size();
    g.T.assign(g.ntargets, {});
  } else if (prim.targets.size() != g.ntargets) {
    throw Error(file, where + ".targets", "primitives disagree on the number of morph targets");
  }
  for (size_t t = 0; t < g.ntargets; ++t) {
    const std::string twhere = where + ".targets[" + std::to_string(t) + "]";
    auto it = prim.targets[t].find("POSITION");
    std::vector<double> d =
        it == prim.targets[t].end() ? std::vector<double>(p.size(), 0.0) : read_accessor(model, it->second, 3, file, twhere);
    if (d.size() != p.size()) throw Error(file, twhere, "count differs from POSITION");
    g.T[t].insert(g.T[t].end(), d.begin(), d.end());
  }
}

// Positions in the scene, as a viewer shows them: the node's world transform applied
// (normals by its inverse transpose, morph offsets by its linear part), and said.
void apply_node_transform(const tinygltf::Model& model, const std::string& file, Mesh& mesh) {
  Eigen::Matrix4d W;
  std::string node;
  if (!mesh_world_matrix(model, W, node)) {
    mesh.notes.push_back("no node instantiates the mesh: positions as stored");
    return;
  }
  if (W.isIdentity(1e-12)) return;
  const Eigen::Matrix3d L = W.topLeftCorner<3, 3>();
  if (!L.allFinite() || std::abs(L.determinant()) < 1e-300)
    throw Error(file, "nodes", "the mesh's node transform is singular or not finite");
  const Eigen::Vector3d t = W.topRightCorner<3, 1>();
  mesh.V = (mesh.V * L.transpose()).rowwise() + t.transpose();
  if (mesh.N.rows()) {
    mesh.N = mesh.N * L.inverse();  // rows: n' = L^-T n
    mesh.N.rowwise().normalize();
  }
  for (auto& tg : mesh.targets) tg.delta = tg.delta * L.transpose();
  if (L.determinant() < 0) mesh.F.col(1).swap(mesh.F.col(2));  // a mirror keeps the faces facing out
  char buf[200];
  const Eigen::Vector3d sc(L.col(0).norm(), L.col(1).norm(), L.col(2).norm());
  std::snprintf(buf, sizeof buf, "node '%s' transform applied (scale %.4g x %.4g x %.4g, translation %.4g %.4g %.4g)", node.c_str(), sc[0],
                sc[1], sc[2], t[0], t[1], t[2]);
  mesh.notes.push_back(buf);
}

}  // namespace

Mesh read_gltf(const std::filesystem::path& path) {
  const std::string file = path.string();
  const tinygltf::Model model = load_model(path, read_text_file(path));
  if (model.meshes.empty()) throw Error(file, "meshes", "the file holds no mesh");
  Gathered g;
  for (size_t pi = 0; pi < model.meshes[0].primitives.size(); ++pi) append_primitive(model, pi, file, g);
  if (g.V.empty()) throw Error(file, "meshes[0]", "no triangle or point primitive with vertices");
  Mesh mesh;
  const Eigen::Index nv = static_cast<Eigen::Index>(g.V.size() / 3);
  mesh.V = Eigen::Map<const MatX3>(g.V.data(), nv, 3);
  mesh.F = Eigen::Map<const MatX3i>(g.F.data(), g.F.size() / 3, 3);
  if (g.normals && g.N.size() == g.V.size()) mesh.N = Eigen::Map<const MatX3>(g.N.data(), nv, 3);
  const auto names = target_names(model.meshes[0]);
  for (size_t t = 0; t < g.ntargets; ++t)
    mesh.targets.push_back({t < names.size() ? names[t] : "target" + std::to_string(t), Eigen::Map<const MatX3>(g.T[t].data(), nv, 3)});
  apply_node_transform(model, file, mesh);
  validate_mesh(mesh, path);
  return mesh;
}

namespace {

// Appends buffer views and accessors to one buffer, 4-byte aligned.
class GlbBuilder {
 public:
  explicit GlbBuilder(tinygltf::Model& m) : m_(m) { m_.buffers.emplace_back(); }

  int add_view(const void* data, size_t bytes, int target) {
    auto& buf = m_.buffers[0].data;
    while (buf.size() % 4) buf.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = buf.size();
    v.byteLength = bytes;
    if (target) v.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    buf.insert(buf.end(), p, p + bytes);
    m_.bufferViews.push_back(v);
    return static_cast<int>(m_.bufferViews.size() - 1);
  }

  int add_accessor(tinygltf::Accessor a) {
    m_.accessors.push_back(std::move(a));
    return static_cast<int>(m_.accessors.size() - 1);
  }

  // float VEC3 rows; min and max where glTF requires them (positions, morph targets).
  int add_vec3(const MatX3& M, bool minmax, int target) {
    std::vector<float> f(M.size());
    for (Eigen::Index i = 0; i < M.rows(); ++i)
      for (int c = 0; c < 3; ++c) f[i * 3 + c] = static_cast<float>(M(i, c));
    tinygltf::Accessor a;
    a.bufferView = add_view(f.data(), f.size() * 4, target);
    a.byteOffset = 0;
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = M.rows();
    a.type = TINYGLTF_TYPE_VEC3;
    if (minmax && M.rows() > 0) {
      a.minValues = {1e300, 1e300, 1e300};
      a.maxValues = {-1e300, -1e300, -1e300};
      for (size_t i = 0; i < f.size(); ++i) {
        a.minValues[i % 3] = std::min<double>(a.minValues[i % 3], f[i]);
        a.maxValues[i % 3] = std::max<double>(a.maxValues[i % 3], f[i]);
      }
    }
    return add_accessor(a);
  }

  int add_indices(const MatX3i& F) {
    std::vector<uint32_t> idx(F.size());
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int c = 0; c < 3; ++c) idx[f * 3 + c] = static_cast<uint32_t>(F(f, c));
    tinygltf::Accessor a;
    a.bufferView = add_view(idx.data(), idx.size() * 4, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.count = idx.size();
    a.type = TINYGLTF_TYPE_SCALAR;
    return add_accessor(a);
  }

  int add_floats(const std::vector<float>& v, bool minmax) {
    tinygltf::Accessor a;
    a.bufferView = add_view(v.data(), v.size() * 4, 0);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = v.size();
    a.type = TINYGLTF_TYPE_SCALAR;
    if (minmax && !v.empty()) {
      a.minValues = {*std::min_element(v.begin(), v.end())};
      a.maxValues = {*std::max_element(v.begin(), v.end())};
    }
    return add_accessor(a);
  }

 private:
  tinygltf::Model& m_;
};

// Normals as glTF requires them: unit length everywhere (a degenerate one points +z).
MatX3 unit_normals(const Mesh& mesh) {
  MatX3 N = mesh.N.rows() == mesh.V.rows() ? mesh.N : vertex_normals(mesh.V, mesh.F);
  for (Eigen::Index i = 0; i < N.rows(); ++i) {
    const double len = N.row(i).norm();
    if (len > 1e-12)
      N.row(i) /= len;
    else
      N.row(i) << 0, 0, 1;
  }
  return N;
}

tinygltf::Mesh make_mesh(GlbBuilder& b, const Mesh& mesh, const MeshWriteOptions& opts) {
  tinygltf::Primitive prim;
  prim.mode = mesh.is_point_cloud() ? TINYGLTF_MODE_POINTS : TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = b.add_vec3(mesh.V, true, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (opts.write_normals && (mesh.N.rows() == mesh.V.rows() || !mesh.is_point_cloud()))
    prim.attributes["NORMAL"] = b.add_vec3(unit_normals(mesh), false, TINYGLTF_TARGET_ARRAY_BUFFER);
  if (!mesh.is_point_cloud()) prim.indices = b.add_indices(mesh.F);
  tinygltf::Mesh gm;
  gm.name = "face";
  if (!mesh.targets.empty()) {
    tinygltf::Value::Array names;
    for (const auto& t : mesh.targets) {
      prim.targets.push_back({{"POSITION", b.add_vec3(t.delta, true, TINYGLTF_TARGET_ARRAY_BUFFER)}});
      names.emplace_back(t.name);
      gm.weights.push_back(0.0);
    }
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(names);
    gm.extras = tinygltf::Value(extras);
  }
  gm.primitives.push_back(prim);
  return gm;
}

// The morph weights of node 0 over time, one LINEAR sampler.
tinygltf::Animation make_animation(GlbBuilder& b, const MorphAnimation& an) {
  tinygltf::AnimationSampler sampler;
  sampler.input = b.add_floats(an.times, true);
  sampler.output = b.add_floats(an.weights, false);
  sampler.interpolation = "LINEAR";
  tinygltf::AnimationChannel ch;
  ch.sampler = 0;
  ch.target_node = 0;
  ch.target_path = "weights";
  tinygltf::Animation anim;
  anim.name = "timeline";
  anim.samplers.push_back(sampler);
  anim.channels.push_back(ch);
  return anim;
}

}  // namespace

void write_glb(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts) {
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "facerig";
  model.asset.copyright = opts.copyright;
  if (!opts.asset_extras.empty()) {
    tinygltf::Value::Object ex;
    for (const auto& [k, v] : opts.asset_extras) ex[k] = tinygltf::Value(v);
    model.asset.extras = tinygltf::Value(ex);
  }
  GlbBuilder builder(model);
  model.meshes.push_back(make_mesh(builder, mesh, opts));
  tinygltf::Node node;
  node.mesh = 0;
  node.name = "face";
  model.nodes.push_back(node);
  if (opts.animation && !mesh.targets.empty() && !opts.animation->times.empty()) {
    if (opts.animation->weights.size() != opts.animation->times.size() * mesh.targets.size())
      throw Error(path.string(), "animation", "weights must be times x targets");
    model.animations.push_back(make_animation(builder, *opts.animation));
  }
  tinygltf::Scene scene;
  scene.nodes = {0};
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  std::ostringstream ss;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, ss, false, true)) throw Error(path.string(), "", "glTF serialisation failed");
  write_file_atomically(path, ss.str());
}

}  // namespace facerig
