// posegraft/runtime/adapters/positions_to_rotations.hpp -- joint positions (+ states) -> a Frame of
// local rotations for any layout.
//
// Depth trackers are surer of joint positions than of joint orientations, and most
// recorded datasets (the Kinect v2 CSV recordings, 3D keypoints) hold positions only.
// PositionsToRotations turns the global joint positions of one frame, in
// posegraft's body frame (metres; see sensor_space.hpp for the camera transforms),
// into the local rotations the rest of posegraft consumes.
//
// Method (per joint j, parents first; details and figures in docs/sensors.md):
//   * swing: the bone of j is the segment from j to its "aim" child (chosen at setup:
//     a midline child for a midline joint, else the child with the deepest subtree,
//     then the longest rest offset). The global rotation of j turns the rest
//     direction of that bone onto the measured direction p[aim] - p[j].
//   * twist (rotation about the bone): from the first usable reference, tried in
//     order and fixed at setup:
//       1. twin_pair  - the line between a left/right pair of children (hip line at
//                       the pelvis, shoulder line at the chest, ears/eyes at the head);
//       2. other_child - another child off the bone axis (the thumb at the wrist);
//       3. twin_pair along the aim chain, up to two levels down (the shoulder line
//          for a mid-spine joint or for the pelvis when the hips are missing);
//       4. hinge      - the bend plane of this bone and the next one, for a limb pair
//                       (upper arm from the elbow bend, thigh from the knee bend): both
//                       segments at least hinge_min_segment_fraction of the figure's
//                       height, their lengths within a factor 1.5 of each other (so not
//                       the clavicle), and within 45 degrees of each other at rest (so
//                       not shank + foot: the knee stays a pure hinge).
//     The rest and measured (bone, reference) pairs give two orthonormal frames; the
//     rotation between them matches the bone exactly and the reference in its plane
//     (math::frame_from_two_axes). A reference nearly parallel to the bone, or a
//     nearly straight hinge, is blended out linearly between two angles
//     (PositionsOptions) towards the fallback below, so the output has no jumps.
//   * fallback twist: the minimal rotation from the parent (local twist 0). This is
//     what a hinge joint does anatomically (elbow, knee), and what remains when no
//     reference is present.
//   * undetermined bone (j or its aim child missing, or the measured bone shorter than
//     min_bone_length_m): local rotation identity (the rest pose relative to the
//     parent). When the aim child is missing but a reference of j's own children is
//     present (pelvis with the spine missing but both hips seen), the minimal rotation
//     that aligns that reference is used instead, so the heading survives.
//   * leaves without an end site: identity; their rotation moves nothing.
//   * root translation: p[root] - offset(root); with the root missing, the mean of
//     p[j] - rest[j] over the present joints.
//
// States (StatePolicy::from_rotation, the default): the state of joint j in the
// output describes its *rotation*: missing when undetermined (identity fallback),
// inferred when any point it was computed from is inferred or the heading-only
// fallback was used, tracked otherwise; Frame::confidence is the minimum of the
// given confidences of those points. A joint reported missing by the sensor is
// therefore missing in the output, and so is the parent whose bone points at it.
// Leaves without an end site keep their input state. StatePolicy::copy copies states
// and confidences unchanged instead. Measured positions are always copied to the
// output (Frame::position_m, has_positions = true).
//
// Body proportions: fit_proportions() builds a copy of the layout with the bone
// lengths of the tracked person (median over frames where both ends are tracked;
// left/right averaged; unmeasured bones scaled by the median length ratio) and the
// directions of the branch bones (a bone that is not its parent's aim: hips, shoulders,
// thumbs) averaged in the parent's solved frame. Aim-bone directions stay those of
// the layout, so its rest pose stays a T-pose. FK of the solved rotations on the
// fitted skeleton then lands on the measured joints (to the person's own variation).
//
// Hot path: solve() allocates nothing, throws nothing, does no I/O and is
// deterministic. Construction and fit_proportions() allocate and may throw
// posegraft::Error.
//
// Thread safety: a constructed PositionsToRotations is immutable; solve() is const
// and may be called from any number of threads at once (each with its own output).
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/runtime/adapters/sensor_space.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace posegraft::adapters {

/// Where the rotation of a bone about its own axis comes from.
enum class TwistSource : std::uint8_t {
  none = 0,         ///< no reference: minimal rotation from the parent (local twist 0)
  twin_pair = 1,    ///< the line between a left/right pair of descendants
  other_child = 2,  ///< another child of the joint, off the bone axis
  hinge = 3,        ///< the bend plane of this bone and the next one
};
const char* to_string(TwistSource) noexcept;

/// How states and confidences of the output frame are set (see the header comment).
enum class StatePolicy : std::uint8_t { from_rotation = 0, copy = 1 };

inline constexpr int kMaxTwistReferences = 4;

/// One twist reference of a joint, fixed at setup.
struct TwistReference {
  TwistSource source = TwistSource::none;
  int first = -1;       ///< twin_pair: the left joint; other_child: the child; hinge: the aim child
  int second = -1;      ///< twin_pair: the right joint; hinge: the grandchild; else -1
  glm::vec3 rest{0.f};  ///< the reference in the rest pose (body frame): pair line, child offset, hinge normal
};

/// How the rotation of one joint is found, fixed at setup (inspect with rule()).
struct JointRule {
  int aim = -1;              ///< child whose bone gives the swing; -1 for a leaf
  glm::vec3 aim_rest{0.f};   ///< unit rest direction of that bone (body frame)
  int reference_count = 0;
  std::array<TwistReference, kMaxTwistReferences> references{};
  bool moves_positions = false;  ///< has children or an end site
};

struct PositionsOptions {
  /// Inferred points count as present (the rotations computed from them are labelled
  /// inferred). false: inferred points are treated like missing ones.
  bool use_inferred = true;
  /// A measured bone shorter than this (metres) gives no direction.
  float min_bone_length_m = 0.01f;
  /// twin_pair / other_child reference: ignored below this angle to the bone (degrees),
  /// trusted fully from reference_full_angle_deg, linear blend between.
  float reference_min_angle_deg = 10.f;
  float reference_full_angle_deg = 20.f;
  /// hinge reference: ignored below this bend (degrees), trusted fully from
  /// hinge_full_bend_deg.
  float hinge_min_bend_deg = 10.f;
  float hinge_full_bend_deg = 25.f;
  /// A rest limb bent by at least this much (degrees) defines its own hinge plane;
  /// a straighter one uses the anatomical default (arms and spine bend forward, legs
  /// backward).
  float rest_bend_min_deg = 5.f;
  /// Both segments of a hinge must be at least this fraction of the rest figure's height.
  float hinge_min_segment_fraction = 0.12f;
  StatePolicy state_policy = StatePolicy::from_rotation;
};

/// Optional per-frame diagnostics of solve().
struct SolveDetail {
  int joint_count = 0;
  std::array<glm::quat, kMaxJoints> global;        ///< solved global rotations
  std::array<TwistSource, kMaxJoints> twist_used;  ///< reference actually used (none = minimal twist)
  std::array<float, kMaxJoints> twist_weight;      ///< 0..1 blend weight of that reference
  std::array<bool, kMaxJoints> determined;         ///< false: identity fallback
};

class PositionsToRotations {
 public:
  PositionsToRotations() = default;
  /// Precomputes the rules of every joint. Throws posegraft::Error for an empty
  /// skeleton or inconsistent options (non-positive or unordered angles).
  explicit PositionsToRotations(const Skeleton& skeleton, const PositionsOptions& options = {});

  const Skeleton& skeleton() const noexcept { return skeleton_; }
  const PositionsOptions& options() const noexcept { return options_; }
  const JointRule& rule(int joint) const { return rules_[static_cast<std::size_t>(joint)]; }
  /// Rest global positions (FK of the identity pose), metres.
  const glm::vec3& rest_position(int joint) const { return rest_[static_cast<std::size_t>(joint)]; }

  /// in.position_m (body frame, metres, valid when in.has_positions), in.state and
  /// in.confidence -> out (see the header comment). Requires in.joint_count() ==
  /// skeleton().joint_count(); `in` and `out` may be the same object.
  void solve(const Frame& in, Frame& out, SolveDetail* diag = nullptr) const noexcept;

 private:
  Skeleton skeleton_;
  PositionsOptions options_;
  std::vector<JointRule> rules_;
  std::vector<glm::vec3> rest_;
  float sin_ref_min_ = 0.f, sin_ref_full_ = 0.f, sin_hinge_min_ = 0.f, sin_hinge_full_ = 0.f;
};

// --- body proportions ---------------------------------------------------------------

struct FitOptions {
  /// Bones measured in fewer frames keep the layout length times the global scale.
  int min_samples = 10;
  /// Average the lengths (and mirrored branch directions) of left/right twins.
  bool symmetric = true;
  /// Also fit the directions of branch bones (see the header comment).
  bool fit_branch_directions = true;
  /// Solve/refit rounds for the branch directions.
  int iterations = 2;
  /// Count inferred ends as measured (default: tracked ends only).
  bool use_inferred = false;
};

struct FitReport {
  int frames_used = 0;
  /// Median of measured / layout length over the measured bones (1 = layout size).
  float global_scale = 1.f;
  /// Per joint (bone from its parent): number of frames measured, fitted and layout
  /// length (metres), and the median absolute deviation of the measured length.
  std::vector<int> samples;
  std::vector<float> length_m, layout_length_m, length_mad_m;
  /// Per joint: angle (degrees) between the fitted and the layout direction of its bone.
  std::vector<float> direction_change_deg;
};

/// A copy of `layout` (same names, parents, mirrors, source indices and name) with
/// the proportions of the person in `frames` (body frame positions, has_positions).
/// Throws posegraft::Error when no frame has positions or joint counts differ.
Skeleton fit_proportions(const Skeleton& layout, const std::vector<Frame>& frames, const FitOptions& options = {},
                         FitReport* report = nullptr, const PositionsOptions& solver_options = {});

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(TwistSource s) noexcept {
  switch (s) {
    case TwistSource::none: return "none";
    case TwistSource::twin_pair: return "twin_pair";
    case TwistSource::other_child: return "other_child";
    case TwistSource::hinge: return "hinge";
  }
  return "?";
}

namespace detail {

inline float deg_to_rad(float d) noexcept { return d * math::kPi / 180.f; }

/// 0 below lo, 1 above hi, linear between (lo < hi).
inline float ramp(float x, float lo, float hi) noexcept {
  if (!(x > lo)) return 0.f;
  if (x >= hi) return 1.f;
  return (x - lo) / (hi - lo);
}

inline JointState worse(JointState a, JointState b) noexcept {
  return static_cast<std::uint8_t>(a) > static_cast<std::uint8_t>(b) ? a : b;
}

inline float min_confidence(float a, float b) noexcept {
  if (a < 0.f) return b;
  if (b < 0.f) return a;
  return a < b ? a : b;
}

inline int subtree_depth(const Skeleton& s, int j) {
  int d = 0;
  for (int c : s.children(j)) d = std::max(d, 1 + subtree_depth(s, c));
  return d;
}

}  // namespace detail

inline PositionsToRotations::PositionsToRotations(const Skeleton& skeleton, const PositionsOptions& options)
    : skeleton_(skeleton), options_(options) {
  const int n = skeleton_.joint_count();
  if (n <= 0) throw Error(skeleton_.name(), 0, "PositionsToRotations: empty skeleton");
  const auto bad_pair = [](float lo, float hi) { return !(lo >= 0.f) || !(hi > lo) || !(hi < 90.f); };
  if (bad_pair(options_.reference_min_angle_deg, options_.reference_full_angle_deg))
    throw Error(skeleton_.name(), 0, "PositionsOptions: need 0 <= reference_min_angle_deg < reference_full_angle_deg < 90");
  if (bad_pair(options_.hinge_min_bend_deg, options_.hinge_full_bend_deg))
    throw Error(skeleton_.name(), 0, "PositionsOptions: need 0 <= hinge_min_bend_deg < hinge_full_bend_deg < 90");
  if (!(options_.min_bone_length_m >= 0.f))
    throw Error(skeleton_.name(), 0, "PositionsOptions: min_bone_length_m must be >= 0");
  sin_ref_min_ = std::sin(detail::deg_to_rad(options_.reference_min_angle_deg));
  sin_ref_full_ = std::sin(detail::deg_to_rad(options_.reference_full_angle_deg));
  sin_hinge_min_ = std::sin(detail::deg_to_rad(options_.hinge_min_bend_deg));
  sin_hinge_full_ = std::sin(detail::deg_to_rad(options_.hinge_full_bend_deg));

  // Rest global positions: rest rotations are identity, so offsets simply add up.
  rest_.assign(static_cast<std::size_t>(n), glm::vec3(0.f));
  float min_y = 0.f, max_y = 0.f;
  for (int j = 0; j < n; ++j) {
    const int p = skeleton_.parent(j);
    rest_[static_cast<std::size_t>(j)] = (p < 0 ? glm::vec3(0.f) : rest_[static_cast<std::size_t>(p)]) + skeleton_.offset(j);
    const float y = rest_[static_cast<std::size_t>(j)].y;
    if (j == 0 || y < min_y) min_y = y;
    if (j == 0 || y > max_y) max_y = y;
  }
  const float height = std::max(max_y - min_y, 1e-3f);
  const float hinge_min_len = options_.hinge_min_segment_fraction * height;

  std::vector<int> depth(static_cast<std::size_t>(n));
  for (int j = n - 1; j >= 0; --j) depth[static_cast<std::size_t>(j)] = detail::subtree_depth(skeleton_, j);

  rules_.assign(static_cast<std::size_t>(n), JointRule{});
  // Aim children first (the references look at the aims of descendants).
  for (int j = 0; j < n; ++j) {
    JointRule& r = rules_[static_cast<std::size_t>(j)];
    r.moves_positions = !skeleton_.children(j).empty() || skeleton_.joint(j).has_end_site;
    const bool midline = skeleton_.mirror(j) == j;
    int best = -1;
    for (int c : skeleton_.children(j)) {
      if (glm::length(skeleton_.offset(c)) < 1e-6f) continue;  // no direction at rest
      if (best < 0) {
        best = c;
        continue;
      }
      const bool c_mid = skeleton_.mirror(c) == c, b_mid = skeleton_.mirror(best) == best;
      if (midline && c_mid != b_mid) {
        if (c_mid) best = c;
        continue;
      }
      const int dc = depth[static_cast<std::size_t>(c)], db = depth[static_cast<std::size_t>(best)];
      if (dc != db) {
        if (dc > db) best = c;
        continue;
      }
      if (glm::length(skeleton_.offset(c)) > glm::length(skeleton_.offset(best)) + 1e-7f) best = c;
    }
    r.aim = best;
    if (best >= 0) r.aim_rest = glm::normalize(skeleton_.offset(best));
  }

  const auto rest_at = [&](int j) { return rest_[static_cast<std::size_t>(j)]; };
  // Twin pair among the children of g (excluding `exclude`), left = larger rest x.
  const auto find_twins = [&](int g, int exclude, int& left, int& right) {
    for (int c : skeleton_.children(g)) {
      if (c == exclude) continue;
      const int m = skeleton_.mirror(c);
      if (m == c || m == exclude || skeleton_.parent(m) != g) continue;
      left = rest_at(c).x >= rest_at(m).x ? c : m;
      right = left == c ? m : c;
      return true;
    }
    return false;
  };

  for (int j = 0; j < n; ++j) {
    JointRule& r = rules_[static_cast<std::size_t>(j)];
    if (r.aim < 0) continue;
    const auto add = [&](TwistSource s, int a, int b, const glm::vec3& rest) {
      if (r.reference_count >= kMaxTwistReferences) return;
      // Unusable at rest when parallel to the bone.
      const glm::vec3 perp = rest - glm::dot(rest, r.aim_rest) * r.aim_rest;
      if (s != TwistSource::hinge && glm::length(perp) < sin_ref_full_ * glm::length(rest)) return;
      TwistReference& t = r.references[static_cast<std::size_t>(r.reference_count++)];
      t.source = s;
      t.first = a;
      t.second = b;
      t.rest = rest;
    };
    // 1. twin pair among j's own children.
    int left = -1, right = -1;
    const bool own_twins = find_twins(j, r.aim, left, right);
    if (own_twins) add(TwistSource::twin_pair, left, right, rest_at(left) - rest_at(right));
    // 2. another child off the bone axis: the one making the largest angle with the bone.
    int other = -1;
    float other_sin = 0.f;
    for (int c : skeleton_.children(j)) {
      if (c == r.aim || (own_twins && (c == left || c == right))) continue;
      const float len = glm::length(skeleton_.offset(c));
      if (len < 1e-6f) continue;
      const glm::vec3 d = skeleton_.offset(c) / len;
      const float s = glm::length(glm::cross(d, r.aim_rest));
      if (s > other_sin) {
        other_sin = s;
        other = c;
      }
    }
    if (other >= 0) add(TwistSource::other_child, other, -1, skeleton_.offset(other));
    // 3. twin pairs along the aim chain, up to two levels down.
    int g = r.aim;
    for (int level = 0; level < 2 && g >= 0; ++level) {
      int l2 = -1, r2 = -1;
      if (find_twins(g, rules_[static_cast<std::size_t>(g)].aim, l2, r2)) {
        add(TwistSource::twin_pair, l2, r2, rest_at(l2) - rest_at(r2));
        break;
      }
      g = rules_[static_cast<std::size_t>(g)].aim;
    }
    // 4. hinge: the bend plane of this bone and the next, for long limb segments.
    // A limb pair: two long segments of similar length (upper arm + forearm, thigh +
    // shank; not clavicle + upper arm), roughly in line at rest (not shank + foot).
    const int c = r.aim;
    const int gc = rules_[static_cast<std::size_t>(c)].aim;
    const float len_c = glm::length(skeleton_.offset(c));
    const float len_g = gc >= 0 ? glm::length(skeleton_.offset(gc)) : 0.f;
    const bool limb_pair = gc >= 0 && len_c >= hinge_min_len && len_g >= hinge_min_len && len_c <= 1.5f * len_g &&
                           len_g <= 1.5f * len_c && glm::dot(r.aim_rest, skeleton_.offset(gc) / len_g) > std::cos(detail::deg_to_rad(45.f));
    if (limb_pair) {
      const glm::vec3 a = r.aim_rest;
      const glm::vec3 f = skeleton_.offset(gc) / len_g;
      glm::vec3 normal = glm::cross(a, f);
      if (glm::length(normal) < std::sin(detail::deg_to_rad(options_.rest_bend_min_deg))) {
        // Straight at rest: anatomical bend direction. Legs (bone pointing down) bend
        // backwards (-Z), arms and the spine bend forwards (+Z).
        const glm::vec3 bend_dir = a.y < -0.5f ? glm::vec3(0.f, 0.f, -1.f) : glm::vec3(0.f, 0.f, 1.f);
        normal = glm::cross(a, bend_dir);
      }
      if (glm::length(normal) > 1e-6f) add(TwistSource::hinge, c, gc, glm::normalize(normal));
    }
  }
}

inline void PositionsToRotations::solve(const Frame& in, Frame& out, SolveDetail* diag) const noexcept {
  const int n = skeleton_.joint_count();
  POSEGRAFT_ASSERT(in.joint_count() == n, "frame and skeleton joint counts differ");
  const bool has = in.has_positions;
  // Everything read from `in` below is read before the same joint is written to
  // `out`, except the position arrays, which are copied first (aliasing is allowed).
  if (&in != &out) {
    out.position_m = in.position_m;
    out.state = in.state;
    out.confidence = in.confidence;
    out.time_s = in.time_s;
  }
  out.has_positions = has;
  out.pose.joint_count = n;
  const std::array<JointState, kMaxJoints> in_state = out.state;   // values of `in` (copied above or same object)
  const std::array<float, kMaxJoints> in_conf = out.confidence;
  const auto pos = [&](int j) { return out.position_m[static_cast<std::size_t>(j)]; };
  const auto ok = [&](int j) {
    if (!has) return false;
    const JointState s = in_state[static_cast<std::size_t>(j)];
    if (s == JointState::missing || (s == JointState::inferred && !options_.use_inferred)) return false;
    return math::is_finite(pos(j));
  };

  std::array<glm::quat, kMaxJoints> global;
  if (diag) diag->joint_count = n;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = skeleton_.parent(j);
    const glm::quat gp = p < 0 ? math::identity() : global[static_cast<std::size_t>(p)];
    const JointRule& r = rules_[ju];
    glm::quat g = gp;
    JointState st = JointState::missing;
    float conf = kNoConfidence;
    TwistSource used = TwistSource::none;
    float used_w = 0.f;
    bool determined = false;

    if (r.aim < 0) {
      // Leaf: nothing to aim at. Invisible without an end site, so it keeps its state.
      st = r.moves_positions ? JointState::missing : in_state[ju];
      conf = r.moves_positions ? 0.f : in_conf[ju];
      determined = !r.moves_positions;
    } else if (ok(j) && ok(r.aim) && glm::length(pos(r.aim) - pos(j)) >= std::max(options_.min_bone_length_m, 1e-9f)) {
      const glm::vec3 aim_now = glm::normalize(pos(r.aim) - pos(j));
      const glm::quat g_min = math::normalize_or_identity(math::rotation_between(gp * r.aim_rest, aim_now) * gp);
      g = g_min;
      determined = true;
      st = detail::worse(in_state[ju], in_state[static_cast<std::size_t>(r.aim)]);
      conf = detail::min_confidence(in_conf[ju], in_conf[static_cast<std::size_t>(r.aim)]);
      for (int k = 0; k < r.reference_count; ++k) {
        const TwistReference& t = r.references[static_cast<std::size_t>(k)];
        glm::vec3 ref_now(0.f);
        float w = 0.f;
        if (t.source == TwistSource::twin_pair || t.source == TwistSource::other_child) {
          const int a = t.first;
          const int b = t.source == TwistSource::twin_pair ? t.second : j;
          if (!ok(a) || !ok(b)) continue;
          ref_now = pos(a) - pos(b);
          const float len = glm::length(ref_now);
          if (!(len > 1e-9f)) continue;
          w = detail::ramp(glm::length(glm::cross(ref_now / len, aim_now)), sin_ref_min_, sin_ref_full_);
        } else if (t.source == TwistSource::hinge) {
          if (!ok(t.second)) continue;  // t.first is the aim child, already present
          const glm::vec3 next = pos(t.second) - pos(t.first);
          const float len = glm::length(next);
          if (!(len > 1e-9f)) continue;
          ref_now = glm::cross(aim_now, next / len);
          w = detail::ramp(glm::length(ref_now), sin_hinge_min_, sin_hinge_full_);
        }
        if (!(w > 0.f)) continue;
        const glm::quat g_full = math::normalize_or_identity(math::frame_from_two_axes(aim_now, ref_now) *
                                                             glm::conjugate(math::frame_from_two_axes(r.aim_rest, t.rest)));
        g = w >= 1.f ? g_full : math::slerp(g_min, g_full, w);
        used = t.source;
        used_w = w;
        const int a = t.first;
        const int b = t.source == TwistSource::other_child ? -1 : t.second;
        st = detail::worse(st, in_state[static_cast<std::size_t>(a)]);
        conf = detail::min_confidence(conf, in_conf[static_cast<std::size_t>(a)]);
        if (b >= 0) {
          st = detail::worse(st, in_state[static_cast<std::size_t>(b)]);
          conf = detail::min_confidence(conf, in_conf[static_cast<std::size_t>(b)]);
        }
        break;
      }
    } else if (ok(j) && r.reference_count > 0 && r.references[0].source != TwistSource::hinge) {
      // Aim child missing: keep at least the direction of j's own reference (heading).
      const TwistReference& t = r.references[0];
      const int a = t.first;
      const int b = t.source == TwistSource::twin_pair ? t.second : j;
      const bool own = skeleton_.parent(a) == j;
      if (own && ok(a) && ok(b) && glm::length(pos(a) - pos(b)) > 1e-6f && glm::length(t.rest) > 1e-9f) {
        const glm::vec3 ref_now = glm::normalize(pos(a) - pos(b));
        g = math::normalize_or_identity(math::rotation_between(gp * glm::normalize(t.rest), ref_now) * gp);
        determined = true;
        used = t.source;
        used_w = 1.f;
        st = detail::worse(JointState::inferred, detail::worse(in_state[static_cast<std::size_t>(a)], in_state[static_cast<std::size_t>(b)]));
        conf = detail::min_confidence(in_conf[ju], detail::min_confidence(in_conf[static_cast<std::size_t>(a)], in_conf[static_cast<std::size_t>(b)]));
      }
    }

    global[ju] = g;
    out.pose.local_rotations[ju] = math::normalize_or_identity(glm::conjugate(gp) * g);
    if (options_.state_policy == StatePolicy::from_rotation) {
      out.state[ju] = determined ? st : JointState::missing;
      out.confidence[ju] = determined ? conf : 0.f;
    }
    if (diag) {
      diag->global[ju] = g;
      diag->twist_used[ju] = used;
      diag->twist_weight[ju] = used_w;
      diag->determined[ju] = determined;
    }
  }

  // Root translation.
  if (ok(0)) {
    out.pose.root_translation_m = pos(0) - skeleton_.offset(0);
  } else {
    glm::vec3 sum(0.f);
    int count = 0;
    for (int j = 0; j < n; ++j) {
      if (!ok(j)) continue;
      sum += pos(j) - rest_[static_cast<std::size_t>(j)];
      ++count;
    }
    out.pose.root_translation_m = count > 0 ? sum / static_cast<float>(count) : glm::vec3(0.f);
  }
}

