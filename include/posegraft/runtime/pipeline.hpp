// posegraft/runtime/pipeline.hpp -- the whole method per frame: label, search, compose, integrate.
//
//   PipelineModel<> model(database, LimitTable::defaults_for(database.skeleton()));  // setup, once
//   std::vector<Pipeline<>> people;                          // one Pipeline per tracked person
//   for (int i = 0; i < 6; ++i) people.emplace_back(model);  // all share the model's search index
//   for (each sensor frame of person i) {
//     const PipelineOutput& out = people[i].process(frame);  // no allocation, no throw
//     apply(out.pose);                                       // local rotations + root translation
//   }
//
// PipelineModel holds what every tracked person shares and nobody changes -- the
// database (borrowed), the limits, the body model, the checked configuration and ONE
// search index -- so that N people cost one index, not N. A Pipeline holds only one
// person's per-frame state. Pipeline(database, limits, config) still works: it builds a
// model of its own.
//
// process(frame):
//   1. JointConfidence labels every joint confident / low / missing (the four cues
//      and the sensor's own state; joint_confidence.hpp).
//   2. Joints with an estimate from their own measurement: a noisy joint (a jitter
//      burst) its low-passed value; swapped legs the legs with their labels exchanged
//      back (limbs.hpp), when that uncrosses them and is closer to the previous output.
//   3. ReplacementSolver runs Eq. 1 over the PoseDatabase with the confident joints
//      (and the estimates of step 2) and the previous OUTPUT pose as r_{t-1}, and
//      returns the top-k matches; skipped when step 2 covered every low joint.
//   4. The replacement for every other non-confident joint is the cost-weighted blend
//      of the top-k matches (Eq. 2 per match, averaged); the single matches follow as
//      fallbacks for the Integrator's self-penetration check. When a frame of the
//      stream's own history (stream_history.hpp: the last frames in which every joint
//      was trusted) matches the confident joints more closely than the best database
//      sample, its rotations are the replacement instead, and noisy joints' low-passed
//      values move half-way towards them.
//   5. The Integrator cross-fades, smooths, clamps into the LimitTable and keeps
//      every confident joint exactly as measured (integrator.hpp).
//
// Components: the stage types come from a Components struct, so each stage (Confidence,
// Solver, Integrator) can be replaced alone by a user type with the members the pipeline
// calls (docs/api.md, "Replacing a stage", lists them; a Solver also names its search
// policy, `SearchType`, and is constructed from the database and a shared index). Limits
// is read by Confidence and Integrator and is replaced with them; Body is not read.
//
//   struct MyComponents : posegraft::DefaultComponents {
//     using Solver = posegraft::ReplacementSolver<posegraft::BruteForceSearch>;
//   };
//   posegraft::Pipeline<MyComponents> pipeline(database, limits);
//
// Bad input is never an error here: a frame with the wrong joint count, NaN or zero
// quaternions or a broken time step yields labels (missing / low) and a valid pose.
//
// Thread safety: a PipelineModel is immutable after construction; any number of
// threads may read it and build or run pipelines from it at once. Copies of a model
// share its state, and every Pipeline keeps that state alive (a shared_ptr), so a model
// object may go out of scope before its pipelines; the Database must outlive them all.
// A Pipeline serves one stream (it keeps the previous output, filter and warm-start
// state): process() and reset() must not run concurrently on the same object, while
// different pipelines run freely in different threads. Pipelines are movable (e.g.
// into a std::vector), not copyable; a moved-from pipeline may only be destroyed or
// assigned to.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/runtime/body_model.hpp"
#include "posegraft/runtime/integrator.hpp"
#include "posegraft/runtime/joint_confidence.hpp"
#include "posegraft/runtime/limb_conventions.hpp"
#include "posegraft/runtime/limbs.hpp"
#include "posegraft/runtime/limit_table.hpp"
#include "posegraft/runtime/replacement_solver.hpp"
#include "posegraft/runtime/stream_history.hpp"
#include "posegraft/setup/pose_database.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace posegraft {

struct Settings;  // settings.hpp: the user's surface over PipelineConfig

/// The stage types a Pipeline is made of; derive and override to replace one (the
/// members each needs: docs/api.md, "Replacing a stage").
struct DefaultComponents {
  using Limits = LimitTable;
  using Body = CapsuleBody;
  using Database = PoseDatabase;
  using Confidence = JointConfidence<LimitTable>;
  using Solver = ReplacementSolver<>;
  using Integrator = posegraft::Integrator<LimitTable, CapsuleBody>;
};

