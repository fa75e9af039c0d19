// Pipeline: the whole method on real CMU clips that are not in the database.
//
// Protocol (also used by docs/pipeline.md): database = the project's sample clips
// minus the clip under test, CMU skeleton, 30 fps, mirrored; input = the held-out
// clip resampled to 30 fps (frame 0, the synthetic T-pose, dropped), with faults from
// eval::inject_faults. Error = mean joint position error (FK, metres) over the joints
// that carry data (fingers and eyes aside).
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/tools/metrics.hpp>
#include <posegraft/runtime/pipeline.hpp>

#include "pipeline_pool.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <vector>

using namespace posegraft;

namespace {

using pipeline_pool::HeldOut;
constexpr float kDeg = math::kPi / 180.f;

HeldOut make_held_out(const std::string& clip) {
  HeldOut h = pipeline_pool::make_held_out(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", clip);
  REQUIRE(!h.truth.frames.empty());
  return h;
}

}  // namespace

TEST_CASE("Clean motion passes through almost unchanged", "[pipeline]") {
  // Every sample clip in turn, held out of the database. Goal (issue 5): clean frames
  // changed by at most 5 mm on average.
  double sum = 0.0;
  long long frames = 0;
  for (const std::string& path : test_support::sorted_files(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", ".bvh")) {
    const std::string clip = std::filesystem::path(path).stem().string();
    HeldOut h = make_held_out(clip);
    const Skeleton& s = h.truth.skeleton;
    Pipeline<> pipeline(h.database, h.limits);
    double clip_sum = 0.0;
    Frame frame(s.joint_count());
    for (int f = 0; f < h.truth.frame_count(); ++f) {
      frame.time_s = f * h.truth.frame_time_s;
      frame.pose = h.truth.frames[static_cast<std::size_t>(f)];
      const PipelineOutput& out = pipeline.process(frame);
      CHECK_FALSE(out.legs_exchanged);
      clip_sum += eval::mean_joint_position_error_m(s, out.pose, frame.pose);
    }
    WARN(clip << ": clean frames changed by " << 1000.0 * clip_sum / h.truth.frame_count() << " mm on average");
    sum += clip_sum;
    frames += h.truth.frame_count();
  }
  const double mean_mm = 1000.0 * sum / static_cast<double>(frames);
  WARN("all clips: clean frames changed by " << mean_mm << " mm on average");
  CHECK(mean_mm <= 5.0);
}

TEST_CASE("Injected faults are repaired to at most 40% of the raw error", "[pipeline]") {
  // Every sample clip held out in turn, kSeeds fault sequences each (seed 20261213 +
  // 1000 k + the clip's index, k < kSeeds), all faulty frames pooled. One sequence per clip
  // is too small a sample: the figure depends on which fault types the draw happens to
  // hold (docs/pipeline.md: 33-79 % for single draws, while pools of 16 give 41-43 %).
  constexpr int kSeeds = 8;
  const pipeline_pool::Pool pool = pipeline_pool::run_pool(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", 20261213, kSeeds);
  for (const pipeline_pool::Sums& c : pool.clips)
    WARN(c.clip << ": faulty frames raw " << 1000 * c.raw << " mm-frames, repaired " << 1000 * c.repaired);
  const long long faulty_frames = pool.all.faulty_frames, clean_frames = pool.all.clean_frames;
  REQUIRE(faulty_frames > 0);
  const double raw_mm = pool.all.raw_mm(), ours_mm = pool.all.repaired_mm(), clean_mm = pool.all.clean_mm();
  WARN("faulty frames: " << faulty_frames << ", raw " << raw_mm << " mm, repaired " << ours_mm
                         << " mm (" << 100.0 * ours_mm / raw_mm << "%); clean frames: " << clean_frames << ", changed "
                         << clean_mm << " mm");
  // Issue 5's goal is ours <= 40% of raw; measured here: 38.3% (docs/pipeline.md; 37.8%
  // with seed base 1 and 16 draws, 43.3% with 4242). This bound guards the goal.
  CHECK(ours_mm <= 0.40 * raw_mm);
  CHECK(clean_mm <= 5.0);
  // The same frames without those whose truth lies in a defect of the raw CMU data (the
  // confidence tests' oracle; 05_08's capture flips, which the repair rightly refuses to
  // follow): measured 33.5 %, clean frames 0.67 mm. Both figures are reported; the bound on
  // all frames above stays the goal's check.
  const pipeline_pool::Figures& o = pool.all.outside_defects;
  REQUIRE(pool.all.defect_frames > 0);
  REQUIRE(o.faulty_frames + o.clean_frames + pool.all.defect_frames == faulty_frames + clean_frames);
  WARN("without the " << pool.all.defect_frames << " frames in a data defect: raw " << o.raw_mm() << " mm, repaired "
                      << o.repaired_mm() << " mm (" << 100.0 * o.repaired_mm() / o.raw_mm() << "%); clean frames changed "
                      << o.clean_mm() << " mm");
  CHECK(o.repaired_mm() <= 0.40 * o.raw_mm());
  CHECK(o.clean_mm() <= 5.0);
  // The defects are where the repair and the truth disagree: leaving them out must not
  // make the clean frames worse.
  CHECK(o.clean_mm() <= clean_mm);
  // By fault type (posegraft-pipeline-pool --by-fault-type): the types partition the faulty
  // frames, every type occurs in the pool, and a joint the sensor reports missing or
  // inferred is never passed through as confident.
  long long typed_frames = 0;
  double typed_raw = 0.0;
  for (int t = 0; t < eval::kFaultTypeCount; ++t) {
    const pipeline_pool::TypeFigures& f = pool.by_type[static_cast<std::size_t>(t)];
    INFO(eval::to_string(static_cast<eval::FaultType>(t)) << ": " << f.all.faulty_frames << " faulty frames, detected " << f.recall());
    CHECK(f.all.faulty_frames > 0);
    CHECK(f.detected_joint_frames <= f.corrupted_joint_frames);
    typed_frames += f.all.faulty_frames;
    typed_raw += f.all.raw;
  }
  CHECK(typed_frames == faulty_frames);
  CHECK(typed_raw == Approx(pool.all.raw).epsilon(1e-9));
  CHECK(pool.by_type[static_cast<std::size_t>(eval::FaultType::dropout)].recall() == 1.0);
  CHECK(pool.by_type[static_cast<std::size_t>(eval::FaultType::inferred_wrong)].recall() == 1.0);
}

namespace {

/// One fault type alone, injected into each of `clips` (held out of the database), run
/// through the default Pipeline and through one with `other`; mean joint position error
/// on the faulty frames. `each(faulty, default_out, other_out, frame)` sees every frame.
struct OneFaultRun {
  long long faulty = 0;
  double raw_mm = 0.0, default_mm = 0.0, other_mm = 0.0;
};
template <class Each>
OneFaultRun run_one_fault(eval::FaultType type, std::uint64_t seed, std::initializer_list<const char*> clips,
                          const PipelineConfig& other, Each each) {
  OneFaultRun r;
  for (const std::string clip : clips) {
    INFO(clip);
    HeldOut h = make_held_out(clip);
    const Skeleton& s = h.truth.skeleton;
    eval::FaultConfig faults;
    faults.events_per_second = 1.5;
    faults.enabled.fill(false);
    faults.enabled[static_cast<std::size_t>(type)] = true;
    const eval::FaultedSequence input = eval::inject_faults(h.truth, faults, seed);
    Pipeline<> a(h.database, h.limits), b(h.database, h.limits, other);
    for (std::size_t fu = 0; fu < input.frames.size(); ++fu) {
      const Pose& truth = h.truth.frames[static_cast<std::size_t>(input.truth_frame[fu])];
      const PipelineOutput& oa = a.process(input.frames[fu]);
      const PipelineOutput& ob = b.process(input.frames[fu]);
      bool is_faulty = false;
      for (int j = 0; j < s.joint_count(); ++j) is_faulty = is_faulty || input.corrupted[fu][static_cast<std::size_t>(j)];
      each(is_faulty, oa, ob, input.frames[fu]);
      if (!is_faulty) continue;
      ++r.faulty;
      r.raw_mm += 1000 * eval::mean_joint_position_error_m(s, input.frames[fu].pose, truth);
      r.default_mm += 1000 * eval::mean_joint_position_error_m(s, oa.pose, truth);
      r.other_mm += 1000 * eval::mean_joint_position_error_m(s, ob.pose, truth);
    }
  }
  REQUIRE(r.faulty > 0);
  r.raw_mm /= r.faulty;
  r.default_mm /= r.faulty;
  r.other_mm /= r.faulty;
  return r;
}

}  // namespace

TEST_CASE("A joint that is only noisy is replaced by its own low-passed measurement, not the database's", "[pipeline]") {
  // Jitter bursts alone: with PipelineConfig::noisy_smoothing_s (the default) the shaking
  // joints show their low-passed measurement, which repairs the bursts better than
  // database rotations (noisy_smoothing_s = 0, every low joint from the database).
  REQUIRE(PipelineConfig().noisy_smoothing_s > 0.f);
  PipelineConfig off;
  off.noisy_smoothing_s = 0.f;
  long long noisy = 0;
  const OneFaultRun r = run_one_fault(eval::FaultType::jitter_burst, 11, {"06_15", "13_30", "09_12"}, off,
                                      [&](bool, const PipelineOutput& a, const PipelineOutput& b, const Frame& f) {
                                        for (int j = 0; j < f.pose.joint_count; ++j) {
                                          const auto ju = static_cast<std::size_t>(j);
                                          // the labels do not depend on the option; a noisy joint is a low one
                                          CHECK(a.labels.noisy[ju] == b.labels.noisy[ju]);
                                          if (!a.labels.noisy[ju]) continue;
                                          CHECK(a.labels.label[ju] == Label::low);
                                          ++noisy;
                                        }
                                      });
  WARN("jitter bursts, " << r.faulty << " faulty frames: raw " << r.raw_mm << " mm, database " << r.other_mm
                         << " mm, low-passed measurement " << r.default_mm << " mm");
  CHECK(noisy > 0);
  CHECK(r.default_mm < 0.9 * r.other_mm);
  CHECK(r.default_mm < r.raw_mm);

  // The low-passed measurement alone (noisy_history_weight = 0) against the default, which
  // moves it half-way towards the stream's own best-matching earlier frame.
  REQUIRE(PipelineConfig().noisy_history_weight > 0.f);
  PipelineConfig alone;
  alone.noisy_history_weight = 0.f;
  const OneFaultRun h = run_one_fault(eval::FaultType::jitter_burst, 11, {"06_15", "13_30", "09_12"}, alone,
                                      [](bool, const PipelineOutput&, const PipelineOutput&, const Frame&) {});
  WARN("jitter bursts: low-passed measurement alone " << h.other_mm << " mm, with the history " << h.default_mm << " mm");
  CHECK(h.default_mm < h.other_mm);
}

TEST_CASE("A noisy joint's low-pass follows its noise and speed: less lag on a fast limb than one time constant", "[pipeline]") {
  // The forearm of a held-out clip shakes by +-12 degrees on alternate frames for 1 s,
  // once where it moves fastest and once where it moves least. Reference: the first-order
  // low-pass of the same measurements with the fixed time constant noisy_smoothing_s,
  // computed here by brute force (what the pipeline did before the time constant followed
  // the noise and the speed). On the fast limb the pipeline's estimate must lag less; on
  // the still one it must still average the noise out.
  HeldOut h = make_held_out("13_30");
  const Skeleton& s = h.truth.skeleton;
  const int j = s.index_of("rForeArm");
  REQUIRE(j >= 0);
  const auto ju = static_cast<std::size_t>(j);
  const int hand = s.index_of("rHand");  // not shaken; low only under the forearm
  REQUIRE(hand >= 0);
  const auto hu = static_cast<std::size_t>(hand);
  const std::vector<Frame> clean = confidence_test::to_frames(h.truth);
  const int n = static_cast<int>(clean.size()), burst = 30;
  REQUIRE(n > 4 * burst);
  // the 1-s windows (after the first second) where the forearm turns fastest and least
  double fastest = -1.0, least = 1e9;
  int fast_at = 0, still_at = 0;
  for (int t0 = 30; t0 + burst < n; ++t0) {
    double turned = 0.0;
    for (int t = t0; t < t0 + burst; ++t)
      turned += math::geodesic_angle(clean[static_cast<std::size_t>(t - 1)].pose.local_rotations[ju], clean[static_cast<std::size_t>(t)].pose.local_rotations[ju]);
    if (turned > fastest) fastest = turned, fast_at = t0;
    if (turned < least) least = turned, still_at = t0;
  }
  REQUIRE(fastest > 10.0 * least);
  PipelineConfig config;  // the estimate alone: no history blended in
  config.history_frames = 0;
  config.noisy_history_weight = 0.f;
  const float tau = config.noisy_smoothing_s;
  REQUIRE(tau > 0.f);
  for (const int at : {fast_at, still_at}) {
    INFO((at == fast_at ? "fast" : "still") << " window from frame " << at << " (" << (at == fast_at ? fastest : least) / burst * 30.0
                                            << " rad/s)");
    std::vector<Frame> frames = clean;
    const glm::vec3 axis = glm::normalize(glm::vec3(0.3f, 0.2f, 1.f));
    for (int t = at; t < at + burst; ++t)
      frames[static_cast<std::size_t>(t)].pose.local_rotations[ju] = math::normalize_or_identity(
          frames[static_cast<std::size_t>(t)].pose.local_rotations[ju] * math::from_axis_angle(axis, (t % 2 ? 12.f : -12.f) * kDeg));
    Pipeline<> p(h.database, h.limits, config);
    glm::quat reference = frames[0].pose.local_rotations[ju];
    double ours = 0.0, fixed = 0.0, raw = 0.0, hand_moved = 0.0;
    int counted = 0, noisy_since = -1, hand_under = 0;
    for (int t = 0; t < n; ++t) {
      const Frame& f = frames[static_cast<std::size_t>(t)];
      const PipelineOutput& o = p.process(f);
      if (t > 0) reference = math::slerp(reference, f.pose.local_rotations[ju], 1.f - std::exp(-static_cast<float>(f.time_s - frames[static_cast<std::size_t>(t - 1)].time_s) / tau));
      if (!o.labels.noisy[ju]) continue;
      if (noisy_since < 0) noisy_since = t;
      if (t < noisy_since + 5 || t >= at + burst) continue;  // after the fade into the estimate (crossfade_s)
      const glm::quat& truth = h.truth.frames[static_cast<std::size_t>(t)].local_rotations[ju];
      if (o.labels.label[hu] == Label::low && o.labels.decided_by[hu] == Cue::hierarchy) {
        hand_moved += math::geodesic_angle(o.pose.local_rotations[hu], f.pose.local_rotations[hu]);
        ++hand_under;
      }
      ours += math::geodesic_angle(o.pose.local_rotations[ju], truth);
      fixed += math::geodesic_angle(reference, truth);
      raw += math::geodesic_angle(f.pose.local_rotations[ju], truth);
      ++counted;
    }
    REQUIRE(counted >= 10);
    WARN((at == fast_at ? "fast" : "still") << " forearm, " << counted << " noisy frames: raw " << raw / counted / kDeg << " deg, one time constant "
                                            << fixed / counted / kDeg << ", the pipeline " << ours / counted / kDeg);
    CHECK(ours < raw);
    // the hand below, low only under the forearm, keeps (nearly) its measurement: its own
    // low-pass, not a database hand
    REQUIRE(hand_under >= 10);
    WARN("hand under the noisy forearm: " << hand_moved / hand_under / kDeg << " deg from its measurement");
    CHECK(hand_moved / hand_under < 1.0 * kDeg);
    if (at == fast_at) {
      CHECK(ours < 0.9 * fixed);
    } else {
      CHECK(ours < 0.5 * raw);
    }
  }
}

TEST_CASE("Swapped legs are exchanged back instead of replaced from the database", "[pipeline]") {
  // Leg swaps alone: with PipelineConfig::undo_leg_swap (the default) the measured legs
  // with their labels exchanged back repair the swap better than database legs; clean
  // frames are never exchanged.
  REQUIRE(PipelineConfig().undo_leg_swap);
  PipelineConfig off;
  off.undo_leg_swap = false;
  long long exchanged_faulty = 0, exchanged_clean = 0;
  const OneFaultRun r = run_one_fault(eval::FaultType::left_right_swap, 5, {"07_12", "13_30", "09_12"}, off,
                                      [&](bool faulty, const PipelineOutput& a, const PipelineOutput& b, const Frame&) {
                                        CHECK_FALSE(b.legs_exchanged);
                                        (faulty ? exchanged_faulty : exchanged_clean) += a.legs_exchanged;
                                      });
  WARN("leg swaps, " << r.faulty << " faulty frames (" << exchanged_faulty << " exchanged back, " << exchanged_clean
                     << " clean frames exchanged): raw " << r.raw_mm << " mm, database " << r.other_mm << " mm, exchanged back "
                     << r.default_mm << " mm");
  CHECK(exchanged_faulty > r.faulty / 2);
  CHECK(exchanged_clean == 0);
  CHECK(r.default_mm < 0.5 * r.other_mm);
}

TEST_CASE("Knees and elbows bent backwards are low by their hinge bend, the elbows behind the convention gate", "[pipeline]") {
  // Hyperextensions alone: with PipelineConfig::knee_bend_test and elbow_bend_test (the
  // defaults) the range-of-motion cue judges the knees' and the elbows' hinge bend (and
  // nothing else; the elbows behind the per-stream convention gate), so a knee or elbow
  // bent backwards is low and replaced; without both the range-of-motion cue is off.
  REQUIRE(PipelineConfig().knee_bend_test);
  REQUIRE(PipelineConfig().elbow_bend_test);
  REQUIRE_FALSE(PipelineConfig().confidence.range_of_motion_enabled);
  PipelineConfig off, knees_only;
  off.knee_bend_test = false;
  off.elbow_bend_test = false;
  knees_only.elbow_bend_test = false;
  const HeldOut h = make_held_out("13_30");
  const Pipeline<> p(h.database, h.limits);
  // The config is kept as given: the cue stays off there ...
  CHECK_FALSE(p.config().confidence.range_of_motion_enabled);
  CHECK(p.config().confidence.range_of_motion_joints == PipelineConfig().confidence.range_of_motion_joints);
  // ... and what runs is stage 1's own: the cue on, bend only, for exactly the knees and
  // the elbows, the elbows gated.
  const ConfidenceConfig& c = p.confidence().config();
  CHECK(c.range_of_motion_enabled);
  CHECK(c.range_of_motion_hinge_bend_only);
  const Skeleton& s = h.database.skeleton();
  const auto is_knee = [&](int j) { return s.joint_name(j) == "lShin" || s.joint_name(j) == "rShin"; };  // the CMU rig's knees
  const auto is_elbow = [&](int j) { return s.joint_name(j) == "lForeArm" || s.joint_name(j) == "rForeArm"; };
  for (int j = 0; j < s.joint_count(); ++j) {
    INFO(s.joint_name(j));
    CHECK(c.range_of_motion_joints[static_cast<std::size_t>(j)] == (is_knee(j) || is_elbow(j)));
    CHECK(c.range_of_motion_convention_gated[static_cast<std::size_t>(j)] == is_elbow(j));
    CHECK(c.range_of_motion_hyperextension_only[static_cast<std::size_t>(j)] == is_elbow(j));
  }
  CHECK_FALSE(Pipeline<>(h.database, h.limits, off).confidence().config().range_of_motion_enabled);
  const ConfidenceConfig k = Pipeline<>(h.database, h.limits, knees_only).confidence().config();
  for (int j = 0; j < s.joint_count(); ++j) CHECK(k.range_of_motion_joints[static_cast<std::size_t>(j)] == is_knee(j));

  long long knee_low = 0, elbow_low = 0, other_low = 0;
  const OneFaultRun r = run_one_fault(eval::FaultType::hyperextension, 3, {"13_30", "09_12", "06_15"}, off,
                                      [&](bool, const PipelineOutput& a, const PipelineOutput& b, const Frame& f) {
                                        for (int j = 0; j < f.pose.joint_count; ++j) {
                                          const auto ju = static_cast<std::size_t>(j);
                                          CHECK(b.labels.decided_by[ju] != Cue::range_of_motion);
                                          if (a.labels.decided_by[ju] != Cue::range_of_motion) continue;
                                          ++(is_knee(j) ? knee_low : is_elbow(j) ? elbow_low : other_low);
                                        }
                                      });
  const OneFaultRun e = run_one_fault(eval::FaultType::hyperextension, 3, {"13_30", "09_12", "06_15"}, knees_only,
                                      [](bool, const PipelineOutput&, const PipelineOutput&, const Frame&) {});
  WARN("hyperextensions, " << r.faulty << " faulty frames (joint-frames low by range of motion: knees " << knee_low
                           << ", elbows " << elbow_low << "): raw " << r.raw_mm << " mm, without the tests " << r.other_mm
                           << " mm, knees alone " << e.other_mm << " mm, knees and elbows " << r.default_mm << " mm");
  CHECK(knee_low > 0);
  CHECK(elbow_low > 0);
  CHECK(other_low == 0);
  CHECK(r.default_mm < 0.8 * r.other_mm);
  CHECK(e.default_mm < 0.97 * e.other_mm);  // the elbows' share: measured 5.41 against 5.83 mm
}

TEST_CASE("The blended database matches lie apart in time: the greedy choice from Eq. 1's best eight", "[pipeline]") {
  // Until the first frame that searches, the default pipeline and one that keeps Eq. 1's
  // eight best matches as they come (top_k 8, no separation) see the same input and give
  // the same output, so on that frame their queries are equal: the default's matches must
  // be the greedy choice from the other's eight. On every frame after it the default's
  // matches are ascending and pairwise more than match_separation_samples successor steps
  // apart.
  const PipelineConfig defaults;
  REQUIRE(defaults.search_top_k == 8);
  REQUIRE(defaults.match_separation_samples > 1);
  PipelineConfig all8;
  all8.top_k = 8;
  all8.search_top_k = 8;
  all8.match_separation_samples = 0;
  HeldOut h = make_held_out("13_30");
  eval::FaultConfig faults;
  faults.events_per_second = 1.5;
  const eval::FaultedSequence input = eval::inject_faults(h.truth, faults, 5);
  Pipeline<> a(h.database, h.limits), b(h.database, h.limits, all8);
  CHECK(a.config().search_top_k == 8);
  auto steps_below = [&](int from, int to, int steps) {
    for (int s = from, i = 0; i < steps && s >= 0; ++i, s = h.database.successor(s))
      if (s == to) return true;
    return false;
  };
  const int sep = defaults.match_separation_samples;
  bool first = true;
  int searched = 0, thinned = 0;
  for (const Frame& f : input.frames) {
    const PipelineOutput& oa = a.process(f);
    const PipelineOutput& ob = b.process(f);
    if (oa.match_count == 0) continue;
    ++searched;
    REQUIRE(oa.match_count <= defaults.top_k);
    for (int i = 1; i < oa.match_count; ++i) {
      const Match& m = oa.matches[static_cast<std::size_t>(i)];
      CHECK(m.cost >= oa.matches[static_cast<std::size_t>(i) - 1].cost);
      for (int k = 0; k < i; ++k) {
        const int other = oa.matches[static_cast<std::size_t>(k)].sample;
        CHECK_FALSE(steps_below(m.sample, other, sep));
        CHECK_FALSE(steps_below(other, m.sample, sep));
      }
    }
    if (!first) continue;
    first = false;
    REQUIRE(ob.match_count == 8);
    std::vector<int> want;  // the greedy reference over b's eight
    for (int i = 0; i < ob.match_count && static_cast<int>(want.size()) < defaults.top_k; ++i) {
      const int s = ob.matches[static_cast<std::size_t>(i)].sample;
      bool near = false;
      for (int w : want) near = near || steps_below(s, w, sep) || steps_below(w, s, sep);
      if (!near) want.push_back(s);
    }
    REQUIRE(oa.match_count == static_cast<int>(want.size()));
    for (int i = 0; i < oa.match_count; ++i) CHECK(oa.matches[static_cast<std::size_t>(i)].sample == want[static_cast<std::size_t>(i)]);
    CHECK(oa.matches[0].sample == ob.matches[0].sample);
    for (int i = 0; i < defaults.top_k; ++i)
      thinned += std::find(want.begin(), want.end(), ob.matches[static_cast<std::size_t>(i)].sample) == want.end();
  }
  CHECK(searched > 100);
  WARN("first searching frame: " << thinned << " of Eq. 1's best four replaced by matches further apart");
}

TEST_CASE("Folded and frozen limbs take the stream's own earlier poses when they match better than the database", "[pipeline]") {
  // Folds and freezes alone (the measurement holds nothing of the truth): with
  // PipelineConfig::history_frames (the default) a replaced joint may come from the
  // clip's own earlier frames in which every joint was trusted; with 0, from the
  // database alone (the paper's method).
  REQUIRE(PipelineConfig().history_frames > 0);
  PipelineConfig off;
  off.history_frames = 0;
  for (const eval::FaultType type : {eval::FaultType::fold_into_body, eval::FaultType::frozen}) {
    INFO(eval::to_string(type));
    long long from_history = 0;
    const OneFaultRun r = run_one_fault(type, 3, {"06_15", "13_30", "09_12"}, off,
                                        [&](bool, const PipelineOutput& a, const PipelineOutput& b, const Frame&) {
                                          CHECK_FALSE(b.from_history);
                                          if (!a.from_history) return;
                                          ++from_history;
                                          bool any_low = false;  // the history only serves joints to be replaced
                                          for (int j = 0; j < a.pose.joint_count; ++j)
                                            any_low = any_low || a.labels.label[static_cast<std::size_t>(j)] != Label::confident;
                                          CHECK(any_low);
                                        });
    WARN(eval::to_string(type) << ", " << r.faulty << " faulty frames (" << from_history << " frames from the history): raw "
                               << r.raw_mm << " mm, database alone " << r.other_mm << " mm, with the history " << r.default_mm
                               << " mm");
    CHECK(from_history > 0);
    CHECK(r.default_mm < r.other_mm);
  }
}

TEST_CASE("A joint the sensor reports lost keeps the history's frames up to its loss", "[pipeline]") {
  // When a joint turns low, the stream's history takes back its trust in the frames in which
  // the fault may already have begun unseen: frozen_s for a fault seen late (a freeze), none
  // for one seen at its first frame (the sensor's report; a jump). Constructed stream: every
  // joint turns steadily (so every frame differs and the newest frames match best), the left
  // upper arm at 1 rad/s; from frame `lost` on the sensor reports it missing. With the fade
  // and the filter off the output shows the replacement itself: on every frame of the loss
  // the history's frame just before it, not one frozen_s (6 frames, 11 degrees of the arm's
  // turn) older (the trust is taken back at the end of the loss's first frame).
  HeldOut h = make_held_out("13_26");
  const Skeleton& s = h.truth.skeleton;
  const int arm = s.index_of("lShldr");
  REQUIRE(arm >= 0);
  PipelineConfig config;
  config.integrator.fade_in_s = 0.f;
  config.integrator.smoothing_s = 0.f;
  config.knee_bend_test = false;  // the constructed poses are not a person's
  config.elbow_bend_test = false;
  Pipeline<> pipeline(h.database, h.limits, config);
  const double dt = 1.0 / 30.0;
  auto pose_at = [&](int f) {
    Pose p(s.joint_count());
    for (int j = 0; j < s.joint_count(); ++j) {
      const glm::vec3 axis = glm::normalize(glm::vec3(std::sin(1.7f * j), std::cos(0.9f * j), 0.5f));
      const float rate = j == arm ? 1.f : 0.1f;  // rad/s
      p.local_rotations[static_cast<std::size_t>(j)] = math::from_axis_angle(axis, rate * static_cast<float>(f * dt));
    }
    return p;
  };
  const int lost = 45;
  Frame frame(s.joint_count());
  for (int f = 0; f <= lost + 3; ++f) {
    frame.time_s = f * dt;
    frame.pose = pose_at(f);
    if (f >= lost) frame.state[static_cast<std::size_t>(arm)] = JointState::missing;
    const PipelineOutput& out = pipeline.process(frame);
    if (f < lost) {
      CHECK(out.labels.label[static_cast<std::size_t>(arm)] == Label::confident);
      continue;
    }
    INFO("frame " << f << ", " << f - lost << " after the loss");
    REQUIRE(out.labels.decided_by[static_cast<std::size_t>(arm)] == Cue::sensor);
    REQUIRE(out.from_history);
    const glm::quat shown = out.pose.local_rotations[static_cast<std::size_t>(arm)];
    const float to_last = math::geodesic_angle(shown, pose_at(lost - 1).local_rotations[static_cast<std::size_t>(arm)]);
    const float to_old = math::geodesic_angle(shown, pose_at(lost - 6).local_rotations[static_cast<std::size_t>(arm)]);
    INFO("degrees from the frame before the loss " << to_last * 180.f / math::kPi << ", from frozen_s before " << to_old * 180.f / math::kPi);
    CHECK(to_last < 1.f * math::kPi / 180.f);
    CHECK(to_old > 8.f * math::kPi / 180.f);
  }
}

TEST_CASE("A limb that follows the other roll convention takes the database's rotations turned into it", "[pipeline]") {
  // CMU 13_18 and 01_01 roll the upper arm by half a turn and bend the elbow the other way:
  // every joint centre as in the database's convention, every local rotation of the arm
  // different. Constructed here from a held-out clip: its left arm turned into the other
  // convention (upper arm * half turn about its bone, forearm conjugated, hand turned
  // back), then the forearm and hand lost for 1.5 s twice. The pipeline finds the
  // convention from the stream (the elbow reads bent backwards in its confident frames)
  // and grafts the database's forearm turned into it; without, the database's forearm
  // under the measured upper arm points elsewhere.
  HeldOut h = make_held_out("13_26");
  const Skeleton& s = h.truth.skeleton;
  const int hinge = s.index_of("lForeArm"), child = s.index_of("lHand");
  const std::vector<LimbTurn> turns = find_limb_turns(s);
  CHECK(turns.size() == 4);  // both arms and both legs, as on the layouts
  CHECK(find_limb_turns(layouts::kinect_v2()).size() == 4);
  const auto arm = std::find_if(turns.begin(), turns.end(), [&](const LimbTurn& t) { return t.hinge == hinge; });
  REQUIRE(arm != turns.end());
  CHECK(arm->upper == s.index_of("lShldr"));
  CHECK(arm->child == child);
  const std::size_t n = std::min<std::size_t>(h.truth.frames.size(), 360);  // 12 s
  std::vector<GlobalPose> truth_fk(n);
  std::vector<Frame> plain(n, Frame(s.joint_count())), other(n, Frame(s.joint_count()));
  const auto lost = [](std::size_t f) { return (f >= 120 && f < 165) || (f >= 240 && f < 285); };
  GlobalPose g;
  float moved = 0.f;
  for (std::size_t f = 0; f < n; ++f) {
    const Pose& p = h.truth.frames[f];
    forward_kinematics(s, p, truth_fk[f]);
    for (Frame* fr : {&plain[f], &other[f]}) {
      fr->time_s = static_cast<double>(f) / 30.0;
      fr->pose = p;
    }
    turn_limb(*arm, other[f].pose);
    forward_kinematics(s, other[f].pose, g);
    for (int j = 0; j < s.joint_count(); ++j)
      moved = std::max(moved, glm::length(g.positions_m[static_cast<std::size_t>(j)] - truth_fk[f].positions_m[static_cast<std::size_t>(j)]));
    if (lost(f))
      for (Frame* fr : {&plain[f], &other[f]})
        for (int j : {hinge, child}) {
          fr->state[static_cast<std::size_t>(j)] = JointState::missing;
          fr->pose.local_rotations[static_cast<std::size_t>(j)] = math::identity();
        }
  }
  CHECK(moved < 1e-4f);  // the other convention moves no joint centre
  PipelineConfig stored;
  stored.follow_limb_conventions = false;
  const auto run = [&](const std::vector<Frame>& frames, const PipelineConfig& config, bool& other_found) {
    Pipeline<> pipeline(h.database, h.limits, config);
    double sum = 0.0;
    int count = 0;
    other_found = false;
    for (std::size_t f = 0; f < n; ++f) {
      const PipelineOutput& out = pipeline.process(frames[f]);
      if (f == 90) other_found = pipeline.follows_other_convention(hinge);  // found before the first loss
      if (!lost(f)) continue;
      forward_kinematics(s, out.pose, g);
      for (int j : {child, s.find("lFingers")}) {
        if (j < 0) continue;
        sum += glm::length(g.positions_m[static_cast<std::size_t>(j)] - truth_fk[f].positions_m[static_cast<std::size_t>(j)]);
        ++count;
      }
    }
    return 1000.0 * sum / count;
  };
  bool found_plain = true, found_other = false, found_stored = true;
  const double plain_mm = run(plain, PipelineConfig(), found_plain);
  const double other_mm = run(other, PipelineConfig(), found_other);
  const double stored_mm = run(other, stored, found_stored);
  WARN("hand over the losses: the database's convention " << plain_mm << " mm, the other convention " << other_mm
                                                          << " mm, its rotations as stored " << stored_mm << " mm");
  CHECK_FALSE(found_plain);
  CHECK(found_other);
  CHECK_FALSE(found_stored);
  CHECK(other_mm < 0.5 * stored_mm);
  CHECK(std::abs(other_mm - plain_mm) < 0.05 * plain_mm + 1.0);  // as if the stream followed the database's
}

namespace {
// 13_30 held out with dense faults (1.5 events per second, seed 7): the work-limit tests' input.
eval::FaultedSequence dense_faults(const HeldOut& h) {
  eval::FaultConfig faults;
  faults.events_per_second = 1.5;
  return eval::inject_faults(h.truth, faults, 7);
}
}  // namespace

TEST_CASE("PipelineConfig::search_work_limit cuts the search and the output says so", "[pipeline]") {
  HeldOut h = make_held_out("13_30");
  const eval::FaultedSequence input = dense_faults(h);
  PipelineConfig exhaustive, limited;
  exhaustive.search_work_limit = 0;
  limited.search_work_limit = 1;
  Pipeline<> exact(h.database, h.limits, exhaustive), cut(h.database, h.limits, limited);
  int searched = 0, reported_cut = 0;
  for (const Frame& f : input.frames) {
    const PipelineOutput& e = exact.process(f);
    CHECK(e.search_complete);  // 0: the exact argmin on every frame
    const PipelineOutput& c = cut.process(f);
    if (c.match_count == 0) {
      CHECK(c.search_complete);  // no search, nothing cut
      continue;
    }
    ++searched;
    reported_cut += !c.search_complete;
    for (int j = 0; j < c.pose.joint_count; ++j) CHECK(math::is_unit(c.pose.local_rotations[static_cast<std::size_t>(j)], 1e-4f));
  }
  REQUIRE(searched > 0);
  CHECK(reported_cut == searched);  // one unit of work never proves an answer on this database
}

TEST_CASE("Pipeline::set_search_stats counts the search's work; the default bounds it per frame", "[pipeline]") {
  HeldOut h = make_held_out("13_30");
  const eval::FaultedSequence input = dense_faults(h);
  PipelineConfig exhaustive;
  exhaustive.search_work_limit = 0;
  Pipeline<> exact(h.database, h.limits, exhaustive), bounded(h.database, h.limits);  // bounded: the default config
  const long long limit = bounded.config().search_work_limit;
  REQUIRE(limit > 0);
  SearchStats exact_stats, bounded_stats;
  exact.set_search_stats(&exact_stats);
  bounded.set_search_stats(&bounded_stats);
  auto work = [](const SearchStats& now, const SearchStats& before) {
    return now.boxes - before.boxes + now.rows - before.rows + now.row_bounds - before.row_bounds;
  };
  int searched = 0, exact_over_limit = 0, bounded_cut = 0;
  long long bounded_max = 0;
  for (const Frame& f : input.frames) {
    const SearchStats exact_before = exact_stats, bounded_before = bounded_stats;
    const PipelineOutput& e = exact.process(f);
    const long long exact_work = work(exact_stats, exact_before);
    if (e.match_count == 0) {
      CHECK(exact_work == 0);  // no search this frame
    } else {
      ++searched;
      CHECK(exact_stats.rows > exact_before.rows);  // at least the answer's row distance
      CHECK(exact_work < h.database.sample_count());  // the box tree prunes (brute force would compute every row)
      exact_over_limit += exact_work > 2 * (limit + 16);
    }
    const PipelineOutput& b = bounded.process(f);
    const long long bounded_work = work(bounded_stats, bounded_before);
    if (b.match_count == 0) CHECK(bounded_work == 0);
    bounded_max = std::max(bounded_max, bounded_work);
    // The limit counts hints, box bounds and a leaf's rows, checked before each node; the
    // counters add a row's byte bound and its distance separately, so they count at least
    // what the limit counts and at most twice that.
    if (!b.search_complete) CHECK(bounded_work >= limit);
    bounded_cut += !b.search_complete;
  }
  REQUIRE(searched > 0);
  WARN(searched << " searching frames: exact, " << exact_over_limit << " of them above twice the limit " << limit
                << "; bounded, " << bounded_cut << " cut, at most " << bounded_max << " units");
  CHECK(exact_over_limit > 0);  // the input has frames the limit cuts
  CHECK(bounded_cut > 0);
  CHECK(bounded_max <= 2 * (limit + 16));  // one node past the limit at most (16 children or a leaf's 8 rows)
  // detached: no further counting
  exact.set_search_stats(nullptr);
  const SearchStats frozen = exact_stats;
  exact.reset();
  for (const Frame& f : input.frames) exact.process(f);
  CHECK(exact_stats.boxes == frozen.boxes);
  CHECK(exact_stats.rows == frozen.rows);
}

TEST_CASE("A twist flip keeps the measured bone directions: joint centres stay within 5 mm", "[pipeline]") {
  // A tracker turns a bone's roll by 170 degrees for 1.5 s while the person moves on, in
  // either model: (local) the joint's local rotation turned about its bone, the children
  // as they were; (global) the bone's global orientation turned, so the child's local
  // rotation is turned back and every joint centre stays where it was (a Kinect's twist
  // flip). The flip is repaired in place (ConfidenceLabels::flipped): the roll turned
  // back, the measured bone direction and the motion since kept. Goal (issue 21): joint
  // centres within 5 mm; holding or a database rotation moves them by centimetres.
  HeldOut h = make_held_out("13_26");
  const Skeleton& s = h.truth.skeleton;
  const int arm = s.index_of("lShldr"), fore = s.index_of("lForeArm");
  REQUIRE(arm >= 0);
  REQUIRE(fore >= 0);
  const glm::quat flip = math::from_axis_angle(bone_axis(s, arm), 170.f * math::kPi / 180.f);
  const int first = 60, last = first + static_cast<int>(std::lround(1.5 / h.truth.frame_time_s));
  REQUIRE(last + 30 < h.truth.frame_count());
  struct Run {
    double mean_mm = 0.0, worst_mm = 0.0;
    int flipped = 0;
  };
  // the clip with the flip, from `first` on scored against the truth
  auto run = [&](Pipeline<>& pipeline, bool global) {
    Frame frame(s.joint_count());
    Run r;
    for (int f = 0; f < last + 30; ++f) {
      const Pose& truth = h.truth.frames[static_cast<std::size_t>(f)];
      frame.time_s = f * h.truth.frame_time_s;
      frame.pose = truth;
      if (f >= first && f < last) {
        glm::quat& q = frame.pose.local_rotations[static_cast<std::size_t>(arm)];
        q = math::normalize_or_identity(q * flip);
        if (global) {
          glm::quat& c = frame.pose.local_rotations[static_cast<std::size_t>(fore)];
          c = math::normalize_or_identity(glm::conjugate(flip) * c);
        }
      }
      const PipelineOutput& out = pipeline.process(frame);
      if (f < first) continue;
      r.flipped += f < last && out.labels.flipped[static_cast<std::size_t>(arm)];
      const double mm = 1000.0 * eval::mean_joint_position_error_m(s, out.pose, truth);
      r.mean_mm += mm / (last + 30 - first);
      r.worst_mm = std::max(r.worst_mm, mm);
    }
    return r;
  };
  for (const bool global : {false, true}) {
    INFO((global ? "global" : "local") << " flip model");
    Pipeline<> pipeline(h.database, h.limits);
    const Run r = run(pipeline, global);
    WARN((global ? "global" : "local") << " flip model: joint centres " << r.mean_mm << " mm on average, at worst " << r.worst_mm << " mm");
    CHECK(r.flipped == last - first);  // repaired in place from the flip to its undo
    CHECK(r.mean_mm < 5.0);
    CHECK(r.worst_mm < 15.0);
    // PipelineConfig::turn_flips_back = false (Settings::paper()): the flipped joint from the
    // database, as the paper replaces any low joint: the joint centres move by centimetres
    PipelineConfig paper;
    paper.turn_flips_back = false;
    Pipeline<> replaced(h.database, h.limits, paper);
    const Run p = run(replaced, global);
    WARN("turn_flips_back = false: joint centres " << p.mean_mm << " mm on average");
    CHECK(p.mean_mm > 2.0 * r.mean_mm);
  }
}
