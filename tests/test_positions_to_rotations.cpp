// Positions -> rotations: constructed poses on the built-in layouts, CMU round trips
// (FK -> positions -> rotations -> FK), proportion fitting on a CMU motion mapped onto
// the Kinect v2 layout, the Kinect v2 camera transform on the real recordings, and the
// no-allocation guarantee of the per-frame call.
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/adapters/positions_to_rotations.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/io/kinect2_csv.hpp>

#include "../examples/support/svg.hpp"

#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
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

using test_support::kSanitized;

const std::string kSample = POSEGRAFT_SAMPLE_DATA_DIR;
const std::string kShared = POSEGRAFT_SHARED_DATA_DIR;

float angle_deg(const glm::quat& a, const glm::quat& b) { return math::geodesic_angle(a, b) * 180.f / math::kPi; }

Frame positions_frame(const Skeleton& s, const Pose& pose) {
  GlobalPose g;
  forward_kinematics(s, pose, g);
  Frame f(s.joint_count());
  f.has_positions = true;
  for (int j = 0; j < s.joint_count(); ++j) f.position_m[static_cast<std::size_t>(j)] = g.positions_m[static_cast<std::size_t>(j)];
  return f;
}

glm::quat axis_deg(const glm::vec3& axis, float deg) { return math::from_axis_angle(glm::normalize(axis), deg * math::kPi / 180.f); }

void check_identity_except(const Skeleton& s, const Pose& solved, const std::vector<std::pair<std::string, glm::quat>>& expected,
                           float tol_deg) {
  for (int j = 0; j < s.joint_count(); ++j) {
    glm::quat want = math::identity();
    for (const auto& e : expected)
      if (e.first == s.joint_name(j)) want = e.second;
    INFO(s.name() << " joint " << s.joint_name(j));
    CHECK(angle_deg(solved.local_rotations[static_cast<std::size_t>(j)], want) < tol_deg);
  }
}

struct Percentiles {
  double median = 0, p95 = 0, max = 0;
};
Percentiles percentiles(std::vector<double> v) {
  Percentiles p;
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  p.median = v[v.size() / 2];
  p.p95 = v[std::min(v.size() - 1, static_cast<std::size_t>(0.95 * static_cast<double>(v.size())))];
  p.max = v.back();
  return p;
}

/// Figure for docs/sensors.md: measured Kinect joints (dots; orange = inferred) and the
/// fitted skeleton posed by the solved rotations (lines), front and side views, for a
/// few frames. Written only when POSEGRAFT_FIGURE_DIR is set.
void kinect_figure(const std::string& path, const Skeleton& fitted, const std::vector<Frame>& measured,
                   const std::vector<Frame>& solved, const std::vector<std::size_t>& picks) {
  const double scale = 170.0, panel = 260.0, top = 40.0;
  posegraft_examples::Svg svg(panel * 2.0 * static_cast<double>(picks.size()), 400.0);
  for (std::size_t k = 0; k < picks.size(); ++k) {
    const Frame& m = measured[picks[k]];
    GlobalPose g;
    forward_kinematics(fitted, solved[picks[k]].pose, g);
    const glm::vec3 c = m.position_m[0];
    for (int view = 0; view < 2; ++view) {
      const double ox = panel * (2.0 * static_cast<double>(k) + view) + panel / 2.0;
      // front (seen from in front of the person): x, their left, to the right; side: z (forward) to the right.
      const auto px = [&](const glm::vec3& p) { return ox + scale * (view == 0 ? (p.x - c.x) : (p.z - c.z)); };
      const auto py = [&](const glm::vec3& p) { return top + 160.0 - scale * (p.y - c.y); };
      for (int j = 1; j < fitted.joint_count(); ++j) {
        const glm::vec3 a = g.positions_m[static_cast<std::size_t>(fitted.parent(j))], b = g.positions_m[static_cast<std::size_t>(j)];
        svg.line(px(a), py(a), px(b), py(b), "#2b6cb0", 3.0);
      }
      for (int j = 0; j < fitted.joint_count(); ++j) {
        const JointState st = m.state[static_cast<std::size_t>(j)];
        if (st == JointState::missing) continue;
        const glm::vec3 p = m.position_m[static_cast<std::size_t>(j)];
        svg.circle(px(p), py(p), 3.5, st == JointState::inferred ? "#dd6b20" : "#222");
      }
      char title[96];
      std::snprintf(title, sizeof title, "t = %.2f s, %s", m.time_s, view == 0 ? "front" : "side");
      svg.text(ox, 24.0, title, 13.0);
    }
  }
  svg.text(10.0, 390.0, "dots: Kinect v2 joints (orange = inferred); lines: fitted skeleton posed by the rotations solved from them", 12.0, "start");
  svg.save(path);
}