/// The expert layer: every threshold of every stage, for research and ablations. Most
/// users edit Settings (settings.hpp) instead, which maps onto these fields. The
/// constructors check it (validate()) and never clamp or rewrite it.
struct PipelineConfig {
  /// Stage 1's thresholds. One default differs from a stand-alone JointConfidence:
  /// the range-of-motion cue is OFF (confidence.range_of_motion_enabled = false) except
  /// for the knees' bend (knee_bend_test below), a measured choice: on motion of people
  /// the database does not hold, their clean joints leave limits learned from others
  /// (ankles, hips, the spine of a bend-over) far more often than a tracker's broken
  /// rotations do, and each such flag hands a correctly measured joint to the database
  /// (the figures: docs/evaluation.md, "posegraft with the range-of-motion cue on"). The
  /// LimitTable still bounds every replaced joint (Integrator) and the cue can be switched on.
  ConfidenceConfig confidence;
  /// While the range-of-motion cue is off (confidence.range_of_motion_enabled false, the
  /// default), judge the knees anyway, by their hinge bend alone
  /// (ConfidenceConfig::range_of_motion_hinge_bend_only): a knee bent backwards past the
  /// LimitTable's hyperextension tolerance is low. The knees are the legs' hinges
  /// (find_limbs). Knees are the one joint whose hinge reading holds on all the shared CMU
  /// clips; the elbows' does not (two clips whose upper arms are rolled by half a turn read
  /// bent backwards in every frame: docs/confidence.md, "Hinge bend only"). Measured in
  /// docs/pipeline.md, "Knees bent backwards". The Pipeline's confidence().config() shows the cue
  /// on, bend only, for the knees alone.
  bool knee_bend_test = true;
  /// With knee_bend_test's conditions, judge the elbows (the arms' hinges) too, by the
  /// backward side of their bend alone (ConfidenceConfig::range_of_motion_hyperextension_only:
  /// clean motion folds elbows past their 150 degree flexion limit), and behind
  /// ConfidenceConfig's per-stream convention gate
  /// (range_of_motion_convention_gated): not in the stream's first 2 s, and never if an
  /// elbow had read bent backwards in 20 % of those frames (a rig convention such as the
  /// half-turn upper-arm roll of CMU 01_01 / 13_18, not a tracking fault) or later reads so
  /// for longer than a fault lasts. Measured in docs/pipeline.md, "Elbows bent backwards".
  bool elbow_bend_test = true;
  ReplacementWeights weights;
  IntegratorConfig integrator;
  /// Matches returned by Eq. 1 and blended into the replacement (1..kMaxTopK).
  int top_k = 4;
  /// Blend weight of match i: exp(-(cost_i - cost_0) / (blend_softness * cost_0 + 1e-3)).
  /// Small values follow q-hat alone; large values average the k matches evenly.
  float blend_softness = 0.5f;
  /// Matches Eq. 1 returns (top_k..kMaxTopK), of which the top_k blended ones
  /// are taken apart in time: in ascending cost, a match is kept unless it lies fewer than
  /// match_separation_samples successor steps (PoseDatabase::successor) from a match kept
  /// before it, i.e. is a neighbouring frame of the same clip. matches[0], q-hat, is always
  /// kept. Neighbours of one moment add nothing to a blend; other clips, or other moments of
  /// one, average out how each differs from this person (the history's repeats, below, the
  /// same way). search_top_k = top_k or match_separation_samples <= 1: the top_k best
  /// matches as Eq. 1 ranks them. Measured, with the cost of searching for more matches, in
  /// docs/pipeline.md, "Blended matches apart in time". The check walks successor links: at most 2 x top_k x search_top_k x match_separation_samples
  /// reads per searching frame (640 at the defaults), fewer at clip ends.
  int search_top_k = 8;
  int match_separation_samples = 10;
  /// Work limit of the Eq. 1 search per frame (ReplacementQuery::work_limit: box bounds
  /// + row distances + row bounds): N > 0 bounds the frame's search cost and may, on the
  /// frames that reach it, use the best samples found so far (PipelineOutput::
  /// search_complete); 0 = the exact argmin on every frame, whatever it costs. The
  /// default 1000 is a frame budget that bounds the per-frame cost at a large database and
  /// repairs as the exact search does (docs/benchmarks.md, "The default frame budget").
  long long search_work_limit = 1000;
  /// A joint that is low only because it oscillates (ConfidenceLabels::noisy: a jitter
  /// burst) is replaced by its own measurement low-passed instead of the database's
  /// rotation: noise around the motion averages out, while a database pose of other
  /// people does not know this person's motion. First order, over every valid frame, with
  /// the time constant that balances lag against noise for the joint's own noise and
  /// speed (cube root of noise^2 dt / (4 speed^2)); this (seconds) is the window over which
  /// both are estimated and the longest time constant. 0 = off (the database, as for every
  /// other low joint).
  float noisy_smoothing_s = 0.1f;
  /// After a replacement, a joint trusted again closes the gap to its measurement at least
  /// as fast as this quantile of the joint's angular speed in the database's own motion
  /// (PoseDatabase::joint_speed_quantiles over confidence.continuity_baseline_s; it fills
  /// IntegratorConfig::fade_back_speed_rad_s, not crossfade_s, which stays the longest
  /// fade back): a correction no faster than people move that joint shows as motion,
  /// while a replacement that no longer applies is not shown longer than that takes. The
  /// same speed closes the offset between a joint's own estimate and its held value when
  /// the estimate takes over. 0.99: a speed the joint reaches in 1 % of the database's
  /// frames. 0 = the integrator's own fade_back_speed_rad_s as given (zeros: crossfade_s alone).
  /// Measured in docs/pipeline.md, "Fading back at the joint's speed".
  float fade_back_speed_quantile = 0.99f;
  /// Largest share of the stream's history in a noisy joint's estimate: the low-passed
  /// measurement is slerped towards the rotation of the history's answer (history_frames)
  /// by the inverse-variance share e_lp / (e_lp + e_h), at most this; e_lp is the low-pass's
  /// expected squared error (its lag and the noise it leaves), e_h the history's mean squared
  /// angle from the measured confident joints (measured in docs/pipeline.md, "Noisy joints").
  /// 0 = the low-passed measurement alone.
  float noisy_history_weight = 0.5f;
  /// When both thighs are low, also try the legs with their labels exchanged
  /// (exchange_legs: what a tracker that swapped the legs did, undone). The exchanged
  /// legs are taken -- as the legs' replacement, fading in over crossfade_s -- when they
  /// cross less than the measured ones (CapsuleBody::legs_crossed_rad) and lie closer
  /// to the previous output (sum of the legs' joint angles); else the legs come from
  /// the database as usual. PipelineOutput::legs_exchanged says when.
  bool undo_leg_swap = true;
  /// A joint whose roll the tracker flipped (ConfidenceLabels::flipped) is turned back by
  /// the flip's step, keeping the motion measured since, and its children low only under it
  /// keep their measured rotations; false: it is replaced from the database like any low
  /// joint (the paper's method).
  bool turn_flips_back = true;
  /// A stream whose limb reads its hinge (elbow, knee) bent backwards in its confident
  /// frames for confidence.range_convention_wait_s (2 s) longer in all than bent forwards
  /// follows the other convention of the limb's rolls
  /// (its upper bone turned by half a turn about itself, the hinge bent the other way: CMU
  /// 01_01's left arm, 13_18's two): the database's rotations of that limb are turned into
  /// the stream's convention before they are grafted, the stream's turned into the
  /// database's for Eq. 1, and the limits bend a replacement in the database's convention.
  /// Every joint centre is the same in either convention. false: the database's
  /// rotations as stored (the paper's method). Measured in docs/pipeline.md, "A limb that
  /// follows another convention".
  bool follow_limb_conventions = true;
  /// Frames of the stream's own history searched beside the database (StreamHistory):
  /// the last frames in which every joint was valid and confident. A joint to be
  /// replaced takes the rotation of the history frame whose confident joints match best
  /// when that match is closer than the database's best sample (first term of Eq. 1 on
  /// both). 900 = 30 s at 30 fps, several repeats of most movements (its cost per frame
  /// that needs a replacement: docs/benchmarks.md); 0 = off (the paper's method: the
  /// database alone).
  /// PipelineOutput::from_history says when. See docs/pipeline.md.
  int history_frames = 900;
  /// History frames blended into the history's replacement (1..kMaxTopK; 1 = the nearest
  /// frame alone): the nearest history_top_k frames at least history_separation_frames
  /// apart (StreamHistory::nearest_k), weighted by cost as the database's top-k are
  /// (blend_softness). The frames of one repeat of a movement lie next to each other; those
  /// of other repeats are what averages out how this repeat differs (measured in
  /// docs/pipeline.md, "Blending the history's repeats").
  int history_top_k = 4;
  /// Smallest distance in frames between two blended history frames; 10 = a third of a
  /// second at 30 fps.
  int history_separation_frames = 10;

  PipelineConfig() noexcept { confidence.range_of_motion_enabled = false; }

  /// Empty when every field is in its range; else one line naming the first field out of
  /// range, its value and the range ("PipelineConfig::top_k = 0: expected an integer in
  /// 1..8"). The PipelineModel constructor throws posegraft::Error with it (setup; never
  /// clamps). Defined in settings.hpp.
  std::string validate() const;
};

/// A valid measured rotation as the pipeline passes it through: bit for bit, normalised
/// only beyond float noise (a norm of 1.0009, inside is_unit's default 1e-3, would
/// otherwise reach the avatar; found by tests/test_pipeline_abuse.cpp).
inline glm::quat as_measured(const glm::quat& q) noexcept {
  return math::is_unit(q, 1e-5f) ? q : math::normalize_or_identity(q);
}

struct PipelineOutput {
  /// The avatar's pose: local rotations + root translation.
  Pose pose;
  /// Labels and cue scores of this frame.
  ConfidenceLabels labels;
  /// Joint shows (part of) a replacement in `pose` (replaced, completed or fading): a
  /// database rotation, or for a noisy joint (labels.noisy) its low-passed measurement.
  std::array<bool, kMaxJoints> replaced;
  /// Share of the replacement in the joint's output rotation, 0..1.
  std::array<float, kMaxJoints> replacement_weight;
  /// The joint's replacement is its own measurement repaired (a noisy joint low-passed, a
  /// flip turned back, swapped legs exchanged back), not the database's or the history's.
  std::array<bool, kMaxJoints> own_estimate;
  /// Eq. 1 matches of this frame that were blended (ascending cost; at most top_k, apart
  /// in time: PipelineConfig::match_separation_samples); matches[0] is q-hat.
  int match_count = 0;
  std::array<Match, kMaxTopK> matches;
  /// Which replacement candidate the Integrator used (0 = the blend, i > 0 = match i-1), -1 none.
  int candidate_used = -1;
  /// false when PipelineConfig::search_work_limit stopped this frame's search early.
  bool search_complete = true;
  /// true when this frame's legs are the measured legs with their labels exchanged back
  /// (PipelineConfig::undo_leg_swap).
  bool legs_exchanged = false;
  /// (Part of) this frame's replacement came from the stream's own history, not the
  /// database (PipelineConfig::history_frames: the joints left for the database, and the
  /// noisy joints' share, at most noisy_history_weight); matches[] still lists the database's matches.
  bool from_history = false;
};

