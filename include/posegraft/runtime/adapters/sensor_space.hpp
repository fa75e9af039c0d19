// posegraft/runtime/adapters/sensor_space.hpp -- what every sensor adapter shares: camera coordinates
// -> posegraft's body frame (CameraToBody), sensor joint enumerations -> layout indices
// (SensorJointMap), and each SDK's per-joint tracking state -> JointState.
//
// Every depth-sensor SDK reports joints in its own camera coordinates. posegraft's
// world (the "body frame" of docs/architecture.md) is +Y up, and a person standing
// in the rest pose faces +Z with their left side towards +X. CameraToBody is the
// rigid map between the two, plus the unit change:
//
//     p_body = rotation * (scale_to_m * p_camera) + translation_m
//
// The built-in maps put a person who faces the sensor into the body frame facing
// +Z (so a sensor-facing T-pose becomes posegraft's rest pose) and keep the sensor
// at the origin:
//
//   sensor            camera axes (SDK documentation)                 unit  rotation
//   Kinect v2         +X to the sensor's left, +Y up, +Z away        m     180 deg about Y: (x,y,z) -> (-x, y, -z)
//   NiTE2 / OpenNI2   same handedness as Kinect v2 when the depth   mm    180 deg about Y
//                     stream is mirrored (OpenNI's default for
//                     PrimeSense devices), see docs/sensors.md
//   Azure Kinect      +X right, +Y down, +Z away (depth camera)      mm    180 deg about X: (x,y,z) -> (x, -y, -z)
//
// A person facing a Kinect v2 faces -Z in camera space and has their left side at
// -X (the sensor's right); after the 180-degree turn about Y they face +Z with their
// left at +X. The sources of every axis statement are in docs/sensors.md.
//
// leveled_to_floor() removes the sensor's tilt using the floor plane the SDKs report
// (Kinect v2 BodyFrame::FloorClipPlane, NiTE2 UserTrackerFrameRef::getFloor()), so
// that +Y is the true vertical and the floor is y = 0.
//
// SensorJointMap translates the SDK's joint enumeration (nite::JointType, Kinect v2
// JointType, k4abt_joint_id_t; stored in JointDesc::source_index by layouts.hpp)
// into layout indices and back, with fixed-size tables usable on the per-frame path.
//
// Tracking states (sources in docs/sensors.md):
//   Kinect v2 TrackingState   0 NotTracked -> missing, 1 Inferred -> inferred, 2 Tracked -> tracked
//   NiTE2 confidence 0..1     < 0.25 -> missing, < 0.75 -> inferred, else tracked (NiTE reports
//                             0, 0.5 or 1 in practice); the value itself goes to Frame::confidence
//   k4abt confidence level    NONE (0) -> missing, LOW (1) -> inferred, MEDIUM (2) / HIGH (3) ->
//                             tracked; Frame::confidence = level / 3
//
// Thread safety: plain value types; all member functions are const, pure,
// allocation-free and safe to call concurrently (construction of SensorJointMap
// validates and may throw posegraft::Error; it does not allocate).
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

namespace posegraft::adapters {

struct CameraToBody {
  /// Rotation from camera axes to body axes.
  glm::quat rotation = math::identity();
  /// Metres per sensor unit (1 for metres, 0.001 for millimetres).
  float scale_to_m = 1.f;
  /// Added after rotating, metres in the body frame.
  glm::vec3 translation_m{0.f};

  /// Kinect v2 camera space (metres): 180 degrees about Y.
  static CameraToBody kinect_v2() noexcept;
  /// NiTE2 / OpenNI2 world coordinates (millimetres, mirrored depth): 180 degrees about Y.
  static CameraToBody nite2() noexcept;
  /// Azure Kinect depth-camera coordinates (millimetres): 180 degrees about X.
  static CameraToBody azure_kinect() noexcept;

  /// Sensor point -> body-frame point (metres).
  glm::vec3 point_to_body(const glm::vec3& p_camera) const noexcept;
  /// Body-frame point (metres) -> sensor point (sensor units).
  glm::vec3 point_to_camera(const glm::vec3& p_body_m) const noexcept;
  /// Sensor direction (any length) -> body-frame direction (same length, unit-free).
  glm::vec3 direction_to_body(const glm::vec3& d_camera) const noexcept { return rotation * d_camera; }
  /// An absolute orientation (a joint frame whose columns are axes in camera
  /// coordinates) -> the same frame in body coordinates: rotation * q.
  glm::quat frame_to_body(const glm::quat& q_camera) const noexcept { return rotation * q_camera; }
  glm::quat frame_to_camera(const glm::quat& q_body) const noexcept { return glm::conjugate(rotation) * q_body; }

