// posegraft/adapters/openni2.hpp -- moved to posegraft/runtime/adapters/openni2.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/adapters/openni2.hpp"
