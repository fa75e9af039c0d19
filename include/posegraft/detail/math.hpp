// posegraft/detail/math.hpp -- moved to posegraft/core/math.hpp (users name posegraft::math);
// this forwarding header keeps the old include path working.
#pragma once

#include "posegraft/core/math.hpp"
