// posegraft-bench-pipeline: per-frame cost of Pipeline::process on the Kinect v2 layout.
//
//   posegraft-bench-pipeline [--data DIR] [--repeat N] [--input NAME] [--database CACHE] [--top-k K]
//                            [--work-limit W] [--streams N]
//
// Database: every CMU clip of DIR (default: ../shared/data/mocap/cmu when present,
// else the sample clips) except the held-out one, retargeted to kinect_v2, 30 fps,
// mirrored. Input: the held-out clip (NAME, default the last file) at 30 fps with
// injected faults (eval::inject_faults, seed 1). --database CACHE loads a kinect_v2
// PoseDatabase cache instead (e.g. the 1M-pose database that posegraft-bench-search
// --poses 1000000 --cache CACHE writes; its held-back clips 07_12, 09_05, 06_15, 05_08,
// 13_30 are not in it, so take NAME from those); limits are learned from DIR's other
// clips either way. Every frame is timed; the sequence is replayed N times
// (reset() between replays, so each replay's first frame -- no warm start -- is in the
// figures). --work-limit W sets PipelineConfig::search_work_limit (default the
// config's, 1000; 0 = exact); the frames whose search it cut are counted. Also printed:
// the mean joint position error against the truth on frames with a corrupted joint,
// input and output (first replay), and the search's work per searching frame of the
// first replay (box bounds + row distances + row bounds, Pipeline::set_search_stats:
// work_median, work_p99; machine-independent, unlike the times; up to twice what the
// limit counts, which takes a leaf's row once). Baseline in the same run:
// JointConfidence::evaluate alone on the same frames. Prints median / p99 / max in
// microseconds and the ratio to the baseline.
//
// --streams N (default 1): N tracked people over ONE PipelineModel (one search index),
// one Pipeline each, stepped in turn in every frame on one thread as a tracker loop
// would. Stream i's input is the held-out clip with fault seed i + 1 (stream 0's is the
// input above). The times, frame counts, errors and work figures pool every stream; the
// baseline runs on stream 0's frames. For the peak memory of N people (docs/benchmarks.md).
#include <posegraft/posegraft.hpp>
#include <posegraft/tools.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {
double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t k = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(k, v.size() - 1)];
}
}  // namespace

