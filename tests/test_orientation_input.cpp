// Orientation input: each sensor's conventions on constructed poses (a T-pose and a
// known arm raise written directly in the sensor's own coordinates), the tracking
// state mappings, round trips, calibration, and the no-allocation guarantee.
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/adapters/orientation_input.hpp>

#include <catch2/catch.hpp>

#include <atomic>
#include <cstdlib>
#include <new>
#include <random>
#include <string>
#include <vector>

using namespace posegraft;
using namespace posegraft::adapters;

#include "allocation_counter.hpp"

namespace {
using test_support::g_allocations;
using test_support::g_counting;
}  // namespace

namespace {

constexpr float kDeg = math::kPi / 180.f;

float angle_deg(const glm::quat& a, const glm::quat& b) { return math::geodesic_angle(a, b) / kDeg; }
glm::quat axis_deg(const glm::vec3& axis, float deg) { return math::from_axis_angle(glm::normalize(axis), deg * kDeg); }
glm::quat frame(const glm::vec3& x, const glm::vec3& y, const glm::vec3& z) { return math::normalize_or_identity(glm::quat_cast(glm::mat3(x, y, z))); }

GlobalPose fk(const Skeleton& s, const Pose& p) {
  GlobalPose g;
  forward_kinematics(s, p, g);
  return g;
}

void expect_locals(const Skeleton& s, const Frame& out, const std::vector<std::pair<std::string, glm::quat>>& expected, float tol_deg,
                   bool skip_unreported = true) {
  for (int j = 0; j < s.joint_count(); ++j) {
    if (skip_unreported && out.state[static_cast<std::size_t>(j)] == JointState::missing) continue;
    glm::quat want = math::identity();
    for (const auto& e : expected)
      if (e.first == s.joint_name(j)) want = e.second;
    INFO(s.name() << " joint " << s.joint_name(j));
    CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], want) < tol_deg);
  }
}

std::vector<SensorJoint> tracked_joints(int count) {
  std::vector<SensorJoint> v(static_cast<std::size_t>(count));
  for (SensorJoint& j : v) {
    j.position_state = j.orientation_state = JointState::tracked;
    j.position_confidence = j.orientation_confidence = 1.f;
  }
  return v;
}

}  // namespace

TEST_CASE("Tracking states and confidences of the three SDKs", "[orientation][states]") {
  CHECK(kinect_v2_state(0) == JointState::missing);
  CHECK(kinect_v2_state(1) == JointState::inferred);
  CHECK(kinect_v2_state(2) == JointState::tracked);
  CHECK(kinect_v2_state(7) == JointState::missing);
  for (int t = 0; t <= 2; ++t) CHECK(kinect_v2_tracking_state(kinect_v2_state(t)) == t);
  CHECK(nite2_state(0.f) == JointState::missing);
  CHECK(nite2_state(0.5f) == JointState::inferred);
  CHECK(nite2_state(1.f) == JointState::tracked);
  CHECK(nite2_state(std::nanf("")) == JointState::missing);
  CHECK(azure_kinect_state(0) == JointState::missing);   // K4ABT_JOINT_CONFIDENCE_NONE
  CHECK(azure_kinect_state(1) == JointState::inferred);  // LOW: occluded, predicted
  CHECK(azure_kinect_state(2) == JointState::tracked);   // MEDIUM: the best the SDK reports today
  CHECK(azure_kinect_state(3) == JointState::tracked);   // HIGH
  CHECK(azure_kinect_confidence(2) == Approx(2.f / 3.f));
  CHECK(azure_kinect_confidence(9) == 1.f);
  const SensorJointMap m(layouts::nite2());
  CHECK(m.source_count() == 15);
  CHECK(layouts::nite2().joint_name(m.joint_of(8)) == "TORSO");  // nite::JOINT_TORSO = 8
  CHECK(m.source_of(m.joint_of(13)) == 13);
  CHECK(m.joint_of(15) == -1);
  CHECK(SensorJointMap(layouts::kinect_v2()).source_count() == 25);
  CHECK(SensorJointMap(layouts::azure_kinect()).source_count() == 32);
}

