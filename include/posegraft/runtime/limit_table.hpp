// posegraft/runtime/limit_table.hpp -- range-of-motion limits per joint (cue 2 of the method).
//
// Every joint's local rotation q is split into swing and twist about the joint's
// BONE AXIS a (the rest direction, in the joint's own frame, of the bone the joint
// moves; see bone_axis()). The twist is the roll of that bone about itself; the
// swing is where the bone points. Limits are expressed on these two parts:
//
//   * free   : no limit (roots, leaves without a bone, joints without data).
//   * cone   : ball joints (shoulder, hip, spine, neck, wrist, ankle). The swing's
//              rotation vector w (angle * unit axis, perpendicular to a) is split
//              into x = w.u and y = w.v with u = `reference`, v = a x u. The allowed
//              region is a per-quadrant ellipse: (x / U)^2 + (y / V)^2 <= 1 with
//              U = swing_u_pos for x >= 0, swing_u_neg for x < 0, and V likewise.
//              Plus a twist range [twist_min, twist_max].
//   * hinge  : elbow, knee. q = twist * bend (the roll about the bone axis is
//              taken off on the parent side first, so that a bend plane rolled with
//              the forearm's own twist -- as the CMU rig does in fast arm swings --
//              still reads as a clean hinge). The bend's rotation vector gives the
//              flexion x = w.h about the hinge axis h = `reference` (allowed in
//              [-swing_u_neg, swing_u_pos]: hyperextension tolerance .. maximal
//              flexion) and the off-axis part y = w.(a x h) (allowed in
//              [-swing_v_neg, swing_v_pos], a small tolerance); plus the twist range.
//
// violation_rad() is the angle (radians) by which q lies outside: the swing part is
// the radial excess of the swing angle beyond the boundary along the same swing
// direction (cone) or the excess of flexion / off-axis component (hinge), the twist
// part the excess beyond the twist range; the two are combined as sqrt(s^2 + t^2).
//
// Sources of the defaults (defaults_for): clinical ranges from the American Academy
// of Orthopaedic Surgeons, "Joint Motion: Method of Measuring and Recording" (1965),
// as tabulated in Greene & Heckman, "The Clinical Measurement of Joint Motion", AAOS
// (1994). Clinical angles are measured from the anatomical position (arms hanging,
// palms forward); every skeleton here rests in a T-pose (arms abducted 90 degrees,
// palms down). Shoulder limits are therefore re-expressed relative to the T-pose
// (abduction 180 = 90 up from rest, arm at the side = 90 down, horizontal flexion /
// extension forward / backward). Ellipses in swing space only approximate the
// clinical envelopes; where an ellipse would cut off a clinical motion it was
// widened (never narrowed). The table in docs/confidence.md lists every number.
//
// Learned limits (learn): per joint, the extents of the swing components and twist
// over a motion set at a high percentile, plus a margin; clip-joints that violate a
// reference table most of the time are left out and reported (LearnReport), so that a
// rig artefact (CMU 01_01 / 13_18 elbows bent backwards in every frame) cannot widen
// the limits unnoticed.
//
// File format (save/load), one record per line, '#' starts a comment:
//     posegraft-limits 1
//     joint <name> <kind> <ax> <ay> <az> <rx> <ry> <rz> <u+> <u-> <v+> <v-> <twist_min> <twist_max> [source text...]
// kind is free|cone|hinge; a = bone axis, r = reference (u for cones, hinge axis h),
// both in the joint's local frame (normalised on load; r is made perpendicular to a);
// angles in DEGREES; everything after the 15th field is the source note. Joints not
// listed are free. Errors throw posegraft::Error "file:line: field 'name': problem".
//
// Thread safety: a const LimitTable may be queried from any number of threads;
// violation_rad/clamp are pure, allocation-free and noexcept.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace posegraft {

enum class LimitKind : std::uint8_t { free = 0, cone = 1, hinge = 2 };

/// "free", "cone", "hinge".
const char* to_string(LimitKind) noexcept;

/// Limits of one joint. Angles in radians.
struct JointLimit {
  LimitKind kind = LimitKind::free;
  glm::vec3 axis{0.f, 1.f, 0.f};       ///< bone axis a, unit, joint's local frame
  glm::vec3 reference{1.f, 0.f, 0.f};  ///< u (cone) or hinge axis h, unit, perpendicular to a
  float swing_u_pos = math::kPi;       ///< cone: semi-axis for x >= 0; hinge: maximal flexion
  float swing_u_neg = math::kPi;       ///< cone: semi-axis for x < 0; hinge: hyperextension tolerance
  float swing_v_pos = math::kPi;       ///< cone: semi-axis for y >= 0; hinge: off-axis tolerance (+)
  float swing_v_neg = math::kPi;       ///< cone: semi-axis for y < 0; hinge: off-axis tolerance (-)
  float twist_min = -math::kPi;        ///< twist range about a, radians in [-pi, pi]
  float twist_max = math::kPi;
  std::string source;                  ///< where the numbers come from (free text)
};

/// Swing/twist coordinates of a local rotation under one JointLimit (radians).
struct LimitCoordinates {
  float x = 0.f;      ///< swing (cone) or bend (hinge) component along reference
  float y = 0.f;      ///< component along axis x reference
  float twist = 0.f;  ///< twist about the bone axis, (-pi, pi]
};

/// Options of LimitTable::learn.
struct LearnOptions {
  double percentile = 0.999;        ///< fraction of samples inside each learned extent
  float margin_rad = 0.1745f;       ///< added to every learned extent (10 degrees)
  /// Clip-joint screening against the reference table: a clip's joint is left out when
  /// more than `screen_fraction` of its frames violate the reference by more than
  /// `screen_violation_rad`. Set screen_fraction >= 1 to disable.
  double screen_fraction = 0.2;
  float screen_violation_rad = 0.5236f;  ///< 30 degrees
  /// Screen hinge joints only: a hinge bent to the wrong side is a rig artefact, while
  /// ball joints' extremes vary between people (dancers' feet and hips exceed AAOS).
  bool screen_hinges_only = true;
  int skip_leading_frames = 0;      ///< frames skipped at the start of every motion (CMU: T-pose + blend)
  bool widen_only = false;          ///< result = union(reference, learned) instead of learned alone
};

