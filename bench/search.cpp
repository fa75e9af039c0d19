// posegraft-bench-search: the Eq. 1 search on real data, per search method.
//
//   posegraft-bench-search [--poses N] [--queries Q] [--json] [--methods a,b,...]
//                          [--sequence-length L] [--seed S] [--data DIR]
//                          [--leaf-size N] [--branching B]   (options of "default")
//
// Database: the CMU clips (the shared set when present, else the project's sample),
// retargeted to Kinect v2, mirrored, 30 Hz. Held back for queries (not in the
// database), one clip per kind of motion: 07_12 brisk walk, 09_05 run, 06_15
// basketball dribble and shot, 05_08 dance, 13_30 jumping jacks / side twists /
// squats (the hardest: poses far from everything else). Clips missing from the data
// directory are skipped; at least one must be present.
// --poses N: 0 (default) = the real database as it is; fewer = its first N samples;
// more = the real samples plus synthetic clips, each a copy of a real clip with, per
// joint, a fixed random rotation offset (angle ~ N(0, 3 deg), uniform axis) and
// per-frame jitter (angle ~ N(0, 1 deg)): other performers of the same motions, with
// capture noise. Successor links are kept inside every copy.
//
// Queries: sequences of L consecutive held-back frames (default 30 = 1 s) from random
// start frames; per sequence a random mask of 2..8 joints not confident (their input
// rotation scrambled); the first query of a sequence has no previous output (and the
// solver is reset), the others take the reference's composed output of the previous
// frame as r_{t-1}. Every method answers exactly the same queries.
//
// Output: per method, median/p99/mean microseconds per solve() -- thread CPU time,
// the fastest of --repeat (3) runs of the same solve from the same solver state --
// (p99 over all queries, first queries of sequences included), the median of first queries,
// recall@1 against brute force (a hit = the same sample or the same cost), index
// build time and bytes, rows (float distances), boxes and byte-row bounds evaluated
// per query. --json prints one JSON object per method per line (keys: method, poses,
// queries, median_us, p99_us, mean_us, first_query_median_us, recall_at_1, build_ms,
// memory_bytes, database_bytes, rows_per_query, boxes_per_query,
// row_bounds_per_query, feature_floats, wall_median_us, wall_p99_us).
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/replacement_solver.hpp>
#include <posegraft/runtime/search_flann.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/setup/retarget.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

#include <time.h>

namespace {

// --leaf-size / --branching: options of the "default" method (experiments).
BoxTreeSearch::Options g_default_options;

struct Args {
  long long poses = 0;
  int queries = 300;
  bool json = false;
  int sequence_length = 30;
  int repeat = 3;
  std::string dump;
  unsigned seed = 1;
  std::string data;
  std::string cache;
  std::string methods =
      "brute_force,default,box_tree_float,box_tree_u16,box_tree_u8_boxes,box_tree_u8_rows,box_tree_leaf8_b8,box_tree_leaf4_b16,run_boxes,flann_seeded,"
      "flann_pca_candidates,flann_kdtree_exact,flann_kdtree_approx";
};

[[noreturn]] void usage(const char* why) {
  std::fprintf(stderr,
               "%s\nusage: posegraft-bench-search [--poses N] [--queries Q] [--json] [--methods a,b] "
               "[--sequence-length L] [--repeat R] [--seed S] [--data DIR] [--cache FILE]\n",
               why);
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value after " + k).c_str());
      return argv[++i];
    };
    if (k == "--poses") a.poses = std::atoll(value().c_str());
    else if (k == "--queries") a.queries = std::atoi(value().c_str());
    else if (k == "--json") a.json = true;
    else if (k == "--methods") a.methods = value();
    else if (k == "--sequence-length") a.sequence_length = std::atoi(value().c_str());
    else if (k == "--repeat") a.repeat = std::atoi(value().c_str());
    else if (k == "--dump") a.dump = value();
    else if (k == "--seed") a.seed = static_cast<unsigned>(std::atoi(value().c_str()));
    else if (k == "--data") a.data = value();
    else if (k == "--cache") a.cache = value();
    else if (k == "--leaf-size") g_default_options.leaf_size = std::atoi(value().c_str());
    else if (k == "--branching") g_default_options.branching = std::atoi(value().c_str());
    else usage(("unknown argument " + k).c_str());
  }
  if (a.queries < 1 || a.sequence_length < 1 || a.poses < 0 || a.repeat < 1) usage("bad numbers");
  return a;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::size_t b = 0;
  while (b <= s.size()) {
    const std::size_t e = s.find(',', b);
    out.push_back(s.substr(b, e == std::string::npos ? std::string::npos : e - b));
    if (e == std::string::npos) break;
    b = e + 1;
  }
  return out;
}

