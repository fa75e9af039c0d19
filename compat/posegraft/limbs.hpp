// posegraft/limbs.hpp -- moved to posegraft/runtime/limbs.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/limbs.hpp"