/// A Kinect v2 recording of the sample data, in the body frame.
std::vector<Frame> read_kinect_csv(const std::string& path, const Skeleton& layout, const CameraToBody& camera) {
  const SensorJointMap map(layout);
  std::vector<Frame> frames;
  for (const io::Kinect2Frame& k : io::read_kinect2_csv(path)) {
    Frame f(layout.joint_count());
    set_sensor_positions(map, layout.joint_count(), camera, k.position_m.data(), k.state.data(), nullptr, io::kKinect2JointCount,
                         k.time_s, f);
    frames.push_back(f);
  }
  return frames;
}

}  // namespace

TEST_CASE("The rest T-pose of every built-in layout gives identity rotations", "[positions]") {
  for (const Skeleton& s : {layouts::nite2(), layouts::kinect_v2(), layouts::azure_kinect()}) {
    const PositionsToRotations solver(s);
    Frame f = positions_frame(s, Pose(s.joint_count()));
    Frame out;
    solver.solve(f, out);
    check_identity_except(s, out.pose, {}, 1e-3f);
    CHECK(glm::length(out.pose.root_translation_m) < 1e-6f);
    for (int j = 0; j < s.joint_count(); ++j) CHECK(out.state[static_cast<std::size_t>(j)] == JointState::tracked);
  }
}

TEST_CASE("The setup rules pick the bones and twist references a reader expects", "[positions]") {
  const Skeleton k = layouts::kinect_v2();
  const PositionsToRotations solver(k);
  const auto rule = [&](const char* n) { return solver.rule(k.index_of(n)); };
  CHECK(rule("SpineBase").aim == k.index_of("SpineMid"));
  REQUIRE(rule("SpineBase").reference_count >= 2);
  CHECK(rule("SpineBase").references[0].source == TwistSource::twin_pair);
  CHECK(rule("SpineBase").references[0].first == k.index_of("HipLeft"));   // hip line
  CHECK(rule("SpineBase").references[1].first == k.index_of("ShoulderLeft"));  // shoulder line, fallback
  CHECK(rule("SpineShoulder").aim == k.index_of("Neck"));
  CHECK(rule("SpineShoulder").references[0].first == k.index_of("ShoulderLeft"));
  CHECK(rule("WristLeft").aim == k.index_of("HandLeft"));
  CHECK(rule("WristLeft").references[0].source == TwistSource::other_child);
  CHECK(rule("WristLeft").references[0].first == k.index_of("ThumbLeft"));
  CHECK(rule("ShoulderLeft").aim == k.index_of("ElbowLeft"));
  CHECK(rule("ShoulderLeft").references[0].source == TwistSource::hinge);  // upper-arm twist from the elbow bend
  CHECK(rule("HipLeft").references[0].source == TwistSource::hinge);       // thigh twist from the knee bend
  CHECK(rule("ElbowLeft").reference_count == 0);                           // hinge joint: minimal twist
  CHECK(rule("KneeLeft").reference_count == 0);
  CHECK(rule("HandTipLeft").aim == -1);
  const Skeleton a = layouts::azure_kinect();
  const PositionsToRotations sa(a);
  CHECK(sa.rule(a.index_of("CLAVICLE_LEFT")).reference_count == 0);  // short bone: no hinge from the arm
  CHECK(sa.rule(a.index_of("SHOULDER_LEFT")).references[0].source == TwistSource::hinge);
  const Skeleton nite = layouts::nite2();
  const PositionsToRotations sn(nite);
  CHECK(sn.rule(nite.index_of("LEFT_SHOULDER")).references[0].source == TwistSource::hinge);  // elbow bend, hand as the end
  CHECK(sn.rule(nite.index_of("RIGHT_HIP")).references[0].source == TwistSource::hinge);
  CHECK(sn.rule(nite.index_of("NECK")).references[0].first == nite.index_of("LEFT_SHOULDER"));
  CHECK(sa.rule(a.index_of("HEAD")).aim == a.index_of("NOSE"));
  CHECK(sa.rule(a.index_of("HEAD")).references[0].source == TwistSource::twin_pair);  // eyes or ears
}

