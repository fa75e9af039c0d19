// posegraft/runtime/adapters/orientation_input.hpp -- absolute joint orientations from a sensor SDK
// (NiTE2, Kinect v2, Azure Kinect k4abt) -> a Frame of local rotations for a layout.
//
// All three SDKs report, per joint, an absolute orientation: a rotation whose
// columns are the joint's own axes written in camera coordinates. Each SDK attaches
// different axes to each joint. OrientationConvention holds those conventions as
// data -- the camera transform and, per layout joint, the sensor's joint frame when
// the person stands in the layout's rest pose (a T-pose facing the sensor), written
// in posegraft's body coordinates ("rest frame" B_j). With C the camera rotation and
// q_j the reported orientation, the body-frame global rotation of joint j is
//
//     G_j = (C q_j) B_j^-1          and the local rotation  L_j = G_parent^-1 G_j.
//
// In a sensor-facing T-pose q_j = C^-1 B_j, so G_j = identity: the rest pose.
// Which bone a sensor joint's frame follows is the joint's own bone (the segment
// from the joint to its child), exactly like posegraft's rotation of that joint.
//
// Built-in conventions (sources and the reasoning behind every axis: docs/sensors.md):
//   nite2_orientations      NiTE2: identity = T-pose facing the sensor, for every
//                           joint. B_j = C.
//   kinect_v2_orientations  Kinect v2: +Y of a joint frame along its bone (towards
//                           the child), +Z the bone "normal" and +X the binormal. In
//                           the T-pose the normal of every bone is taken as the body's
//                           forward direction (for the spine this matches the
//                           documented SpineBase frame, quaternion (w,x,y,z) =
//                           (0,0,1,0) facing the sensor; for the limbs the SDK leaves
//                           the roll of a straight limb unspecified: calibrate).
//                           Leaves (Head, HandTip, Thumb, Foot) report no orientation.
//   azure_kinect_orientations  k4abt: per-joint axes of the documented joint-frame
//                           figure, mirrored across the sides ("flipped axis
//                           orientation ... to simplify mirror movement"), as read in
//                           docs/sensors.md. Public samples disagree on these frames;
//                           calibrate when it matters.
// Where a convention is uncertain, calibrate_rest_frames() replaces it by
// measurement: the user holds the rest pose (or any pose, when positions are given
// to the PositionsToRotations solver) and the rest frames are set so that this frame
// converts to that pose.
//
// Missing data: a joint whose orientation is not reported (a zero quaternion, a
// non-finite one, or orientation_state missing) keeps local identity (the rest
// pose relative to the parent) and is labelled missing -- except leaves without an
// end site, whose rotation moves nothing: they keep their position state. A reported
// joint keeps the state of its orientation (inferred/tracked) even when its parent
// fell back: its local rotation is relative to the parent's *output* global rotation,
// so forward kinematics still reproduces its measured global orientation.
// Frame::confidence gets the orientation confidence (kNoConfidence when absent).
// Positions are converted too (Frame::position_m, has_positions), and the root
// translation is the converted root position minus the layout's root offset.
//
// Hot path: convert() and to_sensor() allocate nothing, throw nothing, do no I/O.
// Construction and calibration allocate and may throw posegraft::Error.
//
// Thread safety: a constructed OrientationInput is read-only for convert() and
// to_sensor(), which may run concurrently; calibrate_rest_frames() must not run
// concurrently with anything else on the same object.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/runtime/adapters/positions_to_rotations.hpp"
#include "posegraft/runtime/adapters/sensor_space.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace posegraft::adapters {

/// One joint as the SDK reports it, in the SDK's coordinates and units.
struct SensorJoint {
  glm::vec3 position{0.f};                                  ///< camera coordinates, sensor units
  glm::quat orientation = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);  ///< absolute joint frame; zero = not reported
  JointState position_state = JointState::missing;
  JointState orientation_state = JointState::missing;
  float position_confidence = kNoConfidence;
  float orientation_confidence = kNoConfidence;
};

/// A sensor's orientation conventions for one layout (see the header comment).
struct OrientationConvention {
  std::string sensor;  ///< for messages
  CameraToBody camera;
  /// Per layout joint: the sensor's joint frame in the rest pose, body coordinates.
  std::vector<glm::quat> rest_frame;
  /// Per layout joint: the sensor reports an orientation there.
  std::vector<bool> has_orientation;
};

/// NiTE2 on `layout` (layouts::nite2() or a fitted copy of it).
OrientationConvention nite2_orientations(const Skeleton& layout);
/// Kinect v2 on `layout` (layouts::kinect_v2() or a fitted copy).
OrientationConvention kinect_v2_orientations(const Skeleton& layout);
/// Azure Kinect k4abt on `layout` (layouts::azure_kinect() or a fitted copy).
OrientationConvention azure_kinect_orientations(const Skeleton& layout);

