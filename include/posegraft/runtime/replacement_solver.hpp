// posegraft/runtime/replacement_solver.hpp -- Eq. 1 (similar-pose search) and Eq. 2
// (composition) of the seed paper (Tanaka et al., Utsunomiya University).
//
//   q^ = argmin_q [ alpha sum_{c in Mconf} w_c^dist ||p^c - q^c||^2
//                 + beta  sum_j w_j^diff ||r_t^j - r_{t-1}^j||^2 ]          (Eq. 1)
//   r^j = p^j if j in Mconf, q^j otherwise                                  (Eq. 2)
//
// For a confident joint r_t^j = p^j does not depend on q, so the second term only
// involves the replaced joints n: ||q^n - r_{t-1}^n||^2. Eq. 1 is therefore ONE
// weighted nearest-neighbour query over the whole joint vector of q with a per-query
// target (p^c for confident joints, r_{t-1}^n for the others) and per-query diagonal
// weights (alpha w_c^dist, beta w_n^diff). On the first frame (no r_{t-1}) the
// second term vanishes and the replaced joints get weight 0.
//
// Distance: ||a - b||^2 := ||R(a) - R(b)||_F^2 = 4 (1 - cos theta(a, b)), the squared
// distance of the database's feature rows (pose_database.hpp): sign-invariant and
// increasing with the geodesic angle. Match::cost is the full Eq. 1 value in that
// metric, including the terms that are the same for every sample (constant joints,
// beta ||p^c - r_{t-1}^c||^2 of the confident joints).
//
// Root: the database root carries no heading. The query root is taken heading-free
// the same way (PoseDatabase::database_root). In the composed pose a confident root
// is the input's (heading included); a replaced root is q^'s tilt under the heading
// of r_{t-1} (or of p when there is no previous output), so the avatar keeps facing
// where it faced. The root translation is always the input's.
//
// Search policy (template parameter, see search.hpp): BoxTreeSearch (default,
// exact), BruteForceSearch (reference), RunBoxSearch (exact, Motion Matching boxes),
// FlannSeededBoxTreeSearch / FlannCandidateSearch (search_flann.hpp).
// Warm start: the previous solve's matches and their successors are evaluated first
// (the exact search then prunes against a near-final bound); reset() forgets them.
//
// Thread safety: the search index is immutable and may be shared by any number of
// solvers (the shared_ptr constructor), each used from its own thread. One solver
// object carries per-sequence warm-start state, query buffers and the policy's
// scratch (BoxTreeSearch: a heap with room for every tree node, ~2 MB at 1M samples):
// solve() and reset() must not run concurrently on the same solver. Copying a solver
// (setup time) copies that state.
// solve() allocates nothing, throws nothing and is deterministic.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/runtime/search.hpp"
#include "posegraft/setup/pose_database.hpp"

#include <array>
#include <cmath>
#include <memory>
#include <type_traits>

