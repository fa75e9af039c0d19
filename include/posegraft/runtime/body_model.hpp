// posegraft/runtime/body_model.hpp -- capsule body model for the interference cue (cue 3).
//
// Every bone of the skeleton that belongs to a body segment class (torso, pelvis,
// upper arm, forearm, hand, thigh, shank, foot) becomes a capsule: the line segment
// between two joint positions of the pose (from forward kinematics) swept by a
// radius. Thigh and shank TAPER: the radius runs linearly from the girth at the
// proximal joint to the girth at the distal one (a "round cone"). Two capsules
// interfere when the distance between their segments is smaller than the sum of their
// radii there; the PENETRATION DEPTH (metres) is the largest r_a(s) + r_b(t) -
// |a(s) - b(t)| over the two segments (s, t in [0, 1]): for tapered capsules this
// point lies off the axes' closest points, so tapered_signed_distance finds it exactly (the function is convex in
// (s, t): an interior stationary point or an edge minimum, both in closed form).
//
// Radii. Mean adult segment girths (circumferences) of the 1988 US Army
// anthropometric survey (Gordon et al. 1989, "1988 Anthropometric Survey of U.S.
// Army Personnel", Natick TR-89/044; male means, rounded) give a radius
// girth / (2 pi); the torso uses half the chest / waist DEPTH of the same survey (a
// circle of the torso's breadth would swallow arms that hang at the sides). Each
// radius is expressed as a fraction of the segment's reference length from Winter
// (2009), Fig. 4.1 for a 1.75 m adult, and multiplied by the skeleton's own bone
// length, so a small figure gets thin limbs. A capsule holds the firm core of the
// segment: `core_fraction` (default 0.75) of the girth radius, because soft tissue
// is compressed where body parts touch in real motion. The table is in
// docs/confidence.md.
//
// Which pairs are tested. All pairs of capsules except (a) capsules that share a
// joint (parent-child bones, siblings), (b) bones of one limb chain (they meet at a
// flexed joint), and (c) class pairs that touch in normal motion, decided from the
// shared CMU clips (docs/confidence.md, "Pairs"): trunk pieces among themselves, upper
// arm vs trunk (arms hang against it), thigh vs trunk (sitting, high kicks), forearm vs
// pelvis (hands by the hips), same-side forearm vs thigh (hands on the lap), and hands
// unless CapsuleBodyOptions::test_hands (then hands vs the other limbs, never the trunk
// or the same side's thigh). Every tested pair's 99.9th percentile depth on clean CMU
// motion is at most 5.0 cm. legs_crossed_rad() adds what thin capsules miss: two legs
// crossing in an X at different depths.
//
// Blame rule (evaluate): when a limb capsule penetrates a torso or pelvis capsule,
// the limb capsule's owner (the joint whose rotation orients that bone) is blamed;
// when two limb capsules penetrate each other, both owners are blamed (the caller --
// JointConfidence -- refines this with the other cues: see joint_confidence.hpp).
// The trunk is never blamed: a tracker misplaces limbs far more often than the trunk.
//
// Thread safety: a const CapsuleBody may be used from any number of threads;
// evaluate/contacts are allocation-free, noexcept and write only to their arguments.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"

#include <glm/glm.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace posegraft {

enum class SegmentClass : std::uint8_t { torso = 0, pelvis, upper_arm, forearm, hand, thigh, shank, foot, count };

/// "torso", "pelvis", "upper_arm", "forearm", "hand", "thigh", "shank", "foot".
const char* to_string(SegmentClass) noexcept;

/// One capsule: the segment between joint positions `from` (proximal) and `to` (a joint
/// index, or -1 - j for the end site of joint j), its radii at both ends and the joint
/// blamed for it.
struct Capsule {
  int from = 0;
  int to = 0;
  int owner = 0;          ///< joint whose local rotation orients this bone
  SegmentClass cls = SegmentClass::torso;
  float radius_from_m = 0.f;  ///< radius at `from`
  float radius_to_m = 0.f;    ///< radius at `to` (equal to radius_from_m unless the class tapers)
  /// Radius at parameter s in [0, 1] along the segment (0 = from, 1 = to).
  float radius_at(float s) const noexcept { return radius_from_m + (radius_to_m - radius_from_m) * s; }
};

