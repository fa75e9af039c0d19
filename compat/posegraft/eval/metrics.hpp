// posegraft/eval/metrics.hpp -- moved to posegraft/tools/metrics.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/tools/metrics.hpp"
