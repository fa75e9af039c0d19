// posegraft/motion.hpp -- moved to posegraft/core/motion.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/core/motion.hpp"