/// What learn() did, per joint: samples used and clips left out (with the reason).
struct LearnReport {
  std::vector<int> samples;                 ///< per joint: samples used
  std::vector<std::string> excluded;        ///< "file: joint (fraction of frames violating)"
};

class LimitTable {
 public:
  LimitTable() = default;
  /// All joints free, bone axes from the skeleton.
  explicit LimitTable(const Skeleton& skeleton);

  /// Literature defaults for the built-in layouts (nite2, kinect_v2, azure_kinect) and
  /// for CMU-style BVH skeletons, matched by joint name. Unknown joints stay free.
  static LimitTable defaults_for(const Skeleton& skeleton);

  /// Limits learned from `motions` (all of `skeleton`'s layout): the joint kinds and
  /// reference axes come from `reference` (normally defaults_for), the extents from
  /// the data at options.percentile plus options.margin_rad. Joints that are free in
  /// `reference` stay free. Throws posegraft::Error when a motion's skeleton differs.
  static LimitTable learn(const Skeleton& skeleton, const std::vector<Motion>& motions,
                          const LimitTable& reference, const LearnOptions& options = {},
                          LearnReport* report = nullptr);
  /// learn() with reference = defaults_for(skeleton).
  static LimitTable learn(const Skeleton& skeleton, const std::vector<Motion>& motions,
                          const LearnOptions& options = {}, LearnReport* report = nullptr);

  /// Joint by joint, the wider (union) of the two tables' extents; kinds and axes from `a`
  /// (a free joint in either table stays free).
  static LimitTable combine_union(const LimitTable& a, const LimitTable& b);

  static LimitTable load(const std::string& path, const Skeleton& skeleton);
  static LimitTable parse(const std::string& text, const std::string& name, const Skeleton& skeleton);
  void save(const std::string& path) const;
  std::string format() const;

  int joint_count() const noexcept { return static_cast<int>(limits_.size()); }
  const JointLimit& limit(int joint) const { return limits_[static_cast<std::size_t>(joint)]; }
  /// Edit one joint's limits (mirror twin untouched; see set_symmetric).
  void set(int joint, const JointLimit& limit);
  /// Sets `joint` and the mirror image of `limit` on its twin.
  void set_symmetric(const Skeleton& skeleton, int joint, const JointLimit& limit);
  const std::vector<std::string>& joint_names() const noexcept { return names_; }

  /// 0 inside the limits, else the angle (radians) by which `local` lies outside.
  float violation_rad(int joint, const glm::quat& local) const noexcept;
  /// Hinge joints only (0 for every other kind): the angle (radians) by which the BONE
  /// DIRECTION's bend in the hinge plane lies outside [-hyperextension tolerance,
  /// maximal flexion] -- an elbow or knee bent backwards or folded past its flexion
  /// limit, the part of a range of motion that holds for every person (a ball joint's
  /// extremes and a forearm's roll vary between people). Read from where the bone
  /// points, not from the swing-twist split: a forearm rolled by ~180 degrees and bent
  /// "backwards" points where a normal flexion points (the CMU 01_01 / 13_18 elbows,
  /// SOURCES.md) and is no violation; the off-axis component and the twist are ignored.
  float hinge_bend_violation_rad(int joint, const glm::quat& local) const noexcept;
  /// The backward part of hinge_bend_violation_rad alone: how far (radians) the bend lies
  /// beyond the hyperextension tolerance; a flexion past the flexion limit is 0. Clean
  /// motion folds elbows past the 150 degree AAOS limit (shared CMU clips: up to ~157
  /// degrees), a tracker's bent-backwards limb is what the pipeline's hinge tests are for
  /// (docs/pipeline.md, "Elbows bent backwards").
  float hinge_hyperextension_rad(int joint, const glm::quat& local) const noexcept;
  /// The nearest rotation inside the limits (the swing pulled radially onto the
  /// boundary, the twist clamped); `local` itself when inside.
  glm::quat clamp(int joint, const glm::quat& local) const noexcept;
  /// Coordinates of `local` under the joint's limit (for diagnostics and learning).
  LimitCoordinates coordinates(int joint, const glm::quat& local) const noexcept;

 private:
  std::vector<JointLimit> limits_;
  std::vector<std::string> names_;
};

/// Rest direction, in joint j's own frame, of the bone j's rotation moves: the mean
/// direction of j's children (midline joints: of their midline children), else the
/// end site, else the continuation of the incoming bone, else +Y.
glm::vec3 bone_axis(const Skeleton& skeleton, int joint);

/// Mirror image of a limit across the sagittal plane (for the left/right twin).
JointLimit mirror_limit(const JointLimit& limit);

/// Violation of a single JointLimit (see LimitTable::violation_rad).
float limit_violation_rad(const JointLimit& limit, const glm::quat& local) noexcept;
LimitCoordinates limit_coordinates(const JointLimit& limit, const glm::quat& local) noexcept;

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(LimitKind k) noexcept {
  switch (k) {
    case LimitKind::free: return "free";
    case LimitKind::cone: return "cone";
    case LimitKind::hinge: return "hinge";
  }
  return "free";
}

