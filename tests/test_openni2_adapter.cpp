// The NiTE2 adapter's mapping logic, with a stand-in type that has NiTE's member
// functions (NiTE2 itself is not installed here, so openni2.hpp's template is what
// runs): joint order and sides, NiTE's world -> body frame, confidences -> states,
// untracked skeletons, both rotation sources, no allocation.
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/adapters/openni2.hpp>

#include <catch2/catch.hpp>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>

using namespace posegraft;
using namespace posegraft::adapters;

#include "allocation_counter.hpp"

namespace {
using test_support::g_allocations;
using test_support::g_counting;
}  // namespace

// --- a NiTE-shaped skeleton (same member functions and value types as NiTE.h) ------
namespace fake_nite {
typedef enum {
  JOINT_HEAD, JOINT_NECK, JOINT_LEFT_SHOULDER, JOINT_RIGHT_SHOULDER, JOINT_LEFT_ELBOW, JOINT_RIGHT_ELBOW,
  JOINT_LEFT_HAND, JOINT_RIGHT_HAND, JOINT_TORSO, JOINT_LEFT_HIP, JOINT_RIGHT_HIP, JOINT_LEFT_KNEE,
  JOINT_RIGHT_KNEE, JOINT_LEFT_FOOT, JOINT_RIGHT_FOOT,
} JointType;
typedef enum { SKELETON_NONE, SKELETON_CALIBRATING, SKELETON_TRACKED, SKELETON_CALIBRATION_ERROR_NOT_IN_POSE } SkeletonState;
struct Point3f {
  float x = 0, y = 0, z = 0;
};
struct Quaternion {
  float w = 0, x = 0, y = 0, z = 0;
};
class SkeletonJoint {
 public:
  JointType getType() const { return type; }
  const Point3f& getPosition() const { return position; }
  float getPositionConfidence() const { return position_confidence; }
  const Quaternion& getOrientation() const { return orientation; }
  float getOrientationConfidence() const { return orientation_confidence; }

  JointType type = JOINT_HEAD;
  Point3f position;
  float position_confidence = 1.f;
  Quaternion orientation;
  float orientation_confidence = 1.f;
};
class Skeleton {
 public:
  const SkeletonJoint& getJoint(JointType type) const { return joints[type]; }
  SkeletonState getState() const { return state; }

  SkeletonJoint joints[15];
  SkeletonState state = SKELETON_TRACKED;
};
}  // namespace fake_nite

namespace {

constexpr float kDeg = math::kPi / 180.f;
float angle_deg(const glm::quat& a, const glm::quat& b) { return math::geodesic_angle(a, b) / kDeg; }
glm::quat axis_deg(const glm::vec3& axis, float deg) { return math::from_axis_angle(glm::normalize(axis), deg * kDeg); }

/// What NiTE would report for `pose` of the nite2 layout, the user 2.5 m in front of the
/// sensor and facing it: NiTE world = (-x, y, -z) of the body frame, millimetres;
/// orientation = the body-frame global rotation seen in NiTE's axes.
fake_nite::Skeleton nite_skeleton(const Skeleton& layout, const Pose& pose) {
  GlobalPose g;
  forward_kinematics(layout, pose, g);
  fake_nite::Skeleton s;
  for (int j = 0; j < layout.joint_count(); ++j) {
    const int t = layout.joint(j).source_index;
    fake_nite::SkeletonJoint& joint = s.joints[t];
    joint.type = static_cast<fake_nite::JointType>(t);
    const glm::vec3 b = g.positions_m[static_cast<std::size_t>(j)] + glm::vec3(0.f, 0.f, -2.5f);
    joint.position = {-1000.f * b.x, 1000.f * b.y, -1000.f * b.z};
    // A rotation R of the body frame is R' = C^-1 R C in NiTE's axes (C = 180 deg about Y):
    // x and z of the axis change sign.
    const glm::quat r = g.rotations[static_cast<std::size_t>(j)];
    joint.orientation = {r.w, -r.x, r.y, -r.z};
  }
  return s;
}

}  // namespace

