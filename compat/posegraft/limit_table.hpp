// posegraft/limit_table.hpp -- moved to posegraft/runtime/limit_table.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/limit_table.hpp"