  /// This map with the camera tilt removed: the floor normal (camera coordinates,
  /// pointing up, any length) becomes +Y and the floor point (camera units) lands on
  /// y = 0 (the x and z of translation_m are kept). The heading (rotation about the
  /// vertical) is unchanged. A zero or
  /// non-finite normal returns *this unchanged.
  CameraToBody leveled_to_floor(const glm::vec3& floor_normal_camera, const glm::vec3& floor_point_camera) const noexcept;
  /// Same from a Kinect v2 FloorClipPlane (x, y, z, w): unit normal (x, y, z) in camera
  /// space and w = height of the sensor above the floor in metres (plane
  /// x*X + y*Y + z*Z + w = 0). The point -w * normal lies on the floor.
  CameraToBody leveled_to_floor_clip_plane(const glm::vec4& plane) const noexcept;
};

/// Sensor enumeration <-> layout index, from JointDesc::source_index.
class SensorJointMap {
 public:
  /// Largest sensor enumeration this map can hold (NiTE2 15, Kinect v2 25, k4abt 32).
  static constexpr int kMaxSources = kMaxJoints;

  SensorJointMap() noexcept {
    joint_of_.fill(-1);
    source_of_.fill(-1);
  }
  /// Throws posegraft::Error when no joint has a source index, when one is used twice,
  /// or when one is not below kMaxSources.
  explicit SensorJointMap(const Skeleton& layout);

  /// 1 + the largest source index of the layout.
  int source_count() const noexcept { return source_count_; }
  /// Layout joint of sensor joint `source`, -1 when the layout has none (or out of range).
  int joint_of(int source) const noexcept {
    return source >= 0 && source < source_count_ ? joint_of_[static_cast<std::size_t>(source)] : -1;
  }
  /// Sensor index of layout joint `joint`, -1 when it has none.
  int source_of(int joint) const noexcept {
    return joint >= 0 && joint < kMaxJoints ? source_of_[static_cast<std::size_t>(joint)] : -1;
  }