/// A penetrating pair found by CapsuleBody::contacts.
struct Contact {
  int a = 0, b = 0;       ///< capsule indices
  float depth_m = 0.f;    ///< r_a + r_b - distance, > 0
};

/// Capacity of the per-frame contact list (more contacts are dropped, deepest kept).
inline constexpr int kMaxContacts = 64;

struct CapsuleBodyOptions {
  /// Fraction of the girth radius that a capsule covers (see the header comment).
  float core_fraction = 0.75f;
  /// Also test hand capsules against the other arm and the other leg (off by default:
  /// hands touch the body in normal motion; a misplaced hand shows in its forearm).
  bool test_hands = false;
};

class CapsuleBody {
 public:
  CapsuleBody() = default;
  /// Capsules and pairs for `skeleton`, classes found from the joint names of the
  /// built-in layouts and CMU-style BVH skeletons (other skeletons: by structure).
  explicit CapsuleBody(const Skeleton& skeleton, const CapsuleBodyOptions& options = {});

  /// Per-joint penetration depth (m; 0 where nothing penetrates), by the blame rule in
  /// the header comment; returns the deepest penetration of the pose.
  float evaluate(const GlobalPose& pose, std::array<float, kMaxJoints>& penetration_m) const noexcept;

  /// All penetrating pairs (at most `capacity`, the deepest first); returns the count.
  int contacts(const GlobalPose& pose, Contact* out, int capacity) const noexcept;

  int capsule_count() const noexcept { return static_cast<int>(capsules_.size()); }
  const Capsule& capsule(int i) const { return capsules_[static_cast<std::size_t>(i)]; }
  int pair_count() const noexcept { return static_cast<int>(pairs_.size()); }
  std::pair<int, int> pair(int i) const { return pairs_[static_cast<std::size_t>(i)]; }
  /// True for torso and pelvis capsules (never blamed).
  bool is_trunk(int capsule) const noexcept {
    const SegmentClass c = capsules_[static_cast<std::size_t>(capsule)].cls;
    return c == SegmentClass::torso || c == SegmentClass::pelvis;
  }
  /// Removes a pair (e.g. after a data study of one's own skeleton). False when absent.
  bool exclude_pair(int capsule_a, int capsule_b);
  /// Distance between the two capsules' segments minus their radii (negative = penetration).
  float signed_distance(const GlobalPose& pose, int capsule_a, int capsule_b) const noexcept;

  /// Leg crossing: how far (radians) BOTH thighs point across the body's midline, in the
  /// root joint's frame -- the smaller of the two thighs' adduction past the vertical (so
  /// > 0 only when the legs form an X). Capsules this thin miss legs that pass each other
  /// at different depths; a tracker that swaps the legs' labels produces exactly that.
  /// Clean motion stays below what a label swap gives (docs/confidence.md, "Interference:
  /// CapsuleBody"). -pi when the skeleton has no two thighs.
  float legs_crossed_rad(const GlobalPose& pose) const noexcept;
  /// Capsule index of the left / right thigh, -1 if none.
  int thigh_capsule(bool left) const noexcept { return left ? thigh_left_ : thigh_right_; }

 private:
  // r_a + r_b - distance where > 0, else 0; skips the taper refinement when even the
  // thickest ends of both capsules cannot reach across the axes' distance.
  float penetration(const GlobalPose& pose, int capsule_a, int capsule_b) const noexcept;
  glm::vec3 point(const GlobalPose& pose, int index) const noexcept {
    return index >= 0 ? pose.positions_m[static_cast<std::size_t>(index)]
                      : pose.end_positions_m[static_cast<std::size_t>(-1 - index)];
  }
  std::vector<Capsule> capsules_;
  std::vector<std::pair<int, int>> pairs_;
  int thigh_left_ = -1, thigh_right_ = -1;
};

/// Closest distance between segments [p0,p1] and [q0,q1] (metres).
float segment_distance(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& q0, const glm::vec3& q1) noexcept;
/// The same, and the parameters of the closest points: p0 + s (p1 - p0), q0 + t (q1 - q0).
float segment_distance(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& q0, const glm::vec3& q1, float& s,
                       float& t) noexcept;
