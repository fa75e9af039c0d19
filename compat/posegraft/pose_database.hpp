// posegraft/pose_database.hpp -- moved to posegraft/setup/pose_database.hpp in 0.2; this path forwards until 1.0.
#pragma once
#include "posegraft/setup/pose_database.hpp"
