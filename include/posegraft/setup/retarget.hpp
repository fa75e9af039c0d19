// posegraft/setup/retarget.hpp -- motion of one skeleton re-expressed on another layout
// (the CMU BVH rig -> NiTE2 15 / Kinect v2 25 / Azure Kinect 32), setup time.
//
// The pose database must live in the joint layout the pipeline runs on (the
// sensor's), while the motion-capture data comes on its own rig. Retargeting works
// on GLOBAL orientations and bone DIRECTIONS, never by copying local rotations:
//
//   * every target joint j is placed at a point X_j of the source figure: a source
//     joint, or a point rigidly attached to one (a finger tip, the palm centre, the
//     head centre, the toe end site -- joints the source has as offsets only);
//   * the global rotation G_j of a target joint that has children aims its FIRST
//     child's rest bone exactly at the source direction X_child - X_j, so bone
//     directions agree with the source's forward kinematics at every mapped joint
//     whatever the source joints in between do (collars, buttocks, the abdomen/chest
//     split: "global orientations composed across joints the target lacks");
//   * the rotation about that bone comes either from the global orientation of a
//     source joint (`twist_source`; constant rest alignment A_j included) or, for
//     torso joints whose children spread sideways, from a left/right line (`side_left`,
//     `side_right`: the hip or shoulder line follows the source's, TRIAD fit);
//   * a leaf joint takes the orientation of its `twist_source` (e.g. NiTE2's HEAD
//     takes the CMU head), or keeps its parent's orientation (local identity).
//
// Rest alignment: target identity rotations are the TARGET layout's rest T-pose.
// The CMU rest pose is also a T-pose but its bones point slightly differently (the
// forearm->wrist offset has a 7 cm forward component, the hip joints sit above the
// pelvis origin, ...); per bone, the constant A_j maps the target rest direction
// onto the source rest direction, so a CMU frame at rest retargets to the small
// non-identity pose that reproduces the CMU bone directions, and a target pose at
// identity is the target's own T-pose.
//
// Root: the target root keeps its full global orientation (heading included) and
// gets the translation of its source point scaled by the ratio of rest root heights
// above the lowest rest point (so that feet stay near the floor). The pose database
// removes the heading later (pose_database.hpp).
//
// What cannot be exact: a rigid target joint with several children (Kinect
// SpineShoulder -> Neck and both shoulders) aims one child exactly; the other
// children follow the target's own rest geometry, so their bones differ from the
// source's by the difference in rest shape plus the motion of source joints the
// target lacks (a shrug of the CMU collars). docs/database.md gives the figures.
//
// Thread safety: JointMap is a plain value. A constructed Retargeter is immutable;
// apply() may be called concurrently from any number of threads.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

