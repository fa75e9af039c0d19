// posegraft/detail/search_flann.hpp -- moved to posegraft/runtime/search_flann.hpp (users name its search policies);
// this forwarding header keeps the old include path working.
#pragma once

#include "posegraft/runtime/search_flann.hpp"
