// Integrator: cross-fades bounded per frame, measured joints bit-identical where no
// fade is active, limits respected, self-penetrating candidates avoided.
#include <posegraft/posegraft.hpp>
#include <posegraft/runtime/body_model.hpp>
#include <posegraft/runtime/integrator.hpp>
#include <posegraft/runtime/limit_table.hpp>

#include <catch2/catch.hpp>

#include <cstring>
#include <random>

using namespace posegraft;

namespace {

glm::quat random_small_rotation(std::mt19937& rng, float max_rad) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  glm::vec3 axis(u(rng), u(rng), u(rng));
  if (glm::length(axis) < 1e-3f) axis = glm::vec3(0, 1, 0);
  return math::from_axis_angle(glm::normalize(axis), max_rad * 0.5f * (u(rng) + 1.f));
}

struct Setup {
  Skeleton skeleton = layouts::kinect_v2();
  LimitTable limits = LimitTable::defaults_for(skeleton);
  CapsuleBody body{skeleton};
  std::array<bool, kMaxJoints> valid{};
  std::array<bool, kMaxJoints> replace{};
  Setup() { valid.fill(true); }
  /// One frame's IntegratorInput over this setup's valid/replace arrays.
  IntegratorInput input(const Pose& measured, const Pose* const* candidates, int candidate_count = 1,
                        double dt_s = 1.0 / 30.0) const {
    IntegratorInput in;
    in.dt_s = dt_s;
    in.measured = &measured;
    in.measured_valid = &valid;
    in.replace = &replace;
    in.candidates = candidates;
    in.candidate_count = candidate_count;
    return in;
  }
};

}  // namespace

TEST_CASE("Measured joints pass through bit-identical when nothing is replaced", "[integrator]") {
  Setup s;
  Integrator<> integrator(s.skeleton, &s.limits, &s.body);
  std::mt19937 rng(5);
  Pose candidate(s.skeleton.joint_count());
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  for (int f = 0; f < 200; ++f) {
    Pose measured(s.skeleton.joint_count());
    measured.root_translation_m = glm::vec3(0.1f * f, 1.f, 2.f);
    for (int j = 0; j < s.skeleton.joint_count(); ++j)
      measured.local_rotations[static_cast<std::size_t>(j)] = random_small_rotation(rng, 1.0f);
    // Some joints are replaced, the others must come out exactly as measured.
    s.replace.fill(false);
    if (f >= 50 && f < 120) s.replace[static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"))] = true;
    const IntegratorInput in = s.input(measured, candidates);
    Pose out;
    integrator.integrate(in, out, weight);
    CHECK(out.root_translation_m == measured.root_translation_m);
    for (int j = 0; j < s.skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (weight[ju] > 0.f) continue;
      CHECK(std::memcmp(&out.local_rotations[ju], &measured.local_rotations[ju], sizeof(glm::quat)) == 0);
    }
  }
}

TEST_CASE("A switch cross-fades: no joint moves more per frame than the fade allows", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.crossfade_s = 0.15f;  // back to the measurement
  config.fade_in_s = 0.3f;     // into the replacement
  config.smoothing_s = 0.f;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, config);  // limits off: pure fade
  const int elbow = s.skeleton.index_of("ElbowRight");
  const auto eu = static_cast<std::size_t>(elbow);
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());
  candidate.local_rotations[eu] = math::from_axis_angle(glm::vec3(0, 1, 0), 1.5f);  // 86 degrees away
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  const double dt = 1.0 / 30.0;
  const float allowed = 1.5f * static_cast<float>(dt) / std::min(config.crossfade_s, config.fade_in_s) + 1e-4f;
  Pose previous;
  bool have_previous = false;
  int frames_to_settle = 0, frames_to_return = 0;
  for (int f = 0; f < 60; ++f) {
    s.replace.fill(false);
    s.replace[eu] = f >= 10 && f < 35;
    const IntegratorInput in = s.input(measured, candidates, 1, dt);
    Pose out;
    integrator.integrate(in, out, weight);
    if (have_previous) {
      for (int j = 0; j < s.skeleton.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        CHECK(math::geodesic_angle(out.local_rotations[ju], previous.local_rotations[ju]) <= allowed);
      }
    }
    if (f >= 10 && f < 35 && weight[eu] < 1.f) ++frames_to_settle;
    if (f >= 35 && weight[eu] > 0.f) ++frames_to_return;
    if (f == 34) CHECK(math::geodesic_angle(out.local_rotations[eu], candidate.local_rotations[eu]) < 1e-4f);
    if (f == 59) {
      CHECK(weight[eu] == 0.f);
      CHECK(std::memcmp(&out.local_rotations[eu], &measured.local_rotations[eu], sizeof(glm::quat)) == 0);
    }
    previous = out;
    have_previous = true;
  }
  // 0.3 s at 30 Hz: the fade-in takes 9 frames, so the weight is below 1 for 8 frames;
  // the way back (0.15 s, 4.5 frames) shows part of the replacement for 4 frames.
  CHECK(frames_to_settle == 8);
  CHECK(frames_to_return == 4);
}