/// Signed distance of two round cones (segments swept by radii that run linearly from
/// ra0 at p0 to ra1 at p1, and rb0 at q0 to rb1 at q1): the minimum over s, t in [0, 1]
/// of |a(s) - b(t)| - r_a(s) - r_b(t), negative = penetration (closed form; equals
/// segment_distance - ra0 - rb0 when neither tapers).
float tapered_signed_distance(const glm::vec3& p0, const glm::vec3& p1, float ra0, float ra1, const glm::vec3& q0,
                              const glm::vec3& q1, float rb0, float rb1) noexcept;

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(SegmentClass c) noexcept {
  switch (c) {
    case SegmentClass::torso: return "torso";
    case SegmentClass::pelvis: return "pelvis";
    case SegmentClass::upper_arm: return "upper_arm";
    case SegmentClass::forearm: return "forearm";
    case SegmentClass::hand: return "hand";
    case SegmentClass::thigh: return "thigh";
    case SegmentClass::shank: return "shank";
    case SegmentClass::foot: return "foot";
    case SegmentClass::count: break;
  }
  return "torso";
}

inline float segment_distance(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& q0, const glm::vec3& q1, float& s,
                              float& t) noexcept {
  // Minimise |(p0 + s d1) - (q0 + t d2)| over s, t in [0, 1]: solve the unconstrained
  // 2x2 system, clamp s, recompute t for that s, clamp t, recompute s (exact for
  // segments: the minimum of a convex quadratic over a box lies on this path).
  const glm::vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const float a = glm::dot(d1, d1), e = glm::dot(d2, d2), f = glm::dot(d2, r);
  s = 0.f;
  t = 0.f;
  const float eps = 1e-12f;
  if (a <= eps && e <= eps) return glm::length(r);
  if (a <= eps) {
    t = std::clamp(f / e, 0.f, 1.f);
  } else {
    const float c = glm::dot(d1, r);
    if (e <= eps) {
      s = std::clamp(-c / a, 0.f, 1.f);
    } else {
      const float b = glm::dot(d1, d2), denom = a * e - b * b;
      s = denom > eps ? std::clamp((b * f - c * e) / denom, 0.f, 1.f) : 0.f;
      t = (b * s + f) / e;
      if (t < 0.f) {
        t = 0.f;
        s = std::clamp(-c / a, 0.f, 1.f);
      } else if (t > 1.f) {
        t = 1.f;
        s = std::clamp((b - c) / a, 0.f, 1.f);
      }
    }
  }
  return glm::length((p0 + s * d1) - (q0 + t * d2));
}

inline float segment_distance(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& q0, const glm::vec3& q1) noexcept {
  float s, t;
  return segment_distance(p0, p1, q0, q1, s, t);
}

