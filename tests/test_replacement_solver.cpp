// ReplacementSolver: Eq. 1 / Eq. 2 on real CMU data retargeted to Kinect v2; every
// accelerated search against the brute-force reference; top-k; no allocation.
#include <posegraft/runtime/search_flann.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/core/layouts.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/runtime/replacement_solver.hpp>
#include <posegraft/setup/retarget.hpp>

#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <cstdlib>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <vector>

// ---- counting global allocation functions (the query path must allocate nothing) ----
namespace {
std::atomic<long long> g_allocations{0};
void* counted_alloc(std::size_t n) {
  ++g_allocations;
  void* p = std::malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
void* counted_aligned_alloc(std::size_t n, std::align_val_t a) {
  ++g_allocations;
  void* p = nullptr;
  const std::size_t al = static_cast<std::size_t>(a) < sizeof(void*) ? sizeof(void*) : static_cast<std::size_t>(a);
  if (posix_memalign(&p, al, n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}
}  // namespace
void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  ++g_allocations;
  return std::malloc(n ? n : 1);
}
void* operator new(std::size_t n, std::align_val_t a) { return counted_aligned_alloc(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_aligned_alloc(n, a); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

using namespace posegraft;

namespace {

using test_support::kSanitized;

struct Data {
  Skeleton skeleton = layouts::kinect_v2();
  PoseDatabase db;
  Motion held;  // a clip not in the database, 30 Hz, frame 0 dropped
};

// Sample CMU clips retargeted to Kinect v2; 13_30 (jumping jacks, twists, squats)
// is held back for queries.
const Data& data() {
  static const Data d = [] {
    Data out;
    const std::string dir = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/";
    const char* files[] = {"03_01", "05_02", "05_08", "06_02", "06_15", "07_01", "07_12", "09_01",
                           "09_05", "09_12", "10_01", "10_04", "12_01", "13_07", "13_11", "13_26"};
    const JointMap map = cmu_joint_map(out.skeleton);
    std::vector<Motion> motions;
    for (const char* f : files) motions.push_back(retarget(io::read_bvh(dir + f + ".bvh").motion, out.skeleton, map));
    out.db = PoseDatabase::build(out.skeleton, motions);
    Motion held = retarget(io::read_bvh(dir + "13_30.bvh").motion, out.skeleton, map);
    held.frames.erase(held.frames.begin());
    out.held = resample(held, 30.0);
    return out;
  }();
  return d;
}

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  return math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
}

// Eq. 1 computed directly from rotations and geodesic angles (independent of rows).
double eq1_reference(const PoseDatabase& db, int sample, const ReplacementQuery& q) {
  const ReplacementWeights defaults;
  const ReplacementWeights& w = q.weights ? *q.weights : defaults;
  const glm::quat* s = db.sample_rotations(sample);
  auto rot = [&](const Pose& p, int j) {
    const glm::quat u = math::normalize_or_identity(p.local_rotations[static_cast<std::size_t>(j)]);
    return j == 0 ? PoseDatabase::database_root(u, db.options().root) : u;
  };
  auto d2 = [](const glm::quat& a, const glm::quat& b) { return 4.0 * (1.0 - std::cos(static_cast<double>(math::geodesic_angle(a, b)))); };
  double cost = 0.0;
  for (int j = 0; j < db.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (q.confident[ju]) {
      cost += w.alpha * w.w_dist[ju] * d2(rot(*q.input, j), s[j]);
      if (q.previous_output) cost += w.beta * w.w_diff[ju] * d2(rot(*q.input, j), rot(*q.previous_output, j));
    } else if (q.previous_output) {
      cost += w.beta * w.w_diff[ju] * d2(s[j], rot(*q.previous_output, j));
    }
  }
  return cost;
}

struct RandomQuery {
  Pose input;
  Pose previous;
  ReplacementWeights weights;
  ReplacementQuery query;
};

// A query of real data: a held-back frame, 2-8 joints not confident (their input
// rotation scrambled, as a broken sensor joint would be), random alpha/beta and
// per-joint weights (some zero), a previous output (a neighbouring held-back frame or
// a database sample) or none.
void make_query(std::mt19937& rng, RandomQuery& r) {
  const Data& d = data();
  const int n = d.skeleton.joint_count();
  const int f = static_cast<int>(rng() % static_cast<unsigned>(d.held.frame_count() - 1)) + 1;
  r.input = d.held.frames[static_cast<std::size_t>(f)];
  r.query = ReplacementQuery{};
  for (int j = 0; j < n; ++j) r.query.confident[static_cast<std::size_t>(j)] = true;
  const int broken = 2 + static_cast<int>(rng() % 7);
  for (int k = 0; k < broken; ++k) {
    const int j = static_cast<int>(rng() % static_cast<unsigned>(n));
    r.query.confident[static_cast<std::size_t>(j)] = false;
    if (rng() % 2) r.input.local_rotations[static_cast<std::size_t>(j)] = random_rotation(rng);
  }
  std::uniform_real_distribution<float> u(0.f, 1.f);
  r.weights = ReplacementWeights{};
  r.weights.alpha = 0.1f + 2.f * u(rng);
  r.weights.beta = rng() % 5 == 0 ? 0.f : 0.1f + 2.f * u(rng);
  if (rng() % 2) {
    for (int j = 0; j < n; ++j) {
      r.weights.w_dist[static_cast<std::size_t>(j)] = rng() % 6 == 0 ? 0.f : 2.f * u(rng);
      r.weights.w_diff[static_cast<std::size_t>(j)] = rng() % 6 == 0 ? 0.f : 2.f * u(rng);
    }
  }
  r.query.weights = rng() % 4 == 0 ? nullptr : &r.weights;
  const unsigned prev_kind = rng() % 3;
  if (prev_kind == 0) {
    r.query.previous_output = nullptr;
  } else {
    if (prev_kind == 1) {
      r.previous = d.held.frames[static_cast<std::size_t>(f - 1)];
    } else {
      const int s = static_cast<int>(rng() % static_cast<unsigned>(d.db.sample_count()));
      r.previous = Pose(n);
      for (int j = 0; j < n; ++j) r.previous.local_rotations[static_cast<std::size_t>(j)] = d.db.sample_rotations(s)[j];
    }
    r.query.previous_output = &r.previous;
  }
  r.query.input = &r.input;
  r.query.top_k = 1 + static_cast<int>(rng() % kMaxTopK);
}

template <class Search>
void check_against_brute_force(int queries, unsigned seed) {
  const Data& d = data();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  ReplacementSolver<Search> solver(d.db);
  std::mt19937 rng(seed);
  RandomQuery r;
  ReplacementResult expected, got;
  int mismatches = 0;
  for (int i = 0; i < queries; ++i) {
    make_query(rng, r);
    if (rng() % 5 == 0) solver.reset();  // also start sequences without warm start
    reference.solve(r.query, expected);
    solver.solve(r.query, got);
    bool same = expected.match_count == got.match_count;
    for (int k = 0; same && k < expected.match_count; ++k)
      same = expected.matches[static_cast<std::size_t>(k)].sample == got.matches[static_cast<std::size_t>(k)].sample &&
             expected.matches[static_cast<std::size_t>(k)].cost == got.matches[static_cast<std::size_t>(k)].cost;
    if (!same) ++mismatches;
  }
  CHECK(mismatches == 0);
}

}  // namespace

TEST_CASE("Database of the sample clips has the Kinect v2 feature layout", "[solver]") {
  const Data& d = data();
  REQUIRE(d.db.sample_count() > 5000);
  CHECK(d.db.feature_joint_count() == 16);
  CHECK(d.db.feature_stride() == 144);
  CHECK(d.held.frame_count() > 500);
}

TEST_CASE("BoxTreeSearch (default) returns the brute-force top-k on random real queries", "[solver]") {
  check_against_brute_force<BoxTreeSearch>(kSanitized ? 300 : 1500, 11u);
}

TEST_CASE("RunBoxSearch returns the brute-force top-k on random real queries", "[solver]") {
  check_against_brute_force<RunBoxSearch>(kSanitized ? 200 : 1000, 12u);
}

TEST_CASE("FlannSeededBoxTreeSearch (exact FLANN-backed) returns the brute-force top-k", "[solver][flann]") {
  check_against_brute_force<FlannSeededBoxTreeSearch>(kSanitized ? 200 : 1000, 13u);
}

TEST_CASE("FLANN's exact kd-tree is the Eq. 1 argmin when the weights are uniform", "[solver][flann]") {
  // Default weights with a previous output: every dimension has weight 1, so FLANN's
  // plain L2 is Eq. 1's metric and its exact mode (eps 0, unlimited checks) finds q-hat.
  const Data& d = data();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  ReplacementSolver<FlannKdTreeSearch<true>> flann(d.db);
  std::mt19937 rng(14);
  RandomQuery r;
  ReplacementResult expected, got;
  int mismatches = 0;
  for (int i = 0; i < (kSanitized ? 20 : 100); ++i) {
    make_query(rng, r);
    r.query.weights = nullptr;
    if (!r.query.previous_output) r.query.previous_output = &r.previous, r.previous = r.input;
    reference.solve(r.query, expected);
    flann.solve(r.query, got);
    if (expected.matches[0].sample != got.matches[0].sample && expected.matches[0].cost != got.matches[0].cost) ++mismatches;
  }
  CHECK(mismatches == 0);
}

TEST_CASE("Default search over several leaf sizes, splits, branchings and traversals is exact", "[solver]") {
  const Data& d = data();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  std::mt19937 rng(5);
  RandomQuery r;
  ReplacementResult expected, got;
  using Codes = BoxTreeSearch::BoxCodes;
  for (int variant = 0; variant < 16; ++variant) {
    const int leaf = variant % 4 == 0 ? 1 : (variant % 4 == 1 ? 5 : (variant % 4 == 2 ? 16 : 64));
    BoxTreeSearch::Options o;
    o.leaf_size = leaf;
    o.split = leaf == 16 ? BoxTreeSearch::Split::widest_dimension : BoxTreeSearch::Split::far_pair;
    o.branching = leaf == 1 ? 2 : (leaf == 5 ? 16 : 8);
    o.best_first_always = leaf == 64;
    // every box storage, byte rows on and off
    o.box_codes = variant / 4 == 0 ? Codes::float32 : (variant / 4 == 1 ? Codes::uint16 : Codes::uint8);
    o.byte_rows = variant / 4 == 3 ? 1 : 0;
    INFO("leaf " << leaf << ", variant " << variant);
    ReplacementSolver<BoxTreeSearch> solver(d.db, std::make_shared<const BoxTreeSearch>(d.db, o));
    int mismatches = 0;
    for (int i = 0; i < (kSanitized ? 20 : 100); ++i) {
      make_query(rng, r);
      if (i % 2) solver.reset();  // cold starts: best-first
      reference.solve(r.query, expected);
      solver.solve(r.query, got);
      for (int k = 0; k < expected.match_count; ++k)
        if (expected.matches[static_cast<std::size_t>(k)].sample != got.matches[static_cast<std::size_t>(k)].sample) ++mismatches;
    }
    CHECK(mismatches == 0);
  }
}

TEST_CASE("Box and byte-row lower bounds never exceed a sample's distance (every box storage)", "[solver][kernel]") {
  // The exactness argument of search.hpp, checked directly: for every sample
  // and every node above it, the bound the search prunes with is <= the distance the
  // brute force computes (strictly below for the coded bounds, which keep a margin).
  const Data& d = data();
  const int n = d.db.sample_count(), stride = d.db.feature_stride();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  using Codes = BoxTreeSearch::BoxCodes;
  std::mt19937 rng(21);
  RandomQuery r;
  ReplacementResult res;
  std::vector<float> box, row;
  std::vector<float> target(static_cast<std::size_t>(stride)), weight(target);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (Codes codes : {Codes::float32, Codes::uint16, Codes::uint8}) {
    BoxTreeSearch::Options o;
    o.box_codes = codes;
    o.leaf_size = codes == Codes::uint16 ? 1 : 8;  // leaves of one row: bounds meet distances
    const BoxTreeSearch tree(d.db, o);
    long long above = 0, equal_coded = 0, checked = 0;
    for (int i = 0; i < (kSanitized ? 4 : 24); ++i) {
      if (i % 2 == 0) {  // a real query
        make_query(rng, r);
        reference.solve(r.query, res);
        std::copy(reference.last_target(), reference.last_target() + stride, target.begin());
        std::copy(reference.last_weight(), reference.last_weight() + stride, weight.begin());
      } else {  // adversarial: targets beyond the data's range, weights from 1e-6 to 1e3
        for (int k = 0; k < stride; ++k) {
          const auto ku = static_cast<std::size_t>(k);
          target[ku] = k < d.db.feature_dimension() ? 3.f * u(rng) - 1.5f : 0.f;
          weight[ku] = k < d.db.feature_dimension() && rng() % 7 != 0 ? std::pow(10.f, 9.f * u(rng) - 6.f) : 0.f;
        }
      }
      SearchQuery q;
      q.target = target.data();
      q.weight = weight.data();
      tree.sample_bounds(q, box, row);
      const float inf = std::numeric_limits<float>::infinity();
      for (int s = 0; s < n; ++s) {
        const float dist = detail::weighted_distance(d.db.feature_row(s), target.data(), weight.data(), stride, inf);
        const auto su = static_cast<std::size_t>(s);
        ++checked;
        if (box[su] > dist || row[su] > dist) ++above;
        if (codes != Codes::float32 && dist > 0.f && (box[su] >= dist || row[su] >= dist)) ++equal_coded;
      }
    }
    INFO("box storage " << static_cast<int>(codes));
    CHECK(checked == (kSanitized ? 4 : 24) * static_cast<long long>(n));
    CHECK(above == 0);
    CHECK(equal_coded == 0);
  }
}

TEST_CASE("Byte-code kernels: every implementation gives the same bits", "[solver][kernel]") {
  std::mt19937 rng(98);
  for (int stride : {16, 24, 48, 144, 152}) {
    const int padded = (stride + 15) / 16 * 16;
    std::vector<std::uint8_t> box(static_cast<std::size_t>(2 * padded)), row(static_cast<std::size_t>(padded));
    for (int rep = 0; rep < 300; ++rep) {
      detail::ByteCodeQuery q;
      for (int k = 0; k < padded; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        const int lo = static_cast<int>(rng() % 256), hi = std::min(255, lo + static_cast<int>(rng() % 64));
        box[static_cast<std::size_t>(2 * (k / 16 * 16) + k % 16)] = static_cast<std::uint8_t>(k < stride ? lo : 0);
        box[static_cast<std::size_t>(2 * (k / 16 * 16) + 16 + k % 16)] = static_cast<std::uint8_t>(k < stride ? hi : 0);
        row[ku] = static_cast<std::uint8_t>(k < stride ? rng() % 256 : 0);
        const int t = static_cast<int>(rng() % 256);
        q.t_ceil[k] = static_cast<std::uint8_t>(t);
        q.t_floor[k] = static_cast<std::uint8_t>(std::max(0, t - static_cast<int>(rng() % 2)));
        q.t_floor_1[k] = static_cast<std::uint8_t>(std::max(0, q.t_floor[k] - 1));
        // the largest integer weight prepare_bytes may give for this stride (sums fit 31 bits)
        q.w[k] = static_cast<std::int16_t>(k < stride && rng() % 5 != 0 ? rng() % (2147483647u / (16u * 181u * 181u * static_cast<unsigned>(padded / 16)) + 1u) : 0);
      }
      q.scale = 1e-6f * static_cast<float>(1 + rng() % 1000);
      const float inf = std::numeric_limits<float>::infinity();
      const float b = detail::byte_box_lower_bound_portable(box.data(), q, stride, inf);
      const float rb = detail::byte_row_lower_bound_portable(row.data(), q, q.t_floor_1, stride, inf);
      CHECK(detail::byte_box_lower_bound_generic(box.data(), q, stride, inf) == b);
      CHECK(detail::byte_box_lower_bound(box.data(), q, stride, inf) == b);
      CHECK(detail::byte_row_lower_bound_generic(row.data(), q, q.t_floor_1, stride, inf) == rb);
      CHECK(detail::byte_row_lower_bound(row.data(), q, q.t_floor_1, stride, inf) == rb);
      // early exit: the same partial sum everywhere, above the bound, or the full value
      const float e = detail::byte_box_lower_bound_portable(box.data(), q, stride, 0.3f * b);
      CHECK((e == b || e > 0.3f * b));
      CHECK(detail::byte_box_lower_bound(box.data(), q, stride, 0.3f * b) == e);
#ifdef POSEGRAFT_AVX2_DISPATCH
      if (detail::cpu_has_avx2()) {
        CHECK(detail::byte_box_lower_bound_avx2(box.data(), q, stride, inf) == b);
        CHECK(detail::byte_row_lower_bound_avx2(row.data(), q, q.t_floor_1, stride, inf) == rb);
        CHECK(detail::byte_box_lower_bound_avx2(box.data(), q, stride, 0.3f * b) == e);
      }
#endif
    }
  }
}

TEST_CASE("Top-k is ascending, unique, and its costs are the Eq. 1 values", "[solver]") {
  const Data& d = data();
  ReplacementSolver<> solver(d.db);
  std::mt19937 rng(21);
  RandomQuery r;
  ReplacementResult res;
  for (int i = 0; i < 200; ++i) {
    make_query(rng, r);
    r.query.top_k = kMaxTopK;
    solver.solve(r.query, res);
    REQUIRE(res.match_count == kMaxTopK);
    for (int k = 0; k < res.match_count; ++k) {
      const Match& m = res.matches[static_cast<std::size_t>(k)];
      if (k > 0) {
        const Match& p = res.matches[static_cast<std::size_t>(k - 1)];
        CHECK((p.cost < m.cost || (p.cost == m.cost && p.sample < m.sample)));
      }
      const double ref = eq1_reference(d.db, m.sample, r.query);
      CHECK(m.cost == Approx(ref).margin(2e-3).epsilon(1e-3));
    }
  }
}

TEST_CASE("Eq. 2: confident joints from the input, the others from q-hat; root keeps its heading", "[solver]") {
  const Data& d = data();
  ReplacementSolver<> solver(d.db);
  Pose input = d.held.frames[100];
  Pose previous = d.held.frames[99];
  // Turn the whole figure by 120 degrees: the heading must not change the match.
  const glm::quat turn = math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), 2.0944f);
  Pose turned = input;
  turned.local_rotations[0] = turn * input.local_rotations[0];
  Pose turned_prev = previous;
  turned_prev.local_rotations[0] = turn * previous.local_rotations[0];
  ReplacementQuery q;
  for (int j = 0; j < d.skeleton.joint_count(); ++j) q.confident[static_cast<std::size_t>(j)] = true;
  q.confident[0] = false;  // root replaced
  q.confident[static_cast<std::size_t>(d.skeleton.index_of("ElbowLeft"))] = false;
  q.confident[static_cast<std::size_t>(d.skeleton.index_of("KneeRight"))] = false;
  q.input = &input;
  q.previous_output = &previous;
  ReplacementResult a, b;
  solver.solve(q, a);
  q.input = &turned;
  q.previous_output = &turned_prev;
  solver.solve(q, b);
  REQUIRE(a.match_count == 1);
  CHECK(a.matches[0].sample == b.matches[0].sample);
  CHECK(a.matches[0].cost == Approx(b.matches[0].cost).margin(1e-4));
  const glm::quat* s = d.db.sample_rotations(b.matches[0].sample);
  for (int j = 1; j < d.skeleton.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (q.confident[ju]) {
      CHECK(math::geodesic_angle(b.composed.local_rotations[ju], turned.local_rotations[ju]) < 1e-6f);
    } else {
      CHECK(math::geodesic_angle(b.composed.local_rotations[ju], s[j]) < 1e-6f);
    }
  }
  // Replaced root: the sample's tilt under the previous output's heading.
  const glm::quat h = PoseDatabase::heading(turned_prev.local_rotations[0]);
  CHECK(math::geodesic_angle(b.composed.local_rotations[0], h * s[0]) < 1e-5f);
  CHECK(math::geodesic_angle(PoseDatabase::heading(b.composed.local_rotations[0]), h) < 1e-4f);
  CHECK(b.composed.root_translation_m == turned.root_translation_m);
}

TEST_CASE("First frame: the replaced joints' input values do not matter", "[solver]") {
  const Data& d = data();
  ReplacementSolver<> solver(d.db);
  std::mt19937 rng(3);
  for (int i = 0; i < 50; ++i) {
    Pose input = d.held.frames[static_cast<std::size_t>(1 + rng() % 500)];
    ReplacementQuery q;
    for (int j = 0; j < d.skeleton.joint_count(); ++j) q.confident[static_cast<std::size_t>(j)] = rng() % 4 != 0;
    q.input = &input;
    ReplacementResult a, b;
    solver.reset();
    solver.solve(q, a);
    for (int j = 0; j < d.skeleton.joint_count(); ++j)
      if (!q.confident[static_cast<std::size_t>(j)]) input.local_rotations[static_cast<std::size_t>(j)] = random_rotation(rng);
    solver.reset();
    solver.solve(q, b);
    CHECK(a.matches[0].sample == b.matches[0].sample);
    CHECK(a.matches[0].cost == b.matches[0].cost);
  }
}

TEST_CASE("A query equal to a database sample finds it at cost 0", "[solver]") {
  const Data& d = data();
  ReplacementSolver<> solver(d.db);
  for (int s : {0, 1234, d.db.sample_count() - 1}) {
    Pose p(d.skeleton.joint_count());
    for (int j = 0; j < d.skeleton.joint_count(); ++j) p.local_rotations[static_cast<std::size_t>(j)] = d.db.sample_rotations(s)[j];
    ReplacementQuery q;
    q.confident.fill(true);
    q.input = &p;
    ReplacementResult r;
    solver.reset();
    solver.solve(q, r);
    REQUIRE(r.match_count == 1);
    CHECK(r.matches[0].cost == Approx(0.0).margin(1e-5));
    // the sample itself or an exact duplicate
    const glm::quat* m = d.db.sample_rotations(r.matches[0].sample);
    for (int j = 0; j < d.skeleton.joint_count(); ++j) CHECK(math::geodesic_angle(m[j], p.local_rotations[static_cast<std::size_t>(j)]) < 2e-3f);
  }
}

TEST_CASE("solve() allocates nothing", "[solver][alloc]") {
  const Data& d = data();
  ReplacementSolver<> tree(d.db);
  ReplacementSolver<BruteForceSearch> brute(d.db);
  ReplacementSolver<RunBoxSearch> runs(d.db);
  std::mt19937 rng(8);
  std::vector<RandomQuery> queries(40);
  for (RandomQuery& r : queries) make_query(rng, r);
  ReplacementResult res;
  const long long before = g_allocations.load();
  for (RandomQuery& r : queries) {
    tree.solve(r.query, res);
    brute.solve(r.query, res);
    runs.solve(r.query, res);
  }
  tree.reset();
  const long long after = g_allocations.load();
  CHECK(after - before == 0);
  // the counter is live: a vector allocates
  std::vector<int> v(10);
  CHECK(g_allocations.load() > after);
  // FLANN allocates inside every query (documented in search_flann.hpp).
  ReplacementSolver<FlannCandidateSearch> flann(d.db);
  const long long f0 = g_allocations.load();
  flann.solve(queries.front().query, res);
  CHECK(g_allocations.load() > f0);
}

TEST_CASE("Empty database: no match, the input is passed through", "[solver]") {
  const Skeleton s = layouts::nite2();
  const PoseDatabase db = PoseDatabase::from_samples(s, {}, {}, {}, {});
  ReplacementSolver<> solver(db);
  Pose p(s.joint_count());
  ReplacementQuery q;
  q.input = &p;
  ReplacementResult r;
  solver.solve(q, r);
  CHECK(r.match_count == 0);
  CHECK(r.composed.joint_count == s.joint_count());
}

TEST_CASE("Search kernels: every implementation gives the same bits; bounds never exceed distances", "[solver][kernel]") {
  std::mt19937 rng(99);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int stride : {8, 16, 24, 48, 144, 152}) {
    std::vector<float> x(static_cast<std::size_t>(stride)), t(x), w(x), y(x);
    std::vector<float> box(static_cast<std::size_t>(detail::box_floats(stride)));
    for (int rep = 0; rep < 200; ++rep) {
      for (int d = 0; d < stride; ++d) {
        const auto du = static_cast<std::size_t>(d);
        x[du] = u(rng);
        y[du] = x[du] + 0.3f * u(rng);
        t[du] = u(rng);
        w[du] = rep % 3 == 0 && d % 5 == 0 ? 0.f : u(rng) + 1.f;
      }
      std::vector<float> rows(x);
      rows.insert(rows.end(), y.begin(), y.end());
      detail::box_of_rows(rows.data(), 2, stride, box.data());
      const float inf = std::numeric_limits<float>::infinity();
      const float d = detail::weighted_distance_generic(x.data(), t.data(), w.data(), stride, inf);
      const float dy = detail::weighted_distance_generic(y.data(), t.data(), w.data(), stride, inf);
      const float b = detail::box_lower_bound_generic(box.data(), t.data(), w.data(), stride, inf);
      CHECK(b <= d);
      CHECK(b <= dy);
      CHECK(detail::weighted_distance(x.data(), t.data(), w.data(), stride, inf) == d);
      CHECK(detail::box_lower_bound(box.data(), t.data(), w.data(), stride, inf) == b);
      // a box of one row bounds with that row's own distance, bit for bit
      detail::box_of_rows(x.data(), 1, stride, box.data());
      CHECK(detail::box_lower_bound(box.data(), t.data(), w.data(), stride, inf) == d);
      // early exit returns a partial sum above the bound, never a smaller one
      const float e = detail::weighted_distance(x.data(), t.data(), w.data(), stride, 0.25f * d);
      CHECK((e == d || e > 0.25f * d));
#ifdef POSEGRAFT_AVX2_DISPATCH
      if (detail::cpu_has_avx2()) {
        CHECK(detail::weighted_distance_avx2(x.data(), t.data(), w.data(), stride, inf) == d);
        CHECK(detail::box_lower_bound_avx2(box.data(), t.data(), w.data(), stride, inf) == d);
      }
#endif
    }
  }
}

