// posegraft/posegraft.hpp -- umbrella header: every runtime and setup header, in the
// order of the method (paper Fig. 1); what an engine includes. Not included: the tools'
// headers (posegraft/tools.hpp, target posegraft::tools), the optional NiTE2 adapter
// (runtime/adapters/openni2.hpp, where NiTE2 is available) and the optional FLANN-backed
// search (runtime/search_flann.hpp, target posegraft::flann).
#pragma once

// Vocabulary
#include "posegraft/config.hpp"
#include "posegraft/error.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/core/layouts.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/motion.hpp"

// Setup-time input/output
#include "posegraft/setup/io/text_file.hpp"
#include "posegraft/setup/io/bvh.hpp"
#include "posegraft/setup/io/stream_csv.hpp"
#include "posegraft/setup/io/kinect2_csv.hpp"

// Sensors -> frames
#include "posegraft/runtime/adapters/sensor_space.hpp"
#include "posegraft/runtime/adapters/positions_to_rotations.hpp"
#include "posegraft/runtime/adapters/orientation_input.hpp"

// Stage 1: confidence of every joint
#include "posegraft/runtime/limit_table.hpp"
#include "posegraft/runtime/body_model.hpp"
#include "posegraft/runtime/joint_confidence.hpp"
#include "posegraft/runtime/limb_conventions.hpp"
#include "posegraft/runtime/limbs.hpp"

// Stage 2: replacement (Eq. 1, Eq. 2)
#include "posegraft/setup/retarget.hpp"
#include "posegraft/setup/rig_map.hpp"
#include "posegraft/setup/pose_database.hpp"
#include "posegraft/runtime/search.hpp"
#include "posegraft/runtime/replacement_solver.hpp"
#include "posegraft/runtime/stream_history.hpp"

// Stage 3: integration, and the whole pipeline
#include "posegraft/runtime/integrator.hpp"
#include "posegraft/runtime/pipeline.hpp"
#include "posegraft/runtime/settings.hpp"
#include "posegraft/setup/offline.hpp"  // recordings: both sides of every fault
