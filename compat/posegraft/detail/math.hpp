// posegraft/detail/math.hpp -- moved to posegraft/core/math.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/core/math.hpp"
