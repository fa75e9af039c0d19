// Two translation units include the umbrella headers (tools.hpp includes posegraft.hpp);
// linking them checks that every non-template function defined in a header is `inline`.
#include <posegraft/tools.hpp>

int odr_b_joint_count();

int main() {
  const posegraft::Skeleton s = posegraft::layouts::kinect_v2();
  return (s.joint_count() == 25 && odr_b_joint_count() == 15) ? 0 : 1;
}