TEST_CASE("Work limit: the anytime search stops where told and never claims an answer it did not prove", "[solver]") {
  const Data& d = data();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  // Two traversals under a limit: depth-first (the default below kLargeDatabase samples)
  // and best-first (from kLargeDatabase samples; forced here by best_first_always).
  BoxTreeSearch::Options by_bound;
  by_bound.best_first_always = true;
  const BoxTreeSearch depth_tree(d.db), bound_tree(d.db, by_bound);
  BoxTreeSearch::Scratch depth_scratch(depth_tree), bound_scratch(bound_tree);
  const BruteForceSearch brute(d.db);
  std::mt19937 rng(17);
  RandomQuery r;
  ReplacementResult expected;
  const long long limits[] = {1, 20, 100, 400, 1500, 6000, 1000000000LL};
  int cut = 0, complete_checked = 0;
  for (int i = 0; i < (kSanitized ? 15 : 80); ++i) {
    make_query(rng, r);
    reference.solve(r.query, expected);
    SearchQuery q;
    q.target = reference.last_target();
    q.weight = reference.last_weight();
    q.top_k = r.query.top_k;
    // warm (hints: the exact answer's neighbours in the database) or cold
    int hints[2] = {std::max(0, expected.matches[0].sample - 3), std::min(d.db.sample_count() - 1, expected.matches[0].sample + 5)};
    if (i % 2) {
      q.hints = hints;
      q.hint_count = 2;
    }
    TopK exact;
    brute.search(q, exact);
    float previous_best = std::numeric_limits<float>::infinity();
    for (const long long limit : limits) {
      q.work_limit = limit;
      TopK got;
      if (i % 3 == 0) depth_tree.search(q, got, depth_scratch);  // best-first at cold starts
      else if (i % 3 == 1) bound_tree.search(q, got, bound_scratch);  // best-first always
      else depth_tree.search(q, got);  // depth-first always
      INFO("query " << i << ", limit " << limit);
      REQUIRE(got.count >= 1);
      for (int k = 0; k < got.count; ++k) {
        const auto ku = static_cast<std::size_t>(k);
        REQUIRE(got.sample[ku] >= 0);
        REQUIRE(got.sample[ku] < d.db.sample_count());
        // every reported cost is the sample's real distance
        CHECK(got.cost[ku] == detail::weighted_distance(d.db.feature_row(got.sample[ku]), q.target, q.weight, d.db.feature_stride(),
                                                        std::numeric_limits<float>::infinity()));
      }
      // the truncated traversal is a prefix of the longer one: never worse with more work
      CHECK(got.cost[0] <= previous_best);
      previous_best = got.cost[0];
      CHECK(got.cost[0] >= exact.cost[0]);
      if (got.complete) {
        ++complete_checked;
        REQUIRE(got.count == exact.count);
        for (int k = 0; k < got.count; ++k) CHECK(got.sample[static_cast<std::size_t>(k)] == exact.sample[static_cast<std::size_t>(k)]);
      } else {
        ++cut;
      }
      if (limit == 1000000000LL) CHECK(got.complete);
    }
  }
  // both outcomes were exercised
  CHECK(cut > 0);
  CHECK(complete_checked > 0);

  // The brute force honours the limit too: the best of the first N samples.
  SearchQuery q;
  make_query(rng, r);
  reference.solve(r.query, expected);
  q.target = reference.last_target();
  q.weight = reference.last_weight();
  q.work_limit = 100;
  TopK got;
  brute.search(q, got);
  CHECK_FALSE(got.complete);
  float best = std::numeric_limits<float>::infinity();
  for (int s = 0; s < 100; ++s)
    best = std::min(best, detail::weighted_distance(d.db.feature_row(s), q.target, q.weight, d.db.feature_stride(), std::numeric_limits<float>::infinity()));
  CHECK(got.cost[0] == best);
  CHECK(got.sample[0] < 100);

  // ReplacementQuery::work_limit reaches the search; 0 (the default) is exact.
  ReplacementSolver<> solver(d.db);
  ReplacementResult result;
  r.query.work_limit = 1;
  solver.solve(r.query, result);
  CHECK_FALSE(result.complete);
  CHECK(result.match_count >= 1);
  solver.reset();
  r.query.work_limit = 0;
  solver.solve(r.query, result);
  CHECK(result.complete);
  CHECK(result.matches[0].sample == expected.matches[0].sample);
}