TEST_CASE("NiTE2: T-pose and left-arm raise written in NiTE's world coordinates", "[orientation][nite2]") {
  const Skeleton s = layouts::nite2();
  const OrientationInput input(s, nite2_orientations(s));
  const SensorJointMap& map = input.joint_map();
  // NiTE2 world (mirrored depth): +X towards the user's right when they face the
  // sensor, +Y up, +Z away from the sensor, millimetres. Body -> NiTE: (-x, y, -z) * 1000.
  const auto to_nite = [](const glm::vec3& b) { return glm::vec3(-b.x, b.y, -b.z) * 1000.f; };

  SECTION("T-pose: identity orientations everywhere") {
    std::vector<SensorJoint> joints = tracked_joints(15);
    const GlobalPose rest = fk(s, Pose(s.joint_count()));
    for (int j = 0; j < s.joint_count(); ++j) {
      SensorJoint& sj = joints[static_cast<std::size_t>(map.source_of(j))];
      sj.orientation = math::identity();
      sj.position = to_nite(rest.positions_m[static_cast<std::size_t>(j)] + glm::vec3(0.f, 0.f, -2.5f));  // 2.5 m from the sensor
    }
    Frame out;
    input.convert(joints.data(), 15, 1.5, out);
    expect_locals(s, out, {}, 1e-3f, false);
    CHECK(out.time_s == 1.5);
    CHECK(glm::length(out.pose.root_translation_m - glm::vec3(0.f, 0.f, -2.5f)) < 1e-5f);
    for (int j = 0; j < s.joint_count(); ++j) CHECK(out.state[static_cast<std::size_t>(j)] == JointState::tracked);
  }
  SECTION("left arm raised straight up") {
    std::vector<SensorJoint> joints = tracked_joints(15);
    for (SensorJoint& sj : joints) sj.orientation = math::identity();
    // The user's left arm points to -X in NiTE's world; raised, it points to +Y:
    // a rotation of -90 degrees about NiTE's +Z, for the whole arm.
    const glm::quat raise = axis_deg({0, 0, 1}, -90.f);
    for (int t : {2, 4, 6}) joints[static_cast<std::size_t>(t)].orientation = raise;  // LEFT_SHOULDER, LEFT_ELBOW, LEFT_HAND
    Frame out;
    input.convert(joints.data(), 15, 0.0, out);
    // In the body frame the left arm (+X) goes to +Y: +90 degrees about +Z at the shoulder.
    expect_locals(s, out, {{"LEFT_SHOULDER", axis_deg({0, 0, 1}, 90.f)}}, 1e-3f, false);
  }
  SECTION("confidences: orientation confidence 0 means not reported") {
    std::vector<SensorJoint> joints = tracked_joints(15);
    for (SensorJoint& sj : joints) sj.orientation = math::identity();
    SensorJoint& elbow = joints[4];
    elbow.orientation_confidence = 0.f;
    elbow.orientation_state = nite2_state(elbow.orientation_confidence);
    joints[6].orientation_confidence = 0.5f;
    joints[6].orientation_state = nite2_state(0.5f);
    Frame out;
    input.convert(joints.data(), 15, 0.0, out);
    CHECK(out.state[static_cast<std::size_t>(map.joint_of(4))] == JointState::missing);
    CHECK(out.state[static_cast<std::size_t>(map.joint_of(6))] == JointState::inferred);  // a leaf with its own orientation
    CHECK(out.confidence[static_cast<std::size_t>(map.joint_of(6))] == 0.5f);
  }
}

