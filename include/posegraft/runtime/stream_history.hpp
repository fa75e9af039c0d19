// posegraft/runtime/stream_history.hpp -- the stream's own trusted poses, searched beside the database.
//
// A motion-capture database holds other people's motion. The person in front of the sensor
// repeats their own: a walk, a wave, a dance figure come back every few seconds, and in
// the frames where every joint was trusted the sensor showed exactly how THIS person moves
// the limb that is now folded into the body, frozen or dropped. StreamHistory keeps the
// last `capacity` such frames of one stream (a ring buffer, features in the database's
// row layout) and finds the one whose trusted joints are closest to the current frame's:
//
//   h^ = argmin_h  alpha sum_{c in Mconf} w_c^dist ||p^c - h^c||^2          (Eq. 1, first term)
//
// The Pipeline (pipeline.hpp) takes h^'s rotations for the joints it must replace when h^
// matches the trusted joints more closely than the database's best sample does (the same
// term, computed on that sample). There is no temporal term: the beta term that keeps a
// database replacement close to the previous output held the history's answer near the
// value shown at the fault's onset (measured: docs/pipeline.md, "The stream's own history").
//
// Every frame enters with the joints that were trusted in it (valid and confident: a joint
// with an own estimate, a replacement or a missing joint is not), and only trusted joints
// are matched or taken. Some faults are seen a few frames after they began (a frozen
// joint after `ConfidenceConfig::frozen_s` of exact repeats, a jitter burst after two
// velocity reversals), so `distrust_since(frame, joints)` takes the trust of joints that
// turn low back from the newest entries: the Pipeline does so for the frames of the
// last frozen_s, except for faults seen at their first frame (the sensor's report, a jump).
//
// nearest_k() returns several entries that lie apart in time (other repeats of the
// movement, not the neighbours of one moment); the Pipeline blends them
// (PipelineConfig::history_top_k, history_separation_frames).
//
// Cost: one weighted distance per entry (the database's SIMD kernel; nearest() with early
// exit; measured in docs/benchmarks.md and docs/pipeline.md); nothing is searched when the
// Pipeline needs no replacement.
//
// Thread safety: one StreamHistory per stream (it is per-stream state plus query scratch);
// the const members may be called concurrently (nearest_k is not const: it writes scratch).
// Everything except the constructor and assignment is noexcept and allocation-free.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/runtime/replacement_solver.hpp"
#include "posegraft/runtime/search.hpp"
#include "posegraft/setup/pose_database.hpp"

#include <algorithm>
#include <array>
#include <bitset>
#include <cstddef>
#include <limits>
#include <vector>

namespace posegraft {

class StreamHistory {
 public:
  StreamHistory() = default;
  /// Room for `capacity` frames (>= 0; 0 = a history that never holds anything) in the
  /// feature layout of `database` (which must outlive this object). Allocates.
  StreamHistory(const PoseDatabase& database, int capacity);

  /// Forgets every entry.
  void reset() noexcept {
    size_ = 0;
    next_ = 0;
  }

  int capacity() const noexcept { return capacity_; }
  /// Entries held (<= capacity()).
  int size() const noexcept { return size_; }

  /// Per joint: was it trusted in an entry's frame.
  using Mask = std::bitset<static_cast<std::size_t>(kMaxJoints)>;

  /// Appends `pose` (local rotations of the database's skeleton) as the frame with index
  /// `frame`, with the joints that were trusted in it; frame indices must increase. When
  /// full, the oldest entry is overwritten. Joints not trusted are never matched and never
  /// taken from the entry.
  void push(const Pose& pose, long long frame, const Mask& trusted) noexcept;
  /// The same with every joint trusted.
  void push(const Pose& pose, long long frame) noexcept { push(pose, frame, Mask().set()); }

  /// Marks `joints` as not trusted in the newest entries whose frame index is >= `frame`.
  void distrust_since(long long frame, const Mask& joints) noexcept;

  /// Sets the query: targets p^c of the joints with confident[j] (their rotation in
  /// `input`) weighted alpha * w_dist[j]; every other joint weight 0. Only entries that
  /// trusted every feature joint with a non-zero weight are searched, and every joint of
  /// `needed` (the joints the caller wants from the entry) that some held entry trusted;
  /// a needed joint that no held entry trusted does not restrict the search.
  void prepare(const Pose& input, const std::array<bool, kMaxJoints>& confident,
               const ReplacementWeights& weights, const Mask& needed = Mask()) noexcept;

  /// Joints trusted in at least one held entry.
  Mask ever_trusted() const noexcept;

