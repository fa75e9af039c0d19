// posegraft/integrator.hpp -- moved to posegraft/runtime/integrator.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/integrator.hpp"