TEST_CASE("Kinect v2: T-pose and left-arm raise written in Kinect camera space", "[orientation][kinect]") {
  const Skeleton s = layouts::kinect_v2();
  const OrientationInput input(s, kinect_v2_orientations(s));
  const SensorJointMap& map = input.joint_map();
  // Camera space: +X to the sensor's left, +Y up, +Z away, metres. A person facing the
  // sensor: body -> camera (-x, y, -z).
  const auto to_cam = [](const glm::vec3& b) { return glm::vec3(-b.x, b.y, -b.z); };
  // Kinect joint frames: +Y along the bone towards the child; +Z the normal, here the
  // person's forward (towards the sensor, -Z in camera space; up for the feet);
  // +X = Y x Z. End joints report a zero quaternion.
  const PositionsToRotations chains(s);
  std::vector<SensorJoint> rest = tracked_joints(25);
  const GlobalPose rest_pose = fk(s, Pose(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) {
    SensorJoint& sj = rest[static_cast<std::size_t>(map.source_of(j))];
    sj.position = to_cam(rest_pose.positions_m[static_cast<std::size_t>(j)]) + glm::vec3(0.f, 0.f, 2.f);
    const int child = chains.rule(j).aim;
    if (child < 0) {
      sj.orientation = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);
      continue;
    }
    const glm::vec3 y = glm::normalize(to_cam(s.offset(child)));
    glm::vec3 zref(0.f, 0.f, -1.f);
    if (std::fabs(y.z) > 0.7f) zref = glm::vec3(0.f, 1.f, 0.f);
    const glm::vec3 z = glm::normalize(zref - glm::dot(zref, y) * y);
    sj.orientation = frame(glm::cross(y, z), y, z);
  }
  // The documented SpineBase orientation of a person facing the sensor: (w,x,y,z) = (0,0,1,0).
  const glm::quat base = rest[0].orientation;
  CHECK(std::fabs(std::fabs(base.y) - 1.f) < 1e-5f);

  SECTION("T-pose") {
    Frame out;
    input.convert(rest.data(), 25, 0.0, out);
    expect_locals(s, out, {}, 1e-3f, false);
    CHECK(out.pose.root_translation_m.z == Approx(-2.f).margin(1e-5));
    // End joints have no orientation but move nothing: they keep their tracking state.
    CHECK(out.state[static_cast<std::size_t>(s.index_of("HandTipLeft"))] == JointState::tracked);
    CHECK(out.state[static_cast<std::size_t>(s.index_of("Head"))] == JointState::tracked);
  }
  SECTION("left arm raised straight up") {
    std::vector<SensorJoint> joints = rest;
    // The left arm points to -X in camera space; up is +Y: -90 degrees about camera +Z.
    const glm::quat raise = axis_deg({0, 0, 1}, -90.f);
    for (const char* n : {"ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft"}) {
      SensorJoint& sj = joints[static_cast<std::size_t>(map.source_of(s.index_of(n)))];
      sj.orientation = raise * sj.orientation;
    }
    Frame out;
    input.convert(joints.data(), 25, 0.0, out);
    expect_locals(s, out, {{"ShoulderLeft", axis_deg({0, 0, 1}, 90.f)}}, 1e-3f, false);
  }
  SECTION("a zero quaternion on a joint that moves bones is missing, not identity-and-trusted") {
    std::vector<SensorJoint> joints = rest;
    joints[static_cast<std::size_t>(map.source_of(s.index_of("ElbowLeft")))].orientation = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);
    joints[static_cast<std::size_t>(map.source_of(s.index_of("KneeRight")))].orientation_state = kinect_v2_state(1);
    Frame out;
    input.convert(joints.data(), 25, 0.0, out);
    CHECK(out.state[static_cast<std::size_t>(s.index_of("ElbowLeft"))] == JointState::missing);
    CHECK(out.state[static_cast<std::size_t>(s.index_of("KneeRight"))] == JointState::inferred);
    CHECK(math::is_unit(out.pose.local_rotations[static_cast<std::size_t>(s.index_of("ElbowLeft"))]));
  }
}

