// posegraft/core/pose.hpp -- the per-frame vocabulary: Pose, Frame, GlobalPose, FK, mirroring.
//
// Memory model: every per-frame type is a fixed-capacity value type (capacity
// kMaxJoints, see config.hpp) that lives on the stack or inside a caller-owned
// object. Copying one never allocates, so the per-frame path never touches the heap.
// Entries at indices >= joint_count are unused and ignored.
//
// Thread safety: plain values; distinct objects may be used from distinct threads,
// one object must not be written while it is read. All functions here are pure.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/skeleton.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <array>
#include <cstdint>
#include <limits>

namespace posegraft {

/// Local joint rotations plus the root translation: what drives an avatar.
struct Pose {
  int joint_count = 0;
  /// Translation of the root joint in the world, metres.
  glm::vec3 root_translation_m{0.f};
  /// Local rotation of each joint relative to its parent; identity = the layout's rest T-pose.
  std::array<glm::quat, kMaxJoints> local_rotations;

  Pose() noexcept { local_rotations.fill(math::identity()); }
  explicit Pose(int joints) noexcept : Pose() { joint_count = joints; }
};

/// What the sensor said about a joint.
enum class JointState : std::uint8_t {
  tracked = 0,   ///< measured
  inferred = 1,  ///< reported, but guessed by the tracker (Kinect "Inferred", low NiTE confidence)
  missing = 2,   ///< not reported at all; the value in the pose is meaningless
};

/// Marker for "the sensor gave no confidence value for this joint".
inline constexpr float kNoConfidence = -1.f;

/// One sensor frame in a layout: time, pose and per-joint sensor states.
struct Frame {
  /// Capture time in seconds. Only differences matter; they need not be uniform.
  double time_s = 0.0;
  Pose pose;
  std::array<JointState, kMaxJoints> state;
  /// Optional sensor confidence in [0,1] per joint; kNoConfidence when not given.
  std::array<float, kMaxJoints> confidence;
  /// Optional measured global joint positions (metres); valid only when has_positions.
  bool has_positions = false;
  std::array<glm::vec3, kMaxJoints> position_m;

  Frame() noexcept {
    state.fill(JointState::tracked);
    confidence.fill(kNoConfidence);
    position_m.fill(glm::vec3(0.f));
  }
  explicit Frame(int joints) noexcept : Frame() { pose.joint_count = joints; }
  int joint_count() const noexcept { return pose.joint_count; }
};

/// Global (world) rotations and positions of every joint, from forward kinematics.
struct GlobalPose {
  int joint_count = 0;
  std::array<glm::quat, kMaxJoints> rotations;
  std::array<glm::vec3, kMaxJoints> positions_m;
  /// Position of each joint's end site (bone tip), when the skeleton has one; else the joint position.
  std::array<glm::vec3, kMaxJoints> end_positions_m;
};

/// Forward kinematics: global rotation and position of every joint. Allocation-free.
/// Requires pose.joint_count == skeleton.joint_count().
inline void forward_kinematics(const Skeleton& skeleton, const Pose& pose, GlobalPose& out) noexcept {
  const int n = skeleton.joint_count();
  POSEGRAFT_ASSERT(pose.joint_count == n, "pose and skeleton joint counts differ");
  out.joint_count = n;
  for (int j = 0; j < n; ++j) {
    const int p = skeleton.parent(j);
    const glm::quat& local = pose.local_rotations[static_cast<std::size_t>(j)];
    if (p < 0) {
      out.rotations[0] = local;
      out.positions_m[0] = pose.root_translation_m + skeleton.offset(0);
    } else {
      const auto ps = static_cast<std::size_t>(p);
      out.rotations[static_cast<std::size_t>(j)] = out.rotations[ps] * local;
      out.positions_m[static_cast<std::size_t>(j)] = out.positions_m[ps] + out.rotations[ps] * skeleton.offset(j);
    }
    const JointDesc& d = skeleton.joint(j);
    out.end_positions_m[static_cast<std::size_t>(j)] =
        d.has_end_site ? out.positions_m[static_cast<std::size_t>(j)] + out.rotations[static_cast<std::size_t>(j)] * d.end_site_m
                       : out.positions_m[static_cast<std::size_t>(j)];
  }
}

/// Mirror image of `pose` across the sagittal plane (x -> -x), swapping every
/// joint with its left/right twin. Exact for skeletons whose rest offsets are
/// mirror-symmetric; mirroring twice gives the input back.
inline Pose mirror_pose(const Skeleton& skeleton, const Pose& pose) noexcept {
  Pose out(pose.joint_count);
  out.root_translation_m = math::mirror_x(pose.root_translation_m);
  for (int j = 0; j < pose.joint_count; ++j) {
    out.local_rotations[static_cast<std::size_t>(skeleton.mirror(j))] =
        math::mirror_x(pose.local_rotations[static_cast<std::size_t>(j)]);
  }
  return out;
}

}  // namespace posegraft