class OrientationInput {
 public:
  OrientationInput() = default;
  /// Throws posegraft::Error when the convention does not match the layout (sizes,
  /// non-unit rest frames) or the layout has no sensor source indices.
  OrientationInput(const Skeleton& layout, OrientationConvention convention);

  const Skeleton& layout() const noexcept { return layout_; }
  const OrientationConvention& convention() const noexcept { return convention_; }
  const SensorJointMap& joint_map() const noexcept { return map_; }

  /// Sensor-indexed joints (joints[s] is the SDK's joint s; count >= joint_map().source_count())
  /// -> out (joint_count = layout().joint_count()).
  void convert(const SensorJoint* joints, int count, double time_s, Frame& out) const noexcept;

  /// The inverse, for synthesis and tests: the sensor data this converter would turn
  /// into `pose` (positions by FK of the layout; states tracked, confidences 1; joints
  /// without an orientation get the zero quaternion).
  void to_sensor(const Pose& pose, SensorJoint* joints, int count) const noexcept;

  /// Sets the rest frames from one frame of sensor data in which the user holds the
  /// rest pose (T-pose facing the sensor). With `solver` (a PositionsToRotations on
  /// this layout) the pose may be any pose: the rest frames are then chosen so that
  /// the orientations convert to the pose the solver finds from the positions.
  /// Joints whose orientation is not reported keep their frames. Returns the number
  /// of joints calibrated. Throws posegraft::Error for count < source_count().
  int calibrate_rest_frames(const SensorJoint* joints, int count, const PositionsToRotations* solver = nullptr);

 private:
  static bool reported(const SensorJoint& j) noexcept;

  Skeleton layout_;
  OrientationConvention convention_;
  SensorJointMap map_;
  std::vector<bool> moves_positions_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace orientation_detail {

/// Rotation whose columns are the given axes (a right-handed orthonormal frame).
inline glm::quat frame_of(const glm::vec3& x, const glm::vec3& y, const glm::vec3& z) noexcept {
  return math::normalize_or_identity(glm::quat_cast(glm::mat3(x, y, z)));
}

/// Unit rest direction of the bone from j to `child` (body frame).
inline glm::vec3 bone_dir(const Skeleton& s, int child) {
  const float len = glm::length(s.offset(child));
  return len > 1e-9f ? s.offset(child) / len : glm::vec3(0.f, 1.f, 0.f);
}

inline bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }
inline bool ends_with(const std::string& s, const char* suffix) {
  const std::string t(suffix);
  return s.size() >= t.size() && s.compare(s.size() - t.size(), t.size(), t) == 0;
}

inline void check_layout_size(const Skeleton& layout, const char* sensor) {
  if (layout.joint_count() <= 0) throw Error(layout.name(), 0, std::string(sensor) + " orientations: empty layout");
}

}  // namespace orientation_detail

inline OrientationConvention nite2_orientations(const Skeleton& layout) {
  orientation_detail::check_layout_size(layout, "NiTE2");
  OrientationConvention c;
  c.sensor = "NiTE2";
  c.camera = CameraToBody::nite2();
  const auto n = static_cast<std::size_t>(layout.joint_count());
  // NiTE2: the identity orientation is the T-pose facing the sensor, for every joint;
  // in body coordinates that frame is the camera rotation itself.
  c.rest_frame.assign(n, c.camera.rotation);
  c.has_orientation.assign(n, true);
  return c;
}

inline OrientationConvention kinect_v2_orientations(const Skeleton& layout) {
  orientation_detail::check_layout_size(layout, "Kinect v2");
  OrientationConvention c;
  c.sensor = "Kinect v2";
  c.camera = CameraToBody::kinect_v2();
  const int n = layout.joint_count();
  c.rest_frame.assign(static_cast<std::size_t>(n), math::identity());
  c.has_orientation.assign(static_cast<std::size_t>(n), false);
  // The bone of a joint frame: the first child along the chain (midline child first),
  // the same choice PositionsToRotations makes for its aim.
  const PositionsToRotations chains(layout);
  for (int j = 0; j < n; ++j) {
    const int child = chains.rule(j).aim;
    if (child < 0) continue;  // end joints: the SDK reports a zero quaternion
    const glm::vec3 y = orientation_detail::bone_dir(layout, child);
    // Normal (+Z): the body's forward direction, perpendicular to the bone; for a bone
    // that itself points forward or backward (feet), the body's up direction.
    glm::vec3 zref(0.f, 0.f, 1.f);
    if (std::fabs(glm::dot(y, zref)) > 0.7f) zref = glm::vec3(0.f, 1.f, 0.f);
    const glm::vec3 z = glm::normalize(zref - glm::dot(zref, y) * y);
    const glm::vec3 x = glm::cross(y, z);  // binormal: right-handed (x = y cross z)
    c.rest_frame[static_cast<std::size_t>(j)] = orientation_detail::frame_of(x, y, z);
    c.has_orientation[static_cast<std::size_t>(j)] = true;
  }
  return c;
}

