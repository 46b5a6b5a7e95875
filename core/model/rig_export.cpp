#include "core/model/rig_export.h"

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/geom/closest.h"
#include "core/io/mesh_io.h"
#include "core/model/posing.h"

namespace facerig {
namespace fs = std::filesystem;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using nlohmann::json;

namespace {

constexpr double kSkinScaleMm = 10;  // a skin shape key at value 1 moves its control's point 10 mm

// The model as the rig file holds it, in mm: V(d) = base + constant + Σ w_j(d) basis_j
// + skin · R, R = d - (bound_constant + Σ w_j bound_j) per control (tolerance 0).
struct RigTerms {
  OutputTerms t;
  VectorXd constant;         // the model's constant less its value at rest
  MatX3 bound_constant;      // controls by 3: what `constant` moves each bound point
  std::vector<MatX3> bound;  // per weight: what basis_j moves each bound point
  VectorXd scale;            // per weight: its largest size over the training frames
  bool skin = false;
};

MatX3 as_vertices(const VectorXd& y, Eigen::Index nv) { return Eigen::Map<const MatX3>(y.data(), nv, 3); }

RigTerms rig_terms(const RigModel& m) {
  RigTerms r;
  r.t = m.regressor->output_terms();
  const Eigen::Index nv = m.base.V.rows();
  if (r.t.constant.size() != 3 * nv) throw Error("", "model", "the model's outputs do not match its base mesh");
  r.constant = r.t.constant;
  if (m.rest_offset.size() == r.constant.size()) r.constant -= m.rest_offset;
  if (m.reach.size() == nv) {  // the motion's reach, baked into the targets: one gain per vertex
    for (Eigen::Index v = 0; v < nv; ++v) {
      r.constant.segment<3>(3 * v) *= m.reach[v];
      r.t.basis.middleRows<3>(3 * v) *= m.reach[v];
    }
  }
  r.skin = m.skin_basis.cols() == m.num_controls() && m.skin_basis.rows() == nv;
  // Bound points are barycentric: linear in the vertices, so they move with each term.
  r.bound_constant = surface_positions(as_vertices(r.constant, nv), m.base.F, m.control_binding);
  const Eigen::Index J = r.t.basis.cols();
  r.scale = VectorXd::Constant(J, 1e-12);
  for (Eigen::Index i = 0; i < m.train_inputs.rows(); ++i)
    r.scale = r.scale.cwiseMax(output_weights(r.t, m.train_inputs.row(i).transpose()).cwiseAbs());
  for (Eigen::Index j = 0; j < J; ++j) {
    const VectorXd b = r.t.basis.col(j);
    r.bound.push_back(surface_positions(as_vertices(b, nv), m.base.F, m.control_binding));
  }
  return r;
}

MatX3 residual(const RigModel& m, const RigTerms& r, const VectorXd& w, const VectorXd& d) {
  MatX3 moved = r.bound_constant;
  for (Eigen::Index j = 0; j < w.size(); ++j) moved += w[j] * r.bound[j];
  MatX3 R(m.num_controls(), 3);
  for (int k = 0; k < m.num_controls(); ++k) R.row(k) = d.segment<3>(3 * k).transpose() - moved.row(k);
  return R;
}

json rows(const MatrixXd& M) {
  json a = json::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    json row = json::array();
    for (Eigen::Index j = 0; j < M.cols(); ++j) row.push_back(M(i, j));
    a.push_back(row);
  }
  return a;
}

json list(const VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

std::string weight_target(Eigen::Index j) {
  char b[32];
  std::snprintf(b, sizeof b, "facerig_w%02d", static_cast<int>(j));
  return b;
}

}  // namespace

fs::path rig_data_path(const fs::path& glb) {
  fs::path p = glb;
  p.replace_extension(".rig.json");
  return p;
}

MatX3 pose_from_rig_terms(const RigModel& m, const VectorXd& d) {
  const RigTerms r = rig_terms(m);
  const Eigen::Index nv = m.base.V.rows();
  const VectorXd w = output_weights(r.t, m.bounded_input(d));  // the file's input_bound
  MatX3 V = m.base.V + as_vertices(r.constant, nv);
  for (Eigen::Index j = 0; j < w.size(); ++j) V += w[j] * as_vertices(r.t.basis.col(j), nv);
  if (r.skin) V += m.skin_basis * residual(m, r, w, d);
  return V;
}

fs::path export_rig(const fs::path& glb, const RigModel& m, const std::string& model_name, const ArkitControls* arkit) {
  if (mesh_format_from_path(glb) != MeshFormat::Glb) throw Error(glb.string(), "out", "the rig is written as .glb");
  RigTerms r;
  try {
    r = rig_terms(m);
  } catch (const Error& e) { throw Error(glb.string(), "model", e.reason()); }
  const Eigen::Index nv = m.base.V.rows(), J = r.t.basis.cols();
  const std::vector<std::string> names = control_names(m);
  fs::path data = rig_data_path(glb);

  Mesh out;
  out.V = m.base.V * 1e-3;  // glTF is in metres
  out.F = m.base.F;
  json targets = json::array();
  auto add = [&](const std::string& name, const MatX3& delta_mm, json info) {
    out.targets.push_back({name, delta_mm * 1e-3});
    info["name"] = name;
    targets.push_back(std::move(info));
  };
  add("facerig_constant", as_vertices(r.constant, nv), {{"role", "constant"}, {"value", 1.0}});
  for (Eigen::Index j = 0; j < J; ++j)
    add(weight_target(j), as_vertices(r.t.basis.col(j), nv) * r.scale[j], {{"role", "weight"}, {"weight", j}, {"scale", r.scale[j]}});
  if (r.skin)
    for (int k = 0; k < m.num_controls(); ++k)
      for (int a = 0; a < 3; ++a) {
        MatX3 delta = MatX3::Zero(nv, 3);
        delta.col(a) = m.skin_basis.col(k) * kSkinScaleMm;
        add("facerig_skin_" + names[k] + "_" + "xyz" [a], delta, {
          {"role", "skin"}, {"control", k}, {"axis", a}, { "scale", kSkinScaleMm }
        });
      }
  for (size_t j = 0; arkit && j < arkit->shapes.size(); ++j) {
    std::string name = arkit->shapes[j];  // ARKit's own spelling: jawOpen
    name[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(name[0])));
    add(name, m.pose(arkit->D.col(static_cast<Eigen::Index>(j))) - m.base.V, {{"role", "arkit"}, {"arkit", arkit->shapes[j]}});
  }