// Thread CPU time: excludes time the thread is preempted by other processes (this
// benchmark runs on a shared 2-core machine); wall time is reported beside it.
double thread_cpu_us() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

glm::quat small_rotation(std::mt19937& rng, float sigma_rad) {
  std::normal_distribution<float> n(0.f, 1.f);
  glm::vec3 axis(n(rng), n(rng), n(rng));
  if (glm::dot(axis, axis) < 1e-12f) axis = glm::vec3(1.f, 0.f, 0.f);
  return math::from_axis_angle(glm::normalize(axis), sigma_rad * n(rng));
}

// The real database, optionally cut or scaled up with noisy copies (see header).
PoseDatabase scaled_database(const PoseDatabase& real, long long poses, std::mt19937& rng) {
  if (poses == 0 || poses == real.sample_count()) return real;
  const int n = real.joint_count();
  const auto nu = static_cast<std::size_t>(n);
  std::vector<glm::quat> rot;
  std::vector<SampleSource> src;
  std::vector<int> next;
  std::vector<std::string> names;
  for (int c = 0; c < real.clip_count(); ++c) names.push_back(real.clip_name(c));
  const long long take = std::min<long long>(poses, real.sample_count());
  rot.reserve(static_cast<std::size_t>(poses) * nu);
  for (int s = 0; s < take; ++s) {
    rot.insert(rot.end(), real.sample_rotations(s), real.sample_rotations(s) + n);
    src.push_back(real.source(s));
    next.push_back(real.successor(s) < take ? real.successor(s) : -1);
  }
  // Clip starts of the real database (a clip = a successor chain).
  std::vector<int> starts;
  for (int s = 0; s < real.sample_count(); ++s)
    if (s == 0 || real.successor(s - 1) != s) starts.push_back(s);
  const float deg = math::kPi / 180.f;
  while (static_cast<long long>(src.size()) < poses) {
    const int start = starts[rng() % starts.size()];
    std::array<glm::quat, kMaxJoints> offset;
    for (int j = 0; j < n; ++j) offset[static_cast<std::size_t>(j)] = small_rotation(rng, 3.f * deg);
    for (int s = start;; s = real.successor(s)) {
      const glm::quat* q = real.sample_rotations(s);
      for (int j = 0; j < n; ++j) {
        glm::quat r = q[j] * offset[static_cast<std::size_t>(j)] * small_rotation(rng, 1.f * deg);
        if (j == 0) r = PoseDatabase::database_root(r, real.options().root);
        rot.push_back(math::normalize_or_identity(r));
      }
      src.push_back(real.source(s));
      const bool last = real.successor(s) < 0 || static_cast<long long>(src.size()) >= poses;
      next.push_back(last ? -1 : static_cast<int>(src.size()));
      if (last) break;
    }
  }
  // Synthetic joints that were constant stay constant only if the noise is left out:
  // the noise makes every joint vary, as in a real capture. Keep the real layout by
  // snapping joints that are constant in the real database.
  for (int j = 0; j < n; ++j) {
    if (real.feature_block(j) >= 0) continue;
    for (std::size_t s = 0; s < src.size(); ++s) rot[s * nu + static_cast<std::size_t>(j)] = real.constant_rotation(j);
  }
  return PoseDatabase::from_samples(real.skeleton(), std::move(rot), std::move(src), std::move(next), std::move(names),
                                    real.options());
}

