// posegraft/joint_confidence.hpp -- moved to posegraft/runtime/joint_confidence.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/joint_confidence.hpp"
