// posegraft/offline.hpp -- moved to posegraft/setup/offline.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/offline.hpp"