TEST_CASE("fade_back_speed_rad_s: the way back closes the gap at least at the joint's speed", "[integrator]") {
  // Two elbows replaced by a candidate 86 degrees away, then trusted again while the
  // measurement moves on: the right one fades back over crossfade_s alone (speed 0), the
  // left one at 20 rad/s, i.e. its shown offset from the measurement shrinks by at least
  // 20 rad/s x dt per frame -- and never more slowly than crossfade_s allows.
  Setup s;
  IntegratorConfig config = IntegratorConfig();
  config.crossfade_s = 0.15f;
  config.fade_in_s = 0.1f;
  config.smoothing_s = 0.f;
  const std::size_t fast = static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"));
  const std::size_t slow = static_cast<std::size_t>(s.skeleton.index_of("ElbowRight"));
  config.fade_back_speed_rad_s[fast] = 20.f;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
  Pose candidate(s.skeleton.joint_count());
  for (std::size_t j : {fast, slow}) candidate.local_rotations[j] = math::from_axis_angle(glm::vec3(0, 1, 0), 1.5f);
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  const double dt = 1.0 / 30.0;
  float last_offset[2] = {0.f, 0.f};
  int back_frames[2] = {0, 0};
  for (int f = 0; f < 40; ++f) {
    Pose measured(s.skeleton.joint_count());
    for (std::size_t j : {fast, slow}) measured.local_rotations[j] = math::from_axis_angle(glm::vec3(1, 0, 0), 0.02f * f);  // moving on
    s.replace.fill(false);
    s.replace[fast] = s.replace[slow] = f < 10;
    Pose out;
    integrator.integrate(s.input(measured, candidates, f < 10 ? 1 : 0, dt), out, weight);
    for (int k = 0; k < 2; ++k) {
      const std::size_t j = k == 0 ? fast : slow;
      const float offset = math::geodesic_angle(out.local_rotations[j], measured.local_rotations[j]);
      if (f >= 10) {
        back_frames[k] += weight[j] > 0.f;
        if (k == 0) CHECK(offset <= std::max(0.f, last_offset[k] - 20.f * static_cast<float>(dt)) + 0.03f);  // + the measurement's own step
        CHECK(offset <= last_offset[k] + 0.03f);
      }
      last_offset[k] = offset;
    }
  }
  // crossfade_s alone: 0.15 s = 4.5 frames, 4 of them show part of the replacement; at
  // 20 rad/s the 86-degree gap closes in 1.5 / (20 / 30) = 2.25 frames, 2 of them partly
  CHECK(back_frames[1] == 4);
  CHECK(back_frames[0] == 2);
  CHECK(weight[fast] == 0.f);
}

TEST_CASE("fade_back_speed_rad_s: a small gap closes in one frame, a large one at the speed", "[integrator]") {
  for (const float gap : {0.1f, 2.0f}) {
    INFO("gap " << gap << " rad");
    Setup s;
    IntegratorConfig config;
    config.crossfade_s = 1.0f;  // slow on purpose: the speed decides
    config.fade_in_s = 0.f;
    config.smoothing_s = 0.f;
    const std::size_t j = static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"));
    config.fade_back_speed_rad_s[j] = 6.f;  // 0.2 rad per frame at 30 Hz
    Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
    Pose candidate(s.skeleton.joint_count());
    candidate.local_rotations[j] = math::from_axis_angle(glm::vec3(0, 0, 1), gap);
    const Pose* candidates[] = {&candidate};
    const Pose measured(s.skeleton.joint_count());
    std::array<float, kMaxJoints> weight{};
    int back = 0;
    for (int f = 0; f < 30; ++f) {
      s.replace.fill(false);
      s.replace[j] = f < 5;
      Pose out;
      integrator.integrate(s.input(measured, candidates, f < 5 ? 1 : 0, 1.0 / 30.0), out, weight);
      if (f >= 5) back += weight[j] > 0.f;
    }
    // frames still showing part of the replacement after the switch back
    CHECK(back == (gap < 0.2f ? 0 : static_cast<int>(std::ceil(gap / 0.2f)) - 1));
  }
}

