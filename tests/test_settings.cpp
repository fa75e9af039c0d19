// Settings (settings.hpp): the presets validate, every field's bounds are refused with
// the field's name, defaults() is PipelineConfig{}, paper() switches each extension off
// (in the config and on data), and no setting is clamped or rewritten behind the user.
#include <posegraft/runtime/settings.hpp>
#include <posegraft/tools/fault_injector.hpp>

#include "pipeline_pool.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

const pipeline_pool::HeldOut& held_out() {
  static const pipeline_pool::HeldOut h = pipeline_pool::make_held_out(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", "07_12");
  return h;
}

template <class T>
struct BadValue {
  const char* field;  // as the message names it
  std::function<void(T&)> set;
};

/// Every case makes validate() name its field (and nothing else passes).
template <class T>
void check_refused(const std::vector<BadValue<T>>& cases, const std::string& owner) {
  for (const BadValue<T>& c : cases) {
    INFO(c.field);
    T value{};
    REQUIRE(value.validate().empty());
    c.set(value);
    const std::string problem = value.validate();
    CHECK_THAT(problem, Catch::StartsWith(owner + "::" + c.field + " = "));
    CHECK_THAT(problem, Catch::Contains(": expected "));
    CHECK(problem.find('\n') == std::string::npos);
  }
}

}  // namespace

TEST_CASE("Settings: the presets validate and defaults() is PipelineConfig{}", "[settings]") {
  CHECK(Settings::defaults().validate().empty());
  CHECK(Settings::paper().validate().empty());
  CHECK(PipelineConfig().validate().empty());
  CHECK(Settings::paper().to_config().validate().empty());

  const PipelineConfig d = Settings::defaults().to_config(), p;
  CHECK(d.search_work_limit == p.search_work_limit);
  CHECK(d.top_k == p.top_k);
  CHECK(d.search_top_k == p.search_top_k);
  CHECK(d.match_separation_samples == p.match_separation_samples);
  CHECK(d.history_frames == p.history_frames);
  CHECK(d.history_top_k == p.history_top_k);
  CHECK(d.history_separation_frames == p.history_separation_frames);
  CHECK(d.noisy_smoothing_s == p.noisy_smoothing_s);
  CHECK(d.noisy_history_weight == p.noisy_history_weight);
  CHECK(d.integrator.fade_in_s == p.integrator.fade_in_s);
  CHECK(d.integrator.crossfade_s == p.integrator.crossfade_s);
  CHECK(d.confidence.range_of_motion_enabled == p.confidence.range_of_motion_enabled);
  CHECK(d.knee_bend_test == p.knee_bend_test);
  CHECK(d.elbow_bend_test == p.elbow_bend_test);
  CHECK(d.undo_leg_swap == p.undo_leg_swap);
  CHECK(d.turn_flips_back == p.turn_flips_back);
  CHECK(d.follow_limb_conventions == p.follow_limb_conventions);
  CHECK(d.weights.alpha == p.weights.alpha);
  CHECK(d.weights.beta == p.weights.beta);
}

TEST_CASE("Settings: frame counts follow the frame rate", "[settings]") {
  Settings s;
  s.frame_rate_hz = 60.0;
  const PipelineConfig c = s.to_config();
  CHECK(c.history_frames == 1800);          // 30 s
  CHECK(c.history_separation_frames == 20);  // a third of a second
  s.frame_rate_hz = 1.0;
  CHECK(s.to_config().history_separation_frames == 1);
  s.blended_matches = kMaxTopK;
  CHECK(s.to_config().search_top_k == kMaxTopK);
  CHECK(s.to_config().validate().empty());
}

TEST_CASE("Settings: each range-of-motion choice maps onto its own switches", "[settings]") {
  struct Case {
    RangeOfMotionTest choice;
    bool cue, knees, elbows;  // confidence.range_of_motion_enabled, knee_bend_test, elbow_bend_test
  };
  // every_joint: the cue judges the knees whole, so no bend switch is left on beside it
  for (const Case& c : {Case{RangeOfMotionTest::off, false, false, false}, Case{RangeOfMotionTest::knees, false, true, false},
                        Case{RangeOfMotionTest::knees_and_elbows, false, true, true},
                        Case{RangeOfMotionTest::every_joint, true, false, false}}) {
    INFO(static_cast<int>(c.choice));
    Settings s;
    s.range_of_motion = c.choice;
    const PipelineConfig config = s.to_config();
    CHECK(config.confidence.range_of_motion_enabled == c.cue);
    CHECK(config.knee_bend_test == c.knees);
    CHECK(config.elbow_bend_test == c.elbows);
  }
}

