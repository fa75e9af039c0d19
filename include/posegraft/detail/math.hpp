// posegraft/detail/math.hpp -- moved to posegraft/math.hpp (users name posegraft::math);
// this forwarding header keeps the old include path working.
#pragma once

#include "posegraft/math.hpp"
