// posegraft/eval/fault_injector.hpp -- moved to posegraft/tools/fault_injector.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/tools/fault_injector.hpp"
