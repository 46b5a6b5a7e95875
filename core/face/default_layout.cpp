// The default marker layout on the sample face (capture-format.md, layout.json):
// 29 candidates in 9 groups following the organs and their symmetry, 3 references for
// rigid alignment, and dense markers spread evenly for measuring error.
#include <limits>

#include "core/face/face_model.h"

namespace facerig {

namespace {

struct Placer {
  const FaceModel& m;
  MatX3 N;
  explicit Placer(const FaceModel& model) : m(model), N(vertex_normals(model.head.V, model.face_faces())) {}

  Vec3 lm(int i) const { return m.head.V.row(m.landmarks[i]); }

  // The front-facing face vertex seen first along -z through (x, y): what a frontal
  // camera sees at that image position.
  int front_vertex(double x, double y) const {
    auto dxy = [&](int v) { return std::hypot(m.head.V(v, 0) - x, m.head.V(v, 1) - y); };
    double bd = std::numeric_limits<double>::infinity();
    for (int v = 0; v < m.face_vertices; ++v)
      if (N(v, 2) >= 0.15) bd = std::min(bd, dxy(v));
    int best = -1;  // of the vertices within 1 mm of the ray, the frontmost
    for (int v = 0; v < m.face_vertices; ++v)
      if (N(v, 2) >= 0.15 && dxy(v) <= bd + 1.0 && (best < 0 || m.head.V(v, 2) > m.head.V(best, 2))) best = v;
    return best;
  }
  int at(const Vec3& p) const { return front_vertex(p.x(), p.y()); }
};

struct Spot {
  const char* name;
  const char* group;
  Vec3 p;
};

// The 29 candidates, where the Action Units act. Subject's right is -x. Landmark numbers
// are Multi-PIE's (see assets/ict-face/README).
std::vector<Spot> candidate_spots(const Placer& pl) {
  auto mid = [&](int a, int b) -> Vec3 { return 0.5 * (pl.lm(a) + pl.lm(b)); };
  const double eye_w = (pl.lm(36) - pl.lm(39)).norm();  // ~30 mm
  const Vec3 up(0, 1, 0), out_r(-1, 0, 0), out_l(1, 0, 0);
  return {
      {"brow_inner_R", "inner_brows", pl.lm(21)},
      {"brow_inner_L", "inner_brows", pl.lm(22)},
      {"brow_outer_R", "outer_brows", pl.lm(17)},
      {"brow_mid_R", "outer_brows", pl.lm(19)},
      {"brow_mid_L", "outer_brows", pl.lm(24)},
      {"brow_outer_L", "outer_brows", pl.lm(26)},
      {"lid_upper_R", "eyelids", mid(37, 38)},
      {"lid_lower_R", "eyelids", mid(40, 41)},
      {"lid_upper_L", "eyelids", mid(43, 44)},
      {"lid_lower_L", "eyelids", mid(46, 47)},
      {"cheek_R", "cheeks", Vec3(pl.lm(36).x(), pl.lm(31).y(), 0) + 0.15 * eye_w * out_r},
      {"cheek_low_R", "cheeks", pl.lm(48) + 0.45 * eye_w * out_r + 0.3 * eye_w * up},
      {"cheek_L", "cheeks", Vec3(pl.lm(45).x(), pl.lm(35).y(), 0) + 0.15 * eye_w * out_l},
      {"cheek_low_L", "cheeks", pl.lm(54) + 0.45 * eye_w * out_l + 0.3 * eye_w * up},
      {"nose_wing_R", "nose_wings", pl.lm(31)},
      {"nose_wing_L", "nose_wings", pl.lm(35)},
      {"lip_corner_R", "lip_corners", pl.lm(48)},
      {"lip_corner_L", "lip_corners", pl.lm(54)},
      {"lip_upper_R", "upper_lip", pl.lm(50)},
      {"lip_upper_C", "upper_lip", pl.lm(51)},
      {"lip_upper_L", "upper_lip", pl.lm(52)},
      {"lip_lower_R", "lower_lip", pl.lm(58)},
      {"lip_lower_C", "lower_lip", pl.lm(57)},
      {"lip_lower_L", "lower_lip", pl.lm(56)},
      {"jaw_R", "jaw_chin", pl.lm(5)},
      {"chin_R", "jaw_chin", pl.lm(7)},
      {"chin", "jaw_chin", 0.45 * pl.lm(57) + 0.55 * pl.lm(8)},
      {"chin_L", "jaw_chin", pl.lm(9)},
      {"jaw_L", "jaw_chin", pl.lm(11)},
  };
}

// Cheekbone below each eye and the nose tip (the paper's reference markers).
std::vector<Spot> reference_spots(const Placer& pl) {
  auto mid = [&](int a, int b) -> Vec3 { return 0.5 * (pl.lm(a) + pl.lm(b)); };
  const double eye_w = (pl.lm(36) - pl.lm(39)).norm();
  const Vec3 down(0, -1, 0);
  return {
      {"ref_cheekbone_R", "", mid(40, 41) + 0.4 * eye_w * down},
      {"ref_cheekbone_L", "", mid(46, 47) + 0.4 * eye_w * down},
      {"ref_nose_tip", "", pl.lm(30)},
  };
}

// The groups and the Action Units each serves.
const std::vector<std::pair<const char*, std::vector<std::string>>>& au_groups() {
  static const std::vector<std::pair<const char*, std::vector<std::string>>> groups = {
      {"inner_brows", {"AU1", "AU4"}},         {"outer_brows", {"AU2", "AU4"}},         {"eyelids", {"AU5", "AU7", "AU43", "AU45"}},
      {"cheeks", {"AU6", "AU13", "AU33"}},     {"nose_wings", {"AU9", "AU38"}},         {"lip_corners", {"AU12", "AU15", "AU20"}},
      {"upper_lip", {"AU10", "AU18", "AU22"}}, {"lower_lip", {"AU16", "AU18", "AU25"}}, {"jaw_chin", {"AU17", "AU26", "AU27"}},
  };
  return groups;
}

// Dense markers: farthest-point sampling over the front of the narrow face area, seeded
// at the nose tip, which spreads them evenly and deterministically. The face proper: from
// just below the chin to a hand's width above the brows, between the ends of the jaw line
// (no scalp, no ears).
std::vector<int> dense_vertices(const FaceModel& model, const Placer& pl, int dense) {
  const double top = std::max(pl.lm(19).y(), pl.lm(24).y()) + 40, bottom = pl.lm(8).y() - 5;
  const double half_width = 0.5 * (pl.lm(16).x() - pl.lm(0).x());
  std::vector<int> pool;
  for (int v = 0; v < model.narrow_face_vertices; ++v) {
    const Vec3 p = model.head.V.row(v);
    if (pl.N(v, 2) > 0.2 && p.y() < top && p.y() > bottom && std::abs(p.x()) < half_width) pool.push_back(v);
  }
  std::vector<double> dist(pool.size(), std::numeric_limits<double>::infinity());
  std::vector<int> out;
  int current = model.landmarks[30];
  for (int k = 0; k < dense; ++k) {
    const Vec3 c = model.head.V.row(current);
    size_t far = 0;
    for (size_t i = 0; i < pool.size(); ++i) {
      dist[i] = std::min(dist[i], (Vec3(model.head.V.row(pool[i])) - c).norm());
      if (dist[i] > dist[far]) far = i;
    }
    current = pool[far];
    out.push_back(current);
  }
  return out;
}

}  // namespace

DefaultLayout make_default_layout(const FaceModel& model, int dense) {
  const Placer pl(model);
  DefaultLayout out;
  std::vector<int> verts;
  for (const auto& [gname, aus] : au_groups()) out.layout.groups.push_back({gname, {}, aus});
  for (const auto& s : candidate_spots(pl)) {
    const int g = out.layout.group_index(s.group);
    out.layout.groups[g].markers.push_back(static_cast<int>(out.layout.markers.size()));
    out.layout.markers.push_back({s.name, MarkerRole::Candidate, s.group});
    // Landmarks are vertices already; in-between spots are projected onto the front.
    verts.push_back(pl.at(s.p));
  }
  for (const auto& s : reference_spots(pl)) {
    out.layout.markers.push_back({s.name, MarkerRole::Reference, ""});
    verts.push_back(pl.at(s.p));
  }
  const std::vector<int> dv = dense_vertices(model, pl, dense);
  for (size_t k = 0; k < dv.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "dense_%03zu", k);
    out.layout.markers.push_back({name, MarkerRole::Dense, ""});
    verts.push_back(dv[k]);
  }
  out.markers = MarkerFrame::unseen(static_cast<int>(verts.size()));
  for (size_t i = 0; i < verts.size(); ++i) {
    out.markers.P.row(i) = model.head.V.row(verts[i]);
    out.markers.seen[i] = 1;
  }
  validate_layout(out.layout, "default layout");
  return out;
}

}  // namespace facerig
