// posegraft/runtime/settings.hpp -- the settings a user turns, their presets and their checks.
//
//   posegraft::Settings settings = posegraft::Settings::defaults();  // or Settings::paper()
//   settings.frame_rate_hz = 60.0;                  // the sensor's rate
//   settings.history_s = 0.0;                       // the database alone
//   if (const std::string problem = settings.validate(); !problem.empty()) report(problem);
//   posegraft::PipelineModel<> model(database, limits, settings);   // throws on a bad value too
//
// Settings is the surface: ten fields, each with its unit and what it is for. Everything
// else the pipeline needs is derived from them (frame counts from frame_rate_hz) or is
// an internal constant of PipelineConfig whose comment names its source. No field
// changes another: each one maps onto its own PipelineConfig fields (to_config()).
//
// PipelineConfig (pipeline.hpp) is the expert layer under it: every threshold of every
// stage, for research and ablations. It is checked the same way (PipelineConfig::
// validate()); neither layer is clamped or rewritten behind the user's back.
//
// Errors: validate() returns an empty string when every field is in range, else one line
// naming the first bad field, its value and the allowed range. The PipelineModel and
// Pipeline constructors throw posegraft::Error with that line. Setup only; nothing here
// runs per frame.
//
// Thread safety: plain values; const member functions may run concurrently.
#pragma once

#include "posegraft/runtime/pipeline.hpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>

namespace posegraft {

/// Which joints the range-of-motion cue (the paper's cue 2) judges.
enum class RangeOfMotionTest : std::uint8_t {
  off,               ///< none: no joint is low for its pose alone
  knees,             ///< the knees' hinge bend only (PipelineConfig::knee_bend_test)
  knees_and_elbows,  ///< the knees, and the elbows bent backwards (+ elbow_bend_test; the default)
  every_joint,       ///< every joint against the LimitTable, as in the paper
};

struct Settings {
  /// The stream's frame rate (Hz, 1..1000). Not a tuning knob: the frame counts below
  /// are derived from it (history_s -> history frames, a third of a second between
  /// blended history frames). 30 = Kinect v2, Azure Kinect, NiTE2.
  double frame_rate_hz = 30.0;
  /// Work the Eq. 1 search may do per frame (work units: box bounds + row distances +
  /// row bounds, ReplacementQuery::work_limit), >= 0; 0 = the exact nearest neighbour on
  /// every frame, whatever it costs. 1000 bounds the per-frame cost on a large database
  /// and repairs as the exact search does (docs/benchmarks.md, "The default frame budget").
  long long search_budget = 1000;
  /// Database matches blended into a replacement (count, 1..kMaxTopK); 1 = Eq. 2 on the
  /// best match q-hat alone (the paper). More matches average out how each differs from
  /// this person and smooth a change of the best match (docs/pipeline.md, step 4).
  int blended_matches = 4;
  /// Seconds of the stream's own trusted frames searched beside the database (0..3600;
  /// 0 = the database alone, the paper's method). 30 s hold several repeats of most
  /// movements; the ring is allocated up front (history_s x frame_rate_hz frames).
  double history_s = 30.0;
  /// Fade from the last trusted value into a replacement (s, 0..10; IntegratorConfig::
  /// fade_in_s): a fault is seen some frames after it began, so the jump is spread.
  float fade_in_s = 0.5f;
  /// Cross-fade from a replacement back to the measurement (s, 0..10; IntegratorConfig::
  /// crossfade_s): the measurement, once trusted again, is taken quickly -- at the latest
  /// after this, sooner where the gap closes at the joint's speed in the database
  /// (PipelineConfig::fade_back_speed_quantile).
  float crossfade_s = 0.15f;
  /// A joint low only because it oscillates (a jitter burst) shows its own measurement
  /// low-passed, with the time constant that balances lag against its noise at its speed;
  /// this (s, 0..10) is the window over which noise and speed are estimated and the
  /// longest time constant (0 = off: from the database like any low joint). Noise averages
  /// out; a database pose of other people does not know this person's motion.
  float noisy_smoothing_s = 0.1f;
  /// Which joints the range-of-motion cue judges. Off elsewhere by default: clean joints
  /// of people the database does not hold leave limits learned from others more often
  /// than a tracker's broken rotations do (docs/evaluation.md); the hinges' bend reading
  /// holds (docs/pipeline.md, "Knees bent backwards", "Elbows bent backwards").
  RangeOfMotionTest range_of_motion = RangeOfMotionTest::knees_and_elbows;
  /// Swapped legs (both thighs low) are exchanged back when that uncrosses them and lies
  /// closer to the previous output, instead of taken from the database (on/off).
  bool undo_leg_swap = true;
  /// A roll flip (a bone turned about itself by the tracker) is turned back in place,
  /// keeping the measured motion, instead of taken from the database (on/off): the joint
  /// centres stay where they were measured.
  bool turn_flips_back = true;
  /// A limb whose hinge the stream bends the other way, its upper bone rolled by half a
  /// turn (a rig convention: CMU 01_01, 13_18), takes the database's rotations turned into
  /// that convention, which keeps every joint centre (on/off).
  bool follow_limb_conventions = true;

