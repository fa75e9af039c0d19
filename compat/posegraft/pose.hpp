// posegraft/pose.hpp -- moved to posegraft/core/pose.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/core/pose.hpp"