TEST_CASE("Best-first dives to its first top_k samples: a cold search cut at once costs about one descent", "[solver]") {
  // Without the dive, a cold best-first search pops near-equal bounds level by level before
  // its first leaf; a work limit only cuts once top_k samples are held, so that cost was
  // outside every limit (1M poses: ~7,800 box bounds on a pipeline's first search).
  const Data& d = data();
  ReplacementSolver<BruteForceSearch> reference(d.db);
  BoxTreeSearch::Options by_bound;
  by_bound.best_first_always = true;
  const BoxTreeSearch tree(d.db, by_bound);
  BoxTreeSearch::Scratch scratch(tree);
  std::mt19937 rng(23);
  RandomQuery r;
  ReplacementResult expected;
  long long worst = 0, worst_exact = 0;
  for (int i = 0; i < (kSanitized ? 10 : 60); ++i) {
    make_query(rng, r);
    reference.solve(r.query, expected);
    SearchQuery q;
    q.target = reference.last_target();
    q.weight = reference.last_weight();
    q.top_k = 1 + i % kMaxTopK;
    SearchStats cut_stats, exact_stats;
    q.work_limit = 1;
    q.stats = &cut_stats;
    TopK got;
    tree.search(q, got, scratch);
    REQUIRE(got.count == q.top_k);
    worst = std::max(worst, cut_stats.boxes);
    q.work_limit = 0;
    q.stats = &exact_stats;
    tree.search(q, got, scratch);
    worst_exact = std::max(worst_exact, exact_stats.boxes);
  }
  WARN("cold, cut at once: at most " << worst << " box bounds (exact: " << worst_exact << "), tree of " << tree.node_count() << " nodes");
  CHECK(10 * worst < worst_exact);  // 27 against 923 here; 563 without the dive
}