  /// posegraft's defaults: to_config() is PipelineConfig{} at 30 fps.
  static Settings defaults() noexcept { return Settings{}; }
  /// The seed paper's method (Tanaka et al.) without posegraft's extensions: the four
  /// cues with the range-of-motion cue on every joint, the exact Eq. 1 search, Eq. 2 on
  /// the best match alone, no stream history, no in-place repair of noisy joints or
  /// swapped legs or roll flips, no bend-only tests. The Integrator's fades stay (the
  /// paper blends too).
  static Settings paper() noexcept;

  /// Empty when every field is in range; else one line naming the field, its value and
  /// the range ("Settings::blended_matches = 0: expected an integer in 1..8").
  std::string validate() const;

  /// The expert layer these settings stand for (PipelineConfig{} with the fields above
  /// mapped in and the frame counts derived). Call on validated settings.
  PipelineConfig to_config() const;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail_settings {

/// Collects the first field out of range, as "OWNER::FIELD = VALUE: expected RANGE".
class Checker {
 public:
  explicit Checker(const char* owner) : owner_(owner) {}

  void whole(const std::string& field, long long value, long long lo, long long hi, const std::string& note = {}) {
    if (!problem_.empty() || (value >= lo && value <= hi)) return;
    std::string range = hi == std::numeric_limits<long long>::max() ? " >= " + std::to_string(lo)
                                                                     : " in " + std::to_string(lo) + ".." + std::to_string(hi);
    fail(field, std::to_string(value), "an integer" + range + (note.empty() ? "" : " (" + note + ")"));
  }
  void number(const std::string& field, double value, double lo, double hi, const std::string& unit = {}) {
    if (!problem_.empty() || (std::isfinite(value) && value >= lo && value <= hi)) return;
    std::string range = std::isinf(hi) ? " >= " + text(lo) : " in " + text(lo) + ".." + text(hi);
    fail(field, text(value), "a number" + range + (unit.empty() ? "" : " (" + unit + ")"));
  }
  /// A number > lo (a rate, a time step).
  void above(const std::string& field, double value, double lo, const std::string& unit = {}) {
    if (!problem_.empty() || (std::isfinite(value) && value > lo)) return;
    fail(field, text(value), "a number > " + text(lo) + (unit.empty() ? "" : " (" + unit + ")"));
  }
  void fail(const std::string& field, const std::string& value, const std::string& expected) {
    if (problem_.empty()) problem_ = std::string(owner_) + "::" + field + " = " + value + ": expected " + expected;
  }
  const std::string& problem() const noexcept { return problem_; }

  static std::string text(double v) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%g", v);
    return buffer;
  }

 private:
  const char* owner_;
  std::string problem_;
};

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr long long kNoLimit = std::numeric_limits<long long>::max();

}  // namespace detail_settings

inline Settings Settings::paper() noexcept {
  Settings s;
  s.search_budget = 0;        // Eq. 1 as written: the exact nearest neighbour
  s.blended_matches = 1;      // Eq. 2 on q-hat alone
  s.history_s = 0.0;          // the database alone
  s.noisy_smoothing_s = 0.f;  // noisy joints from the database like any low joint
  s.range_of_motion = RangeOfMotionTest::every_joint;
  s.undo_leg_swap = false;
  s.turn_flips_back = false;
  s.follow_limb_conventions = false;
  return s;
}

inline std::string Settings::validate() const {
  detail_settings::Checker check("Settings");
  check.number("frame_rate_hz", frame_rate_hz, 1.0, 1000.0, "Hz");
  check.whole("search_budget", search_budget, 0, detail_settings::kNoLimit, "work units per frame; 0 = exact");
  check.whole("blended_matches", blended_matches, 1, kMaxTopK, "kMaxTopK");
  // an hour: the ring is allocated up front
  check.number("history_s", history_s, 0.0, 3600.0, "s; 0 = the database alone");
  // 10 s: a fade that long is no repair any more, and milliseconds given as seconds fail here
  check.number("fade_in_s", fade_in_s, 0.0, 10.0, "s");
  check.number("crossfade_s", crossfade_s, 0.0, 10.0, "s");
  check.number("noisy_smoothing_s", noisy_smoothing_s, 0.0, 10.0, "s; 0 = off");
  const auto rom = static_cast<int>(range_of_motion);
  if (rom > static_cast<int>(RangeOfMotionTest::every_joint))
    check.fail("range_of_motion", std::to_string(rom), "off, knees, knees_and_elbows or every_joint");
  return check.problem();
}

inline PipelineConfig Settings::to_config() const {
  PipelineConfig c;
  c.search_work_limit = search_budget;
  c.top_k = blended_matches;
  // Eq. 1 returns twice the blended matches so that they can be taken apart in time
  // (match_separation_samples); a single match needs no choice.
  c.search_top_k = blended_matches > 1 ? std::min(2 * blended_matches, kMaxTopK) : 1;
  c.history_frames = static_cast<int>(std::lround(history_s * frame_rate_hz));
  // a third of a second between blended history frames (10 at 30 fps)
  c.history_separation_frames = std::max(1, static_cast<int>(std::lround(frame_rate_hz / 3.0)));
  c.integrator.fade_in_s = fade_in_s;
  c.integrator.crossfade_s = crossfade_s;
  c.noisy_smoothing_s = noisy_smoothing_s;
  c.confidence.range_of_motion_enabled = range_of_motion == RangeOfMotionTest::every_joint;
  c.knee_bend_test = range_of_motion == RangeOfMotionTest::knees || range_of_motion == RangeOfMotionTest::knees_and_elbows;
  c.elbow_bend_test = range_of_motion == RangeOfMotionTest::knees_and_elbows;
  c.undo_leg_swap = undo_leg_swap;
  c.turn_flips_back = turn_flips_back;
  c.follow_limb_conventions = follow_limb_conventions;
  return c;
}

inline std::string PipelineConfig::validate() const {
  detail_settings::Checker check("PipelineConfig");
  using detail_settings::kInf;
  using detail_settings::kNoLimit;
  check.whole("top_k", top_k, 1, kMaxTopK, "kMaxTopK");
  check.whole("search_top_k", search_top_k, top_k, kMaxTopK, "top_k..kMaxTopK");
  // bounds the successor walk of the separation check (2 x top_k x search_top_k x this per frame)
  check.whole("match_separation_samples", match_separation_samples, 0, 10000, "database samples");
  check.number("blend_softness", blend_softness, 0.0, kInf);
  check.whole("search_work_limit", search_work_limit, 0, kNoLimit, "0 = exact search");
  check.number("noisy_smoothing_s", noisy_smoothing_s, 0.0, kInf, "s; 0 = off");
  check.number("noisy_history_weight", noisy_history_weight, 0.0, 1.0);
  check.number("fade_back_speed_quantile", fade_back_speed_quantile, 0.0, 1.0, "0 = integrator.fade_back_speed_rad_s as given");
  // the ring is allocated up front: ten million frames is over three days at 30 fps
  check.whole("history_frames", history_frames, 0, 10000000, "frames; 0 = the database alone");
  check.whole("history_top_k", history_top_k, 1, kMaxTopK, "kMaxTopK");
  check.whole("history_separation_frames", history_separation_frames, 0, 10000000, "frames");

  check.number("weights.alpha", weights.alpha, 0.0, kInf);
  check.number("weights.beta", weights.beta, 0.0, kInf);
  for (int j = 0; j < kMaxJoints; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    check.number("weights.w_dist[" + std::to_string(j) + "]", weights.w_dist[ju], 0.0, kInf);
    check.number("weights.w_diff[" + std::to_string(j) + "]", weights.w_diff[ju], 0.0, kInf);
  }

  check.number("integrator.crossfade_s", integrator.crossfade_s, 0.0, kInf, "s");
  check.number("integrator.fade_in_s", integrator.fade_in_s, 0.0, kInf, "s");
  check.number("integrator.smoothing_s", integrator.smoothing_s, 0.0, kInf, "s");
  check.number("integrator.penetration_tolerance_m", integrator.penetration_tolerance_m, 0.0, kInf, "m");
  check.above("integrator.max_dt_s", integrator.max_dt_s, 0.0, "s");
  for (int j = 0; j < kMaxJoints; ++j)
    check.number("integrator.fade_back_speed_rad_s[" + std::to_string(j) + "]", integrator.fade_back_speed_rad_s[static_cast<std::size_t>(j)], 0.0, kInf,
                 "rad/s; 0 = crossfade_s alone");

  const ConfidenceConfig& k = confidence;
  check.number("confidence.sensor_confidence_min", k.sensor_confidence_min, 0.0, 1.0);
  check.number("confidence.continuity_baseline_s", k.continuity_baseline_s, 0.0, kInf, "s");
  check.number("confidence.speed_max_rad_s", k.speed_max_rad_s, 0.0, kInf, "rad/s");
  check.number("confidence.accel_max_rad_s2", k.accel_max_rad_s2, 0.0, kInf, "rad/s^2");
  check.number("confidence.speed_accel_min_rad_s2", k.speed_accel_min_rad_s2, 0.0, kInf, "rad/s^2");
  check.number("confidence.position_speed_max_m_s", k.position_speed_max_m_s, 0.0, kInf, "m/s; 0 = off");
  check.number("confidence.min_dt_s", k.min_dt_s, 0.0, kInf, "s");
  check.above("confidence.max_dt_s", k.max_dt_s, k.min_dt_s, "s; above min_dt_s");
  check.number("confidence.continuity_hold_s", k.continuity_hold_s, 0.0, kInf, "s");
  check.number("confidence.jump_latch_rad", k.jump_latch_rad, 0.0, kInf, "rad; 0 = off");
  check.number("confidence.jump_latch_max_s", k.jump_latch_max_s, 0.0, kInf, "s");
  check.number("confidence.flip_memory_s", k.flip_memory_s, 0.0, kInf, "s");
  check.whole("confidence.jitter_reversals", k.jitter_reversals, 0, kNoLimit, "0 = off");
  check.number("confidence.jitter_speed_min_rad_s", k.jitter_speed_min_rad_s, 0.0, kInf, "rad/s");
  check.number("confidence.frozen_s", k.frozen_s, 0.0, kInf, "s; 0 = off");
  check.number("confidence.frozen_epsilon_rad", k.frozen_epsilon_rad, 0.0, kInf, "rad");
  for (int j = 0; j < kMaxJoints; ++j)
    check.number("confidence.continuity_scale[" + std::to_string(j) + "]", k.continuity_scale[static_cast<std::size_t>(j)], 0.0,
                 kInf);
  check.number("confidence.range_enter_rad", k.range_enter_rad, 0.0, kInf, "rad");
  check.number("confidence.range_exit_rad", k.range_exit_rad, 0.0, kInf, "rad");
  check.number("confidence.range_convention_wait_s", k.range_convention_wait_s, 0.0, kInf, "s");
  check.number("confidence.range_convention_share", k.range_convention_share, 0.0, 1.0);
  check.number("confidence.interference_enter_m", k.interference_enter_m, 0.0, kInf, "m");
  check.number("confidence.interference_exit_m", k.interference_exit_m, 0.0, kInf, "m");
  check.number("confidence.legs_crossed_rad", k.legs_crossed_rad, 0.0, kInf, "rad");
  check.whole("confidence.interference_blame_ancestors", k.interference_blame_ancestors, 0, kNoLimit);
  check.number("confidence.release_s", k.release_s, 0.0, kInf, "s");
  return check.problem();
}

template <class Components>
PipelineConfig PipelineModel<Components>::checked(const Settings& settings) {
  const std::string problem = settings.validate();
  if (!problem.empty()) throw Error("", 0, problem);
  return settings.to_config();
}

}  // namespace posegraft
