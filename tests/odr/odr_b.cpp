// The forward declarations first, then the definitions: a declaration that does not match
// its type (kind, namespace, template parameters) fails to compile here.
#include <posegraft/fwd.hpp>

#include <posegraft/tools.hpp>

int odr_b_joint_count() {
  const posegraft::Pipeline<>* none = nullptr;  // fwd.hpp's Pipeline is pipeline.hpp's
  return none == nullptr ? posegraft::layouts::nite2().joint_count() : 0;
}