// --- fit_proportions ---------------------------------------------------------------

namespace detail {

inline float median_of(std::vector<float>& v) {
  if (v.empty()) return 0.f;
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  float m = v[mid];
  if (v.size() % 2 == 0) {
    const float lo = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
    m = 0.5f * (m + lo);
  }
  return m;
}

}  // namespace detail

inline Skeleton fit_proportions(const Skeleton& layout, const std::vector<Frame>& frames, const FitOptions& options,
                                FitReport* report, const PositionsOptions& solver_options) {
  const int n = layout.joint_count();
  const auto measured = [&](const Frame& f, int j) {
    const JointState s = f.state[static_cast<std::size_t>(j)];
    return (s == JointState::tracked || (options.use_inferred && s == JointState::inferred)) &&
           math::is_finite(f.position_m[static_cast<std::size_t>(j)]);
  };
  int usable = 0;
  for (const Frame& f : frames) {
    if (f.joint_count() != n)
      throw Error(layout.name(), 0,
                  "fit_proportions: a frame has " + std::to_string(f.joint_count()) + " joints, the layout " + std::to_string(n));
    if (f.has_positions) ++usable;
  }
  if (usable == 0) throw Error(layout.name(), 0, "fit_proportions: no frame has joint positions");

  // 1. Bone lengths: median over frames where both ends are measured.
  std::vector<std::vector<float>> lengths(static_cast<std::size_t>(n));
  for (const Frame& f : frames) {
    if (!f.has_positions) continue;
    for (int j = 1; j < n; ++j) {
      const int p = layout.parent(j);
      if (!measured(f, j) || !measured(f, p)) continue;
      lengths[static_cast<std::size_t>(j)].push_back(
          glm::length(f.position_m[static_cast<std::size_t>(j)] - f.position_m[static_cast<std::size_t>(p)]));
    }
  }
  std::vector<float> length(static_cast<std::size_t>(n), 0.f), mad(static_cast<std::size_t>(n), 0.f);
  std::vector<bool> has_length(static_cast<std::size_t>(n), false);
  std::vector<float> ratios;
  for (int j = 1; j < n; ++j) {
    auto& v = lengths[static_cast<std::size_t>(j)];
    if (static_cast<int>(v.size()) < options.min_samples) continue;
    std::vector<float> tmp = v;
    const float med = detail::median_of(tmp);
    for (float& x : tmp) x = std::fabs(x - med);
    mad[static_cast<std::size_t>(j)] = detail::median_of(tmp);
    length[static_cast<std::size_t>(j)] = med;
    has_length[static_cast<std::size_t>(j)] = true;
    const float rest = layout.bone_length(j);
    if (rest > 0.01f) ratios.push_back(med / rest);
  }
  const float scale = ratios.empty() ? 1.f : detail::median_of(ratios);
  if (options.symmetric) {
    std::vector<float> sym = length;
    for (int j = 1; j < n; ++j) {
      const int m = layout.mirror(j);
      if (m == j) continue;
      const auto ju = static_cast<std::size_t>(j), mu = static_cast<std::size_t>(m);
      if (has_length[ju] && has_length[mu]) sym[ju] = 0.5f * (length[ju] + length[mu]);
      else if (!has_length[ju] && has_length[mu]) sym[ju] = length[mu];
    }
    for (int j = 1; j < n; ++j) {
      const int m = layout.mirror(j);
      if (m != j && has_length[static_cast<std::size_t>(m)]) has_length[static_cast<std::size_t>(j)] = true;
    }
    length = sym;
  }

  // 2. New offsets: layout direction, fitted length.
  std::vector<JointDesc> joints = layout.joints();
  for (int j = 0; j < n; ++j) {
    JointDesc& d = joints[static_cast<std::size_t>(j)];
    if (j == 0) {
      d.offset_m *= scale;  // rest height of the root (feet near y = 0)
    } else {
      const float rest = glm::length(d.offset_m);
      const float target = has_length[static_cast<std::size_t>(j)] ? length[static_cast<std::size_t>(j)] : rest * scale;
      if (rest > 1e-9f) d.offset_m *= target / rest;
    }
    d.end_site_m *= scale;
  }
  Skeleton fitted(joints, layout.name(), "fit_proportions(" + layout.name() + ")");

  // 3. Branch directions, in the parent's solved frame.
  if (options.fit_branch_directions) {
    for (int round = 0; round < std::max(options.iterations, 0); ++round) {
      const PositionsToRotations solver(fitted, solver_options);
      std::vector<glm::vec3> sum(static_cast<std::size_t>(n), glm::vec3(0.f));
      std::vector<int> count(static_cast<std::size_t>(n), 0);
      Frame out(n);
      SolveDetail diag;
      for (const Frame& f : frames) {
        if (!f.has_positions) continue;
        solver.solve(f, out, &diag);
        for (int j = 1; j < n; ++j) {
          const int p = fitted.parent(j);
          if (solver.rule(p).aim == j || !diag.determined[static_cast<std::size_t>(p)] ||
              out.state[static_cast<std::size_t>(p)] != JointState::tracked || !measured(f, j) || !measured(f, p))
            continue;
          const glm::vec3 d = f.position_m[static_cast<std::size_t>(j)] - f.position_m[static_cast<std::size_t>(p)];
          const float len = glm::length(d);
          if (!(len > 1e-6f)) continue;
          sum[static_cast<std::size_t>(j)] += glm::conjugate(diag.global[static_cast<std::size_t>(p)]) * (d / len);
          ++count[static_cast<std::size_t>(j)];
        }
      }
      bool changed = false;
      for (int j = 1; j < n; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        glm::vec3 s = sum[ju];
        int c = count[ju];
        if (options.symmetric) {
          const int m = fitted.mirror(j);
          if (m != j) {
            s += math::mirror_x(sum[static_cast<std::size_t>(m)]);
            c += count[static_cast<std::size_t>(m)];
          }
        }
        if (c < options.min_samples || !(glm::length(s) > 1e-9f)) continue;
        JointDesc& d = joints[ju];
        const float len = glm::length(d.offset_m);
        d.offset_m = glm::normalize(s) * len;
        changed = true;
      }
      if (!changed) break;
      fitted = Skeleton(joints, layout.name(), "fit_proportions(" + layout.name() + ")");
    }
  }

  if (report) {
    report->frames_used = usable;
    report->global_scale = scale;
    report->samples.assign(static_cast<std::size_t>(n), 0);
    report->length_m.assign(static_cast<std::size_t>(n), 0.f);
    report->layout_length_m.assign(static_cast<std::size_t>(n), 0.f);
    report->length_mad_m = mad;
    report->direction_change_deg.assign(static_cast<std::size_t>(n), 0.f);
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      report->samples[ju] = static_cast<int>(lengths[ju].size());
      report->length_m[ju] = fitted.bone_length(j);
      report->layout_length_m[ju] = layout.bone_length(j);
      const float a = glm::length(layout.offset(j)), b = glm::length(fitted.offset(j));
      if (j > 0 && a > 1e-9f && b > 1e-9f) {
        const float c = std::clamp(glm::dot(layout.offset(j) / a, fitted.offset(j) / b), -1.f, 1.f);
        report->direction_change_deg[ju] = std::acos(c) * 180.f / math::kPi;
      }
    }
  }
  return fitted;
}

}  // namespace posegraft::adapters