namespace detail_body {
// argmin over s in [0, 1] of |p0 + s d - x| - k s (convex): with u the projection of x
// on the line, h its distance and L = |d|, the derivative vanishes at
// s = u + k h / (L sqrt(L^2 - k^2)).
inline float cone_step(const glm::vec3& p0, const glm::vec3& d, float k, const glm::vec3& x) noexcept {
  const float l2 = glm::dot(d, d);
  if (l2 <= 1e-12f) return 0.f;
  const glm::vec3 r = x - p0;
  const float u = glm::dot(r, d) / l2;
  const float h = std::sqrt(std::max(0.f, glm::dot(r, r) - u * u * l2));
  if (k * k >= l2) return k > 0.f ? 1.f : 0.f;  // radius changing faster than the length: an end wins
  return std::clamp(u + k * h / std::sqrt(l2 * (l2 - k * k)), 0.f, 1.f);
}

// tapered_signed_distance given the axes' closest points (distance `axes` at s, t).
inline float tapered_from_axes(const glm::vec3& p0, const glm::vec3& p1, float ra0, float ra1, const glm::vec3& q0,
                               const glm::vec3& q1, float rb0, float rb1, float axes, float s, float t) noexcept {
  // g(s, t) = |w| - r_a(s) - r_b(t), w = c + s A + t B (c = p0 - q0, A = p1 - p0,
  // B = q0 - q1), is convex on [0, 1]^2: its minimum is an interior stationary point or
  // lies on an edge. Candidates: the axes' closest points, the four edges' minima (closed
  // form, cone_step), and the stationary point, where the unit vector n = w / |w| has
  // n.A = ka and n.B = kb (ka, kb: the radius changes).
  const float ka = ra1 - ra0, kb = rb1 - rb0;
  const auto g = [&](float ss, float tt) {
    return glm::length((p0 + ss * (p1 - p0)) - (q0 + tt * (q1 - q0))) - (ra0 + ka * ss) - (rb0 + kb * tt);
  };
  float best = axes - (ra0 + ka * s) - (rb0 + kb * t);
  if (ka == 0.f && kb == 0.f) return best;
  const glm::vec3 da = p1 - p0, db = q1 - q0;
  best = std::min(best, g(0.f, cone_step(q0, db, kb, p0)));
  best = std::min(best, g(1.f, cone_step(q0, db, kb, p1)));
  best = std::min(best, g(cone_step(p0, da, ka, q0), 0.f));
  best = std::min(best, g(cone_step(p0, da, ka, q1), 1.f));
  const glm::vec3 A = da, B = -db, c = p0 - q0;
  const float aa = glm::dot(A, A), ab = glm::dot(A, B), bb = glm::dot(B, B), det = aa * bb - ab * ab;
  const glm::vec3 normal = glm::cross(A, B);
  const float nn = glm::length(normal);
  if (det > 1e-10f && nn > 1e-6f) {
    const float alpha = (bb * ka - ab * kb) / det, beta = (aa * kb - ab * ka) / det;  // n_plane = alpha A + beta B
    const float in_plane2 = alpha * ka + beta * kb;
    const glm::vec3 m = normal / nn;
    const float h = glm::dot(c, m);
    if (in_plane2 < 1.f && std::fabs(h) > 1e-7f) {
      const float nm = std::copysign(std::sqrt(1.f - in_plane2), h);
      const float dist = h / nm;
      const glm::vec3 target = dist * (alpha * A + beta * B) - (c - h * m);  // = s A + t B
      const float ra = glm::dot(A, target), rb = glm::dot(B, target);
      const float si = (bb * ra - ab * rb) / det, ti = (aa * rb - ab * ra) / det;
      if (si >= 0.f && si <= 1.f && ti >= 0.f && ti <= 1.f) best = std::min(best, g(si, ti));
    }
  }
  return best;
}
}  // namespace detail_body

inline float tapered_signed_distance(const glm::vec3& p0, const glm::vec3& p1, float ra0, float ra1, const glm::vec3& q0,
                                     const glm::vec3& q1, float rb0, float rb1) noexcept {
  float s, t;
  const float axes = segment_distance(p0, p1, q0, q1, s, t);
  return detail_body::tapered_from_axes(p0, p1, ra0, ra1, q0, q1, rb0, rb1, axes, s, t);
}

