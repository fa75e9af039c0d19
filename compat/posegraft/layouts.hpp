// posegraft/layouts.hpp -- moved to posegraft/core/layouts.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/core/layouts.hpp"