namespace detail_limits {

using math::rotation_vector;

inline glm::quat from_rotation_vector(const glm::vec3& w) noexcept {
  const float a = glm::length(w);
  if (a < 1e-9f) return math::normalize_or_identity(math::quat_wxyz(1.f, 0.5f * w.x, 0.5f * w.y, 0.5f * w.z));
  return math::from_axis_angle(w / a, a);
}

inline float deg(float d) noexcept { return d * math::kPi / 180.f; }

/// Signed bend (radians) of a hinge limit's bone direction in its hinge plane, + = flexion.
/// A rotation about the hinge axis h by +b maps the bone axis a to a cos b + (h x a) sin b.
inline float hinge_bend_rad(const JointLimit& l, const glm::quat& local) noexcept {
  const glm::vec3 d = math::normalize_or_identity(local) * l.axis;
  return std::atan2(glm::dot(d, glm::cross(l.reference, l.axis)), glm::dot(d, l.axis));
}

inline glm::vec3 pseudo_mirror(const glm::vec3& v) noexcept { return glm::vec3(v.x, -v.y, -v.z); }

// Split a local rotation into (swing vector, twist angle) as this limit's kind reads it.
inline void split(const JointLimit& l, const glm::quat& local, glm::vec3& w, float& twist, glm::quat& twist_q) noexcept {
  const math::SwingTwist st = math::swing_twist(math::normalize_or_identity(local), l.axis);
  twist_q = st.twist;
  {
    const glm::quat t = math::canonical(st.twist);
    twist = 2.f * std::atan2(glm::dot(glm::vec3(t.x, t.y, t.z), l.axis), t.w);
  }
  if (l.kind == LimitKind::hinge) {
    // q = twist * bend  =>  bend = conj(twist) * q
    w = rotation_vector(glm::conjugate(st.twist) * math::normalize_or_identity(local));
  } else {
    w = rotation_vector(st.swing);
  }
}

inline float twist_excess(const JointLimit& l, float t) noexcept {
  if (t < l.twist_min) return l.twist_min - t;
  if (t > l.twist_max) return t - l.twist_max;
  return 0.f;
}

}  // namespace detail_limits

inline glm::vec3 bone_axis(const Skeleton& s, int j) {
  glm::vec3 a(0.f);
  const bool midline = s.mirror(j) == j;
  for (int c : s.children(j)) {
    if (midline && s.mirror(c) != c) continue;
    const glm::vec3 o = s.offset(c);
    if (glm::length(o) > 1e-6f) a += glm::normalize(o);
  }
  if (glm::length(a) < 1e-6f && s.joint(j).has_end_site) a = s.joint(j).end_site_m;
  if (glm::length(a) < 1e-6f && !midline) {  // limb joint whose children are all off-line
    for (int c : s.children(j)) {
      const glm::vec3 o = s.offset(c);
      if (glm::length(o) > 1e-6f) a += glm::normalize(o);
    }
  }
  if (glm::length(a) < 1e-6f && j > 0) a = s.offset(j);
  if (glm::length(a) < 1e-6f) a = glm::vec3(0.f, 1.f, 0.f);
  return glm::normalize(a);
}

inline JointLimit mirror_limit(const JointLimit& l) {
  JointLimit m = l;
  m.axis = math::mirror_x(l.axis);                   // a polar vector
  m.reference = detail_limits::pseudo_mirror(l.reference);  // a rotation axis
  // v = a x u flips sign under the mirror: swap the v semi-axes.
  m.swing_v_pos = l.swing_v_neg;
  m.swing_v_neg = l.swing_v_pos;
  // twist about a mirrored axis changes sign.
  m.twist_min = -l.twist_max;
  m.twist_max = -l.twist_min;
  return m;
}

inline LimitCoordinates limit_coordinates(const JointLimit& l, const glm::quat& local) noexcept {
  glm::vec3 w;
  float t;
  glm::quat tq;
  detail_limits::split(l, local, w, t, tq);
  const glm::vec3 v = glm::cross(l.axis, l.reference);
  return {glm::dot(w, l.reference), glm::dot(w, v), t};
}

inline float limit_violation_rad(const JointLimit& l, const glm::quat& local) noexcept {
  if (l.kind == LimitKind::free) return 0.f;
  glm::vec3 w;
  float t;
  glm::quat tq;
  detail_limits::split(l, local, w, t, tq);
  const glm::vec3 vref = glm::cross(l.axis, l.reference);
  const float x = glm::dot(w, l.reference), y = glm::dot(w, vref);
  float swing_excess = 0.f;
  if (l.kind == LimitKind::cone) {
    const float U = x >= 0.f ? l.swing_u_pos : l.swing_u_neg;
    const float V = y >= 0.f ? l.swing_v_pos : l.swing_v_neg;
    const float ex = U > 1e-6f ? x / U : (std::fabs(x) > 1e-6f ? 1e6f : 0.f);
    const float ey = V > 1e-6f ? y / V : (std::fabs(y) > 1e-6f ? 1e6f : 0.f);
    const float r = std::sqrt(ex * ex + ey * ey);
    if (r > 1.f) swing_excess = std::sqrt(x * x + y * y) * (1.f - 1.f / r);
  } else {  // hinge
    const float fx = x > l.swing_u_pos ? x - l.swing_u_pos : (x < -l.swing_u_neg ? -l.swing_u_neg - x : 0.f);
    const float fy = y > l.swing_v_pos ? y - l.swing_v_pos : (y < -l.swing_v_neg ? -l.swing_v_neg - y : 0.f);
    swing_excess = std::sqrt(fx * fx + fy * fy);
  }
  const float te = detail_limits::twist_excess(l, t);
  return std::sqrt(swing_excess * swing_excess + te * te);
}

inline LimitTable::LimitTable(const Skeleton& s) {
  const int n = s.joint_count();
  limits_.resize(static_cast<std::size_t>(n));
  names_.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    JointLimit& l = limits_[static_cast<std::size_t>(j)];
    l.axis = bone_axis(s, j);
    const glm::vec3 trial = std::fabs(l.axis.x) < 0.9f ? glm::vec3(1.f, 0.f, 0.f) : glm::vec3(0.f, 0.f, 1.f);
    l.reference = glm::normalize(trial - glm::dot(trial, l.axis) * l.axis);
    l.source = "no limit";
    names_[static_cast<std::size_t>(j)] = s.joint_name(j);
  }
}

inline void LimitTable::set(int joint, const JointLimit& limit) {
  if (joint < 0 || joint >= joint_count()) throw Error("", 0, "LimitTable::set: joint index " + std::to_string(joint) + " out of range");
  JointLimit l = limit;
  if (glm::length(l.axis) < 1e-6f || glm::length(l.reference) < 1e-6f)
    throw Error("", 0, "LimitTable::set: joint '" + names_[static_cast<std::size_t>(joint)] + "': zero axis or reference");
  l.axis = glm::normalize(l.axis);
  l.reference = l.reference - glm::dot(l.reference, l.axis) * l.axis;
  if (glm::length(l.reference) < 1e-4f)
    throw Error("", 0, "LimitTable::set: joint '" + names_[static_cast<std::size_t>(joint)] + "': reference parallel to the bone axis");
  l.reference = glm::normalize(l.reference);
  if (l.twist_min > l.twist_max)
    throw Error("", 0, "LimitTable::set: joint '" + names_[static_cast<std::size_t>(joint)] + "': twist_min > twist_max");
  limits_[static_cast<std::size_t>(joint)] = l;
}