namespace posegraft {

struct ReplacementWeights {
  /// Weight of the first term (closeness to the confident input joints).
  float alpha = 1.f;
  /// Weight of the second term (continuity of the replaced joints with r_{t-1}). The
  /// paper gives no values; 1 weighs one degree of jump like one degree of mismatch.
  float beta = 1.f;
  std::array<float, kMaxJoints> w_dist;  ///< per joint, default 1
  std::array<float, kMaxJoints> w_diff;  ///< per joint, default 1
  ReplacementWeights() noexcept {
    w_dist.fill(1.f);
    w_diff.fill(1.f);
  }
};

struct ReplacementQuery {
  const Pose* input = nullptr;                  ///< p: local rotations of the database skeleton
  std::array<bool, kMaxJoints> confident{};     ///< M^conf
  const Pose* previous_output = nullptr;        ///< r_{t-1}; nullptr on the first frame
  const ReplacementWeights* weights = nullptr;  ///< nullptr = defaults
  int top_k = 1;                                ///< 1..kMaxTopK (clamped)
  /// 0 (default): the exact argmin. N > 0: the search stops after N bounds and
  /// distances with the best samples seen (policies that support it; see
  /// SearchQuery::work_limit) and ReplacementResult::complete tells whether it got there.
  long long work_limit = 0;
};

struct Match {
  int sample = -1;
  float cost = 0.f;  ///< Eq. 1 value
};

struct ReplacementResult {
  int match_count = 0;
  std::array<Match, kMaxTopK> matches;  ///< ascending cost (ties: smaller sample); matches[0] = q^
  Pose composed;                        ///< Eq. 2 with q^ (a copy of the input when match_count == 0)
  /// false when ReplacementQuery::work_limit stopped the search before it proved q^ exact.
  bool complete = true;
};

namespace detail {
/// A policy may declare `struct Scratch` (constructed from the policy, owned by each
/// solver, passed to search()); policies without one are called without.
template <class S, class = void>
struct has_scratch : std::false_type {};
template <class S>
struct has_scratch<S, std::void_t<typename S::Scratch>> : std::true_type {};
struct NoScratch {
  template <class S>
  explicit NoScratch(const S&) noexcept {}
};
template <class S, bool = has_scratch<S>::value>
struct ScratchOf {
  using type = NoScratch;
};
template <class S>
struct ScratchOf<S, true> {
  using type = typename S::Scratch;
};
}  // namespace detail

template <class Search = BoxTreeSearch>
class ReplacementSolver {
 public:
  /// The search policy; PipelineModel builds one index of it and shares it.
  using SearchType = Search;
  /// Builds the search index for `database` (setup time; may allocate and throw).
  /// The database must outlive the solver.
  explicit ReplacementSolver(const PoseDatabase& database)
      : ReplacementSolver(database, std::make_shared<const Search>(database)) {}
  /// Shares an index built once for `database` among several solvers (threads).
  ReplacementSolver(const PoseDatabase& database, std::shared_ptr<const Search> index);

  /// Forget the warm-start state (call at the start of a new sequence).
  void reset() noexcept { hint_count_ = 0; }

  /// Eq. 1 and Eq. 2. `query.input` must be non-null with the database's joint count.
  void solve(const ReplacementQuery& query, ReplacementResult& result) noexcept;

  const PoseDatabase& database() const noexcept { return *db_; }
  const Search& search() const noexcept { return *search_; }

  /// The query row and weights of the last solve (feature_stride() floats each) and
  /// the sample-independent part of its cost; for tests and benchmarks.
  const float* last_target() const noexcept { return target_.data(); }
  const float* last_weight() const noexcept { return weight_.data(); }
  float last_constant() const noexcept { return constant_; }
  /// Work counters of every following search are added to *stats (nullptr: off).
  void set_stats(SearchStats* stats) noexcept { stats_ = stats; }

 private:
  void prepare(const ReplacementQuery& q) noexcept;