  /// The prepared query's cost of a feature row in the database's layout (e.g.
  /// database.feature_row(sample)), for comparison with nearest().
  float cost(const float* row) const noexcept {
    return stride_ > 0 ? detail::weighted_distance(row, target_.data(), weight_.data(), stride_,
                                                   std::numeric_limits<float>::infinity())
                       : 0.f;
  }

  /// The entry of smallest prepared cost below `bound` (pass infinity for any): its slot,
  /// or -1 when none is below the bound (or the history is empty). `cost_out` receives its cost.
  int nearest(float bound, float& cost_out) const noexcept;

  /// Up to `k` entries (1 <= k <= kMaxTopK) of small prepared cost that lie at least
  /// `separation` frames apart, chosen greedily: the nearest entry, then the nearest of
  /// those at least `separation` frames from every entry taken, and so on (separation
  /// <= 1: the k nearest). Writes their slots and costs in ascending cost to slots[0..n)
  /// and costs[0..n) and returns n (0 when no entry serves the prepared query); slots[0]
  /// is nearest()'s answer. Costs every entry in full (no early exit), into scratch of
  /// this object: not const, so not concurrently with other calls on the same object.
  int nearest_k(int k, long long separation, int* slots, float* costs) noexcept;

  /// Local rotations of the entry in `slot` (joint_count() of them, as pushed).
  const glm::quat* rotations(int slot) const noexcept {
    return rotations_.data() + static_cast<std::size_t>(slot) * static_cast<std::size_t>(joint_count_);
  }
  /// Frame index the entry in `slot` was pushed with.
  long long frame(int slot) const noexcept { return frames_[static_cast<std::size_t>(slot)]; }
  /// Joints trusted in the entry in `slot`.
  const Mask& trusted(int slot) const noexcept { return masks_[static_cast<std::size_t>(slot)]; }

  int joint_count() const noexcept { return joint_count_; }

 private:
  const PoseDatabase* db_ = nullptr;
  int capacity_ = 0;
  int joint_count_ = 0;
  int stride_ = 0;
  int size_ = 0;
  int next_ = 0;  // slot the next push writes
  detail::aligned_vector<float> rows_;
  std::vector<glm::quat> rotations_;
  std::vector<long long> frames_;
  std::vector<Mask> masks_;
  detail::aligned_vector<float> target_, weight_;
  std::vector<float> entry_cost_;  // nearest_k's scratch, per slot
  Mask required_;  // joints an entry must have trusted to serve the prepared query