inline void LimitTable::set_symmetric(const Skeleton& s, int joint, const JointLimit& limit) {
  set(joint, limit);
  const int m = s.mirror(joint);
  if (m != joint) set(m, mirror_limit(limits_[static_cast<std::size_t>(joint)]));
}

inline float LimitTable::violation_rad(int joint, const glm::quat& local) const noexcept {
  return limit_violation_rad(limits_[static_cast<std::size_t>(joint)], local);
}

inline float LimitTable::hinge_bend_violation_rad(int joint, const glm::quat& local) const noexcept {
  const JointLimit& l = limits_[static_cast<std::size_t>(joint)];
  if (l.kind != LimitKind::hinge) return 0.f;
  const float bend = detail_limits::hinge_bend_rad(l, local);
  if (bend > l.swing_u_pos) return bend - l.swing_u_pos;
  if (bend < -l.swing_u_neg) return -l.swing_u_neg - bend;
  return 0.f;
}

inline float LimitTable::hinge_hyperextension_rad(int joint, const glm::quat& local) const noexcept {
  const JointLimit& l = limits_[static_cast<std::size_t>(joint)];
  if (l.kind != LimitKind::hinge) return 0.f;
  const float bend = detail_limits::hinge_bend_rad(l, local);
  return bend < -l.swing_u_neg ? -l.swing_u_neg - bend : 0.f;
}

inline LimitCoordinates LimitTable::coordinates(int joint, const glm::quat& local) const noexcept {
  return limit_coordinates(limits_[static_cast<std::size_t>(joint)], local);
}

inline glm::quat LimitTable::clamp(int joint, const glm::quat& local) const noexcept {
  const JointLimit& l = limits_[static_cast<std::size_t>(joint)];
  if (l.kind == LimitKind::free || violation_rad(joint, local) <= 0.f) return local;
  glm::vec3 w;
  float t;
  glm::quat tq;
  detail_limits::split(l, local, w, t, tq);
  const glm::vec3 vref = glm::cross(l.axis, l.reference);
  float x = glm::dot(w, l.reference), y = glm::dot(w, vref);
  if (l.kind == LimitKind::cone) {
    const float U = std::max(x >= 0.f ? l.swing_u_pos : l.swing_u_neg, 1e-6f);
    const float V = std::max(y >= 0.f ? l.swing_v_pos : l.swing_v_neg, 1e-6f);
    const float r = std::sqrt((x / U) * (x / U) + (y / V) * (y / V));
    if (r > 1.f) {
      x /= r;
      y /= r;
    }
  } else {
    x = std::min(std::max(x, -l.swing_u_neg), l.swing_u_pos);
    y = std::min(std::max(y, -l.swing_v_neg), l.swing_v_pos);
  }
  t = std::min(std::max(t, l.twist_min), l.twist_max);
  const glm::quat swing = detail_limits::from_rotation_vector(x * l.reference + y * vref);
  const glm::quat twist = math::from_axis_angle(l.axis, t);
  return l.kind == LimitKind::hinge ? math::normalize_or_identity(twist * swing) : math::normalize_or_identity(swing * twist);
}