// The default tree without its best-first cold start (depth-first always), to
// measure what best-first buys.
class DepthFirstBoxTree {
 public:
  explicit DepthFirstBoxTree(const PoseDatabase& db) : tree_(db) {}
  const char* name() const noexcept { return "box_tree_depth_first"; }
  std::size_t memory_bytes() const noexcept { return tree_.memory_bytes(); }
  void search(const SearchQuery& q, TopK& out) const noexcept { tree_.search(q, out); }

 private:
  BoxTreeSearch tree_;
};

// A BoxTreeSearch built with other options, under its own method name: V supplies
// `static BoxTreeSearch::Options options()` and `static const char* name()`.
template <class V>
class TreeVariant {
 public:
  explicit TreeVariant(const PoseDatabase& db) : tree_(db, V::options()) {}
  const char* name() const noexcept { return V::name(); }
  std::size_t memory_bytes() const noexcept { return tree_.memory_bytes(); }
  using Scratch = BoxTreeSearch::Scratch;
  void search(const SearchQuery& q, TopK& out, Scratch& s) const noexcept { tree_.search(q, out, s); }
  operator const BoxTreeSearch&() const noexcept { return tree_; }

 private:
  BoxTreeSearch tree_;
};

// Best-first in every query (hints evaluated first), to measure it against the
// default's depth-first warm queries.
struct BestFirst {
  static BoxTreeSearch::Options options() {
    BoxTreeSearch::Options o;
    o.best_first_always = true;
    return o;
  }
  static const char* name() noexcept { return "box_tree_best_first"; }
};
using BestFirstBoxTree = TreeVariant<BestFirst>;

// The default tree with another box storage (BoxTreeSearch::BoxCodes), to measure
// what the codes buy. box_tree_float is the previous default exactly (float boxes,
// leaves of 8 samples, 8 children, no byte rows).
template <BoxTreeSearch::BoxCodes kCodes, int kByteRows = 0>
struct Coded {
  static BoxTreeSearch::Options options() {
    BoxTreeSearch::Options o;
    o.box_codes = kCodes;
    o.byte_rows = kByteRows;
    if (kCodes == BoxTreeSearch::BoxCodes::float32) o.leaf_size = o.branching = 8;
    return o;
  }
  static const char* name() noexcept {
    return kCodes == BoxTreeSearch::BoxCodes::float32 ? "box_tree_float"
           : kCodes == BoxTreeSearch::BoxCodes::uint16 ? "box_tree_u16"
           : kByteRows > 0                             ? "box_tree_u8_rows"
                                                       : "box_tree_u8_boxes";
  }
};
template <BoxTreeSearch::BoxCodes kCodes, int kByteRows = 0>
using CodedBoxTree = TreeVariant<Coded<kCodes, kByteRows>>;

// The default with fixed leaf size and branching (the default chooses them by
// database size).
template <int kLeaf, int kBranching>
struct FixedShape {
  static BoxTreeSearch::Options options() {
    BoxTreeSearch::Options o = g_default_options;
    o.leaf_size = kLeaf;
    o.branching = kBranching;
    return o;
  }
  static const char* name() noexcept { return kLeaf == 4 ? "box_tree_leaf4_b16" : "box_tree_leaf8_b8"; }
};
template <int kLeaf, int kBranching>
using FixedShapeBoxTree = TreeVariant<FixedShape<kLeaf, kBranching>>;

struct QueryCase {
  Pose input;
  std::array<bool, kMaxJoints> confident{};
  bool first = false;  // first of a sequence: no previous output, solver reset
};

struct Outcome {
  int sample = -1;
  float cost = 0.f;
};

struct MethodResult {
  std::string method, search;
  double build_ms = 0.0;
  std::size_t memory_bytes = 0;
  std::vector<double> times_us;   // thread CPU time
  std::vector<double> wall_us;
  std::vector<double> first_us;
  std::vector<Outcome> outcomes;
  std::vector<SearchStats> per_query;
  SearchStats stats;
};

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double idx = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(idx));
  const auto hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (v[hi] - v[lo]) * (idx - static_cast<double>(lo));
}