TEST_CASE("Azure Kinect: T-pose, arm raises and the documented mirror design", "[orientation][azure]") {
  const Skeleton s = layouts::azure_kinect();
  const OrientationInput input(s, azure_kinect_orientations(s));
  // Depth camera: +X right, +Y down, +Z away, millimetres; facing person: body -> camera (x, -y, -z).
  const auto to_cam = [](const glm::vec3& b) { return glm::vec3(b.x, -b.y, -b.z) * 1000.f; };
  // Joint frames of a person in a T-pose facing the camera, in camera coordinates
  // (columns x, y, z; docs/sensors.md, "Azure Kinect").
  const glm::vec3 X(1, 0, 0), Y(0, 1, 0), Z(0, 0, 1);
  const auto cam_frame = [&](const std::string& n) {
    const bool right = n.find("_RIGHT") != std::string::npos;
    const auto starts = [&](const char* p) { return n.rfind(p, 0) == 0; };
    if (starts("HIP") || starts("KNEE") || starts("ANKLE")) return right ? frame(Y, -Z, -X) : frame(-Y, Z, -X);
    if (starts("FOOT")) return right ? frame(-Z, -Y, -X) : frame(Z, Y, -X);
    if (starts("CLAVICLE") || starts("SHOULDER") || starts("ELBOW") || starts("THUMB")) return right ? frame(-X, -Z, -Y) : frame(-X, Z, Y);
    if (starts("WRIST") || starts("HAND")) return right ? frame(-X, Y, -Z) : frame(-X, -Y, Z);
    return frame(-Y, Z, -X);  // pelvis, spine, neck, head, nose, eyes, ears
  };
  std::vector<SensorJoint> rest = tracked_joints(32);
  const GlobalPose rest_pose = fk(s, Pose(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) {  // k4abt order is the layout order
    rest[static_cast<std::size_t>(j)].orientation = cam_frame(s.joint_name(j));
    rest[static_cast<std::size_t>(j)].position = to_cam(rest_pose.positions_m[static_cast<std::size_t>(j)]) + glm::vec3(0.f, 0.f, 2000.f);
  }

  SECTION("T-pose") {
    Frame out;
    input.convert(rest.data(), 32, 0.0, out);
    expect_locals(s, out, {}, 1e-3f, false);
  }
  SECTION("both arms raised straight up") {
    std::vector<SensorJoint> joints = rest;
    // Left arm along +X (camera right); up is -Y: -90 degrees about camera +Z.
    // Right arm along -X: +90 degrees.
    for (int j = 0; j < s.joint_count(); ++j) {
      const std::string& n = s.joint_name(j);
      const bool arm = n.find("SHOULDER") == 0 || n.find("ELBOW") == 0 || n.find("WRIST") == 0 || n.find("HAND") == 0 || n.find("THUMB") == 0;
      if (!arm) continue;
      const bool right = n.find("_RIGHT") != std::string::npos;
      joints[static_cast<std::size_t>(j)].orientation = axis_deg(Z, right ? 90.f : -90.f) * joints[static_cast<std::size_t>(j)].orientation;
    }
    Frame out;
    input.convert(joints.data(), 32, 0.0, out);
    expect_locals(s, out, {{"SHOULDER_LEFT", axis_deg({0, 0, 1}, 90.f)}, {"SHOULDER_RIGHT", axis_deg({0, 0, 1}, -90.f)}}, 1e-3f, false);
    // The documented design: mirrored joints have flipped axes so that a mirrored
    // movement is the same parent-relative rotation on both sides.
    const auto rel = [&](const char* child, const char* parent) {
      return glm::conjugate(joints[static_cast<std::size_t>(s.index_of(parent))].orientation) *
             joints[static_cast<std::size_t>(s.index_of(child))].orientation;
    };
    CHECK(angle_deg(rel("SHOULDER_LEFT", "CLAVICLE_LEFT"), rel("SHOULDER_RIGHT", "CLAVICLE_RIGHT")) < 1e-3f);
  }
  SECTION("the mirror design holds for the legs too") {
    std::vector<SensorJoint> joints = rest;
    // Both knees flexed 60 degrees: the shanks swing backwards (+Z in camera space
    // is away from the camera = the person's back). Rotation about camera +X.
    for (const char* n : {"KNEE_LEFT", "ANKLE_LEFT", "FOOT_LEFT", "KNEE_RIGHT", "ANKLE_RIGHT", "FOOT_RIGHT"}) {
      SensorJoint& sj = joints[static_cast<std::size_t>(s.index_of(n))];
      sj.orientation = axis_deg(X, 60.f) * sj.orientation;
    }
    const auto rel = [&](const char* child, const char* parent) {
      return glm::conjugate(joints[static_cast<std::size_t>(s.index_of(parent))].orientation) *
             joints[static_cast<std::size_t>(s.index_of(child))].orientation;
    };
    CHECK(angle_deg(rel("KNEE_LEFT", "HIP_LEFT"), rel("KNEE_RIGHT", "HIP_RIGHT")) < 1e-3f);
    Frame out;
    input.convert(joints.data(), 32, 0.0, out);
    // Body frame: +60 degrees about +X takes the shank (-Y) backwards (towards -Z).
    expect_locals(s, out, {{"KNEE_LEFT", axis_deg({1, 0, 0}, 60.f)}, {"KNEE_RIGHT", axis_deg({1, 0, 0}, 60.f)}}, 1e-3f, false);
    const GlobalPose g = fk(s, out.pose);
    const glm::vec3 shank = g.positions_m[static_cast<std::size_t>(s.index_of("ANKLE_LEFT"))] -
                            g.positions_m[static_cast<std::size_t>(s.index_of("KNEE_LEFT"))];
    CHECK(shank.z < -0.3f);  // the lower leg points backwards: a real knee flexion
  }
  SECTION("confidence levels") {
    std::vector<SensorJoint> joints = rest;
    const int wrist = s.index_of("WRIST_LEFT");
    joints[static_cast<std::size_t>(wrist)].orientation_state = azure_kinect_state(1);
    joints[static_cast<std::size_t>(wrist)].orientation_confidence = azure_kinect_confidence(1);
    joints[static_cast<std::size_t>(s.index_of("KNEE_RIGHT"))].orientation_state = azure_kinect_state(0);
    Frame out;
    input.convert(joints.data(), 32, 0.0, out);
    CHECK(out.state[static_cast<std::size_t>(wrist)] == JointState::inferred);
    CHECK(out.confidence[static_cast<std::size_t>(wrist)] == Approx(1.f / 3.f));
    CHECK(out.state[static_cast<std::size_t>(s.index_of("KNEE_RIGHT"))] == JointState::missing);
  }
}

TEST_CASE("Round trips: pose -> sensor data -> frame, for all three sensors", "[orientation][roundtrip]") {
  std::mt19937 rng(20261213);
  std::normal_distribution<float> n(0.f, 0.35f);
  const std::vector<std::pair<Skeleton, OrientationConvention (*)(const Skeleton&)>> cases = {
      {layouts::nite2(), nite2_orientations}, {layouts::kinect_v2(), kinect_v2_orientations}, {layouts::azure_kinect(), azure_kinect_orientations}};
  for (const auto& c : cases) {
    const Skeleton& s = c.first;
    const OrientationInput input(s, c.second(s));
    std::vector<SensorJoint> joints(static_cast<std::size_t>(input.joint_map().source_count()));
    for (int trial = 0; trial < 50; ++trial) {
      Pose p(s.joint_count());
      p.root_translation_m = glm::vec3(n(rng), 0.9f + n(rng), 2.f + n(rng));
      for (int j = 0; j < s.joint_count(); ++j)
        if (input.convention().has_orientation[static_cast<std::size_t>(j)])
          p.local_rotations[static_cast<std::size_t>(j)] = math::normalize_or_identity(math::quat_wxyz(1.f, n(rng), n(rng), n(rng)));
      input.to_sensor(p, joints.data(), static_cast<int>(joints.size()));
      Frame out;
      input.convert(joints.data(), static_cast<int>(joints.size()), 0.0, out);
      const GlobalPose g = fk(s, p);
      for (int j = 0; j < s.joint_count(); ++j) {
        INFO(s.name() << " " << s.joint_name(j));
        CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], p.local_rotations[static_cast<std::size_t>(j)]) < 0.01f);
        CHECK(glm::length(out.position_m[static_cast<std::size_t>(j)] - g.positions_m[static_cast<std::size_t>(j)]) < 1e-4f);
      }
      CHECK(glm::length(out.pose.root_translation_m - p.root_translation_m) < 1e-4f);
    }
  }
}

