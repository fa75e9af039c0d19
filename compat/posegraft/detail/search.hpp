// posegraft/detail/search.hpp -- moved to posegraft/runtime/search.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/search.hpp"
