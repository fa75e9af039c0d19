// posegraft/rig_map.hpp -- moved to posegraft/setup/rig_map.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/rig_map.hpp"