namespace detail_body {

// Girth radii (m) at the proximal and distal end and reference length (m) per class;
// see the header comment. Girths (Gordon et al. 1989, male means, rounded), radius =
// girth / 2 pi: biceps relaxed ~31 cm -> r 4.9; forearm, the mean of its maximum below
// the elbow ~28 cm and the wrist ~17.5 cm -> r 3.6 (not tapered: a taper, 4.46 -> 2.79,
// found fewer forearms folded into the body and flagged more of the broken clip 09_10
// on the calibration clips, docs/confidence.md); hand breadth 8.7 / thickness 3 -> r 2.5
// (over wrist-to-knuckles, half the hand length); thigh from the upper thigh ~58 cm ->
// r 9.23 to the knee ~38 cm -> r 6.05; shank from the calf ~37 cm -> r 5.89 to the ankle
// ~22 cm -> r 3.50; foot breadth ~10 -> r 3.5 (half the breadth less the arch); torso:
// chest depth ~24 / waist depth ~22 -> half-depth 11.5 (torso) and pelvis 11.
// Reference lengths: Winter (2009) fractions of H = 1.75 m: upper arm 0.186 H, forearm
// 0.146 H, hand 0.108 H, thigh 0.245 H, shank 0.246 H, foot 0.152 H, trunk (hip joint
// to shoulder) 0.288 H; the pelvis uses the trunk length.
struct ClassModel {
  float girth_radius_from_m;
  float girth_radius_to_m;
  float reference_length_m;
};
inline ClassModel model(SegmentClass c) noexcept {
  constexpr float H = 1.75f;
  switch (c) {
    case SegmentClass::torso: return {0.115f, 0.115f, 0.288f * H};
    case SegmentClass::pelvis: return {0.110f, 0.110f, 0.288f * H};
    case SegmentClass::upper_arm: return {0.049f, 0.049f, 0.186f * H};
    case SegmentClass::forearm: return {0.036f, 0.036f, 0.146f * H};
    case SegmentClass::hand: return {0.025f, 0.025f, 0.054f * H};  // the capsule spans wrist to knuckles: half the hand
    case SegmentClass::thigh: return {0.0923f, 0.0605f, 0.245f * H};
    case SegmentClass::shank: return {0.0589f, 0.0350f, 0.246f * H};
    case SegmentClass::foot: return {0.035f, 0.035f, 0.152f * H};
    case SegmentClass::count: break;
  }
  return {0.05f, 0.05f, 0.3f};
}

enum class Role { other, root, spine, neck, head, clavicle, shoulder, elbow, wrist, hip, knee, ankle };

inline Role role_of(const std::string& n) {
  auto is = [&](std::initializer_list<const char*> names) {
    for (const char* c : names)
      if (n == c) return true;
    return false;
  };
  if (is({"hip", "SpineBase", "PELVIS", "TORSO"})) return Role::root;
  if (is({"abdomen", "chest", "SpineMid", "SpineShoulder", "SPINE_NAVAL", "SPINE_CHEST"})) return Role::spine;
  if (is({"neck", "Neck", "NECK"})) return Role::neck;
  if (is({"head", "Head", "HEAD"})) return Role::head;
  if (is({"lCollar", "rCollar", "CLAVICLE_LEFT", "CLAVICLE_RIGHT"})) return Role::clavicle;
  if (is({"lShldr", "rShldr", "ShoulderLeft", "ShoulderRight", "SHOULDER_LEFT", "SHOULDER_RIGHT", "LEFT_SHOULDER", "RIGHT_SHOULDER"}))
    return Role::shoulder;
  if (is({"lForeArm", "rForeArm", "ElbowLeft", "ElbowRight", "ELBOW_LEFT", "ELBOW_RIGHT", "LEFT_ELBOW", "RIGHT_ELBOW"}))
    return Role::elbow;
  if (is({"lHand", "rHand", "WristLeft", "WristRight", "WRIST_LEFT", "WRIST_RIGHT"})) return Role::wrist;
  if (is({"lThigh", "rThigh", "HipLeft", "HipRight", "HIP_LEFT", "HIP_RIGHT", "LEFT_HIP", "RIGHT_HIP"})) return Role::hip;
  if (is({"lShin", "rShin", "KneeLeft", "KneeRight", "KNEE_LEFT", "KNEE_RIGHT", "LEFT_KNEE", "RIGHT_KNEE"})) return Role::knee;
  if (is({"lFoot", "rFoot", "AnkleLeft", "AnkleRight", "ANKLE_LEFT", "ANKLE_RIGHT"})) return Role::ankle;
  return Role::other;
}

// Class pairs that touch in normal motion are not tested: upper arm - torso, thigh -
// torso, thigh - pelvis (the hip joint sits in the pelvis), forearm / hand - pelvis (hands
// hang by the hips, rest on them), same-side forearm / hand - thigh (sitting, hands on the
// lap), hand - torso (hands on the chest). Every pair kept stays below the entry depth on
// clean motion (the contact shares and depths: docs/confidence.md, "Interference").
inline bool pair_allowed(SegmentClass a, SegmentClass b, bool same_side, bool test_hands) {
  using C = SegmentClass;
  const auto is = [&](C x, C y) { return (a == x && b == y) || (a == y && b == x); };
  const auto trunk = [](C c) { return c == C::torso || c == C::pelvis; };
  if (trunk(a) && trunk(b)) return false;
  if (a == C::hand || b == C::hand) {
    if (!test_hands) return false;
    const C other = a == C::hand ? b : a;
    if (trunk(other)) return false;
    if (same_side && other == C::thigh) return false;
    return true;
  }
  if (is(C::upper_arm, C::torso) || is(C::upper_arm, C::pelvis)) return false;
  if (is(C::thigh, C::torso) || is(C::thigh, C::pelvis)) return false;
  if (is(C::forearm, C::pelvis)) return false;
  if (same_side && is(C::forearm, C::thigh)) return false;
  return true;
}

}  // namespace detail_body