inline OrientationConvention azure_kinect_orientations(const Skeleton& layout) {
  using orientation_detail::ends_with;
  using orientation_detail::frame_of;
  using orientation_detail::starts_with;
  orientation_detail::check_layout_size(layout, "Azure Kinect");
  OrientationConvention c;
  c.sensor = "Azure Kinect";
  c.camera = CameraToBody::azure_kinect();
  const int n = layout.joint_count();
  c.rest_frame.assign(static_cast<std::size_t>(n), math::identity());
  c.has_orientation.assign(static_cast<std::size_t>(n), true);
  // Body axes: L = +X (the person's left), U = +Y (up), F = +Z (forward).
  const glm::vec3 L(1, 0, 0), U(0, 1, 0), F(0, 0, 1);
  // Frame columns (x, y, z) in body coordinates, T-pose facing the camera
  // (docs/sensors.md, "Azure Kinect": derived from the k4abt joint-frame figure).
  const glm::quat spine = frame_of(U, -F, -L);        // pelvis, spine, neck, head, face; left leg
  const glm::quat right_leg = frame_of(-U, F, -L);
  const glm::quat left_foot = frame_of(-F, -U, -L);
  const glm::quat right_foot = frame_of(F, U, -L);
  const glm::quat left_arm = frame_of(-L, -F, -U);    // clavicle, shoulder, elbow, thumb
  const glm::quat right_arm = frame_of(-L, F, U);
  const glm::quat left_hand = frame_of(-L, U, -F);    // wrist, hand, hand tip
  const glm::quat right_hand = frame_of(-L, -U, F);
  for (int j = 0; j < n; ++j) {
    const std::string& name = layout.joint_name(j);
    const bool left = ends_with(name, "_LEFT"), right = ends_with(name, "_RIGHT");
    glm::quat q = spine;
    if (starts_with(name, "HIP") || starts_with(name, "KNEE") || starts_with(name, "ANKLE")) q = right ? right_leg : spine;
    else if (starts_with(name, "FOOT")) q = right ? right_foot : left_foot;
    else if (starts_with(name, "CLAVICLE") || starts_with(name, "SHOULDER") || starts_with(name, "ELBOW") ||
             starts_with(name, "THUMB"))
      q = right ? right_arm : left_arm;
    else if (starts_with(name, "WRIST") || starts_with(name, "HAND")) q = right ? right_hand : left_hand;
    else if (left || right) q = spine;  // eyes, ears
    c.rest_frame[static_cast<std::size_t>(j)] = q;
  }
  return c;
}

inline OrientationInput::OrientationInput(const Skeleton& layout, OrientationConvention convention)
    : layout_(layout), convention_(std::move(convention)), map_(layout) {
  const auto n = static_cast<std::size_t>(layout_.joint_count());
  if (convention_.rest_frame.size() != n || convention_.has_orientation.size() != n)
    throw Error(layout_.name(), 0,
                convention_.sensor + " orientation convention has " + std::to_string(convention_.rest_frame.size()) +
                    " rest frames for a layout of " + std::to_string(n) + " joints");
  for (std::size_t j = 0; j < n; ++j)
    if (!math::is_unit(convention_.rest_frame[j], 1e-3f))
      throw Error(layout_.name(), 0, convention_.sensor + " rest frame of '" + layout_.joint_name(static_cast<int>(j)) + "' is not a unit quaternion");
  if (!(convention_.camera.scale_to_m > 0.f) || !math::is_unit(convention_.camera.rotation, 1e-3f))
    throw Error(layout_.name(), 0, convention_.sensor + " camera transform: scale must be positive and the rotation unit");
  moves_positions_.assign(n, false);
  for (std::size_t j = 0; j < n; ++j)
    moves_positions_[j] = !layout_.children(static_cast<int>(j)).empty() || layout_.joint(static_cast<int>(j)).has_end_site;
}

inline bool OrientationInput::reported(const SensorJoint& j) noexcept {
  if (j.orientation_state == JointState::missing || !math::is_finite(j.orientation)) return false;
  return math::dot(j.orientation, j.orientation) > 0.25f;  // a zero quaternion means "none"
}