TEST_CASE("The skeleton's joint type is deduced from getJoint's parameter", "[openni2]") {
  STATIC_REQUIRE(std::is_same<nite_detail::joint_type_t<fake_nite::Skeleton>, fake_nite::JointType>::value);
}

TEST_CASE("NiTE skeleton -> Frame: order, sides, units and both rotation sources", "[openni2]") {
  const Skeleton layout = layouts::nite2();
  for (const NiteRotationSource source : {NiteRotationSource::positions, NiteRotationSource::orientations}) {
    NiteOptions options;
    options.rotations = source;
    const NiteSkeletonAdapter adapter(layout, options);
    DYNAMIC_SECTION((source == NiteRotationSource::positions ? "positions" : "orientations")) {
      SECTION("T-pose facing the sensor") {
        const fake_nite::Skeleton s = nite_skeleton(layout, Pose(layout.joint_count()));
        // NiTE's own convention: the T-pose is the identity orientation.
        CHECK(s.joints[fake_nite::JOINT_LEFT_ELBOW].orientation.w == Approx(1.f));
        // The user's left hand is on NiTE's -X side (mirrored depth, user facing the sensor).
        CHECK(s.joints[fake_nite::JOINT_LEFT_HAND].position.x < -500.f);
        Frame out;
        REQUIRE(adapter.convert(s, 3.25, out));
        CHECK(out.time_s == 3.25);
        CHECK(out.joint_count() == 15);
        for (int j = 0; j < 15; ++j) {
          INFO(layout.joint_name(j));
          CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], math::identity()) < 1e-3f);
          CHECK(out.state[static_cast<std::size_t>(j)] == JointState::tracked);
        }
        // Body frame: left = +X, metres, the user 2.5 m from the sensor stands at z = -2.5.
        const glm::vec3 lh = out.position_m[static_cast<std::size_t>(layout.index_of("LEFT_HAND"))];
        CHECK(lh.x > 0.5f);
        CHECK(lh.z == Approx(-2.5f).margin(1e-4));
        CHECK(out.pose.root_translation_m.z == Approx(-2.5f).margin(1e-4));
      }
      SECTION("left arm raised and right elbow bent") {
        Pose p(layout.joint_count());
        p.local_rotations[static_cast<std::size_t>(layout.index_of("LEFT_SHOULDER"))] = axis_deg({0, 0, 1}, 90.f);
        p.local_rotations[static_cast<std::size_t>(layout.index_of("RIGHT_ELBOW"))] = axis_deg({0, 1, 0}, 70.f);
        p.local_rotations[0] = axis_deg({0, 1, 0}, 25.f);
        Frame out;
        REQUIRE(adapter.convert(nite_skeleton(layout, p), 0.0, out));
        for (int j = 0; j < 15; ++j) {
          INFO(layout.joint_name(j));
          CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], p.local_rotations[static_cast<std::size_t>(j)]) < 0.01f);
        }
      }
    }
  }
}

TEST_CASE("NiTE confidences become states; untracked skeletons give a missing frame", "[openni2]") {
  const Skeleton layout = layouts::nite2();
  const NiteSkeletonAdapter adapter(layout);
  fake_nite::Skeleton s = nite_skeleton(layout, Pose(layout.joint_count()));
  s.joints[fake_nite::JOINT_LEFT_HAND].position_confidence = 0.5f;  // NiTE's "estimated"
  s.joints[fake_nite::JOINT_RIGHT_KNEE].position_confidence = 0.f;  // not seen
  s.joints[fake_nite::JOINT_RIGHT_KNEE].position = {0.f, 0.f, 0.f};  // NiTE's placeholder
  Frame out;
  REQUIRE(adapter.convert(s, 0.0, out));
  const auto state = [&](const char* n) { return out.state[static_cast<std::size_t>(layout.index_of(n))]; };
  CHECK(state("LEFT_ELBOW") == JointState::inferred);   // its bone ends at the estimated hand
  CHECK(state("LEFT_HAND") == JointState::inferred);    // a leaf keeps its own state
  CHECK(state("RIGHT_HIP") == JointState::missing);     // its bone ends at the unseen knee
  CHECK(state("RIGHT_KNEE") == JointState::missing);
  CHECK(state("TORSO") == JointState::tracked);
  CHECK(out.confidence[static_cast<std::size_t>(layout.index_of("LEFT_ELBOW"))] == 0.5f);

  std::array<SensorJoint, kNiteJointCount> joints;
  adapter.read_joints(s, joints);
  CHECK(joints[fake_nite::JOINT_LEFT_HAND].position_state == JointState::inferred);
  CHECK(joints[fake_nite::JOINT_RIGHT_KNEE].position_state == JointState::missing);
  CHECK(joints[fake_nite::JOINT_HEAD].position.y > 1000.f);  // millimetres, untouched

  for (const auto st : {fake_nite::SKELETON_NONE, fake_nite::SKELETON_CALIBRATING, fake_nite::SKELETON_CALIBRATION_ERROR_NOT_IN_POSE}) {
    s.state = st;
    Frame f;
    CHECK_FALSE(adapter.convert(s, 1.0, f));
    CHECK_FALSE(f.has_positions);
    for (int j = 0; j < 15; ++j) CHECK(f.state[static_cast<std::size_t>(j)] == JointState::missing);
  }
}