TEST_CASE("A known arm raise, elbow bend and upper-arm twist are recovered", "[positions]") {
  const Skeleton s = layouts::kinect_v2();
  const PositionsToRotations solver(s);
  const int shoulder = s.index_of("ShoulderLeft"), elbow = s.index_of("ElbowLeft");

  SECTION("left arm raised straight up (90 deg about +Z)") {
    Pose p(s.joint_count());
    p.local_rotations[static_cast<std::size_t>(shoulder)] = axis_deg({0, 0, 1}, 90.f);
    Frame out;
    solver.solve(positions_frame(s, p), out);
    check_identity_except(s, out.pose, {{"ShoulderLeft", axis_deg({0, 0, 1}, 90.f)}}, 0.05f);
  }
  SECTION("elbow flexed 90 deg forward, upper arm twisted 30 deg") {
    Pose p(s.joint_count());
    p.local_rotations[static_cast<std::size_t>(shoulder)] = axis_deg({1, 0, 0}, 30.f);
    p.local_rotations[static_cast<std::size_t>(elbow)] = axis_deg({0, 1, 0}, -90.f);  // +X -> +Z: forearm forward
    Frame out;
    SolveDetail diag;
    solver.solve(positions_frame(s, p), out, &diag);
    CHECK(diag.twist_used[static_cast<std::size_t>(shoulder)] == TwistSource::hinge);
    CHECK(diag.twist_weight[static_cast<std::size_t>(shoulder)] == 1.f);
    check_identity_except(s, out.pose, {{"ShoulderLeft", axis_deg({1, 0, 0}, 30.f)}, {"ElbowLeft", axis_deg({0, 1, 0}, -90.f)}},
                          0.05f);
  }
  SECTION("whole body turned 120 deg and moved: only the root rotates") {
    Pose p(s.joint_count());
    p.local_rotations[0] = axis_deg({0, 1, 0}, 120.f);
    p.root_translation_m = glm::vec3(0.3f, -0.1f, 2.0f);
    Frame out;
    solver.solve(positions_frame(s, p), out);
    check_identity_except(s, out.pose, {{"SpineBase", axis_deg({0, 1, 0}, 120.f)}}, 0.05f);
    CHECK(glm::length(out.pose.root_translation_m - p.root_translation_m) < 1e-5f);
  }
  SECTION("wrist pronation is read from the thumb") {
    Pose p(s.joint_count());
    const int wrist = s.index_of("WristLeft");
    p.local_rotations[static_cast<std::size_t>(wrist)] = axis_deg({1, 0, 0}, -70.f);
    Frame out;
    solver.solve(positions_frame(s, p), out);
    check_identity_except(s, out.pose, {{"WristLeft", axis_deg({1, 0, 0}, -70.f)}}, 0.05f);
  }
}

