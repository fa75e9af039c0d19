// posegraft/runtime/adapters/openni2.hpp -- optional: a NiTE2 user skeleton (OpenNI2 + NiTE2, the
// tracker of Kinect v1 / Xtion / Orbbec sensors) -> a posegraft Frame in the NiTE2 layout.
//
// This header is not part of posegraft/posegraft.hpp. Its mapping logic is a
// template over the skeleton type, so it compiles and is tested without NiTE2: any
// type with NiTE's member functions works --
//     skeleton.getState()                       (compared with SKELETON_TRACKED = 2)
//     skeleton.getJoint(JointType)              (JointType deduced from getJoint's parameter)
//     joint.getType(), joint.getPosition()      (.x .y .z, millimetres, NiTE world)
//     joint.getPositionConfidence()             (0..1)
//     joint.getOrientation()                    (.w .x .y .z, absolute, identity = T-pose facing the sensor)
//     joint.getOrientationConfidence()          (0..1)
// Where <NiTE.h> is on the include path (__has_include), the NiTE-specific
// overload for nite::UserData is compiled too and POSEGRAFT_HAS_NITE2 is defined to 1.
// NiTE2 is not packaged by Debian; see examples/openni2_avatar for how to point CMake
// at an installation.
//
// Conventions (docs/sensors.md#nite2): NiTE's world is OpenNI's real-world space in
// millimetres (+Y up, +Z away from the sensor; with the depth stream mirrored, as
// PrimeSense devices deliver it by default, +X points to the user's right when they
// face the sensor -- the same axes as Kinect v2 camera space), mapped to the body frame
// by CameraToBody::nite2() (180 degrees about Y), or a levelled copy of it
// (CameraToBody::leveled_to_floor with UserTrackerFrameRef::getFloor()).
// Confidences -> states: nite2_state() (below 0.25 missing, below 0.75 inferred).
//
// Rotations come from the joint positions by default (PositionsToRotations: NiTE is
// surer of its positions, and reports orientation confidence 0 for head, hands and
// feet), or from NiTE's own orientations (OrientationInput with nite2_orientations)
// when NiteOptions::rotations = orientations.
//
// Hot path: convert() allocates nothing, throws nothing, does no I/O.
// Thread safety: a constructed NiteSkeletonAdapter is read-only for convert(), which
// may run concurrently; set_camera() and calibration are not thread-safe.
#pragma once

#include "posegraft/core/layouts.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/runtime/adapters/orientation_input.hpp"
#include "posegraft/runtime/adapters/positions_to_rotations.hpp"
#include "posegraft/runtime/adapters/sensor_space.hpp"

#include <array>
#include <type_traits>

namespace posegraft::adapters {

/// nite::SKELETON_TRACKED (NiteEnums.h: NONE 0, CALIBRATING 1, TRACKED 2, errors 3..7).
inline constexpr int kNiteSkeletonTracked = 2;
/// Joints of nite::JointType (JOINT_HEAD 0 ... JOINT_RIGHT_FOOT 14).
inline constexpr int kNiteJointCount = 15;

enum class NiteRotationSource : std::uint8_t { positions = 0, orientations = 1 };

struct NiteOptions {
  NiteRotationSource rotations = NiteRotationSource::positions;
  /// NiTE world -> body frame (millimetres -> metres, 180 degrees about Y).
  CameraToBody camera = CameraToBody::nite2();
  /// Options of the positions solver (rotations = positions).
  PositionsOptions positions{};
};

class NiteSkeletonAdapter {
 public:
  /// `layout`: layouts::nite2() or a copy of it with fitted proportions
  /// (fit_proportions). Throws posegraft::Error when the layout is not NiTE-shaped
  /// (a joint without a source index in 0..14).
  explicit NiteSkeletonAdapter(const Skeleton& layout = layouts::nite2(), const NiteOptions& options = {});

  const Skeleton& layout() const noexcept { return solver_.skeleton(); }
  const NiteOptions& options() const noexcept { return options_; }
  /// Replaces the camera transform (e.g. a copy levelled with NiTE's floor plane).
  void set_camera(const CameraToBody& camera);
  /// The orientation converter (calibrate_rest_frames() lives there).
  OrientationInput& orientation_input() noexcept { return orientations_; }

  /// Reads the 15 joints of a NiTE-shaped skeleton into sensor order, with states from
  /// the confidences. No allocation.
  template <class NiteSkeleton>
  void read_joints(const NiteSkeleton& skeleton, std::array<SensorJoint, kNiteJointCount>& joints) const noexcept;

  /// One skeleton -> `out` (joint_count 15, layout order). Returns false, with every
  /// joint missing, when the skeleton is not SKELETON_TRACKED. No allocation.
  template <class NiteSkeleton>
  bool convert(const NiteSkeleton& skeleton, double time_s, Frame& out) const noexcept;

  /// The same from joints already read (sensor order).
  void convert_joints(const std::array<SensorJoint, kNiteJointCount>& joints, double time_s, Frame& out) const noexcept;

  /// `out` = a frame of this layout with every joint missing (no positions).
  void set_untracked(double time_s, Frame& out) const noexcept;