TEST_CASE("Settings::validate names each field out of range", "[settings]") {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  check_refused<Settings>(
      {
          {"frame_rate_hz", [](Settings& s) { s.frame_rate_hz = 0.0; }},
          {"frame_rate_hz", [](Settings& s) { s.frame_rate_hz = 1e6; }},
          {"search_budget", [](Settings& s) { s.search_budget = -1; }},
          {"blended_matches", [](Settings& s) { s.blended_matches = 0; }},
          {"blended_matches", [](Settings& s) { s.blended_matches = kMaxTopK + 1; }},
          {"history_s", [](Settings& s) { s.history_s = -1.0; }},
          {"history_s", [](Settings& s) { s.history_s = 1e5; }},
          {"fade_in_s", [](Settings& s) { s.fade_in_s = -0.1f; }},
          {"fade_in_s", [](Settings& s) { s.fade_in_s = 500.f; }},  // milliseconds given as seconds
          {"crossfade_s", [nan](Settings& s) { s.crossfade_s = nan; }},
          {"crossfade_s", [](Settings& s) { s.crossfade_s = 150.f; }},
          {"noisy_smoothing_s", [](Settings& s) { s.noisy_smoothing_s = -1.f; }},
          {"range_of_motion", [](Settings& s) { s.range_of_motion = static_cast<RangeOfMotionTest>(9); }},
      },
      "Settings");
  Settings s;
  s.blended_matches = 0;
  CHECK(s.validate() == "Settings::blended_matches = 0: expected an integer in 1.." + std::to_string(kMaxTopK) + " (kMaxTopK)");
}

TEST_CASE("PipelineConfig::validate names each field out of range", "[settings]") {
  check_refused<PipelineConfig>(
      {
          {"top_k", [](PipelineConfig& c) { c.top_k = 0; }},
          {"top_k", [](PipelineConfig& c) { c.top_k = kMaxTopK + 1; }},
          {"search_top_k", [](PipelineConfig& c) { c.search_top_k = c.top_k - 1; }},  // was raised to top_k silently
          {"search_top_k", [](PipelineConfig& c) { c.search_top_k = kMaxTopK + 1; }},
          {"match_separation_samples", [](PipelineConfig& c) { c.match_separation_samples = -1; }},
          {"blend_softness", [](PipelineConfig& c) { c.blend_softness = -1.f; }},
          {"search_work_limit", [](PipelineConfig& c) { c.search_work_limit = -1; }},
          {"noisy_smoothing_s", [](PipelineConfig& c) { c.noisy_smoothing_s = -1.f; }},
          {"noisy_history_weight", [](PipelineConfig& c) { c.noisy_history_weight = 1.5f; }},
          {"history_frames", [](PipelineConfig& c) { c.history_frames = -1; }},
          {"history_top_k", [](PipelineConfig& c) { c.history_top_k = 0; }},
          {"history_separation_frames", [](PipelineConfig& c) { c.history_separation_frames = -2; }},
          {"weights.alpha", [](PipelineConfig& c) { c.weights.alpha = -1.f; }},
          {"weights.w_diff[3]", [](PipelineConfig& c) { c.weights.w_diff[3] = -1.f; }},
          {"integrator.crossfade_s", [](PipelineConfig& c) { c.integrator.crossfade_s = -1.f; }},
          {"integrator.fade_in_s", [](PipelineConfig& c) { c.integrator.fade_in_s = -1.f; }},
          {"integrator.max_dt_s", [](PipelineConfig& c) { c.integrator.max_dt_s = 0.f; }},
          {"integrator.fade_back_speed_rad_s[2]", [](PipelineConfig& c) { c.integrator.fade_back_speed_rad_s[2] = -1.f; }},
          {"fade_back_speed_quantile", [](PipelineConfig& c) { c.fade_back_speed_quantile = 1.5f; }},
          {"fade_back_speed_quantile", [](PipelineConfig& c) { c.fade_back_speed_quantile = -0.1f; }},
          {"confidence.sensor_confidence_min", [](PipelineConfig& c) { c.confidence.sensor_confidence_min = 2.f; }},
          {"confidence.max_dt_s", [](PipelineConfig& c) { c.confidence.max_dt_s = c.confidence.min_dt_s; }},
          {"confidence.speed_max_rad_s", [](PipelineConfig& c) { c.confidence.speed_max_rad_s = -1.f; }},
          {"confidence.range_convention_share", [](PipelineConfig& c) { c.confidence.range_convention_share = 1.5f; }},
          {"confidence.interference_enter_m", [](PipelineConfig& c) { c.confidence.interference_enter_m = -0.1f; }},
      },
      "PipelineConfig");
}

TEST_CASE("A bad value is an Error naming the field, never clamped", "[settings]") {
  const pipeline_pool::HeldOut& h = held_out();
  PipelineConfig wide;
  wide.top_k = kMaxTopK + 4;  // was clamped to kMaxTopK without a word
  CHECK_THROWS_WITH(PipelineModel<>(h.database, h.limits, wide), Catch::Contains("PipelineConfig::top_k = 12"));
  CHECK_THROWS_AS(Pipeline<>(h.database, h.limits, wide), Error);
  PipelineConfig few;
  few.top_k = 6;
  few.search_top_k = 4;  // was raised to 6 without a word
  CHECK_THROWS_WITH(Pipeline<>(h.database, h.limits, few), Catch::Contains("PipelineConfig::search_top_k = 4"));
  Settings s;
  s.history_s = -2.0;
  CHECK_THROWS_WITH(PipelineModel<>(h.database, h.limits, s), Catch::Contains("Settings::history_s = -2"));
  CHECK_THROWS_AS(Pipeline<>(h.database, h.limits, s), Error);
}