TEST_CASE("Missing and inferred joints: states describe the rotations, fallbacks are documented", "[positions]") {
  const Skeleton s = layouts::kinect_v2();
  const auto J = [&](const char* n) { return static_cast<std::size_t>(s.index_of(n)); };
  Pose p(s.joint_count());
  p.local_rotations[J("ElbowLeft")] = axis_deg({0, 1, 0}, -40.f);
  const Frame base = positions_frame(s, p);

  SECTION("a missing wrist makes the forearm and the wrist rotation missing") {
    const PositionsToRotations solver(s);
    Frame in = base;
    in.state[J("WristLeft")] = JointState::missing;
    in.position_m[J("WristLeft")] = glm::vec3(std::nanf(""));  // garbage must not leak
    Frame out;
    solver.solve(in, out);
    CHECK(out.state[J("ElbowLeft")] == JointState::missing);
    CHECK(out.state[J("WristLeft")] == JointState::missing);
    CHECK(out.state[J("ShoulderLeft")] == JointState::tracked);  // elbow seen: upper arm determined
    CHECK(out.state[J("HandLeft")] == JointState::tracked);      // hand -> hand tip both seen
    CHECK(out.state[J("ThumbLeft")] == JointState::tracked);     // a leaf keeps its state
    CHECK(angle_deg(out.pose.local_rotations[J("ElbowLeft")], math::identity()) < 1e-4f);  // fallback: rest
    for (int j = 0; j < s.joint_count(); ++j) CHECK(math::is_unit(out.pose.local_rotations[static_cast<std::size_t>(j)]));
    CHECK(out.confidence[J("ElbowLeft")] == 0.f);
  }
  SECTION("StatePolicy::copy keeps the sensor's states") {
    PositionsOptions o;
    o.state_policy = StatePolicy::copy;
    const PositionsToRotations solver(s, o);
    Frame in = base;
    in.state[J("WristLeft")] = JointState::missing;
    Frame out;
    solver.solve(in, out);
    CHECK(out.state[J("ElbowLeft")] == JointState::tracked);
    CHECK(out.state[J("WristLeft")] == JointState::missing);
  }
  SECTION("inferred points give inferred rotations, or missing ones when inferred points are refused") {
    Frame in = base;
    in.state[J("KneeLeft")] = JointState::inferred;
    in.confidence[J("KneeLeft")] = 0.5f;
    Frame out;
    PositionsToRotations(s).solve(in, out);
    CHECK(out.state[J("HipLeft")] == JointState::inferred);
    CHECK(out.state[J("KneeLeft")] == JointState::inferred);
    CHECK(out.state[J("AnkleLeft")] == JointState::tracked);
    CHECK(out.confidence[J("HipLeft")] == 0.5f);
    PositionsOptions strict;
    strict.use_inferred = false;
    PositionsToRotations(s, strict).solve(in, out);
    CHECK(out.state[J("HipLeft")] == JointState::missing);
    CHECK(out.state[J("KneeLeft")] == JointState::missing);
  }
  SECTION("pelvis with the spine missing keeps its heading from the hip line") {
    Pose turned(s.joint_count());
    turned.local_rotations[0] = axis_deg({0, 1, 0}, 90.f);
    Frame in = positions_frame(s, turned);
    in.state[J("SpineMid")] = JointState::missing;
    Frame out;
    SolveDetail diag;
    PositionsToRotations(s).solve(in, out, &diag);
    CHECK(out.state[0] == JointState::inferred);
    CHECK(angle_deg(out.pose.local_rotations[0], axis_deg({0, 1, 0}, 90.f)) < 0.05f);
    CHECK(out.state[J("HipLeft")] == JointState::tracked);
  }
  SECTION("no positions at all: everything undetermined, nothing NaN") {
    Frame in(s.joint_count());
    in.has_positions = false;
    Frame out;
    PositionsToRotations(s).solve(in, out);
    for (int j = 0; j < s.joint_count(); ++j) {
      CHECK(math::is_unit(out.pose.local_rotations[static_cast<std::size_t>(j)]));
      if (PositionsToRotations(s).rule(j).moves_positions) CHECK(out.state[static_cast<std::size_t>(j)] == JointState::missing);
    }
  }
  SECTION("the input frame may also be the output frame") {
    Frame in = base;
    Frame copy_out;
    const PositionsToRotations solver(s);
    solver.solve(in, copy_out);
    solver.solve(in, in);
    for (int j = 0; j < s.joint_count(); ++j)
      CHECK(angle_deg(in.pose.local_rotations[static_cast<std::size_t>(j)], copy_out.pose.local_rotations[static_cast<std::size_t>(j)]) < 1e-4f);
  }
}

