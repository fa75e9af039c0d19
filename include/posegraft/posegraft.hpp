// posegraft/posegraft.hpp -- umbrella header: every runtime and setup header, in the
// order of the method (paper Fig. 1); what an engine includes. Not included: the tools'
// headers (posegraft/tools.hpp, target posegraft::tools), the optional NiTE2 adapter
// (adapters/openni2.hpp, where NiTE2 is available) and the optional FLANN-backed search
// (search_flann.hpp, target posegraft::flann).
#pragma once

// Vocabulary
#include "posegraft/config.hpp"
#include "posegraft/error.hpp"
#include "posegraft/math.hpp"
#include "posegraft/skeleton.hpp"
#include "posegraft/layouts.hpp"
#include "posegraft/pose.hpp"
#include "posegraft/motion.hpp"

// Setup-time input/output
#include "posegraft/io/text_file.hpp"
#include "posegraft/io/bvh.hpp"
#include "posegraft/io/stream_csv.hpp"
#include "posegraft/io/kinect2_csv.hpp"

// Sensors -> frames
#include "posegraft/adapters/sensor_space.hpp"
#include "posegraft/adapters/positions_to_rotations.hpp"
#include "posegraft/adapters/orientation_input.hpp"

// Stage 1: confidence of every joint
#include "posegraft/limit_table.hpp"
#include "posegraft/body_model.hpp"
#include "posegraft/joint_confidence.hpp"
#include "posegraft/limbs.hpp"

// Stage 2: replacement (Eq. 1, Eq. 2)
#include "posegraft/retarget.hpp"
#include "posegraft/rig_map.hpp"
#include "posegraft/pose_database.hpp"
#include "posegraft/search.hpp"
#include "posegraft/replacement_solver.hpp"
#include "posegraft/stream_history.hpp"

// Stage 3: integration, and the whole pipeline
#include "posegraft/integrator.hpp"
#include "posegraft/pipeline.hpp"
#include "posegraft/settings.hpp"
#include "posegraft/offline.hpp"  // recordings: both sides of every fault
