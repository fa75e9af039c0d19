// posegraft/stream_history.hpp -- moved to posegraft/runtime/stream_history.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/runtime/stream_history.hpp"