TEST_CASE("CMU round trip: FK -> positions -> rotations -> FK reproduces every joint within 1 mm", "[positions][cmu]") {
  const std::vector<std::string> clips = {"05_02.bvh", "06_02.bvh", "09_01.bvh", "13_07.bvh", "10_04.bvh"};
  const int stride = kSanitized ? 24 : 4;
  double worst_m = 0.0;
  long joints_checked = 0, frames_checked = 0;
  std::vector<double> rigid_err_deg, hinge_err_deg, minimal_err_deg, no_hinge_err_deg;
  PositionsOptions no_hinges;
  no_hinges.hinge_min_segment_fraction = 10.f;  // no segment qualifies: minimal twist instead
  for (const std::string& name : clips) {
    const io::BvhFile file = io::read_bvh(kSample + "/cmu/" + name);
    const Skeleton& s = file.motion.skeleton;
    REQUIRE(s.joint_count() == 43);
    const PositionsToRotations solver(s);
    const PositionsToRotations solver_no_hinge(s, no_hinges);
    Frame out, out_no_hinge;
    GlobalPose no_hinge;
    SolveDetail diag;
    GlobalPose truth, again;
    for (int f = 1; f < file.motion.frame_count(); f += stride) {  // frame 0 is the synthetic T-pose
      const Pose& pose = file.motion.frames[static_cast<std::size_t>(f)];
      const Frame in = positions_frame(s, pose);
      solver.solve(in, out, &diag);
      solver_no_hinge.solve(in, out_no_hinge);
      forward_kinematics(s, pose, truth);
      forward_kinematics(s, out.pose, again);
      forward_kinematics(s, out_no_hinge.pose, no_hinge);
      for (int j = 0; j < s.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const double e = glm::length(truth.positions_m[ju] - again.positions_m[ju]);
        worst_m = std::max(worst_m, e);
        ++joints_checked;
        if (!solver.rule(j).moves_positions || solver.rule(j).aim < 0) continue;
        const double r = angle_deg(truth.rotations[ju], again.rotations[ju]);
        const TwistSource t = diag.twist_used[ju];
        if ((t == TwistSource::twin_pair || t == TwistSource::other_child) && diag.twist_weight[ju] >= 1.f &&
            s.parent(solver.rule(j).references[0].first) == j)
          rigid_err_deg.push_back(r);
        else if (t == TwistSource::hinge) {
          hinge_err_deg.push_back(r);
          no_hinge_err_deg.push_back(angle_deg(truth.rotations[ju], no_hinge.rotations[ju]));
        } else
          minimal_err_deg.push_back(r);
      }
      ++frames_checked;
    }
  }
  const Percentiles rigid = percentiles(rigid_err_deg), hinge = percentiles(hinge_err_deg), minimal = percentiles(minimal_err_deg);
  const Percentiles without = percentiles(no_hinge_err_deg);
  std::printf("[positions] CMU round trip: %ld frames, %ld joint positions, max position error %.3g mm\n", frames_checked,
              joints_checked, worst_m * 1e3);
  std::printf("[positions]   global rotation error, twist from the joint's own children: median %.3g, p95 %.3g, max %.3g deg (n=%zu)\n",
              rigid.median, rigid.p95, rigid.max, rigid_err_deg.size());
  std::printf("[positions]   hinge twist (upper arm, thigh): median %.3g, p95 %.3g, max %.3g deg (n=%zu)\n", hinge.median, hinge.p95,
              hinge.max, hinge_err_deg.size());
  std::printf("[positions]     the same joints with minimal twist instead: median %.3g, p95 %.3g, max %.3g deg\n", without.median,
              without.p95, without.max);
  std::printf("[positions]   minimal twist: median %.3g, p95 %.3g, max %.3g deg (n=%zu)\n", minimal.median, minimal.p95, minimal.max,
              minimal_err_deg.size());
  CHECK(frames_checked > 100);
  CHECK(worst_m < 1e-3);
  // Rigid references (hip line, collar line, fingers, eyes) determine the rotation completely.
  CHECK(rigid.max < 0.5);
  // The bend plane recovers most of the upper-arm and thigh twist a minimal rotation loses.
  CHECK(hinge.median < 0.5 * without.median);
  CHECK(hinge.p95 < 0.5 * without.p95);
}

TEST_CASE("CMU round trip over the shared 67-clip set", "[positions][cmu][shared]") {
  const std::string dir = kShared + "/mocap/cmu";
  if (!std::filesystem::exists(dir)) {
    WARN("shared data not found at " << dir << ": skipping the 67-clip round trip");
    return;
  }
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().extension() == ".bvh") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (kSanitized) files.resize(std::min<std::size_t>(files.size(), 6));
  const int stride = kSanitized ? 120 : 30;
  double worst = 0.0;
  long n = 0;
  for (const std::string& path : files) {
    const io::BvhFile file = io::read_bvh(path);
    const Skeleton& s = file.motion.skeleton;
    const PositionsToRotations solver(s);
    Frame out;
    GlobalPose truth, again;
    for (int f = 1; f < file.motion.frame_count(); f += stride) {
      const Pose& pose = file.motion.frames[static_cast<std::size_t>(f)];
      solver.solve(positions_frame(s, pose), out);
      forward_kinematics(s, pose, truth);
      forward_kinematics(s, out.pose, again);
      for (int j = 0; j < s.joint_count(); ++j)
        worst = std::max(worst, static_cast<double>(glm::length(truth.positions_m[static_cast<std::size_t>(j)] -
                                                                 again.positions_m[static_cast<std::size_t>(j)])));
      ++n;
    }
  }
  std::printf("[positions] shared CMU set: %zu clips, %ld frames, max position error %.3g mm\n", files.size(), n, worst * 1e3);
  CHECK(n > 0);
  CHECK(worst < 1e-3);
}

