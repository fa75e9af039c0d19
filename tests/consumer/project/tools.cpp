// A consumer tool: posegraft::tools (posegraft/tools.hpp) and the optional
// FLANN-backed search (posegraft::flann), which must link without extra flags.
#include <posegraft/runtime/search_flann.hpp>
#include <posegraft/tools.hpp>

#include <cstdio>

int main() {
  const posegraft::Skeleton skeleton = posegraft::layouts::kinect_v2();
  posegraft::Pose pose(skeleton.joint_count());
  const double error_m = posegraft::eval::mean_joint_position_error_m(skeleton, pose, pose);
  const std::string labels = posegraft::io::format_labels_csv(skeleton, {}, {});
  std::printf("consumer_tools: error %.3f m, %zu bytes of labels\n", error_m, labels.size());
  return error_m == 0.0 ? 0 : 1;
}