  /// The held entries are the size_ slots before next_ (cyclically), oldest first: the slot
  /// of the one at position `pos` (0 = the oldest).
  int slot_at(int pos) const noexcept {
    const int s = next_ - size_ + pos;
    return s < 0 ? s + capacity_ : s >= capacity_ ? s - capacity_ : s;
  }
  /// The prepared cost of the entry in slot `s`, with the kernel's early exit at `bound`;
  /// infinity when the entry does not serve the prepared query (a required joint untrusted).
  float entry_cost(int s, float bound) const noexcept {
    const auto su = static_cast<std::size_t>(s);
    if ((masks_[su] & required_) != required_) return std::numeric_limits<float>::infinity();
    return detail::weighted_distance(rows_.data() + su * static_cast<std::size_t>(stride_), target_.data(), weight_.data(), stride_, bound);
  }
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline StreamHistory::StreamHistory(const PoseDatabase& database, int capacity)
    : db_(&database),
      capacity_(capacity > 0 ? capacity : 0),
      joint_count_(database.joint_count()),
      stride_(database.feature_stride()),
      rows_(static_cast<std::size_t>(capacity_) * static_cast<std::size_t>(stride_), 0.f),
      rotations_(static_cast<std::size_t>(capacity_) * static_cast<std::size_t>(joint_count_), math::identity()),
      frames_(static_cast<std::size_t>(capacity_), 0),
      masks_(static_cast<std::size_t>(capacity_)),
      target_(static_cast<std::size_t>(stride_), 0.f),
      weight_(static_cast<std::size_t>(stride_), 0.f),
      entry_cost_(static_cast<std::size_t>(capacity_), 0.f) {}

inline void StreamHistory::push(const Pose& pose, long long frame, const Mask& trusted) noexcept {
  if (capacity_ == 0) return;
  POSEGRAFT_ASSERT(pose.joint_count == joint_count_, "StreamHistory::push: pose and database joint counts differ");
  const auto slot = static_cast<std::size_t>(next_);
  float* row = rows_.data() + slot * static_cast<std::size_t>(stride_);
  for (int b = 0; b < db_->feature_joint_count(); ++b) {
    const int j = db_->feature_joint(b);
    PoseDatabase::rotation_feature(db_->stored_rotation(pose.local_rotations[static_cast<std::size_t>(j)], j),
                                   row + PoseDatabase::kFeatureFloatsPerJoint * b);
  }
  glm::quat* r = rotations_.data() + slot * static_cast<std::size_t>(joint_count_);
  for (int j = 0; j < joint_count_; ++j) r[j] = pose.local_rotations[static_cast<std::size_t>(j)];
  frames_[slot] = frame;
  masks_[slot] = trusted;
  next_ = next_ + 1 == capacity_ ? 0 : next_ + 1;
  if (size_ < capacity_) ++size_;
}

inline void StreamHistory::distrust_since(long long frame, const Mask& joints) noexcept {
  for (int i = size_ - 1; i >= 0; --i) {  // newest first
    const auto s = static_cast<std::size_t>(slot_at(i));
    if (frames_[s] < frame) break;
    masks_[s] &= ~joints;
  }
}

inline StreamHistory::Mask StreamHistory::ever_trusted() const noexcept {
  Mask any;
  for (int i = 0; i < size_; ++i) any |= masks_[static_cast<std::size_t>(slot_at(i))];
  return any;
}

inline void StreamHistory::prepare(const Pose& input, const std::array<bool, kMaxJoints>& confident,
                                   const ReplacementWeights& weights, const Mask& needed) noexcept {
  if (!db_) return;
  std::fill(target_.begin(), target_.end(), 0.f);
  std::fill(weight_.begin(), weight_.end(), 0.f);
  required_ = needed.any() ? needed & ever_trusted() : Mask();
  for (int b = 0; b < db_->feature_joint_count(); ++b) {
    const int j = db_->feature_joint(b);
    const auto ju = static_cast<std::size_t>(j);
    const float w = weights.alpha * weights.w_dist[ju];
    if (!confident[ju] || !(w > 0.f)) continue;  // also rejects NaN weights
    required_.set(ju);
    const auto o = static_cast<std::size_t>(PoseDatabase::kFeatureFloatsPerJoint * b);
    PoseDatabase::rotation_feature(db_->stored_rotation(input.local_rotations[ju], j), target_.data() + o);
    for (std::size_t i = 0; i < static_cast<std::size_t>(PoseDatabase::kFeatureFloatsPerJoint); ++i) weight_[o + i] = w;
  }
}

inline int StreamHistory::nearest(float bound, float& cost_out) const noexcept {
  int best = -1;
  float best_cost = bound;
  for (int i = 0; i < size_; ++i) {  // oldest first: ties go to the oldest
    const int s = slot_at(i);
    const float c = entry_cost(s, best_cost);
    if (c < best_cost) {
      best_cost = c;
      best = s;
    }
  }
  cost_out = best_cost;
  return best;
}

inline int StreamHistory::nearest_k(int k, long long separation, int* slots, float* costs) noexcept {
  k = std::min(std::max(k, 1), kMaxTopK);
  const float inf = std::numeric_limits<float>::infinity();
  // Every held entry's cost (infinity: not serving the query), then k rounds of "take the
  // cheapest, rule out its neighbours in time". Only held slots are ever read.
  for (int i = 0; i < size_; ++i) {
    const int s = slot_at(i);
    entry_cost_[static_cast<std::size_t>(s)] = entry_cost(s, inf);
  }
  int n = 0;
  while (n < k) {
    int best = -1, best_pos = -1;
    float best_cost = inf;
    for (int i = 0; i < size_; ++i) {  // ties: the oldest, as nearest()
      const int s = slot_at(i);
      if (entry_cost_[static_cast<std::size_t>(s)] < best_cost) {
        best_cost = entry_cost_[static_cast<std::size_t>(s)];
        best = s;
        best_pos = i;
      }
    }
    if (best < 0) break;
    slots[n] = best;
    costs[n] = best_cost;
    ++n;
    // Frame indices increase along the ring, so the entries closer than `separation`
    // frames lie within separation - 1 positions of the one taken.
    const long long at = frames_[static_cast<std::size_t>(best)];
    const long long reach = std::min<long long>(std::max<long long>(separation - 1, 0), size_);
    const int lo = static_cast<int>(std::max<long long>(0, best_pos - reach));
    const int hi = static_cast<int>(std::min<long long>(size_ - 1, best_pos + reach));
    for (int i = lo; i <= hi; ++i) {
      const int s = slot_at(i);
      const long long d = frames_[static_cast<std::size_t>(s)] - at;
      if (s == best || (d < separation && -d < separation)) entry_cost_[static_cast<std::size_t>(s)] = inf;
    }
  }
  return n;
}

}  // namespace posegraft
