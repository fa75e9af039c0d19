// posegraft/tools.hpp -- what posegraft's tools are made of and an engine never needs:
// the HTML player, sensor-like fault injection with ground truth, the error metric of
// the tests and the evaluation, and posegraft-repair's STATES / LABELS tables. Kept out
// of posegraft.hpp so that an engine does not compile them; link posegraft::tools.
#pragma once

#include "posegraft/posegraft.hpp"

#include "posegraft/tools/fault_injector.hpp"
#include "posegraft/tools/html_player.hpp"
#include "posegraft/tools/metrics.hpp"
#include "posegraft/tools/states_csv.hpp"