/// What every tracked person shares: the database (borrowed), the limits and body model
/// (held by the stage-1 object each pipeline starts from), the configuration as given
/// (validated), the stage-1 configuration derived from it (knee_bend_test,
/// elbow_bend_test: confidence().config()) and one search index. Immutable; copies share one state. See the thread-safety note above.
template <class Components = DefaultComponents>
class PipelineModel {
 public:
  using Limits = typename Components::Limits;
  using Database = typename Components::Database;
  using Confidence = typename Components::Confidence;
  using Solver = typename Components::Solver;
  using Search = typename Solver::SearchType;

  /// Setup: checks the config (PipelineConfig::validate) and the limits against the
  /// database's skeleton, derives stage 1's configuration and builds the search index
  /// once. `database` must outlive the model and every pipeline built from it. Throws
  /// posegraft::Error when a config field is out of range (the message names it) or the
  /// limits do not fit the skeleton.
  PipelineModel(const Database& database, Limits limits, PipelineConfig config = {});
  /// Setup: the same from the user's settings (settings.hpp): throws posegraft::Error
  /// with Settings::validate()'s message on a bad value, else runs settings.to_config().
  PipelineModel(const Database& database, Limits limits, const Settings& settings);

  const Database& database() const noexcept { return *state_->database; }
  const Skeleton& skeleton() const noexcept { return state_->database->skeleton(); }
  /// The configuration every pipeline of this model runs, exactly as given (nothing in it
  /// is rewritten; what knee_bend_test / elbow_bend_test make of its ConfidenceConfig is
  /// confidence().config(), and what fade_back_speed_quantile makes of its
  /// IntegratorConfig is integrator_config()).
  const PipelineConfig& config() const noexcept { return state_->config; }
  /// Stage 1 as set up and never run: each pipeline starts from a copy of it. Its
  /// config() is config().confidence with the bend tests applied (with_knee_bend_test).
  const Confidence& confidence() const noexcept { return state_->confidence; }
  const Limits& limits() const noexcept { return state_->confidence.limits(); }
  const CapsuleBody& body() const noexcept { return state_->confidence.body(); }
  /// The one search index the pipelines' solvers share.
  const std::shared_ptr<const Search>& search() const noexcept { return state_->search; }
  /// The IntegratorConfig every pipeline runs: config().integrator, with
  /// fade_back_speed_rad_s from the database when config().fade_back_speed_quantile > 0.
  const IntegratorConfig& integrator_config() const noexcept { return state_->integrator; }

 private:
  struct State {
    const Database* database;
    PipelineConfig config;
    Confidence confidence;
    std::shared_ptr<const Search> search;
    IntegratorConfig integrator;  // config.integrator with fade_back_speed_quantile applied
  };
  /// The ConfidenceConfig stage 1 runs: config.confidence, and while its range-of-motion
  /// cue is off, the cue on for the hinges that knee_bend_test / elbow_bend_test name
  /// (setup). The user's config is not changed.
  static ConfidenceConfig with_knee_bend_test(const Skeleton& skeleton, const PipelineConfig& config);
  /// config itself; throws posegraft::Error with validate()'s message when it is bad.
  static const PipelineConfig& checked(const PipelineConfig& config);
  /// settings.to_config(); throws posegraft::Error with Settings::validate()'s message.
  static PipelineConfig checked(const Settings& settings);

  std::shared_ptr<const State> state_;
};

template <class Components = DefaultComponents>
class Pipeline {
 public:
  using Model = PipelineModel<Components>;  // the stage types below are the model's
  using Limits = typename Model::Limits;
  using Database = typename Model::Database;
  using Confidence = typename Model::Confidence;
  using Solver = typename Model::Solver;
  using IntegratorType = typename Components::Integrator;

  /// Setup: one more tracked person over `model` (allocates this stream's state; the
  /// search index, limits and body model are the model's, shared).
  explicit Pipeline(const Model& model);
  /// Setup: a pipeline with a model of its own (Pipeline(Model(database, limits, config))).
  /// The pipeline's skeleton is the database's. `database` must outlive the pipeline.
  /// Throws posegraft::Error when the limits do not fit the skeleton.
  Pipeline(const Database& database, Limits limits, PipelineConfig config = {});
  /// Setup: the same from the user's settings (settings.hpp; Settings::validate()'s
  /// message as a posegraft::Error on a bad value).
  Pipeline(const Database& database, Limits limits, const Settings& settings);

  Pipeline(Pipeline&&) = default;  // nothing points into the object: see candidate_ptr_
  Pipeline& operator=(Pipeline&&) = default;
  Pipeline(const Pipeline&) = delete;  // per-stream state: build another from the model
  Pipeline& operator=(const Pipeline&) = delete;

  /// One frame. Never allocates, throws or does I/O. The reference stays valid until
  /// the next call.
  const PipelineOutput& process(const Frame& frame) noexcept;

  /// Start a new sequence: forget the previous output, histories and warm starts.
  void reset() noexcept;

  const Skeleton& skeleton() const noexcept { return database_->skeleton(); }
  const PipelineConfig& config() const noexcept { return model_.config(); }
  const Model& model() const noexcept { return model_; }
  const Confidence& confidence() const noexcept { return confidence_; }
  const Database& database() const noexcept { return *database_; }
  const Solver& solver() const noexcept { return solver_; }
  /// Joint j belongs to a limb that this stream has so far found to follow the other
  /// convention of its rolls (PipelineConfig::follow_limb_conventions): the database's
  /// rotations of it are turned into the stream's before they are shown.
  bool follows_other_convention(int j) const noexcept {
    for (const LimbConvention& c : conventions_)
      if (c.other && (j == c.turn.upper || j == c.turn.hinge || j == c.turn.child)) return true;
    return false;
  }
  /// Work counters of every following Eq. 1 search are added to *stats (nullptr: off;
  /// ReplacementSolver::set_stats; for measurements, e.g. posegraft-bench-pipeline).
  void set_search_stats(SearchStats* stats) noexcept { solver_.set_stats(stats); }

 private:
  /// This frame's per-joint flags, written by the steps of process() in this order.
  struct JointFlags {
    std::array<bool, kMaxJoints> valid{};           // sanitise: the joint has a usable measurement
    std::array<bool, kMaxJoints> own{};             // own_estimates: replaced by an estimate from its own measurement
    std::array<bool, kMaxJoints> smoothed_own{};    // own, and the estimate is the low-passed measurement
    std::array<bool, kMaxJoints> trust_measured{};  // low by hierarchy under a flipped joint: kept as measured
    std::array<bool, kMaxJoints> replace{};         // choose_replaced: not confident, the output replaces it
    std::array<bool, kMaxJoints> seen_late{};       // mark_fades: noisy, its fade starts from smoothed_
    std::array<bool, kMaxJoints> doubtful{};        // mark_fades: low only for moving abruptly, fades from the measurement
  };
  /// What choose_replaced found, for the steps that build the candidates.
  struct Needs {
    bool any_own = false;       // a replaced joint has an estimate of its own
    bool any_smoothed = false;  // ... which is its low-passed measurement
    bool database = false;      // a replaced joint has none: Eq. 1 searches the database
  };

