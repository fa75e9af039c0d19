// posegraft/adapters/positions_to_rotations.hpp -- moved to posegraft/runtime/adapters/positions_to_rotations.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/adapters/positions_to_rotations.hpp"
