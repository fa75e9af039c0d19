// A consumer program, as an engine uses posegraft: the umbrella header, linked
// against posegraft::posegraft alone (GLM, no FLANN, no tools). It also names one
// header by its folder (core/) and one by its path of before 0.2, which forwards
// from compat/ until 1.0: both must be installed.
#include <posegraft/posegraft.hpp>
#include <posegraft/core/pose.hpp>
#include <posegraft/layouts.hpp>  // old path: posegraft/core/layouts.hpp

#include <cstdio>
#include <type_traits>

// The umbrella header leaves the tools out (posegraft/tools.hpp): the HTML
// player's clip type is declared here and must stay incomplete.
namespace posegraft::io {
struct PlayerClip;
}
template <class T, class = void>
struct is_complete : std::false_type {};
template <class T>
struct is_complete<T, std::void_t<decltype(sizeof(T))>> : std::true_type {};
static_assert(!is_complete<posegraft::io::PlayerClip>::value, "posegraft.hpp includes the HTML player");

int main() {
  const posegraft::Skeleton skeleton = posegraft::layouts::kinect_v2();
  posegraft::Pose pose(skeleton.joint_count());
  posegraft::GlobalPose global;
  posegraft::forward_kinematics(skeleton, pose, global);
  std::printf("consumer: %d joints, head at y=%.2f m\n", skeleton.joint_count(),
              global.positions_m[static_cast<std::size_t>(skeleton.find("Head"))].y);
  return skeleton.joint_count() == 25 ? 0 : 1;
}
