// An engine translation unit built with -fno-exceptions (config.hpp, "Exceptions"):
// it names posegraft's types through fwd.hpp and uses math.hpp, and reaches the
// pipeline through functions of setup.cpp, which is compiled with exceptions.
#include <posegraft/config.hpp>
#include <posegraft/core/math.hpp>
#include <posegraft/fwd.hpp>

#if defined(__cpp_exceptions) || defined(__EXCEPTIONS)
#error "engine.cpp must be compiled with -fno-exceptions (tests/CMakeLists.txt)"
#endif

#include <cstdio>

#include "avatar.hpp"

int main() {
  avatar::Repair* repair = avatar::make_repair(POSEGRAFT_SAMPLE_DATA_DIR "/cmu/07_01.bvh");
  if (!repair) return 1;
  const int frames = avatar::run_frames(*repair, 60);
  avatar::destroy(repair);
  // math.hpp in this translation unit: the rotation between two frames' roots.
  const float angle = posegraft::math::geodesic_angle(posegraft::math::identity(), posegraft::math::identity());
  std::printf("no_exceptions: %d frames repaired, %d joints at most, angle %.1f\n", frames, posegraft::kMaxJoints, angle);
  return frames == 60 && angle == 0.f ? 0 : 1;
}