/// An IntegratorConfig with these fade and filter times (seconds).
IntegratorConfig timed(float crossfade_s, float fade_in_s, float smoothing_s) {
  IntegratorConfig config;
  config.crossfade_s = crossfade_s;
  config.fade_in_s = fade_in_s;
  config.smoothing_s = smoothing_s;
  return config;
}

/// The left elbow marked fade_in_fast, the right one not (the fade_in_fast tests).
struct FastAndSlow {
  std::size_t fast, slow;
  std::array<bool, kMaxJoints> fast_fade{};
  explicit FastAndSlow(const Skeleton& skeleton)
      : fast(static_cast<std::size_t>(skeleton.index_of("ElbowLeft"))), slow(static_cast<std::size_t>(skeleton.index_of("ElbowRight"))) {
    fast_fade[fast] = true;
  }
};


TEST_CASE("Replaced joints are clamped into the LimitTable", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.crossfade_s = 0.f;
  config.smoothing_s = 0.f;
  Integrator<> integrator(s.skeleton, &s.limits, nullptr, config);
  std::mt19937 rng(9);
  std::array<float, kMaxJoints> weight{};
  Pose measured(s.skeleton.joint_count());
  for (int trial = 0; trial < 100; ++trial) {
    Pose candidate(s.skeleton.joint_count());
    for (int j = 1; j < s.skeleton.joint_count(); ++j)
      candidate.local_rotations[static_cast<std::size_t>(j)] = random_small_rotation(rng, 3.f);
    const Pose* candidates[] = {&candidate};
    s.replace.fill(true);
    const IntegratorInput in = s.input(measured, candidates);
    Pose out;
    integrator.integrate(in, out, weight);
    for (int j = 0; j < s.skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      CHECK(math::is_unit(out.local_rotations[ju]));
      CHECK(s.limits.violation_rad(j, out.local_rotations[ju]) < 1e-3f);
    }
  }
}

TEST_CASE("A joint's own estimate (fade_in_fast) is not clamped into the LimitTable", "[integrator]") {
  // The left elbow's replacement is its own estimate (e.g. a flip turned back), the right one's
  // a database answer; both bent 40 degrees backwards: only the database answer is clamped.
  Setup s;
  Integrator<> integrator(s.skeleton, &s.limits, nullptr, timed(0.f, 0.f, 0.f));
  const FastAndSlow elbows(s.skeleton);
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());
  for (const std::size_t j : {elbows.fast, elbows.slow}) {
    const JointLimit& lim = s.limits.limit(static_cast<int>(j));
    candidate.local_rotations[j] = math::from_axis_angle(lim.reference, -(lim.swing_u_neg + 40.f * math::kPi / 180.f));
    REQUIRE(s.limits.violation_rad(static_cast<int>(j), candidate.local_rotations[j]) > 0.5f);
  }
  const Pose* candidates[] = {&candidate};
  s.replace[elbows.fast] = s.replace[elbows.slow] = true;
  IntegratorInput in = s.input(measured, candidates);
  in.fade_in_fast = &elbows.fast_fade;
  std::array<float, kMaxJoints> weight{};
  Pose out;
  integrator.integrate(in, out, weight);
  integrator.integrate(in, out, weight);
  REQUIRE(weight[elbows.fast] == 1.f);
  REQUIRE(weight[elbows.slow] == 1.f);
  CHECK(math::geodesic_angle(out.local_rotations[elbows.fast], candidate.local_rotations[elbows.fast]) < 1e-4f);
  CHECK(s.limits.violation_rad(static_cast<int>(elbows.slow), out.local_rotations[elbows.slow]) < 1e-3f);
}