int main(int argc, char** argv) try {
  std::string dir = std::string(POSEGRAFT_SHARED_DATA_DIR) + "/mocap/cmu";
  if (!fs::is_directory(dir)) dir = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu";
  int repeat = 20;
  std::string input_name, cache;
  PipelineConfig config;
  int streams = 1;
  for (int i = 1; i < argc; i += 2) {
    const std::string a = argv[i];
    if (i + 1 >= argc) throw Error("", 0, "option " + a + " needs a value");
    if (a == "--data") dir = argv[i + 1];
    else if (a == "--repeat") repeat = std::max(1, std::atoi(argv[i + 1]));
    else if (a == "--input") input_name = argv[i + 1];
    else if (a == "--database") cache = argv[i + 1];
    else if (a == "--top-k") config.top_k = std::atoi(argv[i + 1]);
    else if (a == "--search-top-k") config.search_top_k = std::atoi(argv[i + 1]);
    else if (a == "--match-separation") config.match_separation_samples = std::atoi(argv[i + 1]);
    else if (a == "--work-limit") config.search_work_limit = std::atoll(argv[i + 1]);
    else if (a == "--history-frames") config.history_frames = std::atoi(argv[i + 1]);
    else if (a == "--history-top-k") config.history_top_k = std::atoi(argv[i + 1]);
    else if (a == "--history-separation") config.history_separation_frames = std::atoi(argv[i + 1]);
    else if (a == "--streams") {
      streams = std::atoi(argv[i + 1]);
      if (streams < 1 || streams > 64) throw Error("", 0, "--streams takes 1..64, not " + std::string(argv[i + 1]));
    } else throw Error("", 0, "unknown option " + a + " (options: --data DIR --repeat N --input NAME --database CACHE --top-k K --search-top-k K --match-separation SAMPLES --work-limit W --history-frames N --history-top-k K --history-separation FRAMES --streams N)");
  }
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".bvh") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.size() < 2) throw Error(dir, 0, "need at least two .bvh files");
  std::size_t input_index = files.size() - 1;
  if (!input_name.empty()) {
    const auto it = std::find_if(files.begin(), files.end(), [&](const std::string& f) { return fs::path(f).stem().string() == input_name; });
    if (it == files.end()) throw Error(dir, 0, "no clip " + input_name + ".bvh");
    input_index = static_cast<std::size_t>(it - files.begin());
  }
  const Skeleton layout = layouts::kinect_v2();
  const JointMap map = cmu_joint_map(layout);
  std::vector<Motion> clips;
  for (std::size_t i = 0; i < files.size(); ++i)
    if (i != input_index) clips.push_back(retarget(io::read_bvh(files[i]).motion, layout, map));
  Motion held = retarget(io::read_bvh(files[input_index]).motion, layout, map);
  if (held.frames.size() < 8) throw Error(files[input_index], 0, "clip too short (fewer than 8 frames)");
  held.frames.erase(held.frames.begin(), held.frames.begin() + kCmuConversionFrames);
  held = resample(held, 30.0);
  const PoseDatabase database = cache.empty() ? PoseDatabase::build(layout, clips) : PoseDatabase::load(cache);
  if (database.joint_count() != layout.joint_count()) throw Error(cache, 0, "not a kinect_v2 database");
  for (int j = 0; j < layout.joint_count(); ++j)
    if (database.skeleton().joint_name(j) != layout.joint_name(j)) throw Error(cache, 0, "not a kinect_v2 database (joint " + layout.joint_name(j) + ")");
  LearnOptions learn;
  learn.widen_only = true;
  learn.skip_leading_frames = kCmuConversionFrames;
  const LimitTable limits = LimitTable::learn(layout, clips, LimitTable::defaults_for(layout), learn);
  eval::FaultConfig faults;
  faults.events_per_second = 1.0;
  std::vector<eval::FaultedSequence> inputs;
  for (int k = 0; k < streams; ++k) inputs.push_back(eval::inject_faults(held, faults, static_cast<std::uint64_t>(k) + 1));
  const eval::FaultedSequence& input = inputs.front();

  const PipelineModel<> model(database, limits, config);
  std::vector<Pipeline<>> pipelines;
  for (int k = 0; k < streams; ++k) pipelines.emplace_back(model);
  const Pipeline<>& pipeline = pipelines.front();
  JointConfidence<> confidence(layout, limits);
  ConfidenceLabels labels;
  std::vector<double> ours, base, work;
  SearchStats stats;  // the search's work per frame (boxes + rows + row bounds), first replay
  long long searched = 0, cut = 0;  // frames with a search, and those the work limit cut
  // Repair quality on the first replay (the replays are identical): mean joint position
  // error against the truth on the frames with a corrupted joint (eval::mean_joint_position_error_m).
  double raw_sum = 0.0, ours_sum = 0.0;
  long long faulty = 0;
  using Clock = std::chrono::steady_clock;
  for (int r = 0; r < repeat; ++r) {
    for (Pipeline<>& p : pipelines) {
      p.reset();
      p.set_search_stats(r == 0 ? &stats : nullptr);
    }
    confidence.reset();
    for (std::size_t fi = 0; fi < input.frames.size(); ++fi) {
      for (std::size_t k = 0; k < pipelines.size(); ++k) {
        const eval::FaultedSequence& in = inputs[k];
        if (fi >= in.frames.size()) continue;
        const Frame& f = in.frames[fi];
        const SearchStats before = stats;
        const auto t0 = Clock::now();
        const PipelineOutput& out = pipelines[k].process(f);
        const auto t1 = Clock::now();
        if (r == 0 && out.match_count > 0)
          work.push_back(static_cast<double>(stats.boxes - before.boxes + stats.rows - before.rows + stats.row_bounds - before.row_bounds));
        if (k == 0) {
          confidence.evaluate(f, labels);
          base.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t1).count());
        }
        if (out.pose.joint_count != layout.joint_count()) return 3;
        searched += out.match_count > 0;
        cut += !out.search_complete;
        bool corrupted = false;
        for (int j = 0; j < layout.joint_count(); ++j) corrupted = corrupted || in.corrupted[fi][static_cast<std::size_t>(j)];
        if (r == 0 && corrupted) {
          const Pose& truth = held.frames[static_cast<std::size_t>(in.truth_frame[fi])];
          raw_sum += eval::mean_joint_position_error_m(layout, f.pose, truth);
          ours_sum += eval::mean_joint_position_error_m(layout, out.pose, truth);
          ++faulty;
        }
        ours.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
      }
    }
  }
  const double m = percentile(ours, 0.5), p99 = percentile(ours, 0.99), mx = percentile(ours, 1.0);
  const double bm = percentile(base, 0.5), bp99 = percentile(base, 0.99);
  if (cache.empty())
    std::printf("database: %d poses (%zu clips of %s, kinect_v2, 30 fps, mirrored)", database.sample_count(), clips.size(), dir.c_str());
  else
    std::printf("database: %d poses (cache %s)", database.sample_count(), cache.c_str());
  std::printf("; input %s, %zu frames x %d replays", fs::path(files[input_index]).filename().string().c_str(), input.frames.size(), repeat);
  if (streams > 1) std::printf(" x %d streams", streams);
  std::printf(", top_k %d, work limit %lld\n", pipeline.config().top_k, pipeline.config().search_work_limit);
  std::printf("{\"method\":\"pipeline\",\"poses\":%d,\"median_us\":%.2f,\"p99_us\":%.2f,\"max_us\":%.2f,\"searched_frames\":%lld,\"cut_frames\":%lld,"
              "\"faulty_frames\":%lld,\"raw_faulty_mm\":%.2f,\"faulty_mm\":%.2f,\"work_median\":%.0f,\"work_p99\":%.0f,\"streams\":%d}\n",
              database.sample_count(), m, p99, mx, searched, cut, faulty, faulty ? 1000.0 * raw_sum / faulty : 0.0,
              faulty ? 1000.0 * ours_sum / faulty : 0.0,
              work.empty() ? 0.0 : percentile(work, 0.5), work.empty() ? 0.0 : percentile(work, 0.99), streams);
  std::printf("{\"method\":\"confidence_only\",\"poses\":%d,\"median_us\":%.2f,\"p99_us\":%.2f}\n", database.sample_count(),
              bm, bp99);
  std::printf("pipeline / confidence stage alone: %.1fx (median), %.1fx (p99)\n", m / bm, p99 / bp99);

  // The stream-history search alone (PipelineConfig::history_frames), its ring full: the
  // input's frames pushed cyclically, then per input frame one prepare + nearest with 4
  // joints not confident (a search over every entry), against one database row distance
  // per entry as the baseline (the same kernel without the ring's bookkeeping); and one
  // prepare + nearest_k as the Pipeline calls it (history_top_k, history_separation_frames).
  if (config.history_frames > 0) {
    StreamHistory history(database, config.history_frames);
    for (long long k = 0; history.size() < history.capacity(); ++k)
      history.push(input.frames[static_cast<std::size_t>(k) % input.frames.size()].pose, k);
    std::array<bool, kMaxJoints> confident{};
    for (int j = 0; j < layout.joint_count(); ++j) confident[static_cast<std::size_t>(j)] = j % 6 != 5;
    std::vector<double> hist, hist_k, rows;
    volatile float sink = 0.f;
    std::array<int, kMaxTopK> slots{};
    std::array<float, kMaxTopK> costs{};
    for (int r = 0; r < repeat; ++r)
      for (const Frame& f : input.frames) {
        const auto t0 = Clock::now();
        history.prepare(f.pose, confident, config.weights);
        float cost = 0.f;
        sink = sink + static_cast<float>(history.nearest(std::numeric_limits<float>::infinity(), cost));
        const auto t1 = Clock::now();
        for (int s = 0; s < history.capacity(); ++s) sink = sink + history.cost(database.feature_row(s % database.sample_count()));
        const auto t2 = Clock::now();
        history.prepare(f.pose, confident, config.weights);
        sink = sink + static_cast<float>(history.nearest_k(config.history_top_k, config.history_separation_frames, slots.data(), costs.data()));
        const auto t3 = Clock::now();
        hist.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
        rows.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
        hist_k.push_back(std::chrono::duration<double, std::micro>(t3 - t2).count());
      }
    std::printf("{\"method\":\"history_search\",\"entries\":%d,\"median_us\":%.2f,\"p99_us\":%.2f}\n", history.size(),
                percentile(hist, 0.5), percentile(hist, 0.99));
    std::printf("{\"method\":\"history_search_k\",\"entries\":%d,\"k\":%d,\"separation_frames\":%d,\"median_us\":%.2f,\"p99_us\":%.2f}\n",
                history.size(), config.history_top_k, config.history_separation_frames, percentile(hist_k, 0.5), percentile(hist_k, 0.99));
    std::printf("{\"method\":\"row_distances\",\"rows\":%d,\"median_us\":%.2f,\"p99_us\":%.2f}\n", history.capacity(),
                percentile(rows, 0.5), percentile(rows, 0.99));
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "posegraft-bench-pipeline: %s\n", e.what());
  return 1;
}
