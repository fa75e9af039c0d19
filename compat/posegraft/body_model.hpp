// posegraft/body_model.hpp -- moved to posegraft/runtime/body_model.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/body_model.hpp"