TEST_CASE("The limits bend the replacement and not the held rotation a fade starts from", "[integrator]") {
  // A person's elbow measured 40 degrees past its generic limit (a rig's convention, e.g.
  // CMU 13_18's upper-arm roll), then replaced by an answer inside the limits: the fade
  // starts from the held measurement, and only the replacement it moves to is clamped.
  Setup s;
  Integrator<> integrator(s.skeleton, &s.limits, nullptr, timed(0.f, 1.f, 0.f));  // 1-s fade in
  const std::size_t j = static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"));
  const JointLimit& lim = s.limits.limit(static_cast<int>(j));
  Pose measured(s.skeleton.joint_count());
  measured.local_rotations[j] = math::from_axis_angle(lim.reference, -(lim.swing_u_neg + 40.f * math::kPi / 180.f));
  REQUIRE(s.limits.violation_rad(static_cast<int>(j), measured.local_rotations[j]) > 0.5f);
  Pose bent(s.skeleton.joint_count());  // a database answer, as far outside on the same side
  bent.local_rotations[j] = measured.local_rotations[j];
  const Pose* candidates[] = {&bent};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  s.replace.fill(false);
  integrator.integrate(s.input(measured, candidates, 1, 1.0 / 30.0), out, weight);  // trusted: held
  s.replace[j] = true;
  for (int f = 1; f <= 15; ++f) {
    integrator.integrate(s.input(measured, candidates, 1, 1.0 / 30.0), out, weight);
    const glm::quat clamped = s.limits.clamp(static_cast<int>(j), bent.local_rotations[j]);
    INFO("frame " << f << ", weight " << weight[j]);
    CHECK(math::geodesic_angle(out.local_rotations[j], math::slerp(measured.local_rotations[j], clamped, weight[j])) < 1e-3f);
  }
  REQUIRE(weight[j] == Approx(0.5f).margin(1e-4));
  // half-way: still half of the 40 degrees outside; clamping the blend would show none
  CHECK(s.limits.violation_rad(static_cast<int>(j), out.local_rotations[j]) > 0.25f);
}

TEST_CASE("A self-penetrating candidate gives way to one that is not", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.crossfade_s = 0.f;
  config.smoothing_s = 0.f;
  config.clamp_to_limits = false;
  Integrator<> integrator(s.skeleton, &s.limits, &s.body, config);
  const int shoulder = s.skeleton.index_of("ShoulderLeft");
  const int elbow = s.skeleton.index_of("ElbowLeft");
  // Candidate 0: upper arm hanging down, forearm bent 90 degrees inwards, straight
  // through the belly (the forearm segment crosses the spine).
  Pose into_chest(s.skeleton.joint_count());
  into_chest.local_rotations[static_cast<std::size_t>(shoulder)] = math::from_axis_angle(glm::vec3(0, 0, 1), -1.5708f);
  into_chest.local_rotations[static_cast<std::size_t>(elbow)] = math::from_axis_angle(glm::vec3(0, 0, 1), -1.5708f);
  // Candidate 1: the rest T-pose arm.
  Pose rest(s.skeleton.joint_count());
  GlobalPose g;
  std::array<float, kMaxJoints> depth{};
  forward_kinematics(s.skeleton, into_chest, g);
  REQUIRE(s.body.evaluate(g, depth) > config.penetration_tolerance_m);
  forward_kinematics(s.skeleton, rest, g);
  REQUIRE(s.body.evaluate(g, depth) <= config.penetration_tolerance_m);

  const Pose* candidates[] = {&into_chest, &rest};
  Pose measured(s.skeleton.joint_count());
  s.replace.fill(false);
  s.replace[static_cast<std::size_t>(shoulder)] = true;
  s.replace[static_cast<std::size_t>(elbow)] = true;
  const IntegratorInput in = s.input(measured, candidates, 2);
  Pose out;
  std::array<float, kMaxJoints> weight{};
  CHECK(integrator.integrate(in, out, weight) == 1);
  forward_kinematics(s.skeleton, out, g);
  CHECK(s.body.evaluate(g, depth) <= config.penetration_tolerance_m);
}

