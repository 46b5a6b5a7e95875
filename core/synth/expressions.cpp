#include "core/synth/expressions.h"

#include <cmath>

#include "core/error.h"

namespace facerig {

const std::vector<ExpressionPreset>& expression_catalogue() {
  static const std::vector<ExpressionPreset> c = {
      {"raise both brows", {{"browInnerUp_L", 1}, {"browInnerUp_R", 1}, {"browOuterUp_L", 1}, {"browOuterUp_R", 1}}},
      {"raise left brow", {{"browInnerUp_L", 0.8}, {"browOuterUp_L", 1}}},
      {"raise right brow", {{"browInnerUp_R", 0.8}, {"browOuterUp_R", 1}}},
      {"knit brows", {{"browDown_L", 1}, {"browDown_R", 1}, {"browInnerUp_L", 0.25}, {"browInnerUp_R", 0.25}}},
      {"raise left cheek", {{"cheekSquint_L", 1}, {"eyeSquint_L", 0.4}, {"mouthSmile_L", 0.3}}},
      {"raise right cheek", {{"cheekSquint_R", 1}, {"eyeSquint_R", 0.4}, {"mouthSmile_R", 0.3}}},
      {"raise both cheeks", {{"cheekSquint_L", 1}, {"cheekSquint_R", 1}, {"eyeSquint_L", 0.3}, {"eyeSquint_R", 0.3}}},
      {"open mouth wide", {{"jawOpen", 1}, {"mouthLowerDown_L", 0.3}, {"mouthLowerDown_R", 0.3}}},
      {"pucker", {{"mouthPucker", 1}, {"mouthFunnel", 0.3}}},
      {"open eyes wide", {{"eyeWide_L", 1}, {"eyeWide_R", 1}, {"browInnerUp_L", 0.3}, {"browInnerUp_R", 0.3}}},
      {"shut eyes tight",
       {{"eyeBlink_L", 1},
        {"eyeBlink_R", 1},
        {"eyeSquint_L", 0.6},
        {"eyeSquint_R", 0.6},
        {"cheekSquint_L", 0.3},
        {"cheekSquint_R", 0.3},
        {"noseSneer_L", 0.3},
        {"noseSneer_R", 0.3}}},
      {"smile", {{"mouthSmile_L", 1}, {"mouthSmile_R", 1}, {"cheekSquint_L", 0.3}, {"cheekSquint_R", 0.3}}},
      {"wrinkle nose", {{"noseSneer_L", 1}, {"noseSneer_R", 1}, {"mouthUpperUp_L", 0.3}, {"mouthUpperUp_R", 0.3}}},
      {"smile with open mouth",
       {{"mouthSmile_L", 0.9}, {"mouthSmile_R", 0.9}, {"jawOpen", 0.5}, {"cheekSquint_L", 0.3}, {"cheekSquint_R", 0.3}}},
      {"surprise",
       {{"browInnerUp_L", 1},
        {"browInnerUp_R", 1},
        {"browOuterUp_L", 0.8},
        {"browOuterUp_R", 0.8},
        {"eyeWide_L", 0.8},
        {"eyeWide_R", 0.8},
        {"jawOpen", 0.5}}},
      {"frown", {{"browDown_L", 0.8}, {"browDown_R", 0.8}, {"mouthFrown_L", 1}, {"mouthFrown_R", 1}, {"mouthShrugLower", 0.5}}},
  };
  return c;
}

const ExpressionPreset& expression_preset(const std::string& label) {
  for (const auto& p : expression_catalogue())
    if (p.label == label) return p;
  throw Error("", "expression", "unknown expression '" + label + "'");
}

// The rotation about the x axis through `pivot` by `angle` radians, applied to p.
static Vec3 rotate_x(const Vec3& p, const Vec3& pivot, double angle) {
  const Eigen::AngleAxisd r(angle, Vec3::UnitX());
  return pivot + r * (p - pivot);
}

PosedFace::PosedFace(const FaceModel& model, MatX3 identity) : model_(model), identity_(std::move(identity)) {
  const MatX3& jaw = model.expression("jawOpen").delta;
  const Eigen::VectorXd mag = jaw.rowwise().norm();
  const int chin = model.landmarks[8];
  // The jaw joint sits near the ear tragus: just above and behind the top of the jaw line.
  const Vec3 top = 0.5 * (Vec3(identity_.row(model.landmarks[0])) + Vec3(identity_.row(model.landmarks[16])));
  jaw_pivot_ = top + Vec3(0, 8, -12);
  const Vec3 c = identity_.row(chin);
  const double r = (Vec3(c.x(), c.y(), c.z()) - jaw_pivot_).norm();
  const double d = mag[chin];
  jaw_max_rad_ = 2 * std::asin(std::min(1.0, d / (2 * r)));
  // Opening must move the chin the way the kit's jawOpen does.
  if ((rotate_x(c, jaw_pivot_, jaw_max_rad_) - c).dot(Vec3(jaw.row(chin))) < 0) jaw_max_rad_ = -jaw_max_rad_;
  jaw_mask_ = (mag / std::max(1e-9, d)).cwiseMin(1.0);
  jaw_residual_.resize(jaw.rows(), 3);
  for (Eigen::Index i = 0; i < jaw.rows(); ++i) {
    const Vec3 p = identity_.row(i);
    jaw_residual_.row(i) = jaw.row(i) - jaw_mask_[i] * (rotate_x(p, jaw_pivot_, jaw_max_rad_) - p).transpose();
  }
}

MatX3 PosedFace::shape(const ShapeWeights& w_in) const {
  ShapeWeights w = w_in;
  auto get = [&](const char* n) {
    auto it = w.find(n);
    return it == w.end() ? 0.0 : it->second;
  };
  // Weights stay within [0, 1] unless the caller asks for stronger expressions (weights
  // past 1 extrapolate the kit's shapes, as `facerig synth --intensity` does).
  double cap = 1.0;
  for (const auto& [name, weight] : w_in) cap = std::max(cap, weight);
  const double jaw = std::clamp(get("jawOpen"), 0.0, cap);
  // Interactions: an open jaw stretches the lips out of a pucker; a smile pushes the
  // cheeks up further (the effect grows with the square of the smile).
  if (w.count("mouthPucker")) w["mouthPucker"] *= 1.0 - 0.5 * jaw;
  const double smile = 0.5 * (get("mouthSmile_L") + get("mouthSmile_R"));
  for (const char* n : {"cheekSquint_L", "cheekSquint_R"}) w[n] = std::min(cap, get(n) + 0.35 * smile * smile);

  MatX3 V = identity_;
  for (const auto& [name, weight] : w) {
    if (name == "jawOpen" || weight == 0.0) continue;
    V += weight * model_.expression(name).delta;
  }
  if (jaw > 0) {
    // The other shapes ride on the jaw: rotate them with it, then add the part of jawOpen
    // that is not rigid (lips and cheeks stretching) linearly.
    for (Eigen::Index i = 0; i < V.rows(); ++i) {
      if (jaw_mask_[i] <= 0) continue;
      const Vec3 p = V.row(i);
      V.row(i) += jaw_mask_[i] * (rotate_x(p, jaw_pivot_, jaw * jaw_max_rad_) - p).transpose();
    }
    V += jaw * jaw_residual_;
  }
  return V;
}

}  // namespace facerig
