// posegraft/io/states_csv.hpp -- moved to posegraft/tools/states_csv.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/tools/states_csv.hpp"