  // The steps of process(), in order (each says what it reads and writes).
  /// frame -> clean_ (bad values replaced by the last valid ones), flags_.valid, last_valid_.
  void sanitise(const Frame& frame) noexcept;
  /// clean_, flags_.valid -> smoothed_: the low-passed measurement of every valid joint.
  void low_pass() noexcept;
  /// clean_ -> out_.labels: the Confidence stage's labels and cues.
  void label() noexcept;
  /// out_.labels, smoothed_ -> query_input_ with the joints' own estimates in place,
  /// flags_.own / smoothed_own / trust_measured, out_.legs_exchanged.
  void own_estimates() noexcept;
  /// out_.labels, flags_ -> flags_.replace, query_ (Eq. 1's confident joints and inputs).
  Needs choose_replaced() noexcept;
  /// query_ -> result_, candidates_ (the blend, then the single matches, own estimates
  /// in place); returns the candidate count (0: the database was not searched).
  int search_database(const Needs& needs) noexcept;
  /// The candidates without a database match, and the stream's history: candidates_[0],
  /// out_.from_history; returns the candidate count.
  int fall_back(const Needs& needs, int candidate_count) noexcept;
  /// out_.labels, flags_ -> flags_.seen_late / doubtful: where each joint's fade starts.
  void mark_fades() noexcept;
  /// clean_, flags_, candidates_ -> out_ (pose, replacement weights, matches).
  void integrate(int candidate_count) noexcept;
  /// out_, clean_ -> history_, previous_output_, the time of this frame.
  void remember_frame() noexcept;

  void compose_match(int sample, const Pose& facing, Pose& out) const noexcept;
  /// A replaced root: the heading-free `tilt` under the heading of `facing` (the avatar
  /// keeps facing where it faced).
  static glm::quat shown_root(const glm::quat& tilt, const Pose& facing) noexcept {
    return math::normalize_or_identity(PoseDatabase::heading(math::normalize_or_identity(facing.local_rotations[0])) * tilt);
  }
  /// PipelineConfig::search_top_k / match_separation_samples: result_'s matches cut to
  /// top_k, neighbours of a better match left out.
  void keep_matches_apart() noexcept;
  /// `to` is reached from `from` in fewer than `steps` successor steps (0 steps: itself).
  bool within_steps(int from, int to, int steps) const noexcept {
    for (int s = from, i = 0; i < steps && s >= 0; ++i, s = database_->successor(s))
      if (s == to) return true;
    return false;
  }
  /// The blend weights of ascending costs: exp(-(cost_i - cost_0) / (blend_softness
  /// cost_0 + 1e-3)), for the database's matches and the history's frames alike.
  std::array<float, kMaxTopK> blend_weights(const float* costs, int count) const noexcept {
    const float scale = config().blend_softness * costs[0] + 1e-3f;
    std::array<float, kMaxTopK> w{};
    for (int i = 0; i < count; ++i) w[static_cast<std::size_t>(i)] = std::exp(-(costs[i] - costs[0]) / scale);
    return w;
  }
  /// sum += weight * q with q's sign aligned to `ref` (a weighted quaternion mean; for
  /// rotations this close the normalised sum is accurate).
  static void accumulate(glm::quat& sum, glm::quat q, const glm::quat& ref, float weight) noexcept {
    if (math::dot(q, ref) < 0.f) q = math::quat_wxyz(-q.w, -q.x, -q.y, -q.z);
    sum = math::quat_wxyz(sum.w + weight * q.w, sum.x + weight * q.x, sum.y + weight * q.y, sum.z + weight * q.z);
  }
  void blend_candidates(const Pose& facing) noexcept;
  bool try_leg_exchange() noexcept;
  /// Joint j is low only by the hierarchy rule, under a parent marked in `parent_mark`.
  bool low_under(int j, const std::array<bool, kMaxJoints>& parent_mark) const noexcept {
    const int p = database_->skeleton().parent(j);
    const auto ju = static_cast<std::size_t>(j);
    return p >= 0 && out_.labels.label[ju] == Label::low && out_.labels.decided_by[ju] == Cue::hierarchy &&
           parent_mark[static_cast<std::size_t>(p)];
  }
  /// PipelineConfig::history_frames: when the best history frame beats the database's best
  /// match (or there is none), puts its rotations into candidate 0 for the joints left for
  /// the database and moves the noisy joints' estimates towards it. True when it did.
  bool take_history(bool have_database_match) noexcept;
  /// PipelineConfig::follow_limb_conventions: the evidence of each limb's convention from
  /// this frame's confident hinge (clean_, out_.labels), and the per-joint change of
  /// convention (convention_left_ / convention_right_) it implies.
  void follow_conventions() noexcept;
  /// A rotation of joint j in the database's convention, turned into the stream's (the
  /// other way: turn_limb).
  glm::quat to_stream(std::size_t j, const glm::quat& q) const noexcept {
    return math::normalize_or_identity(glm::conjugate(convention_left_[j]) * q * glm::conjugate(convention_right_[j]));
  }
  /// The database's feature row of `sample` with the rotations of limbs that follow
  /// another convention turned into the stream's (the row itself when none does).
  const float* stream_row(int sample) noexcept;
  /// history_blend_ = the cost-weighted blend of the given history frames.
  void blend_history(const int* slots, const float* costs, int count) noexcept;
  void update_history() noexcept;

  Model model_;  // shared, immutable; the Integrator points into it, never into *this
  const Database* database_;
  Confidence confidence_;
  Solver solver_;
  IntegratorType integrator_;
  int joint_count_;

