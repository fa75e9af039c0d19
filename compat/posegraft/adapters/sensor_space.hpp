// posegraft/adapters/sensor_space.hpp -- moved to posegraft/runtime/adapters/sensor_space.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/adapters/sensor_space.hpp"
