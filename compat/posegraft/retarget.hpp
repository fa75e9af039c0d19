// posegraft/retarget.hpp -- moved to posegraft/setup/retarget.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/retarget.hpp"
