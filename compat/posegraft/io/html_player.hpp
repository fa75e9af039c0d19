// posegraft/io/html_player.hpp -- moved to posegraft/tools/html_player.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/tools/html_player.hpp"