namespace posegraft {

/// Where one target joint is on the source figure and where its twist comes from.
struct JointMapEntry {
  std::string target;              ///< target joint name
  std::string source;              ///< source joint that carries this joint's point
  /// Optional: the point is the REST position of this source joint ("name") or of its
  /// end site ("name/end") relative to `source`, scaled by tip_fraction (0.5 = half
  /// way). The source joints in between are taken at rest (CMU fingers carry no data).
  std::string source_tip;
  float tip_fraction = 1.f;
  glm::vec3 source_offset_m{0.f};  ///< added to the point, in the frame of `source`, metres
  /// Source joint whose global orientation gives the rotation about the bone (and,
  /// for a leaf, its whole orientation). Empty for a leaf: local identity.
  std::string twist_source;
  /// Alternative to twist_source for a joint with children: target joints whose
  /// right -> left line is aligned with the line between their source points.
  std::string side_left, side_right;
  /// Optional, for a joint with twist_source: a roll (radians, right-handed) about the
  /// target bone, applied after the bone is aimed. It changes no joint position; it moves
  /// the source's rotation convention onto the target's. cmu_joint_map uses it for the
  /// arms (kCmuArmRollRad).
  float roll_rad = 0.f;
};

/// Correspondence from a source rig to a target layout: one entry per target joint.
struct JointMap {
  std::string name;  ///< e.g. "cmu->kinect_v2", for messages
  std::vector<JointMapEntry> entries;
};

/// Roll of the left upper arm and forearm (the right: its negative) in cmu_joint_map's
/// maps. Without it the retargeted elbows bend in a plane turned by 27.5 degrees about
/// the bone from the one the target layouts define: the median over every frame bent
/// more than 20 degrees of the 65 shared CMU clips with a consistent elbow (01_01 and
/// 13_18 aside), the same for Kinect v2, NiTE2 and Azure Kinect within 1 degree
/// (docs/database.md, "The arms' roll"). That plane is the one LimitTable::defaults_for
/// and adapters::PositionsToRotations (upper arm twist from the elbow bend) use, so a
/// database retargeted without the roll disagreed with every sensor stream by ~27
/// degrees of upper-arm roll. The knees bend within 1 degree of their plane unrolled.
inline constexpr float kCmuArmRollRad = -27.5f * 3.14159265358979f / 180.f;

/// Built-in map from the CMU BVH rig (shared/data/mocap/cmu, 43 joints: hip, abdomen,
/// chest, neck, head, l/rCollar, l/rShldr, ...) to a built-in layout, chosen by
/// target.name(): "nite2", "kinect_v2" or "azure_kinect". Throws posegraft::Error
/// for any other layout name.
JointMap cmu_joint_map(const Skeleton& target);

/// Frames at the start of every CMU BVH file (../shared/data/mocap/cmu, SOURCES.md) that
/// are no performed motion: frame 0 is the conversion's synthetic T-pose and frames 1-4
/// blend out of it (09_05's left elbow: 0, 40, 76, 99, 110 degrees in 33 ms at 120 fps).
/// Skip them before using a clip as truth, database or limit-learning data.
inline constexpr int kCmuConversionFrames = 5;

/// Precomputed retargeting from `source` to `target` (rest alignments, resolved
/// indices). Construction validates the map and throws posegraft::Error naming the
/// entry: a target joint not mapped or mapped twice, an unknown source joint, a
/// side_left/side_right that is not a target joint, a degenerate rest bone.
class Retargeter {
 public:
  Retargeter(const Skeleton& source, const Skeleton& target, const JointMap& map);

  const Skeleton& source() const noexcept { return source_; }
  const Skeleton& target() const noexcept { return target_; }

  /// Retargets one pose (source.joint_count() joints) into `out`. Allocation-free.
  void apply(const Pose& source_pose, Pose& out) const noexcept;

  /// World position on the source figure of target joint `target_joint`, for the
  /// source forward-kinematics result `source_global` (what bone directions are
  /// compared against).
  glm::vec3 source_point(int target_joint, const GlobalPose& source_global) const noexcept;

  /// Root translation scale (target rest root height / source rest root height).
  float translation_scale() const noexcept { return translation_scale_; }

 private:
  enum class Mode : unsigned char { leaf_identity, leaf_twist, aim_twist, aim_side };
  struct Resolved {
    Mode mode = Mode::leaf_identity;
    int anchor = -1;           // source joint carrying the point
    glm::vec3 local_point{0};  // point in the anchor's frame
    int twist = -1;            // source joint of the twist (aim_twist, leaf_twist)
    int child = -1;            // first target child (aim_*)
    int left = -1, right = -1; // target joints of the side line (aim_side)
    glm::vec3 rest_dir{0};     // target rest direction of the bone to `child`, world
    glm::vec3 rest_side{0};    // target rest direction right -> left, world
    glm::quat align = math::identity();  // A_j
    glm::quat roll = math::identity();   // about the target rest bone (JointMapEntry::roll_rad)
  };

  void solve_globals(const GlobalPose& src, std::array<glm::quat, kMaxJoints>& global,
                     std::array<glm::vec3, kMaxJoints>& points) const noexcept;

