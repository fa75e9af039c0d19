// Every header path of before 0.2 still works (compat/posegraft/, forwarding until 1.0):
// each old path is included here and one thing it declares is named, so that a
// forwarder pointing nowhere or at the wrong header fails the build. (Each forwarder is
// also compiled alone, twice, by the header hygiene target in tests/CMakeLists.txt.)
#include <posegraft/math.hpp>
#include <posegraft/skeleton.hpp>
#include <posegraft/layouts.hpp>
#include <posegraft/pose.hpp>
#include <posegraft/motion.hpp>

#include <posegraft/pipeline.hpp>
#include <posegraft/settings.hpp>
#include <posegraft/joint_confidence.hpp>
#include <posegraft/limit_table.hpp>
#include <posegraft/body_model.hpp>
#include <posegraft/limbs.hpp>
#include <posegraft/replacement_solver.hpp>
#include <posegraft/search.hpp>
#include <posegraft/search_flann.hpp>
#include <posegraft/stream_history.hpp>
#include <posegraft/integrator.hpp>
#include <posegraft/adapters/sensor_space.hpp>
#include <posegraft/adapters/positions_to_rotations.hpp>
#include <posegraft/adapters/orientation_input.hpp>
#include <posegraft/adapters/openni2.hpp>

#include <posegraft/pose_database.hpp>
#include <posegraft/retarget.hpp>
#include <posegraft/rig_map.hpp>
#include <posegraft/offline.hpp>
#include <posegraft/io/bvh.hpp>
#include <posegraft/io/stream_csv.hpp>
#include <posegraft/io/kinect2_csv.hpp>
#include <posegraft/io/text_file.hpp>

#include <posegraft/io/html_player.hpp>
#include <posegraft/io/states_csv.hpp>
#include <posegraft/eval/fault_injector.hpp>
#include <posegraft/eval/metrics.hpp>

#include <posegraft/detail/math.hpp>
#include <posegraft/detail/search.hpp>
#include <posegraft/detail/search_flann.hpp>

#include <cstdio>
#include <type_traits>

namespace pg = posegraft;

template <class... T>
constexpr bool complete = ((sizeof(T) > 0) && ...);

// core/
static_assert(std::is_same_v<decltype(pg::math::identity()), glm::quat>);
static_assert(complete<pg::Skeleton, pg::JointDesc>);
static_assert(std::is_same_v<decltype(pg::layouts::kinect_v2()), pg::Skeleton>);
static_assert(complete<pg::Pose, pg::Frame, pg::GlobalPose>);
static_assert(complete<pg::Motion>);
// runtime/
static_assert(complete<pg::PipelineConfig, pg::DefaultComponents>);
static_assert(complete<pg::Settings>);
static_assert(complete<pg::JointConfidence<>, pg::ConfidenceConfig>);
static_assert(complete<pg::LimitTable>);
static_assert(complete<pg::CapsuleBody>);
static_assert(complete<pg::Limb>);
static_assert(complete<pg::ReplacementSolver<>>);
static_assert(complete<pg::BoxTreeSearch, pg::SearchStats>);
static_assert(complete<pg::FlannKdTreeSearch<true>, pg::FlannCandidateSearch>);
static_assert(complete<pg::StreamHistory>);
static_assert(complete<pg::Integrator<>, pg::IntegratorConfig>);
static_assert(complete<pg::adapters::CameraToBody, pg::adapters::SensorJointMap>);
static_assert(complete<pg::adapters::PositionsToRotations>);
static_assert(complete<pg::adapters::OrientationInput>);
static_assert(complete<pg::adapters::NiteOptions>);
// setup/
static_assert(complete<pg::PoseDatabase>);
static_assert(complete<pg::Retargeter>);
static_assert(complete<pg::RigMap>);
static_assert(complete<pg::OfflineRepair>);
static_assert(complete<pg::io::BvhFile>);
static_assert(complete<pg::io::StreamCsvWriteOptions>);
static_assert(complete<pg::io::Kinect2Frame>);
static_assert(complete<pg::io::AtomicOutputs>);
// tools/
static_assert(complete<pg::io::PlayerClip>);
static_assert(std::is_same_v<decltype(&pg::io::read_states_csv),
                             std::vector<pg::io::JointStates> (*)(const std::string&, const pg::Skeleton&, int)>);
static_assert(complete<pg::eval::FaultConfig, pg::eval::FaultedSequence>);
static_assert(std::is_same_v<decltype(&pg::eval::mean_joint_position_error_m),
                             double (*)(const pg::Skeleton&, const pg::Pose&, const pg::Pose&) noexcept>);

int main() {
  // One call through the old paths, so that the program also links and runs.
  const pg::Skeleton skeleton = pg::layouts::kinect_v2();
  const pg::Pose pose(skeleton.joint_count());
  const double error_m = pg::eval::mean_joint_position_error_m(skeleton, pose, pose);
  std::printf("compat: %d joints through the old paths, error %.3f m\n", skeleton.joint_count(), error_m);
  return skeleton.joint_count() == 25 && error_m == 0.0 ? 0 : 1;
}