inline CapsuleBody::CapsuleBody(const Skeleton& s, const CapsuleBodyOptions& options) {
  using detail_body::Role;
  const int n = s.joint_count();
  std::vector<Role> role(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) role[static_cast<std::size_t>(j)] = detail_body::role_of(s.joint_name(j));
  // Unknown skeletons: classify by structure. Midline joints are trunk, the first limb
  // joint with a long bone below a midline joint is a shoulder or hip depending on the
  // direction of the chain, and the next two are elbow/wrist or knee/ankle.
  bool any_known = false;
  for (Role r : role) any_known = any_known || r != Role::other;
  if (!any_known) {
    for (int j = 0; j < n; ++j) {
      if (s.mirror(j) == j) {
        role[static_cast<std::size_t>(j)] = j == 0 ? Role::root : Role::spine;
        continue;
      }
      int depth = 0;
      int k = j;
      while (k >= 0 && s.mirror(k) != k) {
        ++depth;
        k = s.parent(k);
      }
      // global rest direction of the chain from the limb root
      glm::vec3 g(0.f);
      for (int m = j; m >= 0 && s.mirror(m) != m; m = s.parent(m)) g += s.offset(m);
      const bool leg = g.y < 0.f;
      static const Role arm_roles[] = {Role::shoulder, Role::elbow, Role::wrist};
      static const Role leg_roles[] = {Role::hip, Role::knee, Role::ankle};
      if (depth >= 1 && depth <= 3) role[static_cast<std::size_t>(j)] = leg ? leg_roles[depth - 1] : arm_roles[depth - 1];
    }
  }
  // Trunk length as in Winter's table: hip joint to shoulder joint height at rest (the
  // sum of the midline trunk bones when the skeleton has no shoulder or hip role).
  float trunk_length = 0.f;
  {
    float shoulder_y = 0.f, hip_y = 0.f;
    int ns = 0, nh = 0;
    for (int j = 0; j < n; ++j) {
      const Role r = role[static_cast<std::size_t>(j)];
      if (r == Role::shoulder) { shoulder_y += s.rest_position(j).y; ++ns; }
      if (r == Role::hip) { hip_y += s.rest_position(j).y; ++nh; }
    }
    if (ns > 0 && nh > 0) trunk_length = shoulder_y / static_cast<float>(ns) - hip_y / static_cast<float>(nh);
    if (!(trunk_length > 0.05f)) {
      trunk_length = 0.f;
      for (int j = 1; j < n; ++j)
        if (s.mirror(j) == j && s.mirror(s.parent(j)) == s.parent(j)) {
          const Role rp = role[static_cast<std::size_t>(s.parent(j))];
          if (rp == Role::root || rp == Role::spine) trunk_length += s.bone_length(j);
        }
    }
  }
  const auto radius = [&](SegmentClass c, float length, bool distal) {
    const detail_body::ClassModel m = detail_body::model(c);
    const float use = (c == SegmentClass::torso || c == SegmentClass::pelvis) ? trunk_length : length;
    return options.core_fraction * (distal ? m.girth_radius_to_m : m.girth_radius_from_m) * use / m.reference_length_m;
  };
  auto add = [&](int from, int to, int owner, SegmentClass c, float length) {
    if (length < 0.02f) return;  // shorter than 2 cm: no extent of its own
    Capsule cap;
    cap.from = from;
    cap.to = to;
    cap.owner = owner;
    cap.cls = c;
    cap.radius_from_m = radius(c, length, false);
    cap.radius_to_m = radius(c, length, true);
    capsules_.push_back(cap);
  };
  for (int p = 0; p < n; ++p) {
    const Role rp = role[static_cast<std::size_t>(p)];
    const bool mid_p = s.mirror(p) == p;
    // the limb joints own one bone each: the longest child bone (or the end site)
    int longest = -1;
    for (int c : s.children(p))
      if (longest < 0 || s.bone_length(c) > s.bone_length(longest)) longest = c;
    SegmentClass limb_class = SegmentClass::count;
    switch (rp) {
      case Role::shoulder: limb_class = SegmentClass::upper_arm; break;
      case Role::elbow: limb_class = SegmentClass::forearm; break;
      case Role::wrist: limb_class = SegmentClass::hand; break;
      case Role::hip: limb_class = SegmentClass::thigh; break;
      case Role::knee: limb_class = SegmentClass::shank; break;
      case Role::ankle: limb_class = SegmentClass::foot; break;
      default: break;
    }
    if (limb_class != SegmentClass::count) {
      if (longest >= 0) add(p, longest, p, limb_class, s.bone_length(longest));
      else if (s.joint(p).has_end_site) add(p, -1 - p, p, limb_class, glm::length(s.joint(p).end_site_m));
      continue;
    }
    if (!mid_p || !(rp == Role::root || rp == Role::spine)) continue;  // neck, head, clavicles, others: no capsule
    for (int c : s.children(p)) {
      const glm::vec3 o = s.offset(c);
      if (s.mirror(c) == c) {
        add(p, c, p, SegmentClass::torso, s.bone_length(c));
      } else if (o.y < 0.f || rp == Role::root) {
        add(p, c, p, SegmentClass::pelvis, s.bone_length(c));  // hip-joint offsets of the pelvis
      }
      // upward limb offsets from a spine joint are the shoulder girdle: no capsule
    }
  }
  for (int i = 0; i < capsule_count(); ++i)
    if (capsules_[static_cast<std::size_t>(i)].cls == SegmentClass::thigh) {
      const float x = s.rest_position(capsules_[static_cast<std::size_t>(i)].owner).x;
      (x > 0.f ? thigh_left_ : thigh_right_) = i;
    }
  // pairs
  auto bone_side = [](const Skeleton& sk, int j) { return glm::vec3(sk.rest_position(j).x, 0.f, 0.f); };
  auto shares_joint = [&](const Capsule& a, const Capsule& b) {
    return a.from == b.from || a.from == b.to || a.to == b.from || a.to == b.to;
  };
  for (int i = 0; i < capsule_count(); ++i)
    for (int k = i + 1; k < capsule_count(); ++k) {
      const Capsule& a = capsules_[static_cast<std::size_t>(i)];
      const Capsule& b = capsules_[static_cast<std::size_t>(k)];
      if (shares_joint(a, b)) continue;
      // bones of one limb chain (e.g. forearm and thigh never; upper arm and hand of the
      // same arm only through the elbow): a capsule whose owner is an ancestor of the
      // other's owner within one limb touches it at a flexed joint
      bool same_chain = false;
      if (s.mirror(a.owner) != a.owner && s.mirror(b.owner) != b.owner) {
        for (int m = b.owner; m >= 0; m = s.parent(m))
          if (m == a.owner) same_chain = true;
        for (int m = a.owner; m >= 0; m = s.parent(m))
          if (m == b.owner) same_chain = true;
      }
      if (same_chain) continue;
      const bool same_side = s.mirror(a.owner) != a.owner && s.mirror(b.owner) != b.owner &&
                             (glm::dot(bone_side(s, a.owner), bone_side(s, b.owner)) > 0.f);
      if (!detail_body::pair_allowed(a.cls, b.cls, same_side, options.test_hands)) continue;
      pairs_.emplace_back(i, k);
    }
}

