// posegraft/config.hpp -- version, assertion hook and user configuration macros.
//
// Every macro below may be defined by the user before the first posegraft include
// (or on the compiler command line). They must be defined identically in every
// translation unit of a program.
//
//   POSEGRAFT_MAX_JOINTS   capacity of the fixed-size per-frame types (Pose, Frame,
//                          GlobalPose, labels). Default 64: the largest built-in
//                          layout is Azure Kinect (32 joints); the CMU BVH skeleton
//                          has 43 joints with channels. Raising it costs memory per
//                          frame object (about 40 bytes per joint per Frame), never
//                          an allocation.
//   POSEGRAFT_ASSERT(cond, msg)
//                          invoked on a broken precondition of a hot-path call (a
//                          programming error, not bad data). Default: `assert`.
//                          Bad *data* is never reported through this hook: it is
//                          labelled (per-frame path) or thrown as posegraft::Error
//                          (setup path).
//
// Exceptions: posegraft's setup calls (readers, builders, constructors that check their
// input) throw posegraft::Error, and the stage headers hold setup and per-frame code
// together, so a translation unit that includes them needs exceptions enabled
// (error.hpp stops a -fno-exceptions build with a clear message). The per-frame calls
// are noexcept and never throw. An engine built with -fno-exceptions includes fwd.hpp
// (and config.hpp, math.hpp) in its own headers and keeps the few translation units that
// set up and call posegraft compiled with exceptions (tests/no_exceptions shows it).
#pragma once

#include <cassert>
#include <cstddef>

#define POSEGRAFT_VERSION_MAJOR 0
#define POSEGRAFT_VERSION_MINOR 1
#define POSEGRAFT_VERSION_PATCH 0
#define POSEGRAFT_VERSION_STRING "0.1.0"

#ifndef POSEGRAFT_MAX_JOINTS
#define POSEGRAFT_MAX_JOINTS 64
#endif

#ifndef POSEGRAFT_ASSERT
#define POSEGRAFT_ASSERT(cond, msg) assert((cond) && (msg))
#endif

namespace posegraft {

/// Capacity of every fixed-size per-frame array. See POSEGRAFT_MAX_JOINTS.
inline constexpr int kMaxJoints = POSEGRAFT_MAX_JOINTS;
static_assert(kMaxJoints >= 1 && kMaxJoints <= 1024, "POSEGRAFT_MAX_JOINTS out of range");

}  // namespace posegraft