inline void OrientationInput::convert(const SensorJoint* joints, int count, double time_s, Frame& out) const noexcept {
  const int n = layout_.joint_count();
  POSEGRAFT_ASSERT(count >= map_.source_count(), "fewer sensor joints than the layout's enumeration");
  out.time_s = time_s;
  out.pose.joint_count = n;
  out.has_positions = true;
  std::array<glm::quat, kMaxJoints> global;
  const glm::quat c = convention_.camera.rotation;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = layout_.parent(j);
    const glm::quat gp = p < 0 ? math::identity() : global[static_cast<std::size_t>(p)];
    const int s = map_.source_of(j);
    const SensorJoint* sj = (s >= 0 && s < count) ? &joints[s] : nullptr;
    glm::quat g = gp;
    JointState st = JointState::missing;
    float conf = 0.f;
    if (sj && convention_.has_orientation[ju] && reported(*sj)) {
      g = math::normalize_or_identity(math::normalize_or_identity(c * sj->orientation) * glm::conjugate(convention_.rest_frame[ju]));
      st = sj->orientation_state;
      conf = sj->orientation_confidence;
    } else if (!moves_positions_[ju]) {
      st = sj ? sj->position_state : JointState::missing;
      conf = sj ? sj->position_confidence : 0.f;
    }
    global[ju] = g;
    out.pose.local_rotations[ju] = math::normalize_or_identity(glm::conjugate(gp) * g);
    out.state[ju] = st;
    out.confidence[ju] = conf;
    out.position_m[ju] = sj ? convention_.camera.point_to_body(sj->position) : glm::vec3(0.f);
  }
  const int rs = map_.source_of(0);
  const bool root_seen = rs >= 0 && rs < count && joints[rs].position_state != JointState::missing && math::is_finite(joints[rs].position);
  out.pose.root_translation_m = root_seen ? out.position_m[0] - layout_.offset(0) : glm::vec3(0.f);
}

inline void OrientationInput::to_sensor(const Pose& pose, SensorJoint* joints, int count) const noexcept {
  GlobalPose g;
  forward_kinematics(layout_, pose, g);
  const glm::quat ci = glm::conjugate(convention_.camera.rotation);
  for (int j = 0; j < layout_.joint_count(); ++j) {
    const int s = map_.source_of(j);
    if (s < 0 || s >= count) continue;
    const auto ju = static_cast<std::size_t>(j);
    SensorJoint& sj = joints[s];
    sj.position = convention_.camera.point_to_camera(g.positions_m[ju]);
    sj.position_state = JointState::tracked;
    sj.position_confidence = 1.f;
    if (convention_.has_orientation[ju]) {
      sj.orientation = math::normalize_or_identity(ci * g.rotations[ju] * convention_.rest_frame[ju]);
      sj.orientation_state = JointState::tracked;
      sj.orientation_confidence = 1.f;
    } else {
      sj.orientation = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);
      sj.orientation_state = JointState::missing;
      sj.orientation_confidence = 0.f;
    }
  }
}

inline int OrientationInput::calibrate_rest_frames(const SensorJoint* joints, int count, const PositionsToRotations* solver) {
  if (count < map_.source_count())
    throw Error(layout_.name(), 0,
                convention_.sensor + " calibration: " + std::to_string(count) + " sensor joints, the layout needs " +
                    std::to_string(map_.source_count()));
  const int n = layout_.joint_count();
  std::vector<glm::quat> pose_global(static_cast<std::size_t>(n), math::identity());
  if (solver) {
    if (solver->skeleton().joint_count() != n)
      throw Error(layout_.name(), 0, convention_.sensor + " calibration: the solver's skeleton is not this layout");
    Frame in(n), out(n);
    in.has_positions = true;
    for (int j = 0; j < n; ++j) {
      const int s = map_.source_of(j);
      if (s < 0) {
        in.state[static_cast<std::size_t>(j)] = JointState::missing;
        continue;
      }
      in.position_m[static_cast<std::size_t>(j)] = convention_.camera.point_to_body(joints[s].position);
      in.state[static_cast<std::size_t>(j)] = joints[s].position_state;
    }
    SolveDetail diag;
    solver->solve(in, out, &diag);
    for (int j = 0; j < n; ++j) pose_global[static_cast<std::size_t>(j)] = diag.global[static_cast<std::size_t>(j)];
  }
  int done = 0;
  for (int j = 0; j < n; ++j) {
    const int s = map_.source_of(j);
    if (s < 0 || !convention_.has_orientation[static_cast<std::size_t>(j)] || !reported(joints[s])) continue;
    // G = (C q) B^-1 must equal the pose's global rotation: B = G^-1 (C q).
    convention_.rest_frame[static_cast<std::size_t>(j)] = math::normalize_or_identity(
        glm::conjugate(pose_global[static_cast<std::size_t>(j)]) * convention_.camera.rotation * joints[s].orientation);
    ++done;
  }
  return done;
}

}  // namespace posegraft::adapters