inline bool CapsuleBody::exclude_pair(int a, int b) {
  for (std::size_t i = 0; i < pairs_.size(); ++i)
    if ((pairs_[i].first == a && pairs_[i].second == b) || (pairs_[i].first == b && pairs_[i].second == a)) {
      pairs_.erase(pairs_.begin() + static_cast<std::ptrdiff_t>(i));
      return true;
    }
  return false;
}

inline float CapsuleBody::signed_distance(const GlobalPose& pose, int ia, int ib) const noexcept {
  const Capsule& a = capsules_[static_cast<std::size_t>(ia)];
  const Capsule& b = capsules_[static_cast<std::size_t>(ib)];
  return tapered_signed_distance(point(pose, a.from), point(pose, a.to), a.radius_from_m, a.radius_to_m, point(pose, b.from),
                                 point(pose, b.to), b.radius_from_m, b.radius_to_m);
}

inline float CapsuleBody::legs_crossed_rad(const GlobalPose& pose) const noexcept {
  if (thigh_left_ < 0 || thigh_right_ < 0) return -math::kPi;
  const glm::quat to_root = glm::conjugate(pose.rotations[0]);
  const auto across = [&](int capsule, float side) {
    const Capsule& c = capsules_[static_cast<std::size_t>(capsule)];
    const glm::vec3 d = to_root * (point(pose, c.to) - point(pose, c.from));
    const float len = glm::length(d);
    if (len < 1e-6f) return 0.f;
    // adduction past the vertical: the thigh's sideways component toward the other side
    return std::asin(std::clamp(-side * d.x / len, -1.f, 1.f));
  };
  return std::min(across(thigh_left_, 1.f), across(thigh_right_, -1.f));
}

