// posegraft/io/text_file.hpp -- moved to posegraft/setup/io/text_file.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/io/text_file.hpp"
