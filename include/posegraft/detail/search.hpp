// posegraft/detail/search.hpp -- moved to posegraft/runtime/search.hpp (users name BoxTreeSearch, SearchStats and kMaxTopK);
// this forwarding header keeps the old include path working.
#pragma once

#include "posegraft/runtime/search.hpp"