  // Per-frame scratch, allocated once with the object.
  Frame clean_;  // sanitise: the frame with every value usable (missing joints: last valid)
  JointFlags flags_;
  ReplacementQuery query_;
  ReplacementResult result_;
  std::array<Pose, kMaxTopK + 1> candidates_;
  // Pointers into candidates_, each written in process() before the Integrator reads it
  // that frame: no stale pointer survives a move.
  std::array<const Pose*, kMaxTopK + 1> candidate_ptr_{};
  Pose previous_output_;
  Pose history_blend_;  // take_history: the blend of the history's frames (rotations as pushed, root heading-free)
  Pose query_input_;  // p for Eq. 1: the measurement, own estimates in place
  // Per joint the last valid measured rotation (identity before the first): what the
  // confidence stage sees for a joint without a usable value. Deliberately not the
  // output: the labels then depend on the sensor stream alone, so a disturbance of
  // the output (a replacement, a fade) cannot feed back into later labels.
  Pose last_valid_;
  // Per joint the low-passed measurement (PipelineConfig::noisy_smoothing_s), and what
  // sets its time constant: the mean squared noise (rad^2, from the steps' changes) and
  // speed (rad^2/s^2, from the measurement smoothed over the window), the last valid
  // measurement and step.
  Pose smoothed_;
  std::array<bool, kMaxJoints> smoothed_valid_{};
  Pose window_smoothed_, last_measured_;
  std::array<glm::vec3, kMaxJoints> last_step_{};
  std::array<bool, kMaxJoints> has_step_{};
  std::array<float, kMaxJoints> noise2_{}, speed2_{};
  std::array<float, kMaxJoints> low_pass_error2_{};  // the low-pass's expected squared error, rad^2
  // the estimates' window and longest time constant: noisy_smoothing_s; with 0 (no
  // estimate) the fade's start still needs one, the default's (setup)
  float smoothing_tau_s_ = PipelineConfig{}.noisy_smoothing_s;
  // PipelineConfig::undo_leg_swap: the legs (setup) and the exchanged pose with its FK.
  LegPair legs_;
  Pose exchanged_;
  GlobalPose fk_measured_, fk_exchanged_;
  // PipelineConfig::history_frames: the stream's frames, and which joints were trusted in
  // the previous frame (a joint turning low loses its trust in the last frozen_s
  // entries when the fault may have begun that long before it was seen, in none when
  // it was seen at its first frame: update_history).
  StreamHistory history_;
  StreamHistory::Mask was_trusted_;
  // PipelineConfig::follow_limb_conventions: per limb whose other convention is defined
  // (find_limb_turns, setup) the time its confident hinge read bent backwards / forwards;
  // per joint the change of convention (identity where the stream follows the database's:
  // the database's rotation is left * stream's * right).
  struct LimbConvention {
    LimbTurn turn;
    double backward_s = 0.0, forward_s = 0.0;
    bool other = false;
  };
  std::vector<LimbConvention> conventions_;
  std::array<glm::quat, kMaxJoints> convention_left_{}, convention_right_{};
  bool any_convention_ = false;
  Pose query_database_, previous_database_;  // query_input_ / previous_output_ in the database's convention
  std::vector<float> row_scratch_;           // stream_row
  long long frame_index_ = 0;
  bool have_previous_ = false;
  double last_time_s_ = 0.0;
  PipelineOutput out_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

template <class Components>
PipelineModel<Components>::PipelineModel(const Database& database, Limits limits, PipelineConfig config) {
  Confidence confidence(database.skeleton(), std::move(limits), with_knee_bend_test(database.skeleton(), checked(config)));
  auto search = std::make_shared<const Search>(database);
  IntegratorConfig integrator = config.integrator;
  if (config.fade_back_speed_quantile > 0.f)
    integrator.fade_back_speed_rad_s = database.joint_speed_quantiles(config.fade_back_speed_quantile, config.confidence.continuity_baseline_s);
  state_ = std::make_shared<const State>(State{&database, std::move(config), std::move(confidence), std::move(search), integrator});
}

template <class Components>
PipelineModel<Components>::PipelineModel(const Database& database, Limits limits, const Settings& settings)
    : PipelineModel(database, std::move(limits), checked(settings)) {}

template <class Components>
const PipelineConfig& PipelineModel<Components>::checked(const PipelineConfig& config) {
  const std::string problem = config.validate();
  if (!problem.empty()) throw Error("", 0, problem);
  return config;
}

template <class Components>
ConfidenceConfig PipelineModel<Components>::with_knee_bend_test(const Skeleton& skeleton, const PipelineConfig& config) {
  ConfidenceConfig c = config.confidence;
  if ((!config.knee_bend_test && !config.elbow_bend_test) || c.range_of_motion_enabled) return c;
  c.range_of_motion_enabled = true;
  c.range_of_motion_hinge_bend_only = true;
  c.range_of_motion_joints.fill(false);
  c.range_of_motion_convention_gated.fill(false);
  for (const Limb& limb : find_limbs(skeleton)) {
    if (limb.hinge < 0 || !(limb.leg ? config.knee_bend_test : config.elbow_bend_test)) continue;
    const auto hu = static_cast<std::size_t>(limb.hinge);
    c.range_of_motion_joints[hu] = true;
    c.range_of_motion_convention_gated[hu] = !limb.leg;
    c.range_of_motion_hyperextension_only[hu] = !limb.leg;
  }
  return c;
}

template <class Components>
Pipeline<Components>::Pipeline(const Model& model)
    : model_(model),
      database_(&model.database()),
      confidence_(model.confidence()),
      solver_(model.database(), model.search()),
      integrator_(model.skeleton(), &model.limits(), &model.body(), model.integrator_config()),
      joint_count_(model.skeleton().joint_count()),
      legs_(find_legs(model.skeleton())),
      history_(model.database(), model.config().history_frames) {
  if (model.config().noisy_smoothing_s > 0.f) smoothing_tau_s_ = model.config().noisy_smoothing_s;
  if (model.config().follow_limb_conventions) {
    for (const LimbTurn& t : find_limb_turns(model.skeleton())) {
      LimbConvention c;
      c.turn = t;
      conventions_.push_back(c);
    }
    row_scratch_.assign(static_cast<std::size_t>(database_->feature_stride()), 0.f);
  }
  reset();
}

template <class Components>
Pipeline<Components>::Pipeline(const Database& database, Limits limits, PipelineConfig config)
    : Pipeline(Model(database, std::move(limits), config)) {}

template <class Components>
Pipeline<Components>::Pipeline(const Database& database, Limits limits, const Settings& settings)
    : Pipeline(Model(database, std::move(limits), settings)) {}

template <class Components>
void Pipeline<Components>::reset() noexcept {
  confidence_.reset();
  solver_.reset();
  integrator_.reset();
  have_previous_ = false;
  last_time_s_ = 0.0;
  history_.reset();
  was_trusted_.reset();
  frame_index_ = 0;
  previous_output_ = Pose(joint_count_);
  last_valid_ = Pose(joint_count_);
  smoothed_ = Pose(joint_count_);
  smoothed_valid_.fill(false);
  window_smoothed_ = last_measured_ = Pose(joint_count_);
  has_step_.fill(false);
  noise2_.fill(0.f);
  speed2_.fill(0.f);
  low_pass_error2_.fill(0.f);
  exchanged_ = Pose(joint_count_);
  for (LimbConvention& c : conventions_) {
    c.backward_s = c.forward_s = 0.0;
    c.other = false;
  }
  convention_left_.fill(math::identity());
  convention_right_.fill(math::identity());
  any_convention_ = false;
  query_database_ = Pose(joint_count_);
  previous_database_ = Pose(joint_count_);
  out_ = PipelineOutput{};
  out_.pose = Pose(joint_count_);
}

template <class Components>
void Pipeline<Components>::compose_match(int sample, const Pose& facing, Pose& out) const noexcept {
  // Eq. 2 for one match; a replaced root keeps the heading the avatar already has.
  const glm::quat* q = database_->sample_rotations(sample);
  out = clean_.pose;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (!flags_.replace[ju]) continue;
    out.local_rotations[ju] = j == 0 ? shown_root(q[0], facing) : any_convention_ ? to_stream(ju, q[j]) : q[j];
  }
}

template <class Components>
void Pipeline<Components>::keep_matches_apart() noexcept {
  const int separation = config().match_separation_samples;
  int kept = 0;
  for (int i = 0; i < result_.match_count && kept < config().top_k; ++i) {
    const Match m = result_.matches[static_cast<std::size_t>(i)];
    bool near = false;
    for (int k = 0; k < kept && !near && separation > 1; ++k) {
      const int other = result_.matches[static_cast<std::size_t>(k)].sample;
      near = within_steps(m.sample, other, separation) || within_steps(other, m.sample, separation);
    }
    if (!near) result_.matches[static_cast<std::size_t>(kept++)] = m;
  }
  result_.match_count = kept;
}

template <class Components>
void Pipeline<Components>::blend_candidates(const Pose& facing) noexcept {
  const int k = result_.match_count;
  for (int i = 0; i < k; ++i) compose_match(result_.matches[static_cast<std::size_t>(i)].sample, facing, candidates_[static_cast<std::size_t>(i) + 1]);
  // Candidate 0: per-joint weighted quaternion average of the k matches (signs aligned
  // to the best match; for rotations this close the normalised mean is accurate).
  Pose& blend = candidates_[0];
  blend = candidates_[1];
  if (k > 1) {
    std::array<float, kMaxTopK> costs{};
    for (int i = 0; i < k; ++i) costs[static_cast<std::size_t>(i)] = result_.matches[static_cast<std::size_t>(i)].cost;
    const std::array<float, kMaxTopK> w = blend_weights(costs.data(), k);
    for (int j = 0; j < joint_count_; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (!flags_.replace[ju]) continue;
      const glm::quat ref = candidates_[1].local_rotations[ju];
      glm::quat sum = math::quat_wxyz(0.f, 0.f, 0.f, 0.f);
      for (int i = 0; i < k; ++i)
        accumulate(sum, candidates_[static_cast<std::size_t>(i) + 1].local_rotations[ju], ref, w[static_cast<std::size_t>(i)]);
      blend.local_rotations[ju] = math::normalize_or_identity(sum);
    }
  }
  for (int i = 0; i <= k; ++i) candidate_ptr_[static_cast<std::size_t>(i)] = &candidates_[static_cast<std::size_t>(i)];
}