namespace detail_limits {

struct Template {
  LimitKind kind;
  glm::vec3 reference;   // for the LEFT (or midline) joint, skeleton frame
  float u_pos, u_neg, v_pos, v_neg, tmin, tmax;  // degrees
  const char* source;
};

// Clinical ranges (AAOS 1965 / Greene & Heckman 1994), re-expressed in swing-twist terms
// about the bone axis of a T-pose skeleton in posegraft's body frame (+Y up, +Z forward,
// left = +X). For the left arm the bone axis is +X: swing about +Z raises the arm, about
// -Y brings it forward. For the legs the bone axis is -Y: swing about +Z abducts the left
// leg, about -X flexes the hip (thigh forward). Spine / neck: bone axis +Y, swing about +X
// flexes forward, about -Z bends to the left.
inline Template spine() {
  // Thoracolumbar: flexion 80, extension 25, lateral bending 35, rotation 45 (AAOS). The
  // whole range is allowed at every spine joint: how a rig splits the spine over its joints
  // varies, and the other cues catch gross errors.
  return {LimitKind::cone, {1.f, 0.f, 0.f}, 80.f, 25.f, 35.f, 35.f, -45.f, 45.f,
          "AAOS thoracolumbar spine: flexion 80, extension 25, lateral bending 35, rotation 45 (whole range per spine joint)"};
}
inline Template neck() {
  return {LimitKind::cone, {1.f, 0.f, 0.f}, 45.f, 45.f, 45.f, 45.f, -60.f, 60.f,
          "AAOS cervical spine: flexion 45, extension 45, lateral bending 45, rotation 60 (whole range per neck joint)"};
}
inline Template shoulder() {
  // From the T-pose (abducted 90): up to full abduction 180 = +90; down to the side = 90,
  // +20 for adduction in front of the body; horizontal flexion 135 forward; horizontal
  // extension 45 backward, widened to 80 because the ellipse must also hold extension of a
  // hanging arm (60 clinical) which lies in the same quadrant; humeral rotation internal
  // 70 / external 90. Swing-twist twist differs from clinical rotation for large swings
  // (Codman's paradox), so the twist range is widened to +/-100.
  return {LimitKind::cone, {0.f, 0.f, 1.f}, 90.f, 110.f, 135.f, 80.f, -100.f, 100.f,
          "AAOS shoulder (abduction 180, horizontal flexion 135 / extension 45, extension 60, rotation 70/90), relative to the T-pose"};
}
inline Template elbow(const glm::vec3& hinge_left) {
  // Flexion 0..150, up to 10 hyperextension is normal (AAOS); off-axis 15 for carrying
  // angle and rig slop; forearm pronation / supination 80 / 80.
  return {LimitKind::hinge, hinge_left, 150.f, 10.f, 15.f, 15.f, -80.f, 80.f,
          "AAOS elbow flexion 0-150 (hyperextension to 10), pronation/supination 80/80; off-axis tolerance 15"};
}
inline Template wrist() {
  // Flexion 80 / extension 70, radial 20 / ulnar 30 deviation. The forearm's roll is
  // carried by the wrist joint in most rigs (the Kinect solver takes it from the thumb).
  // Clinically pronation 80 / supination 80 are measured from the thumb-up mid-position;
  // the T-pose hand is palm down, i.e. already pronated about 90 degrees (the shoulder's
  // rotation supplies the rest). Relative to the rest the left forearm can therefore
  // supinate about 170 (negative twist about its +X bone axis: the thumb turns up) and
  // pronate little more: 20 allowed.
  return {LimitKind::cone, {0.f, 0.f, 1.f}, 80.f, 80.f, 30.f, 30.f, -170.f, 20.f,
          "AAOS wrist flexion 80 / extension 70, deviation 20/30; forearm rotation 80/80 from thumb-up = supination 170 / pronation 20 from the palm-down T-pose"};
}
inline Template hip() {
  // Abduction 45 / adduction 30, flexion 120 / extension 30, rotation 45 / 45.
  return {LimitKind::cone, {0.f, 0.f, 1.f}, 45.f, 30.f, 120.f, 30.f, -45.f, 45.f,
          "AAOS hip: flexion 120, extension 30, abduction 45, adduction 30, rotation 45/45"};
}
inline Template knee() {
  // Flexion 0..135, hyperextension tolerance 10 (AAOS); off-axis 10; tibial rotation 30.
  return {LimitKind::hinge, {1.f, 0.f, 0.f}, 135.f, 10.f, 10.f, 10.f, -30.f, 30.f,
          "AAOS knee flexion 0-135 (hyperextension to 10); tibial axial rotation about 30 each way (common clinical value, not in the AAOS table); off-axis 10"};
}
inline Template ankle() {
  // Dorsiflexion 20 / plantarflexion 50, inversion 35 / eversion 15; the foot bone of a
  // sensor or BVH rig points forward, so these act on the foot direction; twist 30.
  return {LimitKind::cone, {1.f, 0.f, 0.f}, 50.f, 20.f, 35.f, 35.f, -35.f, 35.f,
          "AAOS ankle dorsiflexion 20, plantarflexion 50, inversion 35, eversion 15 (both sides 35), twist 35"};
}

enum class Role { none, spine, neck, shoulder, elbow, wrist, hip, knee, ankle };

/// Whether a joint of `role` has its rest bone (unit `axis`) within 60 degrees of where
/// a T-pose in the body frame puts it: spine and neck up, arms out to their side, legs
/// down, the foot forward.
inline bool rests_as_in_tpose(Role role, bool left, const glm::vec3& axis) {
  glm::vec3 expected(0.f);
  switch (role) {
    case Role::spine:
    case Role::neck: expected = glm::vec3(0.f, 1.f, 0.f); break;
    case Role::shoulder:
    case Role::elbow:
    case Role::wrist: expected = glm::vec3(left ? 1.f : -1.f, 0.f, 0.f); break;
    case Role::hip:
    case Role::knee: expected = glm::vec3(0.f, -1.f, 0.f); break;
    case Role::ankle: expected = glm::vec3(0.f, 0.f, 1.f); break;
    case Role::none: return true;
  }
  return glm::length(axis) > 1e-6f && glm::dot(glm::normalize(axis), expected) > 0.5f;
}

inline Role role_of(const std::string& skeleton_name, const std::string& n, bool& left) {
  left = false;
  auto is = [&](std::initializer_list<const char*> names) {
    for (const char* c : names)
      if (n == c) return true;
    return false;
  };
  (void)skeleton_name;
  // CMU / cgspeed BVH names
  if (is({"abdomen", "chest"})) return Role::spine;
  if (is({"neck", "head"})) return Role::neck;
  if (is({"lShldr", "rShldr"})) { left = n[0] == 'l'; return Role::shoulder; }
  if (is({"lForeArm", "rForeArm"})) { left = n[0] == 'l'; return Role::elbow; }
  if (is({"lHand", "rHand"})) { left = n[0] == 'l'; return Role::wrist; }
  if (is({"lThigh", "rThigh"})) { left = n[0] == 'l'; return Role::hip; }
  if (is({"lShin", "rShin"})) { left = n[0] == 'l'; return Role::knee; }
  if (is({"lFoot", "rFoot"})) { left = n[0] == 'l'; return Role::ankle; }
  // Kinect v2
  if (is({"SpineMid", "SpineShoulder"})) return Role::spine;
  if (is({"Neck"})) return Role::neck;
  if (is({"ShoulderLeft", "ShoulderRight"})) { left = n == "ShoulderLeft"; return Role::shoulder; }
  if (is({"ElbowLeft", "ElbowRight"})) { left = n == "ElbowLeft"; return Role::elbow; }
  if (is({"WristLeft", "WristRight"})) { left = n == "WristLeft"; return Role::wrist; }
  if (is({"HipLeft", "HipRight"})) { left = n == "HipLeft"; return Role::hip; }
  if (is({"KneeLeft", "KneeRight"})) { left = n == "KneeLeft"; return Role::knee; }
  if (is({"AnkleLeft", "AnkleRight"})) { left = n == "AnkleLeft"; return Role::ankle; }
  // Azure Kinect
  if (is({"SPINE_NAVAL", "SPINE_CHEST"})) return Role::spine;
  if (is({"NECK"})) return Role::neck;
  if (is({"SHOULDER_LEFT", "SHOULDER_RIGHT"})) { left = n == "SHOULDER_LEFT"; return Role::shoulder; }
  if (is({"ELBOW_LEFT", "ELBOW_RIGHT"})) { left = n == "ELBOW_LEFT"; return Role::elbow; }
  if (is({"WRIST_LEFT", "WRIST_RIGHT"})) { left = n == "WRIST_LEFT"; return Role::wrist; }
  if (is({"HIP_LEFT", "HIP_RIGHT"})) { left = n == "HIP_LEFT"; return Role::hip; }
  if (is({"KNEE_LEFT", "KNEE_RIGHT"})) { left = n == "KNEE_LEFT"; return Role::knee; }
  if (is({"ANKLE_LEFT", "ANKLE_RIGHT"})) { left = n == "ANKLE_LEFT"; return Role::ankle; }
  // NiTE2 (its NECK is the spine above TORSO; its HEAD a leaf)
  if (is({"LEFT_SHOULDER", "RIGHT_SHOULDER"})) { left = n == "LEFT_SHOULDER"; return Role::shoulder; }
  if (is({"LEFT_ELBOW", "RIGHT_ELBOW"})) { left = n == "LEFT_ELBOW"; return Role::elbow; }
  if (is({"LEFT_HIP", "RIGHT_HIP"})) { left = n == "LEFT_HIP"; return Role::hip; }
  if (is({"LEFT_KNEE", "RIGHT_KNEE"})) { left = n == "LEFT_KNEE"; return Role::knee; }
  return Role::none;
}

}  // namespace detail_limits