  Skeleton source_, target_;
  std::vector<Resolved> joints_;
  float translation_scale_ = 1.f;
};

/// Every frame of `source` retargeted (same frame time and source string).
/// Throws posegraft::Error like the Retargeter constructor.
Motion retarget(const Motion& source, const Skeleton& target, const JointMap& map);

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail {

/// Rotation taking the orthonormal frame built from (a1, a2) to the one built from
/// (b1, b2): a1 -> b1 exactly, a2 into the half plane of (b1, b2) that contains b2.
inline glm::quat triad(const glm::vec3& a1, const glm::vec3& a2, const glm::vec3& b1, const glm::vec3& b2) noexcept {
  const glm::vec3 a3 = glm::normalize(glm::cross(a1, a2));
  const glm::vec3 b3 = glm::normalize(glm::cross(b1, b2));
  const glm::mat3 ma(a1, glm::cross(a3, a1), a3);
  const glm::mat3 mb(b1, glm::cross(b3, b1), b3);
  return math::normalize_or_identity(glm::quat_cast(mb * glm::transpose(ma)));
}

inline bool usable_direction(const glm::vec3& v) noexcept { return glm::dot(v, v) > 1e-12f && math::is_finite(v); }

inline GlobalPose rest_global(const Skeleton& s) noexcept {
  GlobalPose g;
  forward_kinematics(s, Pose(s.joint_count()), g);
  return g;
}

}  // namespace detail

inline JointMap cmu_joint_map(const Skeleton& target) {
  // Points on the CMU rig that are not joints. The rig is the same in every file
  // (shared/data/mocap/cmu/SOURCES.md): the eye joints sit 8.05 cm above the head
  // joint and 0.24 cm left of it is the midline, so the head centre at eye height
  // is (0.24, 8.05, 0) cm in the head frame; the nose and ears are estimates from
  // the eye positions (eyes 8.05 cm forward, 7.8 cm apart).
  const glm::vec3 head_centre(0.0024384f, 0.0804674f, 0.f);
  JointMap m;
  m.name = "cmu->" + target.name();
  auto add = [&](const char* t, const char* s, const char* twist, const char* tip = "", float fraction = 1.f,
                 glm::vec3 offset = glm::vec3(0.f), float roll = 0.f) {
    JointMapEntry e;
    e.roll_rad = roll;
    e.target = t;
    e.source = s;
    e.twist_source = twist;
    e.source_tip = tip;
    e.tip_fraction = fraction;
    e.source_offset_m = offset;
    m.entries.push_back(e);
  };
  auto add_side = [&](const char* t, const char* s, const char* left, const char* right) {
    JointMapEntry e;
    e.target = t;
    e.source = s;
    e.side_left = left;
    e.side_right = right;
    m.entries.push_back(e);
  };
  // One side of a limb; `L` is "Left"/"LEFT", `c` the CMU prefix 'l' or 'r'.
  auto cmu = [](char c, const char* rest) { return std::string(1, c) + rest; };
  if (target.name() == "kinect_v2") {
    add_side("SpineBase", "hip", "HipLeft", "HipRight");
    add("SpineMid", "abdomen", "chest");
    add_side("SpineShoulder", "neck", "ShoulderLeft", "ShoulderRight");
    add("Neck", "head", "head");
    add("Head", "head", "", "", 1.f, head_centre);
    for (const char* side : {"Left", "Right"}) {
      const char c = side[0] == 'L' ? 'l' : 'r';
      const std::string S(side);
      const std::string shl = cmu(c, "Shldr"), fa = cmu(c, "ForeArm"), hand = cmu(c, "Hand");
      const std::string mid1 = cmu(c, "Mid1"), mid2e = cmu(c, "Mid2/end"), th = cmu(c, "Thumb2/end");
      const std::string thigh = cmu(c, "Thigh"), shin = cmu(c, "Shin"), foot = cmu(c, "Foot"), toe = cmu(c, "Foot/end");
      const float roll = c == 'l' ? kCmuArmRollRad : -kCmuArmRollRad;
      add(("Shoulder" + S).c_str(), shl.c_str(), shl.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add(("Elbow" + S).c_str(), fa.c_str(), fa.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add(("Wrist" + S).c_str(), hand.c_str(), hand.c_str());
      add(("Hand" + S).c_str(), hand.c_str(), hand.c_str(), mid1.c_str(), 0.5f);
      add(("HandTip" + S).c_str(), hand.c_str(), "", mid2e.c_str());
      add(("Thumb" + S).c_str(), hand.c_str(), "", th.c_str());
      add(("Hip" + S).c_str(), thigh.c_str(), thigh.c_str());
      add(("Knee" + S).c_str(), shin.c_str(), shin.c_str());
      add(("Ankle" + S).c_str(), foot.c_str(), foot.c_str());
      add(("Foot" + S).c_str(), foot.c_str(), "", toe.c_str());
    }
  } else if (target.name() == "nite2") {
    // NiTE2's TORSO sits half way between hips and shoulders: the CMU chest joint is
    // the closest CMU joint (32 cm above the pelvis origin; neck 55 cm).
    add_side("TORSO", "chest", "LEFT_HIP", "RIGHT_HIP");
    add_side("NECK", "neck", "LEFT_SHOULDER", "RIGHT_SHOULDER");
    add("HEAD", "head", "head", "", 1.f, head_centre);
    for (const char* side : {"LEFT", "RIGHT"}) {
      const char c = side[0] == 'L' ? 'l' : 'r';
      const std::string S(side);
      const std::string shl = cmu(c, "Shldr"), fa = cmu(c, "ForeArm"), hand = cmu(c, "Hand"), mid1 = cmu(c, "Mid1");
      const std::string thigh = cmu(c, "Thigh"), shin = cmu(c, "Shin"), foot = cmu(c, "Foot");
      const float roll = c == 'l' ? kCmuArmRollRad : -kCmuArmRollRad;
      add((S + "_SHOULDER").c_str(), shl.c_str(), shl.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add((S + "_ELBOW").c_str(), fa.c_str(), fa.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add((S + "_HAND").c_str(), hand.c_str(), hand.c_str(), mid1.c_str(), 0.5f);
      add((S + "_HIP").c_str(), thigh.c_str(), thigh.c_str());
      add((S + "_KNEE").c_str(), shin.c_str(), shin.c_str());
      add((S + "_FOOT").c_str(), foot.c_str(), foot.c_str());
    }
  } else if (target.name() == "azure_kinect") {
    add_side("PELVIS", "hip", "HIP_LEFT", "HIP_RIGHT");
    add("SPINE_NAVAL", "abdomen", "abdomen");
    add("SPINE_CHEST", "chest", "chest");
    add("NECK", "neck", "neck");
    add("HEAD", "head", "head");
    add("NOSE", "head", "", "", 1.f, glm::vec3(0.0024384f, 0.04f, 0.09f));
    for (const char* side : {"LEFT", "RIGHT"}) {
      const char c = side[0] == 'L' ? 'l' : 'r';
      const float sx = c == 'l' ? 1.f : -1.f;
      const std::string S(side);
      const std::string col = cmu(c, "Collar"), shl = cmu(c, "Shldr"), fa = cmu(c, "ForeArm"), hand = cmu(c, "Hand");
      const std::string mid1 = cmu(c, "Mid1"), mid2e = cmu(c, "Mid2/end"), th = cmu(c, "Thumb2/end");
      const std::string thigh = cmu(c, "Thigh"), shin = cmu(c, "Shin"), foot = cmu(c, "Foot"), toe = cmu(c, "Foot/end");
      const std::string eye = c == 'l' ? "leftEye" : "rightEye";
      add(("CLAVICLE_" + S).c_str(), col.c_str(), col.c_str());
      const float roll = c == 'l' ? kCmuArmRollRad : -kCmuArmRollRad;
      add(("SHOULDER_" + S).c_str(), shl.c_str(), shl.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add(("ELBOW_" + S).c_str(), fa.c_str(), fa.c_str(), "", 1.f, glm::vec3(0.f), roll);
      add(("WRIST_" + S).c_str(), hand.c_str(), hand.c_str());
      add(("HAND_" + S).c_str(), hand.c_str(), hand.c_str(), mid1.c_str(), 0.5f);
      add(("HANDTIP_" + S).c_str(), hand.c_str(), "", mid2e.c_str());
      add(("THUMB_" + S).c_str(), hand.c_str(), "", th.c_str());
      add(("HIP_" + S).c_str(), thigh.c_str(), thigh.c_str());
      add(("KNEE_" + S).c_str(), shin.c_str(), shin.c_str());
      add(("ANKLE_" + S).c_str(), foot.c_str(), foot.c_str());
      add(("FOOT_" + S).c_str(), foot.c_str(), "", toe.c_str());
      add(("EYE_" + S).c_str(), "head", "", eye.c_str());
      add(("EAR_" + S).c_str(), "head", "", "", 1.f, glm::vec3(0.0024384f + sx * 0.07f, 0.07f, 0.f));
    }
  } else {
    throw Error("", 0, "cmu_joint_map: no built-in map for layout '" + target.name() +
                           "' (built in: nite2, kinect_v2, azure_kinect); build a JointMap by hand");
  }
  return m;
}

inline Retargeter::Retargeter(const Skeleton& source, const Skeleton& target, const JointMap& map)
    : source_(source), target_(target), joints_(static_cast<std::size_t>(target.joint_count())) {
  const std::string where = map.name.empty() ? "joint map" : "joint map " + map.name;
  const int n = target.joint_count();
  std::vector<const JointMapEntry*> entry(static_cast<std::size_t>(n), nullptr);
  for (const JointMapEntry& e : map.entries) {
    const int t = target.find(e.target);
    if (t < 0) throw Error(where, 0, "entry for '" + e.target + "': no such joint in target '" + target.name() + "'");
    if (entry[static_cast<std::size_t>(t)]) throw Error(where, 0, "target joint '" + e.target + "' is mapped twice");
    entry[static_cast<std::size_t>(t)] = &e;
  }
  auto source_joint = [&](const std::string& name, const std::string& target_name) {
    const int s = source.find(name);
    if (s < 0)
      throw Error(where, 0, "entry for '" + target_name + "': no joint '" + name + "' in source skeleton '" +
                                source.name() + "'");
    return s;
  };
  const GlobalPose src_rest = detail::rest_global(source);
  const GlobalPose tgt_rest = detail::rest_global(target);
  for (int t = 0; t < n; ++t) {
    const JointMapEntry* e = entry[static_cast<std::size_t>(t)];
    if (!e) throw Error(where, 0, "target joint '" + target.joint_name(t) + "' has no entry");
    if (!std::isfinite(e->roll_rad)) throw Error(where, 0, "entry for '" + e->target + "': roll_rad is not finite");
    Resolved& r = joints_[static_cast<std::size_t>(t)];
    r.anchor = source_joint(e->source, e->target);
    glm::vec3 local = e->source_offset_m;
    if (!e->source_tip.empty()) {
      std::string tip = e->source_tip;
      bool end_site = false;
      if (tip.size() > 4 && tip.compare(tip.size() - 4, 4, "/end") == 0) {
        end_site = true;
        tip.resize(tip.size() - 4);
      }
      const int s = source_joint(tip, e->target);
      glm::vec3 p = src_rest.positions_m[static_cast<std::size_t>(s)];
      if (end_site) {
        if (!source.joint(s).has_end_site)
          throw Error(where, 0, "entry for '" + e->target + "': source joint '" + tip + "' has no end site");
        p = src_rest.end_positions_m[static_cast<std::size_t>(s)];
      }
      // Rest frames are world-aligned, so a rest difference is a local offset.
      local += e->tip_fraction * (p - src_rest.positions_m[static_cast<std::size_t>(r.anchor)]);
    }
    r.local_point = local;
    if (!e->twist_source.empty()) r.twist = source_joint(e->twist_source, e->target);
    const std::vector<int>& kids = target.children(t);
    if (kids.empty()) {
      r.mode = r.twist >= 0 ? Mode::leaf_twist : Mode::leaf_identity;
      if (e->roll_rad != 0.f) throw Error(where, 0, "entry for '" + e->target + "': roll_rad on a joint without children");
    } else {
      r.child = kids.front();
      r.rest_dir = tgt_rest.positions_m[static_cast<std::size_t>(r.child)] - tgt_rest.positions_m[static_cast<std::size_t>(t)];
      if (!detail::usable_direction(r.rest_dir))
        throw Error(where, 0, "target joint '" + e->target + "' has a zero-length bone to its first child");
      r.rest_dir = glm::normalize(r.rest_dir);
      if (!e->side_left.empty() || !e->side_right.empty()) {
        r.left = target.find(e->side_left);
        r.right = target.find(e->side_right);
        if (r.left < 0 || r.right < 0)
          throw Error(where, 0, "entry for '" + e->target + "': side_left/side_right must both name target joints");
        glm::vec3 s = tgt_rest.positions_m[static_cast<std::size_t>(r.left)] - tgt_rest.positions_m[static_cast<std::size_t>(r.right)];
        if (!detail::usable_direction(glm::cross(r.rest_dir, s)))
          throw Error(where, 0, "entry for '" + e->target + "': side line is parallel to the bone at rest");
        r.rest_side = glm::normalize(s);
        r.mode = Mode::aim_side;
        if (e->roll_rad != 0.f) throw Error(where, 0, "entry for '" + e->target + "': roll_rad with side_left/side_right");
      } else if (r.twist >= 0) {
        r.mode = Mode::aim_twist;
        r.roll = math::from_axis_angle(r.rest_dir, e->roll_rad);
      } else {
        throw Error(where, 0, "entry for '" + e->target + "': a joint with children needs twist_source or side_left/side_right");
      }
    }
  }
  // Rest alignment, in joint order (a leaf's alignment uses its parent's rest result).
  std::array<glm::vec3, kMaxJoints> points;
  for (int t = 0; t < n; ++t) points[static_cast<std::size_t>(t)] = source_point(t, src_rest);
  std::array<glm::quat, kMaxJoints> rest_global;
  for (int t = 0; t < n; ++t) {
    Resolved& r = joints_[static_cast<std::size_t>(t)];
    const auto tu = static_cast<std::size_t>(t);
    switch (r.mode) {
      case Mode::aim_twist: {
        const glm::vec3 d = points[static_cast<std::size_t>(r.child)] - points[tu];
        if (!detail::usable_direction(d))
          throw Error(where, 0, "target joint '" + target.joint_name(t) + "': its source bone has zero length at rest");
        r.align = math::rotation_between(r.rest_dir, glm::normalize(d));
        rest_global[tu] = r.align * r.roll;
        break;
      }
      case Mode::aim_side: {
        const glm::vec3 d = points[static_cast<std::size_t>(r.child)] - points[tu];
        const glm::vec3 s = points[static_cast<std::size_t>(r.left)] - points[static_cast<std::size_t>(r.right)];
        if (!detail::usable_direction(d) || !detail::usable_direction(glm::cross(d, s)))
          throw Error(where, 0, "target joint '" + target.joint_name(t) + "': degenerate source bone or side line at rest");
        rest_global[tu] = detail::triad(r.rest_dir, r.rest_side, glm::normalize(d), glm::normalize(s));
        break;
      }
      case Mode::leaf_twist:
        r.align = t == 0 ? math::identity() : rest_global[static_cast<std::size_t>(target.parent(t))];
        rest_global[tu] = r.align;
        break;
      case Mode::leaf_identity:
        rest_global[tu] = t == 0 ? math::identity() : rest_global[static_cast<std::size_t>(target.parent(t))];
        break;
    }
  }
  // Root translation scale: rest height of the root above the lowest rest point.
  auto root_height = [](const Skeleton& s, const GlobalPose& g) {
    float lowest = g.positions_m[0].y;
    for (int j = 0; j < s.joint_count(); ++j) {
      lowest = std::min(lowest, g.positions_m[static_cast<std::size_t>(j)].y);
      lowest = std::min(lowest, g.end_positions_m[static_cast<std::size_t>(j)].y);
    }
    return g.positions_m[0].y - lowest;
  };
  const float hs = root_height(source, src_rest), ht = root_height(target, tgt_rest);
  translation_scale_ = hs > 1e-6f && ht > 1e-6f ? ht / hs : 1.f;
}

inline glm::vec3 Retargeter::source_point(int t, const GlobalPose& g) const noexcept {
  const Resolved& r = joints_[static_cast<std::size_t>(t)];
  const auto a = static_cast<std::size_t>(r.anchor);
  return g.positions_m[a] + g.rotations[a] * r.local_point;
}

inline void Retargeter::solve_globals(const GlobalPose& src, std::array<glm::quat, kMaxJoints>& global,
                                      std::array<glm::vec3, kMaxJoints>& points) const noexcept {
  const int n = target_.joint_count();
  for (int t = 0; t < n; ++t) points[static_cast<std::size_t>(t)] = source_point(t, src);
  for (int t = 0; t < n; ++t) {
    const Resolved& r = joints_[static_cast<std::size_t>(t)];
    const auto tu = static_cast<std::size_t>(t);
    const glm::quat parent = t == 0 ? math::identity() : global[static_cast<std::size_t>(target_.parent(t))];
    const glm::quat twist = r.twist >= 0 ? src.rotations[static_cast<std::size_t>(r.twist)] * r.align : parent;
    switch (r.mode) {
      case Mode::leaf_identity: global[tu] = parent; break;
      case Mode::leaf_twist: global[tu] = math::normalize_or_identity(twist); break;
      case Mode::aim_twist: {
        const glm::vec3 d = points[static_cast<std::size_t>(r.child)] - points[tu];
        if (!detail::usable_direction(d)) {
          global[tu] = math::normalize_or_identity(twist);
          break;
        }
        const glm::quat base = math::normalize_or_identity(twist);
        global[tu] = math::normalize_or_identity(math::rotation_between(base * r.rest_dir, glm::normalize(d)) * base * r.roll);
        break;
      }
      case Mode::aim_side: {
        const glm::vec3 d = points[static_cast<std::size_t>(r.child)] - points[tu];
        const glm::vec3 s = points[static_cast<std::size_t>(r.left)] - points[static_cast<std::size_t>(r.right)];
        if (!detail::usable_direction(d) || !detail::usable_direction(glm::cross(d, s))) {
          global[tu] = parent;
          break;
        }
        global[tu] = detail::triad(r.rest_dir, r.rest_side, glm::normalize(d), glm::normalize(s));
        break;
      }
    }
  }
}

inline void Retargeter::apply(const Pose& source_pose, Pose& out) const noexcept {
  GlobalPose src;
  forward_kinematics(source_, source_pose, src);
  std::array<glm::quat, kMaxJoints> global;
  std::array<glm::vec3, kMaxJoints> points;
  solve_globals(src, global, points);
  const int n = target_.joint_count();
  out = Pose(n);
  for (int t = 0; t < n; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    out.local_rotations[tu] =
        t == 0 ? math::canonical(global[0])
               : math::canonical(math::normalize_or_identity(glm::conjugate(global[static_cast<std::size_t>(target_.parent(t))]) * global[tu]));
  }
  out.root_translation_m = points[0] * translation_scale_ - target_.offset(0);
}

inline Motion retarget(const Motion& source, const Skeleton& target, const JointMap& map) {
  const Retargeter r(source.skeleton, target, map);
  Motion out;
  out.skeleton = target;
  out.frame_time_s = source.frame_time_s;
  out.source = source.source;
  out.frames.resize(source.frames.size());
  for (std::size_t f = 0; f < source.frames.size(); ++f) r.apply(source.frames[f], out.frames[f]);
  return out;
}

}  // namespace posegraft