template <class Components>
bool Pipeline<Components>::try_leg_exchange() noexcept {
  // Both thighs low, every leg joint measured, and a previous output to compare with.
  if (!config().undo_leg_swap || legs_.empty() || !have_previous_) return false;
  for (const std::vector<int>* side : {&legs_.a, &legs_.b}) {
    if (out_.labels.label[static_cast<std::size_t>(side->front())] != Label::low) return false;
    for (int j : *side)
      if (!flags_.valid[static_cast<std::size_t>(j)]) return false;
  }
  const Skeleton& s = database_->skeleton();
  exchanged_ = clean_.pose;
  exchange_legs(s, legs_, exchanged_);
  forward_kinematics(s, clean_.pose, fk_measured_);
  forward_kinematics(s, exchanged_, fk_exchanged_);
  if (!(confidence_.body().legs_crossed_rad(fk_exchanged_) < confidence_.body().legs_crossed_rad(fk_measured_))) return false;
  float measured = 0.f, exchanged = 0.f;
  for (const std::vector<int>* side : {&legs_.a, &legs_.b})
    for (int j : *side) {
      const auto ju = static_cast<std::size_t>(j);
      measured += math::geodesic_angle(clean_.pose.local_rotations[ju], previous_output_.local_rotations[ju]);
      exchanged += math::geodesic_angle(exchanged_.local_rotations[ju], previous_output_.local_rotations[ju]);
    }
  return exchanged < measured;
}

template <class Components>
const PipelineOutput& Pipeline<Components>::process(const Frame& frame) noexcept {
  sanitise(frame);                                  // the frame -> clean_, flags_.valid
  low_pass();                                       // clean_ -> smoothed_
  label();                                          // clean_ -> out_.labels (the cues)
  follow_conventions();                             // clean_, labels -> convention_left_ / right_
  own_estimates();                                  // labels, smoothed_ -> query_input_, flags_.own
  const Needs needs = choose_replaced();            // labels, own -> flags_.replace, query_
  int candidate_count = search_database(needs);     // query_ -> result_, candidates_ (Eq. 1, Eq. 2)
  candidate_count = fall_back(needs, candidate_count);  // no match, history -> candidates_[0]
  mark_fades();                                     // labels -> flags_.seen_late, flags_.doubtful
  integrate(candidate_count);                       // candidates_, flags_ -> out_.pose
  remember_frame();                                 // out_ -> history_, previous_output_
  return out_;
}

template <class Components>
void Pipeline<Components>::sanitise(const Frame& frame) noexcept {
  // A frame of another layout carries nothing usable: every joint missing.
  clean_ = frame;
  const bool layout_ok = frame.pose.joint_count == joint_count_;
  clean_.pose.joint_count = joint_count_;
  // A broken timestamp is replaced by "one nominal frame later" (30 Hz).
  if (!std::isfinite(clean_.time_s)) clean_.time_s = have_previous_ ? last_time_s_ + 1.0 / 30.0 : 0.0;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    glm::quat& q = clean_.pose.local_rotations[ju];
    // |q|^2 must be finite too: components near 1e19 and beyond overflow it, and
    // normalising would then silently give identity, a "measured" rotation nobody
    // measured (found by tests/test_pipeline_abuse.cpp).
    const float norm2 = math::dot(q, q);
    bool ok = layout_ok && clean_.state[ju] != JointState::missing && math::is_finite(q) && norm2 > 1e-6f && std::isfinite(norm2);
    if (ok) q = as_measured(q);
    if (!ok) {
      clean_.state[ju] = JointState::missing;
      q = last_valid_.local_rotations[ju];
    }
    if (ok) last_valid_.local_rotations[ju] = q;
    flags_.valid[ju] = ok;
  }
  if (!math::is_finite(clean_.pose.root_translation_m)) {
    clean_.pose.root_translation_m = previous_output_.root_translation_m;
    flags_.valid[0] = false;
    clean_.state[0] = JointState::missing;
  }
}

template <class Components>
void Pipeline<Components>::low_pass() noexcept {
  // A noisy joint's estimate, and where its fade starts (flags_.seen_late). A first-order
  // low-pass with time constant tau lags a joint turning at speed v by v tau and leaves
  // noise of mean square s2 (per frame) at s2 dt / (2 tau); their sum is least at
  // tau^3 = s2 dt / (4 v^2). s2: a sixth of the squared change of the step (white noise's
  // second difference has six times its variance); v^2: the speed of the measurement
  // smoothed over the window T, less what that smoothing leaves of the noise
  // (a^2 s2 2 / (2 - a) / dt^2). tau is at most T.
  const float window = smoothing_tau_s_;
  const float dt = have_previous_ ? static_cast<float>(std::clamp(clean_.time_s - last_time_s_, 0.0, 0.1)) : 0.f;
  const float a_window = 1.f - std::exp(-dt / window);
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    glm::quat& m = smoothed_.local_rotations[ju];
    const glm::quat& x = clean_.pose.local_rotations[ju];
    // a joint the cues do not evaluate (no data: a CMU finger) is never noisy nor low under one
    if (!flags_.valid[ju] || !out_.labels.evaluated[ju]) {
      smoothed_valid_[ju] = false;
      continue;
    }
    if (!smoothed_valid_[ju]) {  // (re)start at the measurement
      m = window_smoothed_.local_rotations[ju] = last_measured_.local_rotations[ju] = x;
      smoothed_valid_[ju] = true;
      has_step_[ju] = false;
      noise2_[ju] = speed2_[ju] = 0.f;
      continue;
    }
    if (!(dt > 0.f)) continue;  // a repeated time stamp: nothing to filter over
    const glm::vec3 step = math::rotation_vector(glm::conjugate(last_measured_.local_rotations[ju]) * x);
    if (has_step_[ju]) {
      const glm::vec3 change = step - last_step_[ju];
      noise2_[ju] += a_window * (glm::dot(change, change) / 6.f - noise2_[ju]);
    }
    last_step_[ju] = step;
    has_step_[ju] = true;
    last_measured_.local_rotations[ju] = x;
    glm::quat& w = window_smoothed_.local_rotations[ju];
    const float speed = a_window * math::geodesic_angle(w, x) / dt;  // slerp moves a_window of the angle
    w = math::slerp(w, x, a_window);
    speed2_[ju] += a_window * (speed * speed - speed2_[ju]);
    const float noise_speed2 = noise2_[ju] * a_window * a_window * 2.f / (2.f - a_window) / (dt * dt);
    const float v2 = std::max(0.f, speed2_[ju] - noise_speed2);
    const float balance = noise2_[ju] * dt;
    const float tau = balance < 4.f * v2 * window * window * window ? std::cbrt(balance / (4.f * v2)) : window;
    m = math::slerp(m, x, tau > 0.f ? 1.f - std::exp(-dt / tau) : 1.f);
    low_pass_error2_[ju] = tau > 0.f ? v2 * tau * tau + balance / (2.f * tau) : noise2_[ju];
  }
}

template <class Components>
void Pipeline<Components>::label() noexcept {
  out_.labels.noisy.fill(false);  // a user Confidence type that does not set them: never noisy or flipped
  out_.labels.flipped.fill(false);
  out_.labels.abrupt.fill(false);
  out_.labels.replaced_with_parent.fill(false);
  confidence_.evaluate(clean_, out_.labels);
}