TEST_CASE("The joint type reported by each joint decides where it goes", "[openni2]") {
  const Skeleton layout = layouts::nite2();
  const NiteSkeletonAdapter adapter(layout);
  fake_nite::Skeleton s = nite_skeleton(layout, Pose(layout.joint_count()));
  // A skeleton type whose getJoint(i) array is stored in another order still works:
  // the adapter files each joint under its getType().
  fake_nite::Skeleton shuffled = s;
  std::swap(shuffled.joints[fake_nite::JOINT_LEFT_HAND], shuffled.joints[fake_nite::JOINT_RIGHT_FOOT]);
  Frame a, b;
  REQUIRE(adapter.convert(s, 0.0, a));
  REQUIRE(adapter.convert(shuffled, 0.0, b));
  for (int j = 0; j < 15; ++j) CHECK(glm::length(a.position_m[static_cast<std::size_t>(j)] - b.position_m[static_cast<std::size_t>(j)]) < 1e-6f);
  CHECK_THROWS_WITH(NiteSkeletonAdapter(layouts::kinect_v2()), Catch::Contains("has no nite::JointType"));
}

TEST_CASE("A levelled camera and fitted proportions plug in", "[openni2]") {
  const Skeleton layout = layouts::nite2();
  NiteSkeletonAdapter adapter(layout);
  // Sensor 1 m above the floor: NiTE's floor plane point (0, -1000, 2000) mm, normal up.
  adapter.set_camera(CameraToBody::nite2().leveled_to_floor({0.f, 1.f, 0.f}, {0.f, -1000.f, 2000.f}));
  Frame out;
  REQUIRE(adapter.convert(nite_skeleton(layout, Pose(layout.joint_count())), 0.0, out));
  const float foot_y = out.position_m[static_cast<std::size_t>(layout.index_of("LEFT_FOOT"))].y;
  const float rest_foot_y = layouts::detail::Winter::ankle * layouts::kRestHeight_m;
  CHECK(foot_y == Approx(rest_foot_y + 1.f).margin(1e-4));  // heights now measured from the floor
  for (int j = 0; j < 15; ++j) CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], math::identity()) < 1e-3f);
}

TEST_CASE("convert() on a NiTE-shaped skeleton allocates nothing", "[openni2][hot-path]") {
  const Skeleton layout = layouts::nite2();
  const NiteSkeletonAdapter by_positions(layout);
  NiteOptions o;
  o.rotations = NiteRotationSource::orientations;
  const NiteSkeletonAdapter by_orientations(layout, o);
  Pose p(layout.joint_count());
  p.local_rotations[4] = axis_deg({0, 1, 0}, -50.f);
  const fake_nite::Skeleton s = nite_skeleton(layout, p);
  Frame out;
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 100; ++k) {
    by_positions.convert(s, 0.0, out);
    by_orientations.convert(s, 0.0, out);
  }
  g_counting = false;
  CHECK(g_allocations.load() == 0);
}
