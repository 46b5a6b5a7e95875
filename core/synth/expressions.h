// Expressions for synthetic captures: a catalogue of labelled FACS-like poses over the
// sample face's shapes, and a non-linear face (the jaw rotates about its joint, some
// shapes interact) that turns weights into vertex positions.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "core/face/face_model.h"

namespace facerig {

// Weights by expression-shape name; "jaw" is handled by rotation, see PosedFace.
using ShapeWeights = std::map<std::string, double>;

struct ExpressionPreset {
  std::string label;     // e.g. "raise both brows" (the paper's Table 1 names)
  ShapeWeights weights;  // at full intensity
};

// The catalogue: raise both brows, raise one brow (left/right), knit brows, raise one
// cheek (left/right), raise both cheeks, open mouth wide, pucker, open eyes wide, shut
// eyes tight, smile, wrinkle nose, and mixtures.
const std::vector<ExpressionPreset>& expression_catalogue();
const ExpressionPreset& expression_preset(const std::string& label);  // throws if unknown

// One person's face: identity shape plus expression, with a jaw that rotates.
class PosedFace {
 public:
  // identity: full-head vertex positions (mm) of the person, same topology as model.head.
  PosedFace(const FaceModel& model, MatX3 identity);

  // Full-head positions for the weights (mm). jawOpen rotates the lower face about the
  // jaw joint axis; pucker weakens as the jaw opens; smiling lifts the cheeks further.
  MatX3 shape(const ShapeWeights& w) const;
  const MatX3& identity() const { return identity_; }

 private:
  const FaceModel& model_;
  MatX3 identity_;
  Eigen::VectorXd jaw_mask_;  // 0..1 how much each vertex follows the jaw bone
  MatX3 jaw_residual_;        // jawOpen minus its rigid part, blended linearly
  Vec3 jaw_pivot_;
  double jaw_max_rad_ = 0;
};

}  // namespace facerig