template <class Components>
void Pipeline<Components>::own_estimates() noexcept {
  // Noisy joints low-passed, flipped joints turned back by their flip's step, swapped legs
  // exchanged back.
  query_input_ = clean_.pose;
  flags_.own.fill(false);
  flags_.smoothed_own.fill(false);
  flags_.trust_measured.fill(false);
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    // a noisy joint, and a joint low only under one: its own low-pass passes it nearly as
    // measured unless it shakes too
    if (config().noisy_smoothing_s > 0.f && smoothed_valid_[ju] && (out_.labels.noisy[ju] || low_under(j, flags_.smoothed_own))) {
      flags_.own[ju] = flags_.smoothed_own[ju] = true;
      query_input_.local_rotations[ju] = smoothed_.local_rotations[ju];
    }
    const bool flipped = config().turn_flips_back && out_.labels.flipped[ju];
    if (flags_.valid[ju] && flipped) {
      // a flip keeps what is right in the joint: the motion since, without the flip
      flags_.own[ju] = true;
      query_input_.local_rotations[ju] =
          math::normalize_or_identity(out_.labels.unflip_left[ju] * clean_.pose.local_rotations[ju] * out_.labels.unflip[ju]);
    }
    // a joint low only under a flipped (or so kept) parent keeps its measured local
    // rotation: the flip turned the parent, not this joint
    flags_.trust_measured[ju] =
        flags_.valid[ju] && config().turn_flips_back && (low_under(j, out_.labels.flipped) || low_under(j, flags_.trust_measured));
  }
  out_.legs_exchanged = try_leg_exchange();
  if (out_.legs_exchanged)
    for (const std::vector<int>* side : {&legs_.a, &legs_.b})
      for (int j : *side) {
        flags_.own[static_cast<std::size_t>(j)] = true;
        flags_.smoothed_own[static_cast<std::size_t>(j)] = false;
        query_input_.local_rotations[static_cast<std::size_t>(j)] = exchanged_.local_rotations[static_cast<std::size_t>(j)];
      }
}

template <class Components>
typename Pipeline<Components>::Needs Pipeline<Components>::choose_replaced() noexcept {
  // Eq. 1 takes the confident joints and the previous output. A joint with an estimate of
  // its own is replaced by that estimate, and Eq. 1 takes the estimate as a measured
  // joint: the database is searched only for the joints left without one.
  Needs needs;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const bool confident = flags_.valid[ju] && !out_.labels.replaced_with_parent[ju] &&
                           (out_.labels.label[ju] == Label::confident || flags_.trust_measured[ju]);
    if (confident && flags_.own[ju]) {  // a confident joint keeps its measurement
      flags_.own[ju] = flags_.smoothed_own[ju] = false;
      query_input_.local_rotations[ju] = clean_.pose.local_rotations[ju];
    }
    query_.confident[ju] = confident || flags_.own[ju];
    flags_.replace[ju] = !confident;
    needs.any_own = needs.any_own || flags_.own[ju];
    needs.any_smoothed = needs.any_smoothed || flags_.smoothed_own[ju];
    needs.database = needs.database || (!confident && !flags_.own[ju]);
  }
  query_.input = &query_input_;
  query_.previous_output = have_previous_ ? &previous_output_ : nullptr;
  if (any_convention_) {  // Eq. 1 compares rotations in the database's convention
    query_database_ = query_input_;
    previous_database_ = previous_output_;
    for (const LimbConvention& c : conventions_)
      if (c.other) {
        turn_limb(c.turn, query_database_);
        turn_limb(c.turn, previous_database_);
      }
    query_.input = &query_database_;
    query_.previous_output = have_previous_ ? &previous_database_ : nullptr;
  }
  query_.weights = &config().weights;
  query_.top_k = config().search_top_k;
  query_.work_limit = config().search_work_limit;
  return needs;
}

template <class Components>
int Pipeline<Components>::search_database(const Needs& needs) noexcept {
  result_.match_count = 0;
  result_.complete = true;
  out_.from_history = false;
  if (!needs.database || database_->sample_count() == 0) return 0;
  solver_.solve(query_, result_);
  keep_matches_apart();
  blend_candidates(have_previous_ ? previous_output_ : clean_.pose);
  const int candidate_count = result_.match_count + 1;
  for (int j = 0; j < joint_count_; ++j)
    if (flags_.own[static_cast<std::size_t>(j)])
      for (int i = 0; i < candidate_count; ++i)
        candidates_[static_cast<std::size_t>(i)].local_rotations[static_cast<std::size_t>(j)] = query_input_.local_rotations[static_cast<std::size_t>(j)];
  return candidate_count;
}

template <class Components>
int Pipeline<Components>::fall_back(const Needs& needs, int candidate_count) noexcept {
  const bool database_match = candidate_count > 0;
  if (candidate_count == 0 && (needs.any_own || needs.database)) {
    // No database candidate (every replaced joint has its own estimate, or the database
    // is empty): candidate 0 starts as the measurement with the own estimates in place.
    candidates_[0] = query_input_;
    candidate_ptr_[0] = &candidates_[0];
    if (needs.any_own) candidate_count = 1;
  }
  if (history_.size() > 0 && (needs.database || (needs.any_smoothed && config().noisy_history_weight > 0.f))) {
    out_.from_history = take_history(database_match);
    if (out_.from_history) candidate_count = std::max(candidate_count, 1);
  }
  return candidate_count;
}

template <class Components>
void Pipeline<Components>::mark_fades() noexcept {
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    // A noisy joint has shaken for a few frames before the jitter test saw it (two
    // reversals): when it turns low, its fade starts from its low-passed measurement.
    flags_.seen_late[ju] = out_.labels.noisy[ju] && smoothed_valid_[ju];
    // HARM GUARD: a joint low only for moving abruptly, whose measurement the body can take
    // (in range, not inside the body), may well be right: its fade starts from the live
    // measurement, so the replacement moves it little before re-acquisition ends the flag;
    // the same for its children that are low only under it.
    const bool plausible = out_.labels.range_of_motion[ju] <= config().confidence.range_enter_rad &&
                           out_.labels.interference[ju] <= config().confidence.interference_enter_m;
    flags_.doubtful[ju] = flags_.valid[ju] && !flags_.own[ju] && ((out_.labels.abrupt[ju] && plausible) || low_under(j, flags_.doubtful));
  }
}

template <class Components>
void Pipeline<Components>::integrate(int candidate_count) noexcept {
  IntegratorInput in;
  in.dt_s = have_previous_ ? clean_.time_s - last_time_s_ : 0.0;
  in.measured = &clean_.pose;
  in.measured_valid = &flags_.valid;
  in.replace = &flags_.replace;
  in.candidates = candidate_ptr_.data();
  in.candidate_count = candidate_count;
  in.fade_in_fast = &flags_.own;
  in.seen_late = &flags_.seen_late;
  in.onset_rotations = &smoothed_;
  in.doubtful = &flags_.doubtful;
  in.limits_left = any_convention_ ? &convention_left_ : nullptr;
  in.limits_right = any_convention_ ? &convention_right_ : nullptr;
  out_.candidate_used = integrator_.integrate(in, out_.pose, out_.replacement_weight);
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    out_.replaced[ju] = out_.replacement_weight[ju] > 0.f;
    out_.own_estimate[ju] = flags_.replace[ju] && flags_.own[ju];
  }
  out_.match_count = result_.match_count;
  out_.matches = result_.matches;
  out_.search_complete = result_.complete;
}

template <class Components>
void Pipeline<Components>::remember_frame() noexcept {
  update_history();
  previous_output_ = out_.pose;
  have_previous_ = true;
  last_time_s_ = clean_.time_s;
}