inline LimitTable LimitTable::defaults_for(const Skeleton& s) {
  using namespace detail_limits;
  LimitTable table(s);
  const bool cmu = s.find("lForeArm") >= 0 && s.find("lShldr") >= 0;
  for (int j = 0; j < s.joint_count(); ++j) {
    bool left = false;
    const Role role = role_of(s.name(), s.joint_name(j), left);
    if (role == Role::none) continue;
    if (s.children(j).empty() && !s.joint(j).has_end_site) continue;  // moves no bone
    Template t{};
    switch (role) {
      case Role::spine: t = spine(); break;
      case Role::neck: t = neck(); break;
      case Role::shoulder: t = shoulder(); break;
      case Role::elbow:
        // Hinge axis: a T-pose arm with neutral humeral rotation flexes forward about the
        // vertical (-Y for the left arm). The CMU (cgspeed Aiko3) rig's forearm is tilted;
        // its hinge axis is the mean bend axis measured over the 65 shared clips with a
        // consistent elbow (all but 01_01 and 13_18), perpendicular to its bone axis.
        t = elbow(cmu ? glm::vec3(-0.125f, -0.860f, 0.494f) : glm::vec3(0.f, -1.f, 0.f));
        break;
      case Role::wrist: t = wrist(); break;
      case Role::hip: t = hip(); break;
      case Role::knee: t = knee(); break;
      case Role::ankle: t = ankle(); break;
      case Role::none: break;
    }
    // The templates are written for a T-pose rest in the body frame. A joint whose rest
    // bone points elsewhere (a rig whose rest pose is no T-pose, such as the Bandai rig
    // with every bone along its joint's X axis) is left without a limit: map such a rig
    // onto a layout first (rig_map.hpp).
    if (!rests_as_in_tpose(role, left, bone_axis(s, j))) {
      JointLimit free = table.limit(j);
      free.source = "no limit: the rest bone is not where a T-pose puts it (map the rig onto a layout, rig_map.hpp)";
      table.set(j, free);
      continue;
    }
    const bool midline = s.mirror(j) == j;
    JointLimit l;
    l.kind = t.kind;
    l.axis = bone_axis(s, j);
    l.reference = t.reference;
    l.swing_u_pos = deg(t.u_pos);
    l.swing_u_neg = deg(t.u_neg);
    l.swing_v_pos = deg(t.v_pos);
    l.swing_v_neg = deg(t.v_neg);
    l.twist_min = deg(t.tmin);
    l.twist_max = deg(t.tmax);
    l.source = t.source;
    if (!midline && !left) {
      // the template is written for the left side: mirror it (axis from the skeleton)
      JointLimit m = l;
      m.axis = math::mirror_x(bone_axis(s, j));
      const glm::vec3 axis_right = bone_axis(s, j);
      JointLimit mm = mirror_limit(m);  // m described the LEFT twin; its mirror is this joint
      mm.axis = axis_right;
      l = mm;
    }
    table.set(j, l);
  }
  return table;
}

inline LimitTable LimitTable::combine_union(const LimitTable& a, const LimitTable& b) {
  if (a.joint_count() != b.joint_count()) throw Error("", 0, "LimitTable::combine_union: joint counts differ");
  LimitTable out = a;
  for (int j = 0; j < a.joint_count(); ++j) {
    JointLimit& o = out.limits_[static_cast<std::size_t>(j)];
    const JointLimit& lb = b.limits_[static_cast<std::size_t>(j)];
    if (o.kind == LimitKind::free) continue;
    if (lb.kind == LimitKind::free) {
      o.kind = LimitKind::free;
      o.source = "free in one of the combined tables";
      continue;
    }
    o.swing_u_pos = std::max(o.swing_u_pos, lb.swing_u_pos);
    o.swing_u_neg = std::max(o.swing_u_neg, lb.swing_u_neg);
    o.swing_v_pos = std::max(o.swing_v_pos, lb.swing_v_pos);
    o.swing_v_neg = std::max(o.swing_v_neg, lb.swing_v_neg);
    o.twist_min = std::min(o.twist_min, lb.twist_min);
    o.twist_max = std::max(o.twist_max, lb.twist_max);
    o.source = "union of [" + o.source + "] and [" + lb.source + "]";
  }
  return out;
}

namespace detail_limits {
inline double percentile_of(std::vector<float>& v, double p) {
  if (v.empty()) return 0.0;
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size() - 1))));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}
}  // namespace detail_limits

inline LimitTable LimitTable::learn(const Skeleton& s, const std::vector<Motion>& motions, const LearnOptions& options,
                                    LearnReport* report) {
  return learn(s, motions, defaults_for(s), options, report);
}