  json controls = json::array();
  const MatX3 rest = m.bound_points(m.base.V);
  for (int k = 0; k < m.num_controls(); ++k) {
    MatrixXd bj(J, 3);
    for (Eigen::Index j = 0; j < J; ++j) bj.row(j) = r.bound[j].row(k);
    double range = 0;
    for (Eigen::Index i = 0; i < m.train_inputs.rows(); ++i) range = std::max(range, m.train_inputs.row(i).segment<3>(3 * k).norm());
    controls.push_back({{"name", names[k]},
                        {"rest", {rest(k, 0), rest(k, 1), rest(k, 2)}},
                        {"bound_constant", {r.bound_constant(k, 0), r.bound_constant(k, 1), r.bound_constant(k, 2)}},
                        {"bound_weights", rows(bj)},
                        {"training_range_mm", range}});
  }
  json w = {{"kind", r.t.kind}, {"in_mean", list(r.t.in_mean)}, {"in_scale", r.t.in_scale}};
  if (r.t.kind == "rbf") {
    w["gamma"] = r.t.gamma;
    w["support"] = rows(r.t.support);
    w["A"] = rows(r.t.A);
    w["offset"] = list(r.t.offset);
    w["zscale"] = list(r.t.zscale);
    w["trend"] = rows(r.t.trend);
  }
  if (m.input_axes.size()) w["input_bound"] = {{"axes", rows(m.input_axes)}, {"edges", rows(m.input_edges)}};
  const json rig = {{"format", "facerig-rig"},
                    {"version", 1},
                    {"mesh", glb.filename().string()},
                    {"model", model_name},
                    {"units", "mm (the mesh file: metres)"},
                    {"skin_follows_handles", r.skin},
                    {"controls", controls},
                    {"weights", w},
                    {"targets", targets}};
  MeshWriteOptions o;
  o.asset_extras = {{"units", "metres"},
                    {"content", "a facerig rig: the base mesh with the model's output basis and skin correction as morph targets"},
                    {"rig", data.filename().string()}};
  if (!model_name.empty()) o.asset_extras.emplace_back("model", model_name);
  write_mesh(glb, out, o);
  write_file_atomically(data, rig.dump() + "\n");
  return data;
}

}  // namespace facerig