// Runs every query through one solver. `previous` holds the reference's composed
// outputs (so every method sees the same r_{t-1}); for the reference run itself it is
// filled here.
template <class Search>
MethodResult run_method(const std::string& method, const PoseDatabase& db, const std::vector<QueryCase>& cases,
                        std::vector<Pose>& previous, bool fill_previous, int repeat) {
  MethodResult r;
  r.method = method;
  const Clock::time_point t0 = Clock::now();
  std::shared_ptr<const Search> index;
  if constexpr (std::is_same<Search, BoxTreeSearch>::value) index = std::make_shared<const Search>(db, g_default_options);
  else index = std::make_shared<const Search>(db);
  r.build_ms = ms_since(t0);
  r.memory_bytes = index->memory_bytes();
  r.search = index->name();
  ReplacementSolver<Search> solver(db, index);
  ReplacementResult result;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const QueryCase& c = cases[i];
    ReplacementQuery q;
    q.input = &c.input;
    q.confident = c.confident;
    q.previous_output = c.first ? nullptr : &previous[i - 1];
    if (c.first) solver.reset();
    // The same solve (same warm-start state: a copy of the solver) timed `repeat`
    // times; the fastest is kept, which removes most of the interference of other
    // processes on this shared machine. Work counters come from the last repetition.
    double us = 1e30, wall = 1e30;
    for (int k = 0; k < repeat; ++k) {
      ReplacementSolver<Search> trial = solver;
      SearchStats one;
      trial.set_stats(k + 1 == repeat ? &one : nullptr);
      const Clock::time_point a = Clock::now();
      const double c0 = thread_cpu_us();
      trial.solve(q, result);
      us = std::min(us, thread_cpu_us() - c0);
      wall = std::min(wall, std::chrono::duration<double, std::micro>(Clock::now() - a).count());
      if (k + 1 == repeat) {
        solver = trial;
        r.stats.rows += one.rows;
        r.stats.boxes += one.boxes;
        r.stats.row_bounds += one.row_bounds;
        r.per_query.push_back(one);
      }
    }
    r.wall_us.push_back(wall);
    r.times_us.push_back(us);
    if (c.first) r.first_us.push_back(us);
    r.outcomes.push_back(Outcome{result.matches[0].sample, result.matches[0].cost});
    if (fill_previous) previous[i] = result.composed;
  }
  return r;
}

// --dump FILE: one line per method and query (method, query, first, clip, us, rows, boxes).
std::FILE* g_dump = nullptr;
std::vector<int> g_case_clip;
std::vector<bool> g_case_first;