  const PoseDatabase* db_;
  std::shared_ptr<const Search> search_;
  detail::aligned_vector<float> target_, weight_;
  float constant_ = 0.f;
  std::array<int, 2 * kMaxTopK> hints_{};
  int hint_count_ = 0;
  TopK top_;
  SearchStats* stats_ = nullptr;
  typename detail::ScratchOf<Search>::type scratch_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

template <class Search>
ReplacementSolver<Search>::ReplacementSolver(const PoseDatabase& database, std::shared_ptr<const Search> index)
    : db_(&database), search_(std::move(index)), scratch_(search_ ? *search_ : throw Error("", 0, "ReplacementSolver: null search index")) {
  target_.assign(static_cast<std::size_t>(database.feature_stride()), 0.f);
  weight_.assign(static_cast<std::size_t>(database.feature_stride()), 0.f);
}

namespace detail {
inline float feature_distance(const float a[9], const float b[9]) noexcept {
  float s = 0.f;
  for (int i = 0; i < 9; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return s;
}
}  // namespace detail

template <class Search>
void ReplacementSolver<Search>::prepare(const ReplacementQuery& q) noexcept {
  static const ReplacementWeights defaults;
  const ReplacementWeights& w = q.weights ? *q.weights : defaults;
  const PoseDatabase& db = *db_;
  const int n = db.joint_count();
  auto rotation = [&](const Pose& p, int j) { return db.stored_rotation(p.local_rotations[static_cast<std::size_t>(j)], j); };
  std::fill(weight_.begin(), weight_.end(), 0.f);
  std::fill(target_.begin(), target_.end(), 0.f);
  float constant = 0.f;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    float weight = 0.f;
    float t[9];
    if (q.confident[ju]) {
      weight = w.alpha * w.w_dist[ju];
      PoseDatabase::rotation_feature(rotation(*q.input, j), t);
      if (q.previous_output) {  // beta ||p^c - r_{t-1}^c||^2: the same for every sample
        float r[9];
        PoseDatabase::rotation_feature(rotation(*q.previous_output, j), r);
        constant += w.beta * w.w_diff[ju] * detail::feature_distance(t, r);
      }
    } else if (q.previous_output) {
      weight = w.beta * w.w_diff[ju];
      PoseDatabase::rotation_feature(rotation(*q.previous_output, j), t);
    } else {
      continue;
    }
    if (!(weight > 0.f)) continue;  // also rejects NaN weights
    const int b = db.feature_block(j);
    if (b < 0) {
      float c[9];
      PoseDatabase::rotation_feature(db.constant_rotation(j), c);
      constant += weight * detail::feature_distance(t, c);
    } else {
      const auto o = static_cast<std::size_t>(PoseDatabase::kFeatureFloatsPerJoint * b);
      for (std::size_t i = 0; i < 9; ++i) {
        target_[o + i] = t[i];
        weight_[o + i] = weight;
      }
    }
  }
  constant_ = constant;
}

template <class Search>
void ReplacementSolver<Search>::solve(const ReplacementQuery& q, ReplacementResult& result) noexcept {
  POSEGRAFT_ASSERT(q.input != nullptr, "ReplacementQuery::input is null");
  POSEGRAFT_ASSERT(q.input->joint_count == db_->joint_count(), "input pose and database joint counts differ");
  POSEGRAFT_ASSERT(!q.previous_output || q.previous_output->joint_count == db_->joint_count(),
                   "previous output and database joint counts differ");
  const Pose& p = *q.input;
  result.composed = p;
  result.match_count = 0;
  result.complete = true;
  if (db_->sample_count() == 0) return;
  prepare(q);
  SearchQuery sq;
  sq.target = target_.data();
  sq.weight = weight_.data();
  sq.top_k = q.top_k < 1 ? 1 : (q.top_k > kMaxTopK ? kMaxTopK : q.top_k);
  sq.hints = hints_.data();
  sq.hint_count = hint_count_;
  sq.stats = stats_;
  sq.work_limit = q.work_limit;
  if constexpr (detail::has_scratch<Search>::value) {
    search_->search(sq, top_, scratch_);
  } else {
    search_->search(sq, top_);
  }
  result.match_count = top_.count;
  result.complete = top_.complete;
  hint_count_ = 0;
  for (int i = 0; i < top_.count; ++i) {
    const auto iu = static_cast<std::size_t>(i);
    result.matches[iu].sample = top_.sample[iu];
    result.matches[iu].cost = top_.cost[iu] + constant_;
    hints_[static_cast<std::size_t>(hint_count_++)] = top_.sample[iu];
    const int next = db_->successor(top_.sample[iu]);
    if (next >= 0) hints_[static_cast<std::size_t>(hint_count_++)] = next;
  }
  if (result.match_count == 0) return;
  // Eq. 2.
  const glm::quat* best = db_->sample_rotations(result.matches[0].sample);
  const int n = db_->joint_count();
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (q.confident[ju]) continue;
    if (j == 0) {
      const Pose& facing = q.previous_output ? *q.previous_output : p;
      const glm::quat h = PoseDatabase::heading(math::normalize_or_identity(facing.local_rotations[0]));
      result.composed.local_rotations[0] = math::normalize_or_identity(h * best[0]);
    } else {
      result.composed.local_rotations[ju] = best[j];
    }
  }
}

}  // namespace posegraft