inline float CapsuleBody::penetration(const GlobalPose& pose, int ia, int ib) const noexcept {
  const Capsule& a = capsules_[static_cast<std::size_t>(ia)];
  const Capsule& b = capsules_[static_cast<std::size_t>(ib)];
  const glm::vec3 p0 = point(pose, a.from), p1 = point(pose, a.to), q0 = point(pose, b.from), q1 = point(pose, b.to);
  float s, t;
  const float axes = segment_distance(p0, p1, q0, q1, s, t);
  if (!(axes < std::max(a.radius_from_m, a.radius_to_m) + std::max(b.radius_from_m, b.radius_to_m))) return 0.f;
  const float d = detail_body::tapered_from_axes(p0, p1, a.radius_from_m, a.radius_to_m, q0, q1, b.radius_from_m, b.radius_to_m, axes, s, t);
  return d < 0.f ? -d : 0.f;
}

inline int CapsuleBody::contacts(const GlobalPose& pose, Contact* out, int capacity) const noexcept {
  int count = 0;
  for (const auto& pr : pairs_) {
    const float depth = penetration(pose, pr.first, pr.second);
    if (!(depth > 0.f)) continue;
    const Contact c{pr.first, pr.second, depth};
    if (count < capacity) {
      out[count++] = c;
    } else if (capacity > 0) {
      int shallowest = 0;
      for (int i = 1; i < count; ++i)
        if (out[i].depth_m < out[shallowest].depth_m) shallowest = i;
      if (out[shallowest].depth_m < c.depth_m) out[shallowest] = c;
    }
  }
  std::sort(out, out + count, [](const Contact& x, const Contact& y) { return x.depth_m > y.depth_m; });
  return count;
}

inline float CapsuleBody::evaluate(const GlobalPose& pose, std::array<float, kMaxJoints>& penetration_m) const noexcept {
  penetration_m.fill(0.f);
  float deepest = 0.f;
  for (const auto& pr : pairs_) {
    const float depth = penetration(pose, pr.first, pr.second);
    if (!(depth > 0.f)) continue;
    deepest = std::max(deepest, depth);
    const bool ta = is_trunk(pr.first), tb = is_trunk(pr.second);
    if (!ta) {
      float& v = penetration_m[static_cast<std::size_t>(capsules_[static_cast<std::size_t>(pr.first)].owner)];
      v = std::max(v, depth);
    }
    if (!tb) {
      float& v = penetration_m[static_cast<std::size_t>(capsules_[static_cast<std::size_t>(pr.second)].owner)];
      v = std::max(v, depth);
    }
  }
  return deepest;
}

}  // namespace posegraft