namespace {

/// "Simple means" retargeting for the test: Kinect v2 joint positions read off CMU FK
/// (the correspondence of the CMU SOURCES.md, plus a few midpoints).
Frame kinect_from_cmu(const Skeleton& cmu, const GlobalPose& g, const Skeleton& k) {
  const auto P = [&](const char* n) { return g.positions_m[static_cast<std::size_t>(cmu.index_of(n))]; };
  const auto E = [&](const char* n) { return g.end_positions_m[static_cast<std::size_t>(cmu.index_of(n))]; };
  Frame f(k.joint_count());
  f.has_positions = true;
  const auto set = [&](const char* n, const glm::vec3& p) { f.position_m[static_cast<std::size_t>(k.index_of(n))] = p; };
  set("SpineBase", P("hip"));
  set("SpineMid", P("chest"));
  set("SpineShoulder", P("neck"));
  set("Neck", 0.5f * (P("neck") + P("head")));
  set("Head", 0.5f * (P("leftEye") + P("rightEye")));
  for (const char side : {'l', 'r'}) {
    const std::string c(1, side);
    const std::string K = side == 'l' ? "Left" : "Right";
    set(("Shoulder" + K).c_str(), P((c + "Shldr").c_str()));
    set(("Elbow" + K).c_str(), P((c + "ForeArm").c_str()));
    set(("Wrist" + K).c_str(), P((c + "Hand").c_str()));
    set(("Hand" + K).c_str(), P((c + "Mid1").c_str()));
    set(("HandTip" + K).c_str(), E((c + "Mid2").c_str()));
    set(("Thumb" + K).c_str(), E((c + "Thumb2").c_str()));
    set(("Hip" + K).c_str(), P((c + "Thigh").c_str()));
    set(("Knee" + K).c_str(), P((c + "Shin").c_str()));
    set(("Ankle" + K).c_str(), P((c + "Foot").c_str()));
    set(("Foot" + K).c_str(), E((c + "Foot").c_str()));
  }
  return f;
}

}  // namespace

TEST_CASE("Proportions fitted from a CMU motion mapped onto Kinect v2 reproduce its rigid bones", "[positions][fit]") {
  const io::BvhFile file = io::read_bvh(kSample + "/cmu/05_02.bvh");
  const Skeleton& cmu = file.motion.skeleton;
  const Skeleton layout = layouts::kinect_v2();
  std::vector<Frame> frames;
  GlobalPose g;
  const int stride = kSanitized ? 8 : 2;
  for (int f = 1; f < file.motion.frame_count(); f += stride) {
    forward_kinematics(cmu, file.motion.frames[static_cast<std::size_t>(f)], g);
    frames.push_back(kinect_from_cmu(cmu, g, layout));
  }
  FitReport report;
  const Skeleton fitted = fit_proportions(layout, frames, {}, &report);
  REQUIRE(fitted.joint_count() == layout.joint_count());
  CHECK(fitted.name() == layout.name());
  // Rigid CMU segments: their fitted length is the CMU bone length.
  const auto cmu_len = [&](const char* n) { return cmu.bone_length(cmu.index_of(n)); };
  CHECK(fitted.bone_length(fitted.index_of("ElbowLeft")) == Approx(cmu_len("lForeArm")).margin(1e-4));
  CHECK(fitted.bone_length(fitted.index_of("WristRight")) == Approx(cmu_len("rHand")).margin(1e-4));
  CHECK(fitted.bone_length(fitted.index_of("KneeLeft")) == Approx(cmu_len("lShin")).margin(1e-4));
  CHECK(fitted.bone_length(fitted.index_of("AnkleRight")) == Approx(cmu_len("rFoot")).margin(1e-4));
  CHECK(report.global_scale > 0.8f);
  CHECK(report.global_scale < 1.1f);

  const PositionsToRotations solver(fitted);
  Frame out;
  GlobalPose again;
  std::vector<double> rigid_bone_err, all_err;
  const char* rigid[] = {"ElbowLeft", "WristLeft", "ElbowRight", "WristRight", "KneeLeft", "AnkleLeft", "KneeRight", "AnkleRight"};
  for (const Frame& in : frames) {
    solver.solve(in, out);
    forward_kinematics(fitted, out.pose, again);
    for (const char* n : rigid) {
      const int j = fitted.index_of(n), p = fitted.parent(j);
      const glm::vec3 measured = in.position_m[static_cast<std::size_t>(j)] - in.position_m[static_cast<std::size_t>(p)];
      const glm::vec3 fk = again.positions_m[static_cast<std::size_t>(j)] - again.positions_m[static_cast<std::size_t>(p)];
      rigid_bone_err.push_back(glm::length(measured - fk));
    }
    for (int j = 0; j < fitted.joint_count(); ++j)
      all_err.push_back(glm::length(in.position_m[static_cast<std::size_t>(j)] - again.positions_m[static_cast<std::size_t>(j)]));
  }
  const Percentiles rb = percentiles(rigid_bone_err), all = percentiles(all_err);
  std::printf("[positions] CMU 05_02 -> Kinect v2 layout, fitted: rigid bone vectors max %.3g mm; all joint positions median %.3g, p95 %.3g, max %.3g mm (%zu frames)\n",
              rb.max * 1e3, all.median * 1e3, all.p95 * 1e3, all.max * 1e3, frames.size());
  CHECK(rb.max < 1e-3);
  // Non-rigid correspondences (spine midpoints, hand, neck) move against each other:
  // the figure stays within a few centimetres of the measured joints.
  CHECK(all.median < 0.01);
  CHECK(all.p95 < 0.05);
}

