// posegraft/skeleton.hpp -- moved to posegraft/core/skeleton.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/core/skeleton.hpp"