void report(const MethodResult& m, const MethodResult& reference, const PoseDatabase& db, bool json) {
  if (g_dump)
    for (std::size_t i = 0; i < m.times_us.size(); ++i)
      std::fprintf(g_dump, "%s %zu %d %d %.2f %lld %lld\n", m.method.c_str(), i, g_case_first[i] ? 1 : 0, g_case_clip[i], m.times_us[i],
                   m.per_query[i].rows, m.per_query[i].boxes);
  int hits = 0;
  for (std::size_t i = 0; i < m.outcomes.size(); ++i)
    hits += (m.outcomes[i].sample == reference.outcomes[i].sample || m.outcomes[i].cost == reference.outcomes[i].cost) ? 1 : 0;
  const double q = static_cast<double>(m.outcomes.size());
  const double recall = hits / q;
  double mean = 0.0;
  for (double t : m.times_us) mean += t;
  mean /= q;
  if (json) {
    std::printf(
        "{\"method\":\"%s\",\"search\":\"%s\",\"poses\":%d,\"queries\":%d,\"median_us\":%.2f,\"p99_us\":%.2f,\"mean_us\":%.2f,"
        "\"first_query_median_us\":%.2f,\"recall_at_1\":%.4f,\"build_ms\":%.1f,\"memory_bytes\":%zu,\"database_bytes\":%zu,"
        "\"rows_per_query\":%.1f,\"boxes_per_query\":%.1f,\"row_bounds_per_query\":%.1f,\"feature_floats\":%d,\"wall_median_us\":%.2f,\"wall_p99_us\":%.2f}\n",
        m.method.c_str(), m.search.c_str(), db.sample_count(), static_cast<int>(q), percentile(m.times_us, 0.5),
        percentile(m.times_us, 0.99), mean, percentile(m.first_us, 0.5), recall, m.build_ms, m.memory_bytes, db.memory_bytes(),
        static_cast<double>(m.stats.rows) / q, static_cast<double>(m.stats.boxes) / q, static_cast<double>(m.stats.row_bounds) / q,
        db.feature_dimension(), percentile(m.wall_us, 0.5), percentile(m.wall_us, 0.99));
  } else {
    std::printf("%-21s median %8.1f us  p99 %8.1f us  first %8.1f us  (wall %8.1f / %8.1f)  recall@1 %.4f  build %7.1f ms  index %6.1f MB  rows/q %8.1f  boxes/q %7.1f  row bounds/q %7.1f\n",
                m.method.c_str(), percentile(m.times_us, 0.5), percentile(m.times_us, 0.99), percentile(m.first_us, 0.5),
                percentile(m.wall_us, 0.5), percentile(m.wall_us, 0.99),
                recall, m.build_ms, static_cast<double>(m.memory_bytes) / 1e6, static_cast<double>(m.stats.rows) / q,
                static_cast<double>(m.stats.boxes) / q, static_cast<double>(m.stats.row_bounds) / q);
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  std::string dir = args.data;
  if (dir.empty()) {
    const std::string shared = std::string(POSEGRAFT_SHARED_DATA_DIR) + "/mocap/cmu";
    dir = fs::exists(shared) ? shared : std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu";
  }
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".bvh") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  const Skeleton kinect = layouts::kinect_v2();
  const JointMap map = cmu_joint_map(kinect);
  std::vector<Motion> clips;
  std::vector<Motion> held;
  const std::vector<std::string> held_names = {"07_12", "09_05", "06_15", "05_08", "13_30"};
  const Clock::time_point t_read = Clock::now();
  for (const std::string& f : files) {
    Motion m = retarget(io::read_bvh(f).motion, kinect, map);
    if (std::find(held_names.begin(), held_names.end(), fs::path(f).stem().string()) != held_names.end()) held.push_back(std::move(m));
    else clips.push_back(std::move(m));
  }
  if (held.empty()) {
    std::fprintf(stderr, "none of the held-back clips (07_12, 09_05, 06_15, 05_08, 13_30) found in %s\n", dir.c_str());
    return 1;
  }
  const PoseDatabase real = PoseDatabase::build(kinect, clips);
  std::mt19937 rng(args.seed);
  const Clock::time_point t_scale = Clock::now();
  // --cache: the benchmark database is loaded from FILE when it exists and has the
  // asked size, else built and saved there (the load time is printed).
  PoseDatabase db;
  bool loaded = false;
  if (!args.cache.empty() && fs::exists(args.cache)) {
    const Clock::time_point t = Clock::now();
    db = PoseDatabase::load(args.cache);
    loaded = args.poses == 0 ? db.sample_count() == real.sample_count() : db.sample_count() == args.poses;
    if (!args.json) std::printf("cache %s: %d samples loaded in %.0f ms%s\n", args.cache.c_str(), db.sample_count(), ms_since(t), loaded ? "" : " (wrong size, rebuilding)");
  }
  if (!loaded) {
    db = scaled_database(real, args.poses, rng);
    if (!args.cache.empty()) db.save(args.cache);
  }
  if (!args.json)
    std::printf("data %s: %zu clips (%zu held back), real database %d samples (read+retarget+build %.0f ms); benchmark database %d samples (%.0f ms), %d feature floats, %.1f MB\n",
                dir.c_str(), clips.size(), held.size(), real.sample_count(), std::chrono::duration<double, std::milli>(t_scale - t_read).count(),
                db.sample_count(), ms_since(t_scale), db.feature_dimension(), static_cast<double>(db.memory_bytes()) / 1e6);

  // Query sequences from the held-back clip (30 Hz, frame 0 dropped); their own
  // random stream, so that a cached database gives the same queries.
  rng.seed(args.seed * 7919u + 17u);
  std::vector<Motion> query_clips;
  for (Motion& m : held) {
    m.frames.erase(m.frames.begin());
    query_clips.push_back(resample(m, 30.0));
  }
  const int n = kinect.joint_count();
  std::vector<QueryCase> cases;
  std::normal_distribution<float> nd(0.f, 1.f);
  while (static_cast<int>(cases.size()) < args.queries) {
    const std::size_t clip = rng() % query_clips.size();
    const Motion& queries = query_clips[clip];
    const int len = std::min(args.sequence_length, queries.frame_count());
    const int start = static_cast<int>(rng() % static_cast<unsigned>(queries.frame_count() - len + 1));
    std::array<bool, kMaxJoints> confident{};
    for (int j = 0; j < n; ++j) confident[static_cast<std::size_t>(j)] = true;
    const int broken = 2 + static_cast<int>(rng() % 7);
    for (int k = 0; k < broken;) {
      const int j = static_cast<int>(rng() % static_cast<unsigned>(n));
      if (confident[static_cast<std::size_t>(j)]) {
        confident[static_cast<std::size_t>(j)] = false;
        ++k;
      }
    }
    for (int f = 0; f < len && static_cast<int>(cases.size()) < args.queries; ++f) {
      QueryCase c;
      c.input = queries.frames[static_cast<std::size_t>(start + f)];
      c.confident = confident;
      c.first = f == 0;
      g_case_clip.push_back(static_cast<int>(clip));
      g_case_first.push_back(c.first);
      for (int j = 0; j < n; ++j)
        if (!confident[static_cast<std::size_t>(j)])
          c.input.local_rotations[static_cast<std::size_t>(j)] =
              math::normalize_or_identity(math::quat_wxyz(nd(rng), nd(rng), nd(rng), nd(rng)));
      cases.push_back(c);
    }
  }

  if (!args.dump.empty()) g_dump = std::fopen(args.dump.c_str(), "w");
  std::vector<Pose> previous(cases.size());
  const MethodResult reference = run_method<BruteForceSearch>("brute_force", db, cases, previous, true, args.repeat);
  for (const std::string& m : split(args.methods)) {
    if (m == "brute_force") report(reference, reference, db, args.json);
    else if (m == "default") report(run_method<BoxTreeSearch>("default", db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_depth_first") report(run_method<DepthFirstBoxTree>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_best_first") report(run_method<BestFirstBoxTree>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_float") report(run_method<CodedBoxTree<BoxTreeSearch::BoxCodes::float32>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_u16") report(run_method<CodedBoxTree<BoxTreeSearch::BoxCodes::uint16>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_leaf4_b16") report(run_method<FixedShapeBoxTree<4, 16>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_leaf8_b8") report(run_method<FixedShapeBoxTree<8, 8>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_u8_rows") report(run_method<CodedBoxTree<BoxTreeSearch::BoxCodes::uint8, 1>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "box_tree_u8_boxes") report(run_method<CodedBoxTree<BoxTreeSearch::BoxCodes::uint8>>(m, db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "run_boxes") report(run_method<RunBoxSearch>("run_boxes", db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "flann_seeded") report(run_method<FlannSeededBoxTreeSearch>("flann_seeded", db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "flann_pca_candidates") report(run_method<FlannCandidateSearch>("flann_pca_candidates", db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "flann_kdtree_exact") report(run_method<FlannKdTreeSearch<true>>("flann_kdtree_exact", db, cases, previous, false, args.repeat), reference, db, args.json);
    else if (m == "flann_kdtree_approx") report(run_method<FlannKdTreeSearch<false>>("flann_kdtree_approx", db, cases, previous, false, args.repeat), reference, db, args.json);
    else usage(("unknown method " + m).c_str());
  }
  return 0;
}