TEST_CASE("The bend tests do not rewrite the user's config", "[settings]") {
  const pipeline_pool::HeldOut& h = held_out();
  PipelineConfig mine;
  mine.confidence.range_of_motion_joints.fill(false);
  mine.confidence.range_of_motion_joints[1] = true;
  const PipelineModel<> model(h.database, h.limits, mine);
  CHECK(model.config().confidence.range_of_motion_joints == mine.confidence.range_of_motion_joints);
  CHECK_FALSE(model.config().confidence.range_of_motion_enabled);
  // what stage 1 runs is derived beside it: the hinges judged by their bend
  CHECK(model.confidence().config().range_of_motion_enabled);
  CHECK(model.confidence().config().range_of_motion_hinge_bend_only);
}

TEST_CASE("The fade-back speeds come from the database, beside the user's config", "[settings]") {
  const pipeline_pool::HeldOut& h = held_out();
  const PipelineModel<> model(h.database, h.limits);
  const PipelineConfig given;
  CHECK(model.config().integrator.fade_back_speed_rad_s == given.integrator.fade_back_speed_rad_s);  // as given: zeros
  const std::array<float, kMaxJoints> expected =
      h.database.joint_speed_quantiles(given.fade_back_speed_quantile, given.confidence.continuity_baseline_s);
  CHECK(model.integrator_config().fade_back_speed_rad_s == expected);
  int moving = 0;
  for (int j = 0; j < h.database.skeleton().joint_count(); ++j) moving += expected[static_cast<std::size_t>(j)] > 1.f;
  CHECK(moving >= 10);  // the limbs and the spine move faster than 1 rad/s in 1 % of the frames
  // quantile 0: the integrator's own speeds, whatever they are
  PipelineConfig mine;
  mine.fade_back_speed_quantile = 0.f;
  mine.integrator.fade_back_speed_rad_s[3] = 7.f;
  const PipelineModel<> own(h.database, h.limits, mine);
  CHECK(own.integrator_config().fade_back_speed_rad_s == mine.integrator.fade_back_speed_rad_s);
}

TEST_CASE("Settings::paper() runs the paper's method: each extension off", "[settings]") {
  const PipelineConfig c = Settings::paper().to_config();
  CHECK(c.history_frames == 0);         // no stream history
  CHECK(c.noisy_smoothing_s == 0.f);    // noisy joints from the database
  CHECK_FALSE(c.undo_leg_swap);         // swapped legs from the database
  CHECK_FALSE(c.turn_flips_back);       // roll flips from the database
  CHECK_FALSE(c.follow_limb_conventions);  // the database's rotations as stored
  CHECK_FALSE(c.knee_bend_test);        // no bend-only tests ...
  CHECK_FALSE(c.elbow_bend_test);
  CHECK(c.confidence.range_of_motion_enabled);  // ... the range-of-motion cue on every joint
  CHECK(c.top_k == 1);                  // Eq. 2 on q-hat alone
  CHECK(c.search_top_k == 1);
  CHECK(c.search_work_limit == 0);      // Eq. 1 exact

  const pipeline_pool::HeldOut& h = held_out();
  const PipelineModel<> paper(h.database, h.limits, Settings::paper());
  const PipelineModel<> ours(h.database, h.limits, Settings::defaults());
  const ConfidenceConfig& k = paper.confidence().config();
  CHECK(k.range_of_motion_enabled);
  CHECK_FALSE(k.range_of_motion_hinge_bend_only);
  for (int j = 0; j < h.database.skeleton().joint_count(); ++j) CHECK(k.range_of_motion_joints[static_cast<std::size_t>(j)]);
  CHECK(ours.confidence().config().range_of_motion_hinge_bend_only);

  // On data: the same faulted stream through both.
  eval::FaultConfig faults;
  faults.events_per_second = 1.5;
  const std::vector<Frame> frames = eval::inject_faults(h.truth, faults, 7).frames;
  Pipeline<> a(paper), b(ours);
  long long differ = 0;
  for (const Frame& f : frames) {
    const PipelineOutput& pa = a.process(f);
    CHECK_FALSE(pa.from_history);
    CHECK_FALSE(pa.legs_exchanged);
    CHECK(pa.match_count <= 1);
    CHECK(pa.search_complete);
    const Pose shown = pa.pose;
    const PipelineOutput& pb = b.process(f);
    for (int j = 0; j < shown.joint_count; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (math::geodesic_angle(shown.local_rotations[ju], pb.pose.local_rotations[ju]) > 1e-3f) {
        ++differ;
        break;
      }
    }
  }
  INFO(frames.size() << " frames, " << differ << " differ");
  CHECK(differ > 0);
}