template <class Components>
bool Pipeline<Components>::take_history(bool have_database_match) noexcept {
  StreamHistory::Mask needed;  // the joints left for the database
  for (int j = 0; j < joint_count_; ++j)
    if (flags_.replace[static_cast<std::size_t>(j)] && !flags_.own[static_cast<std::size_t>(j)]) needed.set(static_cast<std::size_t>(j));
  history_.prepare(query_input_, query_.confident, config().weights, needed);
  std::array<int, kMaxTopK> slots{};
  std::array<float, kMaxTopK> costs{};
  const int taken = history_.nearest_k(config().history_top_k, config().history_separation_frames, slots.data(), costs.data());
  if (taken == 0) return false;
  const int slot = slots[0];
  const float cost = costs[0];
  // A needed joint that no held entry trusted comes from the database; without a database
  // match the history serves only when it has every needed joint.
  const StreamHistory::Mask& trusted = history_.trusted(slot);
  if (!have_database_match && (needed & trusted) != needed) return false;
  // The history's frame is used only when it matches the trusted joints more closely than
  // the database's best sample (when the database was searched).
  if (have_database_match && !(cost < history_.cost(stream_row(result_.matches[0].sample)))) return false;
  Pose& candidate = candidates_[0];
  blend_history(slots.data(), costs.data(), taken);
  const glm::quat* q = history_blend_.local_rotations.data();
  // how far the history's answer is from this frame where it can be checked (the mean
  // squared angle over the confident joints), needed only when a noisy joint leans on it
  bool noisy = false;
  for (int j = 0; j < joint_count_ && !noisy; ++j) noisy = flags_.smoothed_own[static_cast<std::size_t>(j)];
  float history_error2 = 0.f;
  int checked = 0;
  for (int j = 1; noisy && j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (flags_.replace[ju] || !trusted.test(ju) || !out_.labels.evaluated[ju]) continue;
    const float a = math::geodesic_angle(clean_.pose.local_rotations[ju], q[j]);
    history_error2 += a * a;
    ++checked;
  }
  if (checked > 0) history_error2 /= static_cast<float>(checked);
  const Pose& facing = have_previous_ ? previous_output_ : clean_.pose;
  bool used = false;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (!flags_.replace[ju] || !trusted.test(ju)) continue;
    const glm::quat h = j == 0 ? shown_root(q[0], facing) : q[j];
    if (flags_.smoothed_own[ju] && config().noisy_history_weight > 0.f) {
      // a noisy joint: its low-passed value towards the history's, by their errors' inverse variances
      const float e = low_pass_error2_[ju];
      const float share = e + history_error2 > 0.f ? std::min(config().noisy_history_weight, e / (e + history_error2)) : 0.f;
      candidate.local_rotations[ju] = math::slerp(candidate.local_rotations[ju], h, share);
      used = true;
      continue;
    }
    if (flags_.own[ju]) continue;
    used = true;
    candidate.local_rotations[ju] = h;
  }
  return used;
}

template <class Components>
void Pipeline<Components>::follow_conventions() noexcept {
  // Evidence in seconds of confident frames: the hinge read bent backwards as measured, or
  // bent backwards once turned into the other convention (bent forwards as measured).
  const ConfidenceConfig& cc = config().confidence;
  const double dt = have_previous_ ? std::clamp(clean_.time_s - last_time_s_, 0.0, cc.max_dt_s) : 0.0;
  const double needed = static_cast<double>(cc.range_convention_wait_s);
  any_convention_ = false;
  for (LimbConvention& c : conventions_) {
    const int h = c.turn.hinge;
    const auto hu = static_cast<std::size_t>(h);
    if (flags_.valid[hu] && out_.labels.label[hu] == Label::confident) {
      const glm::quat q = clean_.pose.local_rotations[hu];
      if (detail_confidence::hinge_hyperextension(model_.limits(), h, q) > cc.range_enter_rad) c.backward_s += dt;
      if (detail_confidence::hinge_hyperextension(model_.limits(), h, turned_hinge(c.turn, q)) > cc.range_enter_rad) c.forward_s += dt;
    }
    c.other = c.backward_s >= c.forward_s + needed - 1e-9;
    for (const int j : {c.turn.upper, c.turn.hinge, c.turn.child}) {
      const auto ju = static_cast<std::size_t>(j);
      convention_left_[ju] = convention_right_[ju] = math::identity();
      if (c.other) limb_turn_of(c.turn, j, convention_left_[ju], convention_right_[ju]);
    }
    any_convention_ = any_convention_ || c.other;
  }
}

template <class Components>
const float* Pipeline<Components>::stream_row(int sample) noexcept {
  const float* row = database_->feature_row(sample);
  if (!any_convention_) return row;
  std::copy(row, row + database_->feature_stride(), row_scratch_.begin());
  const glm::quat* q = database_->sample_rotations(sample);
  for (const LimbConvention& c : conventions_) {
    if (!c.other) continue;
    for (const int j : {c.turn.upper, c.turn.hinge, c.turn.child}) {
      const int b = database_->feature_block(j);
      if (b >= 0)
        PoseDatabase::rotation_feature(to_stream(static_cast<std::size_t>(j), q[j]),
                                       row_scratch_.data() + static_cast<std::size_t>(PoseDatabase::kFeatureFloatsPerJoint * b));
    }
  }
  return row_scratch_.data();
}

template <class Components>
void Pipeline<Components>::blend_history(const int* slots, const float* costs, int count) noexcept {
  // blend_weights, as for the database's matches; per joint over the frames that trusted
  // it (slots[0] trusted every joint that is taken). Signs aligned to the nearest frame;
  // the root heading-free (the frames face different ways).
  const std::array<float, kMaxTopK> w = blend_weights(costs, count);
  history_blend_.joint_count = joint_count_;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    auto rotation = [&](int i) {
      const glm::quat& q = history_.rotations(slots[i])[j];
      return j == 0 ? database_->stored_rotation(q, 0) : q;
    };
    const glm::quat ref = rotation(0);
    glm::quat sum = ref;
    for (int i = 1; i < count; ++i)
      if (history_.trusted(slots[i]).test(ju)) accumulate(sum, rotation(i), ref, w[static_cast<std::size_t>(i)]);
    history_blend_.local_rotations[ju] = count > 1 ? math::normalize_or_identity(sum) : ref;
  }
}

template <class Components>
void Pipeline<Components>::update_history() noexcept {
  if (history_.capacity() == 0) return;
  StreamHistory::Mask trusted;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (flags_.valid[ju] && out_.labels.label[ju] == Label::confident) trusted.set(ju);
  }
  const StreamHistory::Mask turned = was_trusted_ & ~trusted;  // trusted last frame, not now
  was_trusted_ = trusted;
  if (turned.any()) {
    // A fault seen at its first frame (the sensor reports it; a jump or a flip is this
    // frame's step) leaves the earlier entries trusted; any other may have begun up to
    // frozen_s earlier (a freeze is seen after frozen_s of repeats, a shaking or a slow
    // drift into the body late too); a hierarchy child follows its parent.
    StreamHistory::Mask late;
    for (int j = 0; j < joint_count_; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const int p = database_->skeleton().parent(j);
      const Cue cue = out_.labels.decided_by[ju];
      const bool at_onset = cue == Cue::hierarchy && p >= 0 ? !late.test(static_cast<std::size_t>(p))
                                                            : cue == Cue::sensor || out_.labels.abrupt[ju] || out_.labels.flipped[ju];
      if (!at_onset) late.set(ju);
    }
    late &= turned;
    // the frames of the last frozen_s (at this frame's step; one at least)
    const double dt = clean_.time_s - last_time_s_;
    const double step = have_previous_ && dt > 1e-4 && dt <= config().confidence.max_dt_s ? dt : 1.0 / 30.0;
    const long long frames = std::max(1LL, static_cast<long long>(std::ceil(static_cast<double>(config().confidence.frozen_s) / step - 1e-3)));
    if (late.any()) history_.distrust_since(frame_index_ - std::min(frames, static_cast<long long>(history_.capacity())), late);
  }
  if (trusted.any()) history_.push(clean_.pose, frame_index_, trusted);
  ++frame_index_;
}

}  // namespace posegraft

// Settings and the checks (PipelineConfig::validate) complete this header.
#include "posegraft/runtime/settings.hpp"