inline LimitTable LimitTable::learn(const Skeleton& s, const std::vector<Motion>& motions, const LimitTable& reference,
                                    const LearnOptions& options, LearnReport* report) {
  using detail_limits::percentile_of;
  const int n = s.joint_count();
  if (reference.joint_count() != n) throw Error("", 0, "LimitTable::learn: reference table has a different joint count");
  for (const Motion& m : motions)
    if (m.skeleton.joint_count() != n) throw Error(m.source, 0, "LimitTable::learn: motion's skeleton has a different joint count");
  LimitTable out = reference;
  if (report) {
    report->samples.assign(static_cast<std::size_t>(n), 0);
    report->excluded.clear();
  }
  for (int j = 0; j < n; ++j) {
    const JointLimit& ref = reference.limit(j);
    if (ref.kind == LimitKind::free) continue;
    std::vector<float> xs, ys, tw;
    std::vector<LimitCoordinates> all;
    for (const Motion& m : motions) {
      const int first = std::min(options.skip_leading_frames, m.frame_count());
      int bad = 0;
      if (!options.screen_hinges_only || ref.kind == LimitKind::hinge)
        for (int t = first; t < m.frame_count(); ++t)
          if (limit_violation_rad(ref, m.frames[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)]) >
              options.screen_violation_rad)
            ++bad;
      const int count = m.frame_count() - first;
      if (count <= 0) continue;
      const double fraction = static_cast<double>(bad) / count;
      if (fraction > options.screen_fraction) {
        if (report)
          report->excluded.push_back(m.source + ": " + s.joint_name(j) + " (" + std::to_string(static_cast<int>(std::lround(100.0 * fraction))) +
                                     "% of frames beyond the reference by more than the screening angle)");
        continue;
      }
      for (int t = first; t < m.frame_count(); ++t) {
        const LimitCoordinates c = limit_coordinates(ref, m.frames[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)]);
        all.push_back(c);
        xs.push_back(c.x);
        ys.push_back(c.y);
        tw.push_back(c.twist);
      }
    }
    if (report) report->samples[static_cast<std::size_t>(j)] = static_cast<int>(all.size());
    if (all.size() < 10) continue;  // too little data: keep the reference
    JointLimit l = ref;
    // Extents from percentiles over ALL samples (the lower tail at 1 - p, the upper at p),
    // so a side that the data barely visits is bounded by the data's tail, not by the
    // largest of a handful of outliers on that side.
    const double p = options.percentile;
    const float floor_rad = 0.0873f;  // never narrower than 5 degrees before the margin
    auto upper = [&](std::vector<float>& v) { return std::max(static_cast<float>(percentile_of(v, p)), floor_rad); };
    auto lower = [&](std::vector<float>& v) { return std::max(-static_cast<float>(percentile_of(v, 1.0 - p)), floor_rad); };
    l.swing_u_pos = upper(xs);
    l.swing_u_neg = lower(xs);
    l.swing_v_pos = upper(ys);
    l.swing_v_neg = lower(ys);
    if (l.kind == LimitKind::cone) {
      // Marginal extents do not bound the diagonals of an ellipse: scale all four
      // semi-axes so that the same percentile of samples lies inside.
      std::vector<float> r;
      r.reserve(all.size());
      for (const LimitCoordinates& c : all) {
        const float U = c.x >= 0.f ? l.swing_u_pos : l.swing_u_neg, V = c.y >= 0.f ? l.swing_v_pos : l.swing_v_neg;
        r.push_back(std::sqrt((c.x / U) * (c.x / U) + (c.y / V) * (c.y / V)));
      }
      const float k = std::max(1.f, static_cast<float>(percentile_of(r, p)));
      l.swing_u_pos *= k;
      l.swing_u_neg *= k;
      l.swing_v_pos *= k;
      l.swing_v_neg *= k;
    }
    l.twist_max = static_cast<float>(percentile_of(tw, p));
    l.twist_min = static_cast<float>(percentile_of(tw, 1.0 - p));
    const float m = options.margin_rad;
    l.swing_u_pos += m;
    l.swing_u_neg += m;
    l.swing_v_pos += m;
    l.swing_v_neg += m;
    l.twist_min = std::max(-math::kPi, l.twist_min - m);
    l.twist_max = std::min(math::kPi, l.twist_max + m);
    l.source = "learned: " + std::to_string(all.size()) + " samples, percentile " + std::to_string(p) + " + margin " +
               std::to_string(m * 180.f / math::kPi) + " deg";
    out.limits_[static_cast<std::size_t>(j)] = l;
  }
  if (options.widen_only) return combine_union(reference, out);
  return out;
}

inline std::string LimitTable::format() const {
  std::string out =
      "# posegraft limit table: swing-twist limits about each joint's bone axis (docs/confidence.md)\n"
      "# joint <name> <free|cone|hinge> <axis x y z> <reference x y z> <u+> <u-> <v+> <v-> <twist_min> <twist_max> [source]\n"
      "# angles in degrees; cone: per-quadrant ellipse semi-axes; hinge: u+ max flexion, u- hyperextension, v+/v- off-axis\n"
      "posegraft-limits 1\n";
  for (int j = 0; j < joint_count(); ++j) {
    const JointLimit& l = limits_[static_cast<std::size_t>(j)];
    out += "joint " + names_[static_cast<std::size_t>(j)] + " " + to_string(l.kind);
    const float v[14] = {l.axis.x, l.axis.y, l.axis.z, l.reference.x, l.reference.y, l.reference.z,
                         l.swing_u_pos * 180.f / math::kPi, l.swing_u_neg * 180.f / math::kPi,
                         l.swing_v_pos * 180.f / math::kPi, l.swing_v_neg * 180.f / math::kPi,
                         l.twist_min * 180.f / math::kPi, l.twist_max * 180.f / math::kPi, 0.f, 0.f};
    for (int i = 0; i < 12; ++i) {
      out += ' ';
      io::detail::append_number(out, static_cast<double>(v[i]), 7);
    }
    std::string src = l.source;
    for (char& c : src)
      if (c == '\n' || c == '\r') c = ' ';
    if (!src.empty()) out += " " + src;
    out += '\n';
  }
  return out;
}

inline void LimitTable::save(const std::string& path) const { io::write_text_file_atomic(path, format()); }

inline LimitTable LimitTable::load(const std::string& path, const Skeleton& s) {
  return parse(io::read_text_file(path), path, s);
}

