// One drag, a whole expression: the handles an artist has not pinned follow the model's
// prior over its controls (core/model/prior.h) while another is dragged.
#include <algorithm>
#include <cmath>

#include "ui/editor_state.h"

namespace facerig::ui {

namespace {

Vec3 mirrored(const Vec3& v) { return {-v.x(), v.y(), v.z()}; }

// The head-frame axis closest to the view direction n: the one a drag in the view plane
// cannot show.
int depth_axis(const Vec3& n) {
  int a = 0;
  n.cwiseAbs().maxCoeff(&a);
  return a;
}

// Two unit vectors spanning the plane facing the camera (normal n).
void screen_axes(const Vec3& n, Vec3& u, Vec3& v) {
  const Vec3 up = std::abs(n.y()) < 0.9 ? Vec3::UnitY() : Vec3::UnitX();
  u = up.cross(n).normalized();
  v = n.cross(u).normalized();
}

// The pinned axes of every control but the ones in `skip`, at their current values.
ControlConstraints pinned_constraints(const EditorState& s, int skip_a, int skip_b) {
  const int nc = s.model->num_controls();
  ControlConstraints c;
  c.A.resize(0, 3 * nc);
  for (int j = 0; j < nc; ++j) {
    if (j == skip_a || j == skip_b) continue;
    for (int a = 0; a < 3; ++a)
      if (s.pins[j] & (1 << a)) c.add_axis(nc, j, a, s.d[3 * j + a]);
  }
  return c;
}

// What a drag of control k to disp gives: the screen axes (all three in depth), and the
// depth axis too where the artist pinned it.
void add_drag(const EditorState& s, ControlConstraints& c, int k, const Vec3& disp, const Vec3& n, bool in_depth) {
  const int nc = s.model->num_controls();
  if (in_depth) {
    for (int a = 0; a < 3; ++a) c.add_axis(nc, k, a, disp[a]);
    return;
  }
  Vec3 u, v;
  screen_axes(n, u, v);
  c.add_direction(nc, k, u, u.dot(disp));
  c.add_direction(nc, k, v, v.dot(disp));
  if (s.pins[k] & (1 << depth_axis(n))) c.add_direction(nc, k, n, n.dot(Vec3(s.d.segment<3>(3 * k))));
}

int partner_of(const EditorState& s, int k) { return s.mirror && k < static_cast<int>(s.partner.size()) ? s.partner[k] : -1; }

}  // namespace

bool following(const EditorState& s) { return s.follow && s.model && !s.model->prior.empty(); }

void drag_control(EditorState& s, int k, const Vec3& disp, const Vec3& n, bool in_depth) {
  if (!following(s)) {
    set_control(s, k, disp);
    return;
  }
  const int p = partner_of(s, k);
  ControlConstraints c = pinned_constraints(s, k, p);
  add_drag(s, c, k, disp, n, in_depth);
  if (p >= 0) add_drag(s, c, p, mirrored(disp), mirrored(n), in_depth);
  s.d = s.model->complete(c);
  if (s.model->prior.only_quiet(c))
    s.status = s.model->layout.markers[s.model->controls[k]].name +
               " tells the other handles too little (training's cross validation): they stay where they are";
  update_pose(s);
}

int dragged_axes(const Vec3& n, bool in_depth) {
  int mask = 0;
  for (int a = 0; a < 3; ++a)
    if (in_depth || std::abs(n[a]) < 0.9) mask |= 1 << a;  // an axis the view plane shows
  return mask;
}

void pin_dragged(EditorState& s, int k, const Vec3& n, bool in_depth) {
  s.pins[k] |= dragged_axes(n, in_depth);
  if (const int p = partner_of(s, k); p >= 0) s.pins[p] |= dragged_axes(mirrored(n), in_depth);
}

std::vector<int> followed_axes(const EditorState& s) {
  if (!following(s) || s.pins.size() != static_cast<size_t>(s.model->num_controls())) return {};
  std::vector<int> exact = s.pins;
  if (const int k = s.drag.handle; k >= 0 && k < static_cast<int>(exact.size())) {
    exact[k] |= dragged_axes(s.drag.plane_normal, s.drag.depth);
    if (const int p = partner_of(s, k); p >= 0) exact[p] |= dragged_axes(mirrored(s.drag.plane_normal), s.drag.depth);
  }
  return exact;
}

void set_control_axis(EditorState& s, int k, int axis, double value) {
  Vec3 v = s.d.segment<3>(3 * k);
  v[axis] = value;
  s.pins[k] |= 1 << axis;
  const int p = partner_of(s, k);
  if (p >= 0) s.pins[p] |= 1 << axis;
  set_control(s, k, v);
  refollow(s);
}

void refollow(EditorState& s) {
  if (!following(s)) return;
  s.d = complete_pins(*s.model, s.d, s.pins);
  update_pose(s);
}

namespace {

// Pins every axis of k where the handle is drawn: a free axis rode the skin, and pinning it
// keeps it there instead of sending it back to the prior's guess.
void pin_where_drawn(EditorState& s, int k) {
  const Vec3 drawn = drawn_displacement(s, k);
  for (int a = 0; a < 3; ++a)
    if (!(s.pins[k] >> a & 1)) s.d[3 * k + a] = drawn[a];
  s.pins[k] = 7;
}

}  // namespace

void toggle_pin(EditorState& s, int k) {
  push_undo(s);
  const int p = partner_of(s, k);
  if (s.pins[k]) {  // freed: it follows the others
    s.pins[k] = 0;
    if (p >= 0) s.pins[p] = 0;
    refollow(s);
    return;
  }
  pin_where_drawn(s, k);  // pinning moves nothing
  if (p >= 0) pin_where_drawn(s, p);
  update_pose(s);
}

void pin_all(EditorState& s, bool pinned) {
  push_undo(s);
  if (!pinned) {
    std::fill(s.pins.begin(), s.pins.end(), 0);
    refollow(s);
    return;
  }
  for (int k = 0; k < static_cast<int>(s.pins.size()); ++k) pin_where_drawn(s, k);
  update_pose(s);
}

std::string pin_label(int pins) {
  if (pins == 0) return "free";
  std::string l;
  for (int a = 0; a < 3; ++a)
    if (pins & (1 << a)) l += static_cast<char>('x' + a);
  return "pinned " + l;
}

}  // namespace facerig::ui