TEST_CASE("Calibration replaces an uncertain convention by measurement", "[orientation][calibration]") {
  const Skeleton s = layouts::kinect_v2();
  // The "true" sensor: the documented frames rolled by an unknown amount per joint.
  OrientationConvention truth = kinect_v2_orientations(s);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> roll(-60.f, 60.f);
  for (int j = 0; j < s.joint_count(); ++j)
    if (truth.has_orientation[static_cast<std::size_t>(j)])
      truth.rest_frame[static_cast<std::size_t>(j)] = truth.rest_frame[static_cast<std::size_t>(j)] * axis_deg({0, 1, 0}, roll(rng));
  const OrientationInput sensor(s, truth);
  std::vector<SensorJoint> joints(25);
  Pose test_pose(s.joint_count());
  test_pose.local_rotations[static_cast<std::size_t>(s.index_of("ElbowLeft"))] = axis_deg({0, 1, 0}, -70.f);
  test_pose.local_rotations[static_cast<std::size_t>(s.index_of("ShoulderRight"))] = axis_deg({1, 0.3f, 0.2f}, 50.f);
  test_pose.local_rotations[0] = axis_deg({0, 1, 0}, 30.f);

  SECTION("without calibration the documented convention is off by the unknown rolls") {
    OrientationInput input(s, kinect_v2_orientations(s));
    sensor.to_sensor(test_pose, joints.data(), 25);
    Frame out;
    input.convert(joints.data(), 25, 0.0, out);
    float worst = 0.f;
    for (int j = 0; j < s.joint_count(); ++j)
      worst = std::max(worst, angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], test_pose.local_rotations[static_cast<std::size_t>(j)]));
    CHECK(worst > 10.f);
  }
  SECTION("calibrated on a T-pose") {
    OrientationInput input(s, kinect_v2_orientations(s));
    sensor.to_sensor(Pose(s.joint_count()), joints.data(), 25);
    CHECK(input.calibrate_rest_frames(joints.data(), 25) == 18);  // 25 joints minus the 7 end joints
    sensor.to_sensor(test_pose, joints.data(), 25);
    Frame out;
    input.convert(joints.data(), 25, 0.0, out);
    for (int j = 0; j < s.joint_count(); ++j)
      CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], test_pose.local_rotations[static_cast<std::size_t>(j)]) < 0.01f);
  }
  SECTION("calibrated on an arbitrary pose through the positions solver") {
    OrientationInput input(s, kinect_v2_orientations(s));
    Pose calib(s.joint_count());  // upper arm twisted and elbow bent: the hinge makes it observable
    calib.local_rotations[static_cast<std::size_t>(s.index_of("ShoulderLeft"))] = axis_deg({1, 0, 0}, 25.f);
    calib.local_rotations[static_cast<std::size_t>(s.index_of("ElbowLeft"))] = axis_deg({0, 1, 0}, -80.f);
    calib.local_rotations[static_cast<std::size_t>(s.index_of("ElbowRight"))] = axis_deg({0, 1, 0}, 80.f);
    calib.local_rotations[static_cast<std::size_t>(s.index_of("KneeLeft"))] = axis_deg({1, 0, 0}, 40.f);
    calib.local_rotations[static_cast<std::size_t>(s.index_of("KneeRight"))] = axis_deg({1, 0, 0}, 40.f);
    calib.local_rotations[0] = axis_deg({0, 1, 0}, -40.f);
    sensor.to_sensor(calib, joints.data(), 25);
    const PositionsToRotations solver(s);
    input.calibrate_rest_frames(joints.data(), 25, &solver);
    sensor.to_sensor(test_pose, joints.data(), 25);
    Frame out;
    input.convert(joints.data(), 25, 0.0, out);
    for (int j = 0; j < s.joint_count(); ++j) {
      INFO(s.joint_name(j));
      CHECK(angle_deg(out.pose.local_rotations[static_cast<std::size_t>(j)], test_pose.local_rotations[static_cast<std::size_t>(j)]) < 0.05f);
    }
  }
  CHECK_THROWS_WITH(OrientationInput(s, kinect_v2_orientations(s)).calibrate_rest_frames(joints.data(), 3),
                    Catch::Contains("calibration"));
  CHECK_THROWS_WITH(OrientationInput(s, nite2_orientations(layouts::nite2())), Catch::Contains("rest frames for a layout of 25"));
}

TEST_CASE("convert() allocates nothing", "[orientation][hot-path]") {
  const Skeleton s = layouts::azure_kinect();
  const OrientationInput input(s, azure_kinect_orientations(s));
  std::vector<SensorJoint> joints(32);
  Pose p(s.joint_count());
  p.local_rotations[6] = axis_deg({0, 0, 1}, 40.f);
  input.to_sensor(p, joints.data(), 32);
  Frame out;
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 200; ++k) {
    input.convert(joints.data(), 32, 0.01 * k, out);
    input.to_sensor(out.pose, joints.data(), 32);
  }
  g_counting = false;
  CHECK(g_allocations.load() == 0);
}