TEST_CASE("A missing joint fades in from its last valid measurement", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.fade_in_s = 0.15f;
  config.smoothing_s = 0.f;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
  const auto knee = static_cast<std::size_t>(s.skeleton.index_of("KneeLeft"));
  Pose measured(s.skeleton.joint_count());
  const glm::quat last_valid = math::from_axis_angle(glm::vec3(1, 0, 0), 0.8f);
  measured.local_rotations[knee] = last_valid;
  Pose candidate(s.skeleton.joint_count());
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  for (int f = 0; f < 12; ++f) {
    const bool missing = f >= 2;
    s.valid[knee] = !missing;
    s.replace[knee] = missing;
    if (missing) measured.local_rotations[knee] = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);  // garbage from the sensor
    const IntegratorInput in = s.input(measured, candidates);
    integrator.integrate(in, out, weight);
    CHECK(math::is_unit(out.local_rotations[knee]));
    if (f == 2) {
      // First missing frame: 1/4.5 of the way from the last valid value to the candidate.
      const float expected = 0.8f * (1.f - static_cast<float>(1.0 / 30.0 / 0.15));
      CHECK(math::geodesic_angle(out.local_rotations[knee], candidate.local_rotations[knee]) ==
            Approx(expected).margin(1e-3));
    }
  }
  CHECK(math::geodesic_angle(out.local_rotations[knee], candidate.local_rotations[knee]) < 1e-5f);
}

TEST_CASE("A joint replaced for a wrong measurement fades in from its last trusted value, not the wrong one", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.fade_in_s = 0.3f;
  config.smoothing_s = 0.f;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
  const auto elbow = static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"));
  const glm::quat trusted = math::from_axis_angle(glm::vec3(1, 0, 0), 0.6f);
  const glm::quat wrong = math::from_axis_angle(glm::vec3(0, 0, 1), 2.5f);  // e.g. a jitter burst
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());  // identity at the elbow
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  for (int f = 0; f < 14; ++f) {
    const bool low = f >= 3 && f < 12;  // valid (reported) but not believed
    measured.local_rotations[elbow] = low ? wrong : trusted;
    s.replace[elbow] = low;
    const IntegratorInput in = s.input(measured, candidates);
    integrator.integrate(in, out, weight);
    if (low) {
      // On the great arc from the trusted value to the candidate: w of the way along it.
      const float w = std::min(1.f, static_cast<float>(f - 2) * static_cast<float>(1.0 / 30.0) / config.fade_in_s);
      const glm::quat expected = math::slerp(trusted, candidate.local_rotations[elbow], w);
      CHECK(math::geodesic_angle(out.local_rotations[elbow], expected) < 1e-3f);
      CHECK(math::geodesic_angle(out.local_rotations[elbow], wrong) > 1.5f);
    }
  }
  // Trusted again: the fade back ends on the measurement itself, bit for bit.
  CHECK(weight[elbow] > 0.f);
  for (int f = 0; f < 6; ++f) {
    s.replace[elbow] = false;
    const IntegratorInput in = s.input(measured, candidates);
    integrator.integrate(in, out, weight);
  }
  CHECK(weight[elbow] == 0.f);
  CHECK(std::memcmp(&out.local_rotations[elbow], &trusted, sizeof(glm::quat)) == 0);
}

TEST_CASE("IntegratorInput::fade_in_fast: those joints fade in over crossfade_s, the others over fade_in_s", "[integrator]") {
  Setup s;
  IntegratorConfig config;
  config.crossfade_s = 0.1f;  // 3 frames at 30 fps
  config.fade_in_s = 0.5f;    // 15 frames
  config.smoothing_s = 0.f;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
  const FastAndSlow elbows(s.skeleton);
  const std::size_t fast = elbows.fast, slow = elbows.slow;
  const std::array<bool, kMaxJoints>& fast_fade = elbows.fast_fade;
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());
  candidate.local_rotations[fast] = candidate.local_rotations[slow] = math::from_axis_angle(glm::vec3(1, 0, 0), 1.f);
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  for (int f = 0; f < 20; ++f) {
    s.replace[fast] = s.replace[slow] = f >= 2;
    IntegratorInput in = s.input(measured, candidates);
    in.fade_in_fast = &fast_fade;
    integrator.integrate(in, out, weight);
    const int into = std::max(0, f - 1);  // frames since the switch, this one included
    INFO("frame " << f);
    CHECK(weight[fast] == Approx(std::min(1.f, into * static_cast<float>(1.0 / 30.0) / config.crossfade_s)).margin(1e-5));
    CHECK(weight[slow] == Approx(std::min(1.f, into * static_cast<float>(1.0 / 30.0) / config.fade_in_s)).margin(1e-5));
  }
  CHECK(weight[fast] == 1.f);
  CHECK(weight[slow] == 1.f);
}

