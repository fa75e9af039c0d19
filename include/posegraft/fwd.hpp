// posegraft/fwd.hpp -- forward declarations, cheap to include from an engine header (also one
// built with -fno-exceptions: config.hpp, "Exceptions").
#pragma once

#include <cstdint>

namespace posegraft {
struct JointDesc;
class Skeleton;
struct Pose;
struct Frame;
struct GlobalPose;
struct Motion;
class Error;
struct JointMapEntry;
struct JointMap;
class Retargeter;
struct DatabaseOptions;
struct SampleSource;
class PoseDatabase;
class BruteForceSearch;
class BoxTreeSearch;
class RunBoxSearch;
struct ReplacementWeights;
struct ReplacementQuery;
struct Match;
struct ReplacementResult;
template <class Search>
class ReplacementSolver;
// stage 1: confidence (limit_table.hpp, body_model.hpp, joint_confidence.hpp)
enum class LimitKind : std::uint8_t;
struct JointLimit;
struct LimitCoordinates;
struct LearnOptions;
struct LearnReport;
class LimitTable;
enum class SegmentClass : std::uint8_t;
struct Capsule;
struct Contact;
struct CapsuleBodyOptions;
class CapsuleBody;
enum class Label : std::uint8_t;
enum class Cue : std::uint8_t;
struct ConfidenceLabels;
struct ConfidenceConfig;
template <class Limits>
class JointConfidence;
// limbs (limbs.hpp)
struct Limb;
struct LegPair;
// stages 2-3 and the pipeline (integrator.hpp, pipeline.hpp)
struct IntegratorConfig;
struct IntegratorInput;
template <class Limits, class Body>
class Integrator;
struct DefaultComponents;
struct PipelineConfig;
enum class RangeOfMotionTest : std::uint8_t;
struct Settings;
struct PipelineOutput;
template <class Components>
class PipelineModel;
template <class Components>
class Pipeline;
namespace eval {  // tools (posegraft/tools.hpp, tools/fault_injector.hpp)
enum class FaultType : std::uint8_t;
struct FaultEvent;
struct FaultConfig;
struct FaultedSequence;
}  // namespace eval
}  // namespace posegraft
