// posegraft/tools/metrics.hpp -- the repair error against ground truth.
//
// mean_joint_position_error_m: forward kinematics of both poses with the root
// translation set to zero (the translation is the sensor's, not the repair's), then the
// mean over the joints that carry data (is_dataless_joint_name false: the CMU fingers
// and eyes are left out) of the distance between their positions, in metres. The error
// that tests/test_pipeline.cpp, posegraft-demo and posegraft-bench-pipeline report.
// Allocation-free; thread-safe (no state).
#pragma once

#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"

#include <glm/glm.hpp>

#include <cstddef>

namespace posegraft::eval {

/// Mean joint position distance (m) between `a` and `b` over the data joints, root
/// translation ignored; 0 when the skeleton has no data joint.
inline double mean_joint_position_error_m(const Skeleton& skeleton, const Pose& a, const Pose& b) noexcept {
  Pose a0 = a, b0 = b;
  a0.root_translation_m = b0.root_translation_m = glm::vec3(0.f);
  GlobalPose ga, gb;
  forward_kinematics(skeleton, a0, ga);
  forward_kinematics(skeleton, b0, gb);
  double sum = 0.0;
  int n = 0;
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    if (is_dataless_joint_name(skeleton.joint_name(j))) continue;
    sum += glm::length(ga.positions_m[static_cast<std::size_t>(j)] - gb.positions_m[static_cast<std::size_t>(j)]);
    ++n;
  }
  return n ? sum / n : 0.0;
}

}  // namespace posegraft::eval