TEST_CASE("IntegratorInput::fade_in_fast: a replacement as current as the measurement is not low-pass filtered", "[integrator]") {
  // Both elbows replaced by a candidate that turns 2 degrees per frame (an own estimate
  // follows the measured motion so): once fully faded in, the fast joint shows the
  // candidate of this very frame, the other lags behind by the filter (smoothing_s).
  Setup s;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, timed(0.1f, 0.1f, 0.1f));
  const FastAndSlow elbows(s.skeleton);
  const std::size_t fast = elbows.fast, slow = elbows.slow;
  const std::array<bool, kMaxJoints>& fast_fade = elbows.fast_fade;
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  for (int f = 0; f < 30; ++f) {
    s.replace[fast] = s.replace[slow] = f >= 2;
    candidate.local_rotations[fast] = candidate.local_rotations[slow] = math::from_axis_angle(glm::vec3(1, 0, 0), 2.f * f * math::kPi / 180.f);
    IntegratorInput in = s.input(measured, candidates);
    in.fade_in_fast = &fast_fade;
    integrator.integrate(in, out, weight);
    if (f < 10) continue;
    INFO("frame " << f);
    REQUIRE(weight[fast] == 1.f);
    REQUIRE(weight[slow] == 1.f);
    CHECK(math::geodesic_angle(out.local_rotations[fast], candidate.local_rotations[fast]) < 1e-3f);
    // the filter's steady lag at 2 degrees per frame: several degrees
    CHECK(math::geodesic_angle(out.local_rotations[slow], candidate.local_rotations[slow]) > 2.f * math::kPi / 180.f);
  }
}

TEST_CASE("IntegratorInput::fade_in_fast: the fade into an own estimate moves with it from the first frame", "[integrator]") {
  // An elbow turning 0.1 rad per frame is trusted, then replaced by an estimate that goes
  // on exactly as it turned (a flip turned back, say). What fades out is the offset between
  // the held value and the estimate on the first frame (one frame of motion), so the shown
  // rotation never falls further behind the estimate than that. A fade from the held value
  // kept still would lag by the motion since the flag: 0.11 rad on the second frame.
  Setup s;
  Integrator<> integrator(s.skeleton, nullptr, nullptr, timed(0.15f, 0.5f, 0.f));
  const FastAndSlow elbows(s.skeleton);
  const std::size_t fast = elbows.fast;
  Pose measured(s.skeleton.joint_count());
  Pose candidate(s.skeleton.joint_count());
  const Pose* candidates[] = {&candidate};
  std::array<float, kMaxJoints> weight{};
  Pose out;
  const float step = 0.1f;
  float last_lag = step;
  int fading = 0;
  for (int f = 0; f < 20; ++f) {
    const glm::quat turned = math::from_axis_angle(glm::vec3(1, 0, 0), step * static_cast<float>(f));
    s.replace[fast] = f >= 10;
    measured.local_rotations[fast] = f >= 10 ? math::from_axis_angle(glm::vec3(0, 1, 0), 2.5f) : turned;  // wrong once flagged
    candidate.local_rotations[fast] = turned;
    IntegratorInput in = s.input(measured, candidates);
    in.fade_in_fast = &elbows.fast_fade;
    integrator.integrate(in, out, weight);
    if (f < 10) {
      REQUIRE(weight[fast] == 0.f);
      continue;
    }
    INFO("frame " << f << ", weight " << weight[fast]);
    const float lag = math::geodesic_angle(out.local_rotations[fast], turned);
    CHECK(lag <= last_lag + 1e-4f);
    CHECK(lag == Approx((1.f - weight[fast]) * step).margin(2e-3));
    last_lag = lag;
    if (weight[fast] < 1.f) ++fading;
  }
  CHECK(fading == 4);  // the fade itself still takes crossfade_s: 0.15 s = 4.5 frames
  CHECK(last_lag < 1e-4f);
}