inline LimitTable LimitTable::parse(const std::string& text, const std::string& name, const Skeleton& s) {
  LimitTable table(s);
  static const char* const kFields[15] = {"kind", "axis_x", "axis_y", "axis_z", "reference_x", "reference_y", "reference_z",
                                          "u_pos", "u_neg", "v_pos", "v_neg", "twist_min", "twist_max", "", ""};
  std::size_t pos = 0;
  long long line_no = 0;
  bool header = false;
  std::vector<bool> seen(static_cast<std::size_t>(s.joint_count()), false);
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const std::size_t hash = line.find('#');
    const std::string body = line.substr(0, hash);
    std::vector<std::pair<std::size_t, std::size_t>> tok;  // begin, length within `line`
    for (std::size_t i = 0; i < body.size();) {
      while (i < body.size() && io::detail::is_blank(body[i])) ++i;
      if (i >= body.size()) break;
      std::size_t k = i;
      while (k < body.size() && !io::detail::is_blank(body[k])) ++k;
      tok.emplace_back(i, k - i);
      i = k;
    }
    if (tok.empty()) {
      if (end == text.size()) break;
      continue;
    }
    auto word = [&](std::size_t i) { return body.substr(tok[i].first, tok[i].second); };
    if (!header) {
      if (word(0) != "posegraft-limits" || tok.size() != 2 || word(1) != "1")
        throw Error(name, line_no, "field 'header': expected 'posegraft-limits 1', got " + io::detail::quote(body));
      header = true;
      continue;
    }
    if (word(0) != "joint") throw Error(name, line_no, "field 'record': expected 'joint', got " + io::detail::quote(word(0)));
    if (tok.size() < 15)
      throw Error(name, line_no, "field '" + std::string(tok.size() < 2 ? "name" : kFields[tok.size() - 2]) +
                                     "': missing (a joint record has 15 fields, this one " + std::to_string(tok.size()) + ")");
    const std::string jname = word(1);
    const int j = s.find(jname);
    if (j < 0) throw Error(name, line_no, "field 'name': no joint " + io::detail::quote(jname) + " in skeleton '" + s.name() + "'");
    if (seen[static_cast<std::size_t>(j)]) throw Error(name, line_no, "field 'name': joint " + io::detail::quote(jname) + " listed twice");
    seen[static_cast<std::size_t>(j)] = true;
    JointLimit l;
    const std::string kind = word(2);
    if (kind == "free") l.kind = LimitKind::free;
    else if (kind == "cone") l.kind = LimitKind::cone;
    else if (kind == "hinge") l.kind = LimitKind::hinge;
    else throw Error(name, line_no, "field 'kind': expected free, cone or hinge, got " + io::detail::quote(kind));
    double v[12];
    for (int i = 0; i < 12; ++i) {
      const std::string w = word(static_cast<std::size_t>(3 + i));
      if (!io::detail::parse_double(w.data(), w.data() + w.size(), v[i]) || !std::isfinite(v[i]))
        throw Error(name, line_no, std::string("field '") + kFields[1 + i] + "': expected a finite number, got " + io::detail::quote(w));
      // Axis components beyond float range would normalise to NaN (fuzzing finding,
      // tests/fuzz/corpus/limit_table/finding-axis_overflow.txt); directions need no more than 1e6.
      if (i < 6 && std::fabs(v[i]) > 1e6)
        throw Error(name, line_no, std::string("field '") + kFields[1 + i] + "': expected a direction component of magnitude at most 1e6, got " + io::detail::quote(w));
    }
    l.axis = glm::vec3(static_cast<float>(v[0]), static_cast<float>(v[1]), static_cast<float>(v[2]));
    l.reference = glm::vec3(static_cast<float>(v[3]), static_cast<float>(v[4]), static_cast<float>(v[5]));
    if (glm::length(l.axis) < 1e-6f) throw Error(name, line_no, "field 'axis_x': the bone axis is zero");
    l.axis = glm::normalize(l.axis);
    glm::vec3 r = l.reference - glm::dot(l.reference, l.axis) * l.axis;
    if (glm::length(r) < 1e-4f) throw Error(name, line_no, "field 'reference_x': the reference is zero or parallel to the bone axis");
    l.reference = glm::normalize(r);
    // Second Gram-Schmidt pass: for a reference close to the axis the first leaves a
    // float-cancellation error (1e-6 at 2 degrees apart) that a save/load round trip
    // then removes (fuzzing finding, tests/fuzz/corpus/limit_table/finding-reference_near_axis.txt).
    l.reference = glm::normalize(l.reference - glm::dot(l.reference, l.axis) * l.axis);
    for (int i = 6; i < 10; ++i)
      if (v[i] < 0.0 || v[i] > 180.0)
        throw Error(name, line_no, std::string("field '") + kFields[1 + i] + "': expected an angle in [0, 180] degrees, got " + io::detail::quote(word(static_cast<std::size_t>(3 + i))));
    for (int i = 10; i < 12; ++i)
      if (v[i] < -180.0 || v[i] > 180.0)
        throw Error(name, line_no, std::string("field '") + kFields[1 + i] + "': expected an angle in [-180, 180] degrees, got " + io::detail::quote(word(static_cast<std::size_t>(3 + i))));
    if (v[10] > v[11]) throw Error(name, line_no, "field 'twist_min': greater than twist_max");
    const float k = math::kPi / 180.f;
    l.swing_u_pos = static_cast<float>(v[6]) * k;
    l.swing_u_neg = static_cast<float>(v[7]) * k;
    l.swing_v_pos = static_cast<float>(v[8]) * k;
    l.swing_v_neg = static_cast<float>(v[9]) * k;
    l.twist_min = static_cast<float>(v[10]) * k;
    l.twist_max = static_cast<float>(v[11]) * k;
    if (tok.size() > 15) l.source = body.substr(tok[15].first);
    while (!l.source.empty() && io::detail::is_blank(l.source.back())) l.source.pop_back();
    table.limits_[static_cast<std::size_t>(j)] = l;
    if (end == text.size()) break;
  }
  if (!header) throw Error(name, line_no, "field 'header': empty file, expected 'posegraft-limits 1'");
  return table;
}

}  // namespace posegraft
