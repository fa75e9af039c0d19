// posegraft/io/stream_csv.hpp -- moved to posegraft/setup/io/stream_csv.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/io/stream_csv.hpp"
