// posegraft/settings.hpp -- moved to posegraft/runtime/settings.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/settings.hpp"