 private:
  NiteOptions options_;
  PositionsToRotations solver_;
  OrientationInput orientations_;
  SensorJointMap map_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace nite_detail {

// The JointType of a NiTE-shaped skeleton: the parameter type of its getJoint().
template <class S, class R, class A>
A joint_type_of(R (S::*)(A) const);
template <class S>
using joint_type_t = std::decay_t<decltype(joint_type_of(&S::getJoint))>;

}  // namespace nite_detail

inline NiteSkeletonAdapter::NiteSkeletonAdapter(const Skeleton& layout, const NiteOptions& options)
    : options_(options), solver_(layout, options.positions), orientations_(), map_(layout) {
  for (int j = 0; j < layout.joint_count(); ++j) {
    const int s = layout.joint(j).source_index;
    if (s < 0 || s >= kNiteJointCount)
      throw Error(layout.name(), 0,
                  "NiteSkeletonAdapter: joint '" + layout.joint_name(j) + "' has no nite::JointType (source index " +
                      std::to_string(s) + ")");
  }
  OrientationConvention c = nite2_orientations(layout);
  c.camera = options_.camera;
  c.rest_frame.assign(c.rest_frame.size(), c.camera.rotation);  // identity in NiTE's world, in body axes
  orientations_ = OrientationInput(layout, c);
}

inline void NiteSkeletonAdapter::set_camera(const CameraToBody& camera) {
  // Rest frames of a calibrated converter stay relative to the old camera; map them.
  OrientationConvention c = orientations_.convention();
  const glm::quat change = camera.rotation * glm::conjugate(c.camera.rotation);
  for (glm::quat& q : c.rest_frame) q = math::normalize_or_identity(change * q);
  c.camera = camera;
  options_.camera = camera;
  orientations_ = OrientationInput(orientations_.layout(), c);
}

template <class NiteSkeleton>
void NiteSkeletonAdapter::read_joints(const NiteSkeleton& skeleton, std::array<SensorJoint, kNiteJointCount>& joints) const noexcept {
  using JointType = nite_detail::joint_type_t<NiteSkeleton>;
  for (SensorJoint& j : joints) j = SensorJoint{};
  for (int i = 0; i < kNiteJointCount; ++i) {
    const auto& joint = skeleton.getJoint(static_cast<JointType>(i));
    int type = static_cast<int>(joint.getType());
    if (type < 0 || type >= kNiteJointCount) type = i;
    SensorJoint& sj = joints[static_cast<std::size_t>(type)];
    const auto& p = joint.getPosition();
    const auto& q = joint.getOrientation();
    sj.position = glm::vec3(static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z));
    sj.orientation = math::quat_wxyz(static_cast<float>(q.w), static_cast<float>(q.x), static_cast<float>(q.y), static_cast<float>(q.z));
    sj.position_confidence = static_cast<float>(joint.getPositionConfidence());
    sj.orientation_confidence = static_cast<float>(joint.getOrientationConfidence());
    sj.position_state = nite2_state(sj.position_confidence);
    sj.orientation_state = nite2_state(sj.orientation_confidence);
  }
}

template <class NiteSkeleton>
bool NiteSkeletonAdapter::convert(const NiteSkeleton& skeleton, double time_s, Frame& out) const noexcept {
  if (static_cast<int>(skeleton.getState()) != kNiteSkeletonTracked) {
    set_untracked(time_s, out);
    return false;
  }
  std::array<SensorJoint, kNiteJointCount> joints;
  read_joints(skeleton, joints);
  convert_joints(joints, time_s, out);
  return true;
}

inline void NiteSkeletonAdapter::set_untracked(double time_s, Frame& out) const noexcept {
  const int n = layout().joint_count();
  out.time_s = time_s;
  out.pose = Pose(n);
  out.has_positions = false;
  for (int j = 0; j < n; ++j) {
    out.state[static_cast<std::size_t>(j)] = JointState::missing;
    out.confidence[static_cast<std::size_t>(j)] = 0.f;
  }
}

inline void NiteSkeletonAdapter::convert_joints(const std::array<SensorJoint, kNiteJointCount>& joints, double time_s, Frame& out) const noexcept {
  if (options_.rotations == NiteRotationSource::orientations) {
    orientations_.convert(joints.data(), kNiteJointCount, time_s, out);
    return;
  }
  std::array<glm::vec3, kNiteJointCount> positions;
  std::array<JointState, kNiteJointCount> states;
  std::array<float, kNiteJointCount> confidences;
  for (int s = 0; s < kNiteJointCount; ++s) {
    positions[static_cast<std::size_t>(s)] = joints[static_cast<std::size_t>(s)].position;
    states[static_cast<std::size_t>(s)] = joints[static_cast<std::size_t>(s)].position_state;
    confidences[static_cast<std::size_t>(s)] = joints[static_cast<std::size_t>(s)].position_confidence;
  }
  set_sensor_positions(map_, layout().joint_count(), options_.camera, positions.data(), states.data(), confidences.data(),
                       kNiteJointCount, time_s, out);
  solver_.solve(out, out);
}

}  // namespace posegraft::adapters

// --- the NiTE2-specific part, only where NiTE2 is installed -------------------------------
#if defined(__has_include)
#if __has_include(<NiTE.h>)
#include <NiTE.h>
#define POSEGRAFT_HAS_NITE2 1

namespace posegraft::adapters {

static_assert(static_cast<int>(nite::SKELETON_TRACKED) == kNiteSkeletonTracked, "NiTE2 SkeletonState values changed");
static_assert(static_cast<int>(nite::JOINT_RIGHT_FOOT) + 1 == kNiteJointCount, "NiTE2 JointType values changed");

/// A user of a nite::UserTrackerFrameRef -> `out`. Returns false (every joint
/// missing) when the user is not visible or its skeleton is not tracked.
inline bool convert_user(const NiteSkeletonAdapter& adapter, const nite::UserData& user, double time_s, Frame& out) noexcept {
  if (!user.isVisible()) {  // out of the field of view: its skeleton is stale
    adapter.set_untracked(time_s, out);
    return false;
  }
  return adapter.convert(user.getSkeleton(), time_s, out);
}

}  // namespace posegraft::adapters
#endif
#endif