TEST_CASE("IntegratorInput::fade_in_fast: an offset no larger than the joint's own motion closes at its speed", "[integrator]") {
  // As the fade back: the carried offset closes at least at fade_back_speed_rad_s. An elbow
  // turning 0.1 rad per frame (3 rad/s at 30 fps) with a speed of 4.5 rad/s: its one-frame
  // offset is gone on the first frame, so the output is the estimate at once; with a speed of
  // 1.5 rad/s it takes two frames (0.05 rad per frame), not crossfade_s.
  Setup s;
  const float step = 0.1f;
  for (const float speed : {4.5f, 1.5f}) {
    INFO("speed " << speed);
    IntegratorConfig config = timed(0.15f, 0.5f, 0.f);
    const FastAndSlow elbows(s.skeleton);
    const std::size_t fast = elbows.fast;
    config.fade_back_speed_rad_s[fast] = speed;
    Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
    Pose measured(s.skeleton.joint_count());
    Pose candidate(s.skeleton.joint_count());
    const Pose* candidates[] = {&candidate};
    std::array<float, kMaxJoints> weight{};
    Pose out;
    s.replace.fill(false);
    for (int f = 0; f < 14; ++f) {
      const glm::quat turned = math::from_axis_angle(glm::vec3(1, 0, 0), step * static_cast<float>(f));
      s.replace[fast] = f >= 10;
      measured.local_rotations[fast] = f >= 10 ? math::from_axis_angle(glm::vec3(0, 1, 0), 2.5f) : turned;
      candidate.local_rotations[fast] = turned;
      IntegratorInput in = s.input(measured, candidates);
      in.fade_in_fast = &elbows.fast_fade;
      integrator.integrate(in, out, weight);
      if (f < 10) continue;
      INFO("frame " << f);
      const float lag = math::geodesic_angle(out.local_rotations[fast], turned);
      const int into = f - 9;  // frames of the fade, this one included
      const float expected = std::max(0.f, step - speed * static_cast<float>(1.0 / 30.0) * static_cast<float>(into));
      CHECK(lag == Approx(expected).margin(2e-3));
    }
    CHECK(weight[fast] == 1.f);
  }
}

TEST_CASE("IntegratorInput::doubtful: a replaced joint fades from its live measurement, not the held value", "[integrator]") {
  // An elbow swinging fast (the continuity cue's speed test flags it, the measurement is
  // right): doubtful, the output follows the measurement within the fade's share; not
  // doubtful, it stays near the value held when the flag began.
  Setup s;
  IntegratorConfig config;
  config.smoothing_s = 0.f;
  const auto elbow = static_cast<std::size_t>(s.skeleton.index_of("ElbowLeft"));
  Pose candidate(s.skeleton.joint_count());  // identity at the elbow
  const Pose* candidates[] = {&candidate};
  for (const bool doubtful : {true, false}) {
    INFO((doubtful ? "doubtful" : "not doubtful"));
    Integrator<> integrator(s.skeleton, nullptr, nullptr, config);
    std::array<bool, kMaxJoints> flag{};
    flag[elbow] = doubtful;
    std::array<float, kMaxJoints> weight{};
    Pose measured(s.skeleton.joint_count()), out;
    double worst_to_measured = 0.0, worst_to_expected = 0.0;
    for (int f = 0; f < 9; ++f) {
      const bool low = f >= 3;  // flagged from frame 3 on, for 0.2 s
      measured.local_rotations[elbow] = math::from_axis_angle(glm::vec3(1, 0, 0), 0.2f + 0.3f * static_cast<float>(f));  // 9 rad/s
      s.replace.fill(false);
      s.replace[elbow] = low;
      IntegratorInput in = s.input(measured, candidates);
      in.doubtful = &flag;
      integrator.integrate(in, out, weight);
      if (!low) continue;
      const float w = weight[elbow];
      const glm::quat source = doubtful ? measured.local_rotations[elbow] : math::from_axis_angle(glm::vec3(1, 0, 0), 0.2f + 0.3f * 2.f);
      worst_to_expected = std::max<double>(worst_to_expected, math::geodesic_angle(out.local_rotations[elbow], math::slerp(source, candidate.local_rotations[elbow], w)));
      worst_to_measured = std::max<double>(worst_to_measured, math::geodesic_angle(out.local_rotations[elbow], measured.local_rotations[elbow]));
    }
    CHECK(worst_to_expected < 1e-3);
    // the last frame: w = 0.4 of the way to the candidate from a 2.6 rad measurement (1.04
    // rad), or from the 0.8 rad held when the flag began (2.1 rad from the measurement)
    if (doubtful) CHECK(worst_to_measured < 1.1);
    else CHECK(worst_to_measured > 1.8);
  }
}
