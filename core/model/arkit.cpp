#include "core/model/arkit.h"

#include <algorithm>
#include <cmath>

#include "core/align/rigid.h"
#include "core/error.h"
#include "core/geom/closest.h"
#include "core/strings.h"

namespace facerig {

namespace {

// The similarity taking the kit's markers onto the model's base markers, over the markers
// both layouts name and both see.
void place_kit(const RigModel& m, const Layout& kit_layout, const MarkerFrame& kit_markers, double& s, RigidTransform& r, double& rms) {
  std::vector<Vec3> src, dst;
  for (size_t i = 0; i < m.layout.markers.size(); ++i) {
    const int k = kit_layout.index_of(m.layout.markers[i].name);
    if (k < 0 || !kit_markers.seen[k] || !m.base_markers.seen[i]) continue;
    src.push_back(kit_markers.P.row(k).transpose());
    dst.push_back(m.base_markers.P.row(i).transpose());
  }
  if (src.size() < 4)
    throw Error("", "controls",
                "the model's layout shares " + std::to_string(src.size()) +
                    " markers with the face kit's (at least 4 place the kit's shapes on the person)");
  umeyama(src, dst, std::vector<double>(src.size(), 1.0), s, r);
  double sum = 0;
  for (size_t q = 0; q < src.size(); ++q) sum += (s * (r.R * src[q]) + r.T - dst[q]).squaredNorm();
  rms = std::sqrt(sum / src.size());
}

}  // namespace

ArkitControls arkit_controls(const RigModel& m, const FaceModel& kit, const Layout& kit_layout, const MarkerFrame& kit_markers,
                             const std::vector<std::string>& shapes) {
  ArkitControls a;
  a.shapes = shapes;
  RigidTransform r;
  place_kit(m, kit_layout, kit_markers, a.scale, r, a.fit_rms_mm);
  // Each control's point on the kit's skin.
  const int nc = m.num_controls();
  MatX3 on_kit(nc, 3);
  for (int c = 0; c < nc; ++c) {
    const std::string& name = m.layout.markers[m.controls[c]].name;
    const int k = kit_layout.index_of(name);
    if (k < 0) throw Error("", "controls", "control '" + name + "' is no marker of the face kit's layout: its ARKit motion is unknown");
    on_kit.row(c) = kit_markers.P.row(k);
  }
  const std::vector<SurfacePoint> binding = bind_to_surface(kit.head.V, kit.head.F, on_kit);
  const MatX3 rest = surface_positions(kit.head.V, kit.head.F, binding);
  a.D = Eigen::MatrixXd::Zero(3 * nc, shapes.size());
  for (size_t j = 0; j < shapes.size(); ++j) {
    const std::vector<std::string> kits = kit_shapes_of(shapes[j]);
    const bool known = std::any_of(kits.begin(), kits.end(), [&](const std::string& k) { return kit.expression_index(k) >= 0; });
    if (!known) a.unknown.push_back(shapes[j]);
    for (const std::string& ks : kits) {
      const int e = kit.expression_index(ks);
      if (e < 0) continue;
      const MatX3 moved = surface_positions(kit.head.V + kit.expressions[e].delta, kit.head.F, binding) - rest;
      for (int c = 0; c < nc; ++c) a.D.col(j).segment<3>(3 * c) += a.scale * (r.R * moved.row(c).transpose());
    }
    if (known && a.D.col(j).reshaped(3, nc).colwise().norm().maxCoeff() < 0.1) a.silent.push_back(shapes[j]);
  }
  return a;
}

ArkitControls arkit_controls(const RigModel& m, const std::filesystem::path& assets, const std::vector<std::string>& shapes) {
  const FaceModel kit = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(assets / "layout.json");
  return arkit_controls(m, kit, layout, read_markers(assets / "sample_markers.csv", layout), shapes);
}

Eigen::MatrixXd take_controls(const ArkitControls& a, const LiveLinkTake& take) {
  // The take's columns by name: a take may order or spell its header differently.
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(take.weights.rows(), a.shapes.size());
  int matched = 0;
  for (size_t j = 0; j < a.shapes.size(); ++j)
    for (size_t k = 0; k < take.shapes.size(); ++k)
      if (take.shapes[k] == a.shapes[j]) {
        W.col(j) = take.weights.col(static_cast<Eigen::Index>(k));
        matched += std::find(a.unknown.begin(), a.unknown.end(), a.shapes[j]) == a.unknown.end();
      }
  if (matched == 0) throw Error("", "take", "no shape column of the take is one the face kit has a shape for");
  return W * a.D.transpose();
}

std::vector<Keyframe> take_keyframes(const ArkitControls& a, const LiveLinkTake& take, double tolerance_mm) {
  const Eigen::MatrixXd D = take_controls(a, take);
  const Eigen::Index n = D.rows();
  if (n < 2) throw Error("", "take", "fewer than two tracked rows: nothing to play");
  const auto key = [&](Eigen::Index r) { return Keyframe{take.seconds[r] - take.seconds[0], D.row(r).transpose()}; };
  std::vector<Keyframe> keys = {key(0)};
  // Greedy: from the last key, the farthest row such that a key there keeps every row in
  // between within tolerance (straight lines between keys, checked per control).
  Eigen::Index last = 0;
  while (last < n - 1) {
    Eigen::Index next = last + 1;
    for (Eigen::Index r = last + 2; r < n; ++r) {
      bool ok = true;
      for (Eigen::Index q = last + 1; q < r && ok; ++q) {
        const double u = (take.seconds[q] - take.seconds[last]) / std::max(1e-9, take.seconds[r] - take.seconds[last]);
        const Eigen::VectorXd between = (1 - u) * D.row(last).transpose() + u * D.row(r).transpose();
        ok = (between - D.row(q).transpose()).reshaped(3, D.cols() / 3).colwise().norm().maxCoeff() <= tolerance_mm;
      }
      if (!ok) break;
      next = r;
    }
    keys.push_back(key(next));
    last = next;
  }
  return keys;
}

}  // namespace facerig