TEST_CASE("Kinect v2 camera space -> body frame on the real recordings", "[positions][kinect]") {
  const Skeleton layout = layouts::kinect_v2();
  const auto J = [&](const char* n) { return static_cast<std::size_t>(layout.index_of(n)); };

  SECTION("the documented transform on constructed points") {
    const CameraToBody c = CameraToBody::kinect_v2();
    // A person 2 m in front of the sensor, facing it: their left shoulder is on the
    // sensor's right (-X in camera space), their nose towards the sensor (-Z).
    CHECK(glm::length(c.point_to_body({-0.2f, 0.4f, 2.0f}) - glm::vec3(0.2f, 0.4f, -2.0f)) < 1e-6f);
    CHECK(glm::length(c.direction_to_body({0.f, 0.f, -1.f}) - glm::vec3(0.f, 0.f, 1.f)) < 1e-6f);
    CHECK(glm::length(c.point_to_camera(c.point_to_body({0.1f, 0.2f, 0.3f})) - glm::vec3(0.1f, 0.2f, 0.3f)) < 1e-6f);
    const CameraToBody a = CameraToBody::azure_kinect();  // +Y down, mm
    CHECK(glm::length(a.point_to_body({100.f, -500.f, 2000.f}) - glm::vec3(0.1f, 0.5f, -2.f)) < 1e-6f);
  }

  SECTION("a tilted sensor is levelled by its floor clip plane") {
    // Sensor 1.2 m above the floor, pitched 15 deg down: in camera space the floor
    // normal leans towards the sensor's +Z.
    const float pitch = 15.f * math::kPi / 180.f;
    const glm::quat cam_from_level = math::from_axis_angle({1.f, 0.f, 0.f}, -pitch);
    const glm::vec3 up_cam = cam_from_level * glm::vec3(0.f, 1.f, 0.f);
    const glm::vec4 plane(up_cam.x, up_cam.y, up_cam.z, 1.2f);
    const CameraToBody c = CameraToBody::kinect_v2().leveled_to_floor_clip_plane(plane);
    // A point on the floor 2 m ahead and one 1.7 m above it.
    const glm::vec3 floor_level(0.f, -1.2f, 2.f), head_level(0.f, 0.5f, 2.f);
    const glm::vec3 floor_b = c.point_to_body(cam_from_level * floor_level);
    const glm::vec3 head_b = c.point_to_body(cam_from_level * head_level);
    CHECK(std::fabs(floor_b.y) < 1e-5f);
    CHECK(head_b.y == Approx(1.7f).margin(1e-5));
    CHECK(std::fabs(head_b.x - floor_b.x) < 1e-5f);
    CHECK(std::fabs(head_b.z - floor_b.z) < 1e-5f);
  }

  for (const char* name : {"Ges01_wavehand.csv", "KinectReader_joints.csv"}) {
    DYNAMIC_SECTION("recording " << name) {
      const std::vector<Frame> frames = read_kinect_csv(kSample + "/kinect/" + name, layout, CameraToBody::kinect_v2());
      REQUIRE(frames.size() > 100);
      int upright = 0, left_is_x = 0, faces_z = 0, toes_forward = 0, counted = 0;
      for (const Frame& f : frames) {
        const auto P = [&](const char* n) { return f.position_m[J(n)]; };
        if (f.state[J("ShoulderLeft")] != JointState::tracked || f.state[J("ShoulderRight")] != JointState::tracked) continue;
        ++counted;
        upright += P("Head").y - P("SpineBase").y > 0.4f;
        const glm::vec3 left = P("ShoulderLeft") - P("ShoulderRight");
        left_is_x += left.x > 0.2f;
        faces_z += glm::normalize(glm::cross(left, glm::vec3(0.f, 1.f, 0.f))).z > 0.7f;
        toes_forward += P("FootLeft").z > P("AnkleLeft").z;
      }
      INFO(name << ": " << counted << " frames with both shoulders tracked");
      REQUIRE(counted > 100);
      CHECK(upright == counted);
      CHECK(left_is_x == counted);
      CHECK(faces_z >= counted * 95 / 100);
      CHECK(toes_forward >= counted * 80 / 100);

      // Fit the person, solve every frame, and see how close FK lands to the tracker.
      FitReport report;
      const Skeleton fitted = fit_proportions(layout, frames, {}, &report);
      const PositionsToRotations solver(fitted);
      Frame out;
      GlobalPose g;
      std::vector<double> err_tracked;
      int missing_rot = 0, inferred_rot = 0, total = 0;
      for (const Frame& f : frames) {
        solver.solve(f, out);
        forward_kinematics(fitted, out.pose, g);
        for (int j = 0; j < fitted.joint_count(); ++j) {
          const auto ju = static_cast<std::size_t>(j);
          ++total;
          missing_rot += out.state[ju] == JointState::missing;
          inferred_rot += out.state[ju] == JointState::inferred;
          CHECK(math::is_unit(out.pose.local_rotations[ju]));
          // Joints whose whole chain from the root was measured and tracked.
          bool chain = true;
          for (int a = j; a >= 0; a = fitted.parent(a))
            chain = chain && f.state[static_cast<std::size_t>(a)] == JointState::tracked;
          if (chain) err_tracked.push_back(glm::length(g.positions_m[ju] - f.position_m[ju]));
        }
      }
      if (const char* dir = std::getenv("POSEGRAFT_FIGURE_DIR"); dir && std::string(name) == "Ges01_wavehand.csv") {
        std::vector<Frame> solved;
        for (const Frame& f : frames) {
          solver.solve(f, out);
          solved.push_back(out);
        }
        const std::size_t n = frames.size();
        kinect_figure(std::string(dir) + "/sensors_kinect_positions.svg", fitted, frames, solved, {n / 5, n / 2, 4 * n / 5});
      }
      const Percentiles e = percentiles(err_tracked);
      std::printf("[positions] Kinect v2 %s: %zu frames, scale %.3f, FK vs tracked joints median %.1f mm, p95 %.1f mm; rotations inferred %.1f%%, missing %.1f%%\n",
                  name, frames.size(), report.global_scale, e.median * 1e3, e.p95 * 1e3, 100.0 * inferred_rot / total,
                  100.0 * missing_rot / total);
      CHECK(e.median < 0.03);
      CHECK(e.p95 < 0.10);
    }
  }
}

TEST_CASE("solve() allocates nothing", "[positions][hot-path]") {
  const Skeleton s = layouts::azure_kinect();
  const PositionsToRotations solver(s);
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.f, 0.3f);
  Pose p(s.joint_count());
  for (int j = 0; j < s.joint_count(); ++j)
    p.local_rotations[static_cast<std::size_t>(j)] = math::normalize_or_identity(math::quat_wxyz(1.f, noise(rng), noise(rng), noise(rng)));
  Frame in = positions_frame(s, p);
  in.state[5] = JointState::missing;
  Frame out;
  SolveDetail diag;
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 200; ++k) solver.solve(in, out, &diag);
  g_counting = false;
  CHECK(g_allocations.load() == 0);
}
