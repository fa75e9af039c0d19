// StreamHistory: the ring of a stream's trusted frames and its search, against a
// brute-force reference on real CMU poses.
#include "allocation_counter.hpp"
#include "test_support.hpp"

#include <posegraft/core/motion.hpp>
#include <posegraft/runtime/stream_history.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>

#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

using namespace posegraft;

namespace {

struct Setup {
  Motion motion;
  PoseDatabase db;
};

const Setup& setup() {
  static const Setup s = [] {
    Setup r;
    Motion m = io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/13_30.bvh").motion;
    m.frames.erase(m.frames.begin(), m.frames.begin() + kCmuConversionFrames);
    r.motion = resample(m, 30.0);
    r.db = PoseDatabase::build(r.motion.skeleton, {io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/13_07.bvh").motion}, {});
    return r;
  }();
  return s;
}

/// Eq. 1's first term written out: sum over the feature joints with confident[j] of
/// alpha w_dist[j] 4 (1 - cos theta_j), theta_j the angle between the two rotations
/// (the root heading-free, as the database stores it).
double reference_cost(const PoseDatabase& db, const Pose& a, const Pose& b, const std::array<bool, kMaxJoints>& confident,
                      const ReplacementWeights& w) {
  double sum = 0.0;
  for (int k = 0; k < db.feature_joint_count(); ++k) {
    const int j = db.feature_joint(k);
    const auto ju = static_cast<std::size_t>(j);
    if (!confident[ju]) continue;
    glm::quat qa = a.local_rotations[ju], qb = b.local_rotations[ju];
    if (j == 0) {
      qa = PoseDatabase::database_root(qa, db.options().root);
      qb = PoseDatabase::database_root(qb, db.options().root);
    }
    sum += static_cast<double>(w.alpha * w.w_dist[ju]) * 4.0 * (1.0 - std::cos(static_cast<double>(math::geodesic_angle(qa, qb))));
  }
  return sum;
}

}  // namespace

TEST_CASE("StreamHistory finds the brute-force argmin over exactly the frames it holds", "[stream_history]") {
  // Entries with random trust masks, some trust taken back later (distrust_since), queries
  // with random confident and needed sets: the answer is the reference argmin over the
  // entries that trusted every matched joint and every needed joint some entry trusted.
  const Setup& s = setup();
  const int n = s.motion.frame_count();
  REQUIRE(n > 150);
  const int capacity = 40;
  StreamHistory h(s.db, capacity);
  CHECK(h.capacity() == capacity);
  struct Held {
    long long frame;
    int source;
    StreamHistory::Mask trusted;
  };
  std::deque<Held> held;  // as pushed, oldest first
  std::mt19937 rng(7);
  long long frame = 0;
  int queries = 0;
  for (int step = 0; step < 400; ++step) {
    const int source = static_cast<int>(rng() % static_cast<unsigned>(n));
    const int joints = s.motion.skeleton.joint_count();
    const unsigned what = rng() % 12;
    if (what < 2) {  // a joint turned low: its trust in the last few frames taken back
      const long long since = frame - static_cast<long long>(rng() % 8);
      StreamHistory::Mask turned;
      turned.set(rng() % static_cast<unsigned>(joints));
      h.distrust_since(since, turned);
      for (Held& e : held)
        if (e.frame >= since) e.trusted &= ~turned;
    } else {
      StreamHistory::Mask trusted;
      trusted.set();
      if (rng() % 3 == 0)
        for (int k = 0; k < 3; ++k) trusted.reset(rng() % static_cast<unsigned>(joints));
      h.push(s.motion.frames[static_cast<std::size_t>(source)], frame, trusted);
      held.push_back({frame, source, trusted});
      if (static_cast<int>(held.size()) > capacity) held.pop_front();
    }
    frame += 1 + static_cast<long long>(rng() % 2);
    REQUIRE(h.size() == static_cast<int>(held.size()));
    if (held.empty()) continue;

    // A query: another real pose, a random confident set, random per-joint weights.
    const Pose& p = s.motion.frames[static_cast<std::size_t>(rng() % static_cast<unsigned>(n))];
    std::array<bool, kMaxJoints> confident{};
    StreamHistory::Mask needed, matched, ever;
    ReplacementWeights w;
    w.alpha = 0.5f + static_cast<float>(rng() % 100) / 50.f;
    for (int j = 0; j < p.joint_count; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      confident[ju] = rng() % 5 != 0;
      if (!confident[ju] && rng() % 2 == 0) needed.set(ju);
      w.w_dist[ju] = static_cast<float>(rng() % 4);
      if (confident[ju] && w.w_dist[ju] > 0.f && s.db.feature_block(j) >= 0) matched.set(ju);
    }
    for (const Held& e : held) ever |= e.trusted;
    CHECK(h.ever_trusted() == ever);
    const StreamHistory::Mask required = matched | (needed & ever);
    h.prepare(p, confident, w, needed);
    float cost = 0.f;
    const int slot = h.nearest(std::numeric_limits<float>::infinity(), cost);
    double best = std::numeric_limits<double>::infinity();
    for (const Held& e : held)
      if ((e.trusted & required) == required)
        best = std::min(best, reference_cost(s.db, p, s.motion.frames[static_cast<std::size_t>(e.source)], confident, w));
    if (!std::isfinite(best)) {  // no entry trusted what the query needs
      CHECK(slot == -1);
      continue;
    }
    REQUIRE(slot >= 0);
    CHECK((h.trusted(slot) & required) == required);
    // the slot holds one of the entries, and its cost is the reference minimum
    bool found = false;
    for (const Held& e : held)
      if (e.frame == h.frame(slot)) {
        found = true;
        CHECK(h.trusted(slot) == e.trusted);
        const Pose& got = s.motion.frames[static_cast<std::size_t>(e.source)];
        CHECK(reference_cost(s.db, p, got, confident, w) == Approx(best).margin(1e-4).epsilon(1e-4));
        for (int j = 0; j < got.joint_count; ++j)
          CHECK(h.rotations(slot)[j] == got.local_rotations[static_cast<std::size_t>(j)]);
      }
    CHECK(found);
    CHECK(cost == Approx(best).margin(1e-4).epsilon(1e-4));
    // the cost of a database row in the same metric
    const int sample = static_cast<int>(rng() % static_cast<unsigned>(s.db.sample_count()));
    Pose sp(s.db.joint_count());
    for (int j = 0; j < sp.joint_count; ++j) sp.local_rotations[static_cast<std::size_t>(j)] = s.db.sample_rotations(sample)[j];
    CHECK(h.cost(s.db.feature_row(sample)) == Approx(reference_cost(s.db, p, sp, confident, w)).margin(1e-4).epsilon(1e-4));
    // a bound at the minimum: nothing strictly below it
    float none = 0.f;
    CHECK(h.nearest(cost, none) == -1);
    ++queries;
  }
  CHECK(queries > 200);
}

TEST_CASE("StreamHistory::nearest_k takes the nearest entries that lie apart in time, as a brute-force greedy reference does", "[stream_history]") {
  // A wrapped ring with random trust masks; per query the reference costs every entry that
  // serves it, then repeatedly takes the cheapest entry and rules out those closer than
  // `separation` frames to it.
  const Setup& s = setup();
  const int n = s.motion.frame_count();
  const int capacity = 60;
  StreamHistory h(s.db, capacity);
  struct Held {
    long long frame;
    int source;
    StreamHistory::Mask trusted;
  };
  std::deque<Held> held;
  std::mt19937 rng(11);
  long long frame = 0;
  int checked = 0, separated = 0;
  for (int step = 0; step < 300; ++step) {
    const int source = static_cast<int>(rng() % static_cast<unsigned>(n));
    StreamHistory::Mask trusted;
    trusted.set();
    if (rng() % 4 == 0) trusted.reset(rng() % static_cast<unsigned>(s.motion.skeleton.joint_count()));
    h.push(s.motion.frames[static_cast<std::size_t>(source)], frame, trusted);
    held.push_back({frame, source, trusted});
    if (static_cast<int>(held.size()) > capacity) held.pop_front();
    frame += 1 + static_cast<long long>(rng() % 3);
    if (step % 3 != 0) continue;

    const Pose& p = s.motion.frames[static_cast<std::size_t>(rng() % static_cast<unsigned>(n))];
    std::array<bool, kMaxJoints> confident{};
    StreamHistory::Mask required;
    for (int j = 0; j < p.joint_count; ++j) {
      confident[static_cast<std::size_t>(j)] = rng() % 4 != 0;
      if (confident[static_cast<std::size_t>(j)] && s.db.feature_block(j) >= 0) required.set(static_cast<std::size_t>(j));
    }
    const ReplacementWeights w;
    h.prepare(p, confident, w);
    std::vector<std::pair<double, long long>> ref;  // (cost, frame) of the entries that serve the query
    for (const Held& e : held)
      if ((e.trusted & required) == required)
        ref.emplace_back(reference_cost(s.db, p, s.motion.frames[static_cast<std::size_t>(e.source)], confident, w), e.frame);
    const int k = 1 + static_cast<int>(rng() % static_cast<unsigned>(kMaxTopK));
    const long long separation = std::array<long long, 4>{0, 1, 6, 25}[rng() % 4];
    std::vector<std::pair<double, long long>> want;
    std::vector<bool> out(ref.size(), false);
    while (static_cast<int>(want.size()) < k) {
      int best = -1;
      for (std::size_t i = 0; i < ref.size(); ++i)
        if (!out[i] && (best < 0 || ref[i].first < ref[static_cast<std::size_t>(best)].first)) best = static_cast<int>(i);
      if (best < 0) break;
      want.push_back(ref[static_cast<std::size_t>(best)]);
      for (std::size_t i = 0; i < ref.size(); ++i)
        if (std::llabs(ref[i].second - want.back().second) < separation) out[i] = true;
      out[static_cast<std::size_t>(best)] = true;
    }

    std::array<int, kMaxTopK> slots{};
    std::array<float, kMaxTopK> costs{};
    const int got = h.nearest_k(k, separation, slots.data(), costs.data());
    REQUIRE(got == static_cast<int>(want.size()));
    for (int i = 0; i < got; ++i) {
      CHECK(h.frame(slots[static_cast<std::size_t>(i)]) == want[static_cast<std::size_t>(i)].second);
      CHECK(costs[static_cast<std::size_t>(i)] == Approx(want[static_cast<std::size_t>(i)].first).margin(1e-4).epsilon(1e-4));
      if (i > 0) CHECK(costs[static_cast<std::size_t>(i)] >= costs[static_cast<std::size_t>(i) - 1]);
      for (int a = 0; a < i; ++a) CHECK(std::llabs(h.frame(slots[static_cast<std::size_t>(i)]) - h.frame(slots[static_cast<std::size_t>(a)])) >= separation);
    }
    if (got > 0) {
      float cost = 0.f;
      CHECK(h.nearest(std::numeric_limits<float>::infinity(), cost) == slots[0]);
      CHECK(cost == costs[0]);
    }
    ++checked;
    if (separation > 1 && got > 1) ++separated;
  }
  CHECK(checked >= 100);
  CHECK(separated >= 10);
}

TEST_CASE("StreamHistory: the feature does not depend on the quaternions' signs; reset and capacity 0", "[stream_history]") {
  const Setup& s = setup();
  const Pose& p = s.motion.frames[10];
  Pose negated = p;
  for (int j = 0; j < negated.joint_count; ++j) {
    glm::quat& q = negated.local_rotations[static_cast<std::size_t>(j)];
    q = math::quat_wxyz(-q.w, -q.x, -q.y, -q.z);
  }
  std::array<bool, kMaxJoints> all{};
  all.fill(true);
  StreamHistory h(s.db, 4);
  h.push(s.motion.frames[40], 0);
  h.push(negated, 1);
  h.prepare(p, all, ReplacementWeights{});
  float cost = 1.f;
  const int slot = h.nearest(std::numeric_limits<float>::infinity(), cost);
  REQUIRE(slot >= 0);
  CHECK(h.frame(slot) == 1);
  CHECK(cost == Approx(0.0).margin(1e-5));

  h.reset();
  CHECK(h.size() == 0);
  CHECK(h.nearest(std::numeric_limits<float>::infinity(), cost) == -1);

  StreamHistory none(s.db, 0);
  none.push(p, 0);
  CHECK(none.size() == 0);
  none.prepare(p, all, ReplacementWeights{});
  CHECK(none.nearest(std::numeric_limits<float>::infinity(), cost) == -1);
}

TEST_CASE("StreamHistory: push, distrust, prepare, nearest and nearest_k allocate nothing", "[stream_history]") {
  const Setup& s = setup();
  StreamHistory h(s.db, 64);
  std::array<bool, kMaxJoints> confident{};
  confident.fill(true);
  confident[5] = false;
  StreamHistory::Mask confident_mask;
  confident_mask.set(5);
  long allocations = 0;
  int found = 0, found_k = 0;
  {
    test_support::AllocationScope scope;
    for (int f = 0; f < 200; ++f) {
      h.push(s.motion.frames[static_cast<std::size_t>(f)], f);
      if (f % 17 == 0) h.distrust_since(f - 3, confident_mask);
      h.prepare(s.motion.frames[static_cast<std::size_t>(f + 1)], confident, ReplacementWeights{});
      float cost = 0.f;
      found += h.nearest(std::numeric_limits<float>::infinity(), cost) >= 0;
      std::array<int, kMaxTopK> slots{};
      std::array<float, kMaxTopK> costs{};
      found_k += h.nearest_k(4, 10, slots.data(), costs.data()) >= 1;
    }
    allocations = scope.count();
  }
  CHECK(allocations == 0);
  CHECK(found > 150);
  CHECK(found_k > 150);
}