 private:
  int source_count_ = 0;
  std::array<int, kMaxSources> joint_of_{};
  std::array<int, kMaxJoints> source_of_{};
};

/// Kinect v2 TrackingState (0 NotTracked, 1 Inferred, 2 Tracked) -> JointState.
/// Any other value is treated as NotTracked.
inline JointState kinect_v2_state(int tracking_state) noexcept {
  return tracking_state == 2 ? JointState::tracked : (tracking_state == 1 ? JointState::inferred : JointState::missing);
}
/// Inverse of kinect_v2_state().
inline int kinect_v2_tracking_state(JointState s) noexcept {
  return s == JointState::tracked ? 2 : (s == JointState::inferred ? 1 : 0);
}

/// NiTE2 confidence in [0, 1] -> JointState (thresholds 0.25 and 0.75; NaN -> missing).
inline JointState nite2_state(float confidence) noexcept {
  if (!(confidence >= 0.25f)) return JointState::missing;
  return confidence < 0.75f ? JointState::inferred : JointState::tracked;
}

/// k4abt_joint_confidence_level_t (0 NONE, 1 LOW, 2 MEDIUM, 3 HIGH) -> JointState.
inline JointState azure_kinect_state(int confidence_level) noexcept {
  if (confidence_level >= 2) return JointState::tracked;
  return confidence_level == 1 ? JointState::inferred : JointState::missing;
}
/// k4abt confidence level -> a value in [0, 1] for Frame::confidence (level / 3, clamped).
inline float azure_kinect_confidence(int confidence_level) noexcept {
  const int l = confidence_level < 0 ? 0 : (confidence_level > 3 ? 3 : confidence_level);
  return static_cast<float>(l) / 3.f;
}

/// Sensor-indexed joint positions (camera coordinates, sensor units) and states ->
/// `out`'s positions, states and time in layout order (has_positions = true;
/// joint_count = the layout's). Layout joints without a sensor source are missing.
/// Rotations are left untouched: PositionsToRotations::solve() fills them. With a
/// Kinect v2 recording (io::read_kinect2_csv): set_sensor_positions(map, layout.joint_count(),
/// CameraToBody::kinect_v2(), frame.position_m.data(), frame.state.data(), nullptr, 25, frame.time_s, out).
/// `confidences` may be null. No allocation.
inline void set_sensor_positions(const SensorJointMap& map, int layout_joint_count, const CameraToBody& camera,
                                 const glm::vec3* positions, const JointState* states, const float* confidences, int count,
                                 double time_s, Frame& out) noexcept {
  out.time_s = time_s;
  out.pose.joint_count = layout_joint_count;
  out.has_positions = true;
  for (int j = 0; j < layout_joint_count; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int s = map.source_of(j);
    if (s < 0 || s >= count) {
      out.state[ju] = JointState::missing;
      out.confidence[ju] = kNoConfidence;
      out.position_m[ju] = glm::vec3(0.f);
      continue;
    }
    out.position_m[ju] = camera.point_to_body(positions[s]);
    out.state[ju] = states[s];
    out.confidence[ju] = confidences ? confidences[s] : kNoConfidence;
  }
}

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline CameraToBody CameraToBody::kinect_v2() noexcept {
  CameraToBody c;
  c.rotation = math::quat_wxyz(0.f, 0.f, 1.f, 0.f);
  c.scale_to_m = 1.f;
  return c;
}

inline CameraToBody CameraToBody::nite2() noexcept {
  CameraToBody c;
  c.rotation = math::quat_wxyz(0.f, 0.f, 1.f, 0.f);
  c.scale_to_m = 0.001f;
  return c;
}

inline CameraToBody CameraToBody::azure_kinect() noexcept {
  CameraToBody c;
  c.rotation = math::quat_wxyz(0.f, 1.f, 0.f, 0.f);
  c.scale_to_m = 0.001f;
  return c;
}

inline glm::vec3 CameraToBody::point_to_body(const glm::vec3& p_camera) const noexcept {
  return rotation * (scale_to_m * p_camera) + translation_m;
}

inline glm::vec3 CameraToBody::point_to_camera(const glm::vec3& p_body_m) const noexcept {
  return (glm::conjugate(rotation) * (p_body_m - translation_m)) / scale_to_m;
}

inline CameraToBody CameraToBody::leveled_to_floor(const glm::vec3& floor_normal_camera,
                                                   const glm::vec3& floor_point_camera) const noexcept {
  const float len = glm::length(floor_normal_camera);
  if (!(len > 1e-9f) || !std::isfinite(len)) return *this;
  const glm::vec3 up_now = rotation * (floor_normal_camera / len);
  CameraToBody out = *this;
  // The shortest rotation taking the measured up onto +Y changes pitch and roll only.
  out.rotation = math::normalize_or_identity(math::rotation_between(up_now, glm::vec3(0.f, 1.f, 0.f)) * rotation);
  out.translation_m = glm::vec3(0.f);
  const glm::vec3 floor_body = out.point_to_body(floor_point_camera);
  out.translation_m = glm::vec3(translation_m.x, -floor_body.y, translation_m.z);
  return out;
}

inline CameraToBody CameraToBody::leveled_to_floor_clip_plane(const glm::vec4& plane) const noexcept {
  const glm::vec3 n(plane.x, plane.y, plane.z);
  const float len = glm::length(n);
  if (!(len > 1e-9f) || !std::isfinite(len)) return *this;
  // Plane in metres; the point on the floor below the sensor, in camera units.
  const glm::vec3 point_m = -(plane.w / len) * (n / len);
  return leveled_to_floor(n, point_m / scale_to_m);
}

inline SensorJointMap::SensorJointMap(const Skeleton& layout) : SensorJointMap() {
  for (int j = 0; j < layout.joint_count(); ++j) {
    const int s = layout.joint(j).source_index;
    if (s < 0) continue;
    if (s >= kMaxSources)
      throw Error(layout.name(), 0,
                  "joint '" + layout.joint_name(j) + "' has source index " + std::to_string(s) + "; at most " +
                      std::to_string(kMaxSources - 1) + " is supported");
    if (joint_of_[static_cast<std::size_t>(s)] >= 0)
      throw Error(layout.name(), 0,
                  "source index " + std::to_string(s) + " is used by both '" +
                      layout.joint_name(joint_of_[static_cast<std::size_t>(s)]) + "' and '" + layout.joint_name(j) + "'");
    joint_of_[static_cast<std::size_t>(s)] = j;
    source_of_[static_cast<std::size_t>(j)] = s;
    source_count_ = s + 1 > source_count_ ? s + 1 : source_count_;
  }
  if (source_count_ == 0) throw Error(layout.name(), 0, "no joint of this layout has a sensor source index");
}

}  // namespace posegraft::adapters
