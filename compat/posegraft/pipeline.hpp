// posegraft/pipeline.hpp -- moved to posegraft/runtime/pipeline.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/pipeline.hpp"
