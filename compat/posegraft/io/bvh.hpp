// posegraft/io/bvh.hpp -- moved to posegraft/setup/io/bvh.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/io/bvh.hpp"
