// posegraft/replacement_solver.hpp -- moved to posegraft/runtime/replacement_solver.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/replacement_solver.hpp"
