// posegraft/detail/search_flann.hpp -- moved to posegraft/runtime/search_flann.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/search_flann.hpp"
