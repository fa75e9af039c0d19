// posegraft/adapters/orientation_input.hpp -- moved to posegraft/runtime/adapters/orientation_input.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/adapters/orientation_input.hpp"
