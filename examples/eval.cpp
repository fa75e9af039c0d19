// posegraft-eval: the evaluation harness (docs/evaluation.md).
//
//   posegraft-eval [--out DIR] [--data DIR] [--kinect DIR] [--layout cmu|kinect_v2] [--quick] [options]
//
// Protocol: leave-one-subject-out over the CMU clips of --data (subject = the file name
// before '_'). For every held-out subject the database holds every OTHER subject
// (mirrored, 30 fps); the input is each of the subject's clips at 30 fps (frame 0, the
// synthetic T-pose, dropped) with sensor-like faults from eval::inject_faults (seeded
// per clip from --seed and the clip's name). Every method sees the same frames, one at
// a time. Error = mean joint position error over the joints that carry data, root
// translation excluded (as tests/test_pipeline.cpp). Then the real Kinect v2
// recordings of --kinect go through PositionsToRotations and the pipeline (kinect_v2
// layout, database = every CMU clip retargeted), without ground truth.
//
// Output: DIR/report.md (tables, figures), DIR/*.svg, DIR/numbers.tsv (every reported
// number except timings: two runs with the same options give identical files).
#include <posegraft/posegraft.hpp>
#include <posegraft/runtime/adapters/positions_to_rotations.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/setup/io/kinect2_csv.hpp>
#include <posegraft/setup/offline.hpp>
#include <posegraft/runtime/pipeline.hpp>

#include "support/database_setup.hpp"
#include "support/eval_baselines.hpp"
#include "support/eval_plots.hpp"
#include "support/svg.hpp"

#include <algorithm>
#include <array>
#include <bitset>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <numeric>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;
namespace ex = posegraft_examples;
namespace ev = posegraft_examples::eval;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

constexpr int kTypes = eval::kFaultTypeCount;
constexpr int kCues = 6;
constexpr double kRadToDeg = 180.0 / math::kPiD;

const char* const kUsage =
    "usage: posegraft-eval [--out DIR] [--data DIR] [--kinect DIR] [--layout cmu|kinect_v2] [--quick]\n"
    "         [--subjects S1,S2,...] [--max-clip-seconds S] [--max-clips-per-subject N] [--no-kinect] [--faults-on DIR]\n"
    "         [--seed N] [--events-per-second R] [--faults TYPE[:WEIGHT],...] [--min-duration S] [--max-duration S]\n"
    "         [--gap S] [--lead-in S] [--jitter-deg D] [--hyperextension-deg MIN,MAX] [--twist-flip-deg MIN,MAX]\n"
    "         [--twist-flip-global] [--corrupt-threshold-deg D] [--drop-frames P] [--onset S] [--rom-threshold-deg D] [--penetration-threshold-m M]\n"
    "         [--holt SMOOTHING,CORRECTION,PREDICTION,JITTER_M,MAX_DEVIATION_M] [--one-euro MINCUTOFF,BETA,DCUTOFF]\n"
    "         [--search-work-limit N] [--rate HZ] [--oracle-labels] [--trace CLIP|all] [--quiet] [--help] [--version]\n"
    "fault types: dropout inferred_wrong fold_into_body hyperextension left_right_swap jitter_burst twist_flip frozen\n";

struct UsageError {
  std::string message;
};

struct Options {
  std::string out = "eval-output";
  std::string data, kinect;
  std::string faults_on;  // cross-dataset: faults on the (rig-mapped) clips of this folder, database = every clip of --data
  std::string layout = "cmu";
  bool quick = false;
  bool kinect_part = true;
  bool quiet = false;
  std::vector<std::string> subjects;
  std::string trace_clip;  // per-frame trace of posegraft on this clip, or "all" of them (DIR/trace_CLIP.tsv)
  long long search_work_limit = PipelineConfig{}.search_work_limit;  // of every posegraft variant (0 = exact)
  double rate_hz = 30.0;        // input and database resampled to this rate
  bool oracle_labels = false;   // every corrupted joint marked missing: the replacement judged alone
  double far_s = 0.5;           // robustness: a frame this far from every fault is "far"
  double max_clip_s = 0.0;      // 0 = whole clips
  int max_clips_per_subject = 0;  // 0 = all
  std::uint64_t seed = 20261213;
  eval::FaultConfig faults;
  float rom_threshold_rad = 0.1745f;      // 10 degrees
  float penetration_threshold_m = 0.05f;
  ev::HoltParameters holt;
  ev::OneEuroParameters one_euro;
  std::string command_line;
};

double parse_number(const std::string& option, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || !std::isfinite(v)) throw UsageError{option + ": expected a number, got '" + value + "'"};
  return v;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::vector<double> parse_numbers(const std::string& option, const std::string& value, std::size_t count) {
  const std::vector<std::string> parts = split(value, ',');
  if (parts.size() != count) throw UsageError{option + ": expected " + std::to_string(count) + " comma-separated numbers, got '" + value + "'"};
  std::vector<double> v;
  for (const std::string& p : parts) v.push_back(parse_number(option, p));
  return v;
}

int fault_type_of(const std::string& name) {
  for (int k = 0; k < kTypes; ++k)
    if (name == eval::to_string(static_cast<eval::FaultType>(k))) return k;
  return -1;
}

bool exists_dir(const std::string& d) {
  std::error_code ec;
  return fs::is_directory(d, ec);
}

Options parse_options(int argc, char** argv) {
  Options o;
  for (int i = 0; i < argc; ++i) o.command_line += (i ? " " : "") + std::string(i == 0 ? "posegraft-eval" : argv[i]);
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError{a + ": missing value"};
      return argv[++i];
    };
    auto deg = [&](double d) { return static_cast<float>(d / kRadToDeg); };
    if (a == "--out") o.out = value();
    else if (a == "--data") o.data = value();
    else if (a == "--kinect") o.kinect = value();
    else if (a == "--layout") {
      o.layout = value();
      if (o.layout != "cmu" && o.layout != "kinect_v2") throw UsageError{"--layout: expected cmu or kinect_v2"};
    } else if (a == "--quick") o.quick = true;
    else if (a == "--no-kinect") o.kinect_part = false;
    else if (a == "--faults-on") o.faults_on = value();
    else if (a == "--quiet") o.quiet = true;
    else if (a == "--search-work-limit") {
      const double v = parse_number(a, value());
      if (!(v >= 0.0) || v > 1e15 || v != std::floor(v)) throw UsageError{"--search-work-limit: expected a non-negative integer"};
      o.search_work_limit = static_cast<long long>(v);
    }
    else if (a == "--trace") o.trace_clip = value();
    else if (a == "--oracle-labels") o.oracle_labels = true;
    else if (a == "--rate") {
      o.rate_hz = parse_number(a, value());
      if (!(o.rate_hz >= 1.0 && o.rate_hz <= 1000.0)) throw UsageError{"--rate: expected a frame rate in 1..1000 Hz"};
    }
    else if (a == "--subjects") o.subjects = split(value(), ',');
    else if (a == "--max-clip-seconds") o.max_clip_s = parse_number(a, value());
    else if (a == "--max-clips-per-subject") o.max_clips_per_subject = static_cast<int>(parse_number(a, value()));
    else if (a == "--seed") {
      const std::string v = value();
      char* end = nullptr;
      o.seed = std::strtoull(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0') throw UsageError{"--seed: expected a non-negative integer"};
    } else if (a == "--events-per-second") {
      o.faults.events_per_second = parse_number(a, value());
    } else if (a == "--faults") {
      o.faults.enabled.fill(false);
      for (const std::string& item : split(value(), ',')) {
        const std::vector<std::string> kv = split(item, ':');
        const int k = fault_type_of(kv[0]);
        if (k < 0 || kv.size() > 2) throw UsageError{"--faults: unknown fault type '" + item + "'"};
        o.faults.enabled[static_cast<std::size_t>(k)] = true;
        if (kv.size() == 2) o.faults.weight[static_cast<std::size_t>(k)] = static_cast<float>(parse_number(a, kv[1]));
      }
    } else if (a == "--min-duration") o.faults.min_duration_s = parse_number(a, value());
    else if (a == "--max-duration") o.faults.max_duration_s = parse_number(a, value());
    else if (a == "--gap") o.faults.gap_s = parse_number(a, value());
    else if (a == "--lead-in") o.faults.lead_in_s = parse_number(a, value());
    else if (a == "--jitter-deg") o.faults.jitter_amplitude_rad = deg(parse_number(a, value()));
    else if (a == "--hyperextension-deg") {
      const std::vector<double> v = parse_numbers(a, value(), 2);
      o.faults.hyperextension_min_rad = deg(v[0]);
      o.faults.hyperextension_max_rad = deg(v[1]);
    } else if (a == "--twist-flip-deg") {
      const std::vector<double> v = parse_numbers(a, value(), 2);
      o.faults.twist_flip_min_rad = deg(v[0]);
      o.faults.twist_flip_max_rad = deg(v[1]);
    } else if (a == "--twist-flip-global") o.faults.twist_flip_keeps_children = true;
    else if (a == "--corrupt-threshold-deg") o.faults.corrupt_threshold_rad = deg(parse_number(a, value()));
    else if (a == "--drop-frames") o.faults.drop_frame_probability = parse_number(a, value());
    else if (a == "--onset") o.faults.onset_s = parse_number(a, value());
    else if (a == "--rom-threshold-deg") o.rom_threshold_rad = deg(parse_number(a, value()));
    else if (a == "--penetration-threshold-m") o.penetration_threshold_m = static_cast<float>(parse_number(a, value()));
    else if (a == "--holt") {
      const std::vector<double> v = parse_numbers(a, value(), 5);
      o.holt.smoothing = static_cast<float>(v[0]);
      o.holt.correction = static_cast<float>(v[1]);
      o.holt.prediction = static_cast<float>(v[2]);
      o.holt.jitter_radius_m = static_cast<float>(v[3]);
      o.holt.max_deviation_radius_m = static_cast<float>(v[4]);
    } else if (a == "--one-euro") {
      const std::vector<double> v = parse_numbers(a, value(), 3);
      o.one_euro.min_cutoff_hz = static_cast<float>(v[0]);
      o.one_euro.beta = static_cast<float>(v[1]);
      o.one_euro.d_cutoff_hz = static_cast<float>(v[2]);
      if (!(o.one_euro.min_cutoff_hz > 0.f) || !(o.one_euro.d_cutoff_hz > 0.f) || o.one_euro.beta < 0.f)
        throw UsageError{"--one-euro: cutoffs must be > 0 and beta >= 0"};
    } else if (a == "--help" || a == "-h") throw UsageError{"help"};
    else if (a == "--version") throw UsageError{"version"};
    else throw UsageError{"unknown option '" + a + "'"};
  }
  if (!o.faults_on.empty()) {  // another rig reaches the database only through a layout
    if (o.layout == "cmu" && std::find(argv + 1, argv + argc, std::string("--layout")) != argv + argc)
      throw UsageError{"--faults-on runs on the kinect_v2 layout: leave out --layout cmu"};
    o.layout = "kinect_v2";
    if (!o.subjects.empty()) throw UsageError{"--faults-on and --subjects: the held-out clips are those of --faults-on"};
  }
  if (o.data.empty()) o.data = exists_dir("../shared/data/mocap/cmu") ? "../shared/data/mocap/cmu" : "examples/data/cmu";
  if (o.kinect.empty())
    o.kinect = exists_dir("../shared/data/kinect/labanotation") ? "../shared/data/kinect/labanotation" : "examples/data/kinect";
  if (o.quick) {
    if (o.max_clip_s <= 0.0) o.max_clip_s = 10.0;
    if (o.max_clips_per_subject <= 0) o.max_clips_per_subject = 3;
  }
  const eval::FaultConfig& f = o.faults;
  if (f.events_per_second < 0 || f.min_duration_s <= 0 || f.max_duration_s < f.min_duration_s || f.gap_s < 0 || f.lead_in_s < 0)
    throw UsageError{"fault timing: need events >= 0, 0 < min-duration <= max-duration, gap >= 0, lead-in >= 0"};
  if (f.drop_frame_probability < 0 || f.drop_frame_probability >= 1) throw UsageError{"--drop-frames: expected 0 <= P < 1"};
  if (!(f.onset_s >= 0 && f.onset_s <= 10)) throw UsageError{"--onset: expected 0 <= S <= 10 seconds"};
  if (o.holt.smoothing < 0 || o.holt.smoothing > 1 || o.holt.correction < 0 || o.holt.correction > 1 || o.holt.prediction < 0 ||
      o.holt.jitter_radius_m < 0 || o.holt.max_deviation_radius_m < 0)
    throw UsageError{"--holt: smoothing, correction in [0, 1]; prediction, radii >= 0"};
  return o;
}

// --- methods -----------------------------------------------------------------------------

enum Method : int {
  kRaw = 0,
  kHoldLast,
  kHolt,
  kOneEuro,
  kNearest,
  kInterp,
  kInterpCubic,
  kOurs,
  kOursOffline,
  kOursBeta0,
  kOursNoHistory,
  kOursLearned,
  kNoSensor,
  kNoContinuity,
  kWithRange,
  kNoInterference,
  kNoHierarchy,
  kMethodCount
};

struct MethodInfo {
  const char* key;
  const char* name;
  const char* colour;
  bool pipeline;
};

constexpr std::array<MethodInfo, kMethodCount> kMethods = {{
    {"raw", "raw input", "#7f7f7f", false},
    {"hold_last", "hold last tracked", "#bcbd22", false},
    {"holt", "Kinect SDK Holt filter", "#ff7f0e", false},
    {"one_euro", "One Euro filter", "#9467bd", false},
    {"nearest_pose", "full-pose nearest neighbour", "#8c564b", false},
    {"interp_slerp", "two-sided slerp (offline)", "#7b4173", false},
    {"interp_cubic", "two-sided cubic (offline)", "#a55194", false},
    {"ours", "posegraft", "#2ca02c", true},
    {"ours_offline", "posegraft offline (both sides, OfflineRepair)", "#637939", false},
    {"ours_beta0", "posegraft, beta = 0", "#17becf", true},
    {"ours_no_history", "posegraft, database only (no stream history)", "#c49c94", true},
    {"ours_learned", "posegraft, limits learned from the database", "#ffbb78", true},
    {"no_sensor", "posegraft without sensor cue", "#e377c2", true},
    {"no_continuity", "posegraft without continuity cue", "#1f77b4", true},
    {"with_range", "posegraft with the range-of-motion cue on", "#d62728", true},
    {"no_interference", "posegraft without interference cue", "#aec7e8", true},
    {"no_hierarchy", "posegraft without hierarchy cue", "#98df8a", true},
}};

/// The methods drawn in the bar chart and compared in the acceptance check.
constexpr std::array<int, 11> kMainMethods = {kRaw, kHoldLast, kHolt, kOneEuro, kNearest, kInterp, kInterpCubic, kOurs, kOursOffline, kOursBeta0, kOursNoHistory};
/// Methods whose error over time is plotted.
constexpr std::array<int, 5> kPlotMethods = {kRaw, kHoldLast, kHolt, kOneEuro, kOurs};

PipelineConfig pipeline_config(int m, long long search_work_limit) {
  PipelineConfig c;
  c.search_work_limit = search_work_limit;
  switch (m) {
    case kOursBeta0: c.weights.beta = 0.f; break;
    case kOursNoHistory: c.history_frames = 0; break;  // the paper's method: the database alone
    case kNoSensor: c.confidence.inferred_is_low = false; c.confidence.sensor_confidence_min = 0.f; break;
    case kNoContinuity: c.confidence.continuity_enabled = false; break;
    case kWithRange: c.confidence.range_of_motion_enabled = true; break;  // off in PipelineConfig's default
    case kNoInterference: c.confidence.interference_enabled = false; break;
    case kNoHierarchy: c.confidence.propagate_to_children = false; break;
    default: break;
  }
  return c;
}

// --- data ----------------------------------------------------------------------------------

struct Clip {
  std::string name;     // file stem, e.g. 13_26
  std::string subject;  // e.g. 13
  Motion truth;         // at --rate (30 fps by default), T-pose and its blend (frames 0-4) dropped, in the pipeline's layout
};

/// Every clip of `dir` at `rate_hz` without its T-pose and blend frames, in the CMU layout.
std::vector<Clip> load_cmu_clips(const std::string& dir, double rate_hz) {
  std::vector<Clip> clips;
  for (const std::string& f : ex::bvh_files(dir)) {
    io::BvhFile b = io::read_bvh(f);
    Motion m = std::move(b.motion);
    if (m.frames.size() < 8) continue;
    // The conversion's T-pose and its blend (conversion_frames, as posegraft-repair finds
    // them; 09_10 eases out of the T-pose for 9 frames, most clips for 4-5): not motion
    // anyone performed. The database is built from these trimmed clips.
    drop_conversion_frames(m);
    Clip c;
    c.name = fs::path(f).stem().string();
    const std::size_t us = c.name.find('_');
    c.subject = us == std::string::npos ? c.name : c.name.substr(0, us);
    c.truth = resample(m, rate_hz);
    clips.push_back(std::move(c));
  }
  if (clips.empty()) throw Error(dir, 0, "no usable .bvh files");
  return clips;
}

std::vector<Clip> retarget_clips(const std::vector<Clip>& clips, const Skeleton& target) {
  const JointMap map = cmu_joint_map(target);
  std::vector<Clip> out;
  out.reserve(clips.size());
  for (const Clip& c : clips) {
    Clip r;
    r.name = c.name;
    r.subject = c.subject;
    r.truth = retarget(c.truth, target, map);
    out.push_back(std::move(r));
  }
  return out;
}

/// Every clip of `dir` whose rig a rig map fits (rig_map.hpp: CMU, Bandai, Mixamo, UE
/// mannequin), mapped onto `target` without conversion frames, at `rate_hz`; all of subject
/// `subject` (the cross-dataset axis of --faults-on).
std::vector<Clip> load_mapped_clips(const std::string& dir, const Skeleton& target, double rate_hz, const std::string& subject) {
  std::vector<Clip> clips;
  for (const std::string& f : ex::bvh_files(dir)) {
    const std::vector<Motion> mapped = ex::load_motions_for(target, {f});
    if (mapped.front().frames.size() < 8) continue;
    Clip c;
    c.name = fs::path(f).stem().string();
    c.subject = subject;
    c.truth = resample(mapped.front(), rate_hz);
    clips.push_back(std::move(c));
  }
  if (clips.empty()) throw Error(dir, 0, "--faults-on: no usable .bvh files");
  return clips;
}

std::vector<Motion> copy_motions(const std::vector<const Motion*>& motions) {
  std::vector<Motion> copies;
  copies.reserve(motions.size());
  for (const Motion* m : motions) copies.push_back(*m);
  return copies;
}

PoseDatabase build_database(const std::vector<Motion>& copies) {
  DatabaseOptions options;
  options.frame_rate_hz = 0.0;      // the clips are at the input's rate already
  options.skip_leading_frames = 0;  // and have no T-pose or blend frames any more
  options.mirror = true;
  return PoseDatabase::build(copies.front().skeleton, copies, options);
}

/// splitmix64 (Steele, Lea & Flood 2014): the per-clip seed mixes --seed with a hash of
/// the clip name, so a clip gets the same faults whichever other clips are evaluated.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9E3779B97F4A7C15ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
std::uint64_t clip_seed(std::uint64_t seed, const std::string& name) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
  return mix64(seed ^ mix64(h));
}

// --- metrics -------------------------------------------------------------------------------

struct SubjectSums {
  double faulty_sum = 0, clean_sum = 0;
  long long faulty_n = 0, clean_n = 0;
};

/// Gap-length buckets of a faulty frame: the duration of the fault event it lies in.
constexpr int kGapBuckets = 4;
constexpr std::array<double, kGapBuckets> kGapBucketEnd_s = {0.3, 1.0, 3.0, 10.0};
constexpr std::array<const char*, kGapBuckets> kGapBucketName = {"le_0.3s", "0.3_1s", "1_3s", "3_10s"};
int gap_bucket(double duration_s) {
  for (int b = 0; b < kGapBuckets; ++b)
    if (duration_s <= kGapBucketEnd_s[static_cast<std::size_t>(b)] + 1e-9) return b;
  return kGapBuckets - 1;
}

struct MethodStats {
  double faulty_sum = 0, clean_sum = 0;
  long long faulty_n = 0, clean_n = 0;
  std::array<double, kTypes> type_sum{};
  std::array<long long, kTypes> type_n{};
  std::array<double, kGapBuckets> gap_sum{};
  std::array<long long, kGapBuckets> gap_n{};
  double angle_sum = 0;
  long long angle_n = 0;
  std::array<double, kTypes> angle_type_sum{};
  std::array<long long, kTypes> angle_type_n{};
  double jitter_sum = 0, jitter_faulty_sum = 0;
  long long jitter_n = 0, jitter_faulty_n = 0;
  long long rom_joint_frames = 0, rom_violating = 0;
  long long frames = 0, penetrating_frames = 0;
  double seconds = 0;
  long long timed_frames = 0;
  bool has_rotations = true;
  std::map<std::string, SubjectSums> subjects;
};

struct DetectionStats {
  long long tp = 0, fp = 0, fn = 0, tn = 0;
  std::array<long long, kTypes> corrupted_type{}, detected_type{}, flagged_in_type{}, tp_in_type{};
  long long flagged_outside = 0, evaluated_outside = 0;
  std::array<long long, kCues> flagged_cue{}, tp_cue{};
  std::array<std::array<long long, kCues>, kTypes> detected_type_cue{};
  /// Per joint and deciding cue: flags outside events (false alarms), and joint-frames outside events.
  std::array<std::array<long long, kCues>, kMaxJoints> false_alarm_joint_cue{};
  std::array<long long, kMaxJoints> outside_joint{};
};

/// What every metric needs about the skeleton.
struct Context {
  Skeleton skeleton;
  std::vector<bool> data_joint;  // joints with data (CMU fingers and eyes aside)
  std::vector<bool> rom_joint;   // data joints with a range-of-motion limit
  LimitTable limits;
  CapsuleBody body;
  float rom_threshold_rad = 0.f;
  float penetration_threshold_m = 0.f;

  Context(const Skeleton& s, const Options& o)
      : skeleton(s), limits(LimitTable::defaults_for(s)), body(s), rom_threshold_rad(o.rom_threshold_rad),
        penetration_threshold_m(o.penetration_threshold_m) {
    for (int j = 0; j < s.joint_count(); ++j) {
      const bool d = !is_dataless_joint_name(s.joint_name(j));
      data_joint.push_back(d);
      rom_joint.push_back(d && limits.limit(j).kind != LimitKind::free);
    }
  }
};

/// Forward kinematics with the root translation set to zero.
void fk_rooted(const Skeleton& s, const Pose& pose, GlobalPose& g) {
  Pose p = pose;
  p.root_translation_m = glm::vec3(0.f);
  forward_kinematics(s, p, g);
}

/// Second difference of positions with possibly uneven time steps (m/s^2), mean over the data joints.
struct JitterState {
  int count = 0;
  std::array<std::array<glm::vec3, kMaxJoints>, 2> p{};
  std::array<double, 2> t{};
  /// Adds a frame; returns the mean acceleration magnitude once three frames are known, else -1.
  double add(const Context& cx, const GlobalPose& g, double time_s) {
    double out = -1.0;
    const int n = cx.skeleton.joint_count();
    if (count >= 2) {
      const double dt1 = time_s - t[1], dt0 = t[1] - t[0];
      if (dt1 > 0 && dt0 > 0) {
        double sum = 0;
        int k = 0;
        for (int j = 0; j < n; ++j) {
          if (!cx.data_joint[static_cast<std::size_t>(j)]) continue;
          const auto ju = static_cast<std::size_t>(j);
          const glm::dvec3 v1 = glm::dvec3(g.positions_m[ju] - p[1][ju]) / dt1;
          const glm::dvec3 v0 = glm::dvec3(p[1][ju] - p[0][ju]) / dt0;
          sum += glm::length(2.0 * (v1 - v0) / (dt1 + dt0));
          ++k;
        }
        out = k ? sum / k : 0.0;
      }
    }
    p[0] = p[1];
    t[0] = t[1];
    for (int j = 0; j < n; ++j) p[1][static_cast<std::size_t>(j)] = g.positions_m[static_cast<std::size_t>(j)];
    t[1] = time_s;
    ++count;
    return out;
  }
};

/// Ground truth of one faulted clip, per output frame.
struct ClipTruth {
  const eval::FaultedSequence* input = nullptr;
  std::vector<const Pose*> pose;
  std::vector<GlobalPose> global;
  std::vector<char> faulty;
  std::vector<int> type;        // fault type of a faulty frame's corrupted joints, -1 clean
  std::vector<int> event_type;  // type of the event the frame lies in, -1 none
  std::vector<int> gap_bucket;  // gap-length bucket of the event the frame lies in, -1 none
};

ClipTruth make_truth(const Context& cx, const Motion& truth, const eval::FaultedSequence& input) {
  ClipTruth ct;
  ct.input = &input;
  const std::size_t T = input.frames.size();
  ct.pose.resize(T);
  ct.global.resize(T);
  ct.faulty.assign(T, 0);
  ct.type.assign(T, -1);
  ct.event_type.assign(T, -1);
  ct.gap_bucket.assign(T, -1);
  for (std::size_t t = 0; t < T; ++t) {
    ct.pose[t] = &truth.frames[static_cast<std::size_t>(input.truth_frame[t])];
    fk_rooted(cx.skeleton, *ct.pose[t], ct.global[t]);
    for (int j = 0; j < cx.skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (!input.corrupted[t][ju]) continue;
      ct.faulty[t] = 1;
      if (input.fault_of[t][ju] >= 0) ct.type[t] = input.fault_of[t][ju];
    }
  }
  for (const eval::FaultEvent& e : input.events) {
    if (e.frame_count <= 0 || e.first_frame < 0) continue;
    const std::size_t first = static_cast<std::size_t>(e.first_frame);
    const std::size_t last = std::min(T - 1, first + static_cast<std::size_t>(e.frame_count) - 1);
    // duration: first to last frame, plus one step (a one-frame event lasts one frame time)
    const double step = T > 1 ? (input.frames[T - 1].time_s - input.frames[0].time_s) / static_cast<double>(T - 1) : 1.0 / 30.0;
    const int bucket = gap_bucket(input.frames[last].time_s - input.frames[first].time_s + step);
    for (std::size_t f = first; f <= last; ++f) {
      ct.event_type[f] = static_cast<int>(e.type);
      ct.gap_bucket[f] = bucket;
    }
  }
  return ct;
}

/// Scores one output frame of one method; returns its position error (m).
double score_frame(const Context& cx, const ClipTruth& ct, std::size_t t, const Pose* pose, const GlobalPose& g, MethodStats& ms,
                   JitterState& js, const std::string& subject) {
  const Skeleton& s = cx.skeleton;
  const int n = s.joint_count();
  const GlobalPose& tg = ct.global[t];
  double sum = 0;
  int k = 0;
  for (int j = 0; j < n; ++j) {
    if (!cx.data_joint[static_cast<std::size_t>(j)]) continue;
    sum += glm::length(g.positions_m[static_cast<std::size_t>(j)] - tg.positions_m[static_cast<std::size_t>(j)]);
    ++k;
  }
  const double err = k ? sum / k : 0.0;
  SubjectSums& sub = ms.subjects[subject];
  if (ct.faulty[t]) {
    ms.faulty_sum += err;
    ++ms.faulty_n;
    sub.faulty_sum += err;
    ++sub.faulty_n;
    if (ct.type[t] >= 0) {
      ms.type_sum[static_cast<std::size_t>(ct.type[t])] += err;
      ++ms.type_n[static_cast<std::size_t>(ct.type[t])];
    }
    if (ct.gap_bucket[t] >= 0) {
      ms.gap_sum[static_cast<std::size_t>(ct.gap_bucket[t])] += err;
      ++ms.gap_n[static_cast<std::size_t>(ct.gap_bucket[t])];
    }
  } else {
    ms.clean_sum += err;
    ++ms.clean_n;
    sub.clean_sum += err;
    ++sub.clean_n;
  }
  if (pose) {
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (ct.input->corrupted[t][ju]) {
        const double a = math::geodesic_angle(pose->local_rotations[ju], ct.pose[t]->local_rotations[ju]);
        ms.angle_sum += a;
        ++ms.angle_n;
        const int ft = ct.input->fault_of[t][ju];
        if (ft >= 0) {
          ms.angle_type_sum[static_cast<std::size_t>(ft)] += a;
          ++ms.angle_type_n[static_cast<std::size_t>(ft)];
        }
      }
      if (cx.rom_joint[ju]) {
        ++ms.rom_joint_frames;
        if (cx.limits.violation_rad(j, pose->local_rotations[ju]) > cx.rom_threshold_rad) ++ms.rom_violating;
      }
    }
  } else {
    ms.has_rotations = false;
  }
  std::array<float, kMaxJoints> depth{};
  if (cx.body.evaluate(g, depth) > cx.penetration_threshold_m) ++ms.penetrating_frames;
  ++ms.frames;
  const double jit = js.add(cx, g, ct.input->frames[t].time_s);
  if (jit >= 0) {
    ms.jitter_sum += jit;
    ++ms.jitter_n;
    if (ct.faulty[t]) {
      ms.jitter_faulty_sum += jit;
      ++ms.jitter_faulty_n;
    }
  }
  return err;
}

void score_labels(const ClipTruth& ct, std::size_t t, const ConfidenceLabels& labels, DetectionStats& d) {
  const int et = ct.event_type[t];
  for (int j = 0; j < labels.joint_count; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (!labels.evaluated[ju]) continue;
    const bool flagged = labels.label[ju] != Label::confident;
    const bool bad = ct.input->corrupted[t][ju];
    const int cue = static_cast<int>(labels.decided_by[ju]);
    if (flagged && bad) ++d.tp;
    else if (flagged) ++d.fp;
    else if (bad) ++d.fn;
    else ++d.tn;
    if (flagged) {
      ++d.flagged_cue[static_cast<std::size_t>(cue)];
      if (bad) ++d.tp_cue[static_cast<std::size_t>(cue)];
    }
    const int ft = ct.input->fault_of[t][ju];
    if (bad && ft >= 0) {
      ++d.corrupted_type[static_cast<std::size_t>(ft)];
      if (flagged) {
        ++d.detected_type[static_cast<std::size_t>(ft)];
        ++d.detected_type_cue[static_cast<std::size_t>(ft)][static_cast<std::size_t>(cue)];
      }
    }
    if (et >= 0) {
      if (flagged) {
        ++d.flagged_in_type[static_cast<std::size_t>(et)];
        if (bad) ++d.tp_in_type[static_cast<std::size_t>(et)];
      }
    } else {
      ++d.evaluated_outside;
      ++d.outside_joint[ju];
      if (flagged) {
        ++d.flagged_outside;
        ++d.false_alarm_joint_cue[ju][static_cast<std::size_t>(cue)];
      }
    }
  }
}

// --- figures -----------------------------------------------------------------------------

const char* const kColourConfident = "#1f5fd6";  // the paper's Figure 2: blue
const char* const kColourLow = "#d62728";        // red
const char* const kColourMissing = "#f2c200";    // yellow
const char* const kColourReplaced = "#2ca02c";   // green
const char* const kColourTruth = "#9a9a9a";

const std::array<const char*, kTypes> kTypeColours = {"#f2c200", "#ff9896", "#c5b0d5", "#d62728", "#9467bd", "#ff7f0e", "#8c564b", "#17becf"};

/// One frame kept for the Figure-2 strips.
struct Snapshot {
  bool valid = false;
  bool fixed = false;
  double raw_peak_mm = 0;
  std::string clip;
  int frame = -1;
  double time_s = 0;
  Pose truth, input, output;
  ConfidenceLabels labels;
  std::array<bool, kMaxJoints> replaced{};
  double raw_mm = 0, ours_mm = 0;
};

std::vector<std::string> label_colours(const Skeleton& s, const ConfidenceLabels& l) {
  std::vector<std::string> c(static_cast<std::size_t>(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    c[ju] = l.label[ju] == Label::confident ? kColourConfident : l.label[ju] == Label::low ? kColourLow : kColourMissing;
  }
  return c;
}

std::vector<std::string> output_colours(const Skeleton& s, const std::array<bool, kMaxJoints>& replaced) {
  std::vector<std::string> c(static_cast<std::size_t>(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) c[static_cast<std::size_t>(j)] = replaced[static_cast<std::size_t>(j)] ? kColourReplaced : kColourConfident;
  return c;
}

/// Draws `pose` facing the viewer, standing on base_y, in view 0 (front) or 1 (side).
void draw_pose(ex::Svg& svg, const Skeleton& s, const Pose& pose, int view, double cx, double base_y, double scale,
               const std::vector<std::string>& colours, const std::vector<bool>& draw, const GlobalPose* reference) {
  GlobalPose g;
  fk_rooted(s, pose, g);
  ex::face_viewer(g);
  GlobalPose ref = reference ? *reference : g;
  if (reference) ex::face_viewer(ref);
  glm::vec3 centre = ref.positions_m[0];
  float lowest = centre.y;
  for (int j = 0; j < s.joint_count(); ++j)
    if (draw[static_cast<std::size_t>(j)]) lowest = std::min(lowest, ref.end_positions_m[static_cast<std::size_t>(j)].y);
  centre.y = lowest;
  ex::draw_stick_figure(svg, s, g, view, cx, base_y, scale, centre, colours, draw);
}

void legend(ex::Svg& svg, double x, double y, bool with_truth) {
  const std::array<std::pair<const char*, const char*>, 5> items = {{{kColourConfident, "confident (kept)"},
                                                                      {kColourLow, "low confidence"},
                                                                      {kColourMissing, "missing"},
                                                                      {kColourReplaced, "replaced / completed"},
                                                                      {kColourTruth, "ground truth"}}};
  for (std::size_t i = 0; i < items.size() - (with_truth ? 0 : 1); ++i) {
    svg.circle(x + 150.0 * static_cast<double>(i), y - 4, 5, items[i].first, "#222");
    svg.text(x + 150.0 * static_cast<double>(i) + 10, y, items[i].second, 11, "start");
  }
}

ex::Svg strips_svg(const Context& cx, const std::array<Snapshot, kTypes>& snaps) {
  int rows = 0;
  for (const Snapshot& s : snaps) rows += s.valid;
  const double cell_w = 125, cell_h = 170, label_w = 150, top = 58;
  ex::Svg svg(label_w + 6 * cell_w + 20, top + cell_h * std::max(1, rows) + 10);
  svg.text(label_w + 1.5 * cell_w, 20, "front view", 13);
  svg.text(label_w + 4.5 * cell_w + 10, 20, "side view", 13);
  for (int v = 0; v < 2; ++v)
    for (int c = 0; c < 3; ++c)
      svg.text(label_w + (3 * v + c + 0.5) * cell_w + 10 * v, 38, c == 0 ? "ground truth" : c == 1 ? "input, labels" : "output", 11);
  legend(svg, 10, top + cell_h * std::max(1, rows) + 2, true);
  const double scale = 82;
  int row = 0;
  for (int k = 0; k < kTypes; ++k) {
    const Snapshot& sn = snaps[static_cast<std::size_t>(k)];
    if (!sn.valid) continue;
    const double base = top + cell_h * (row + 1) - 22;
    svg.text(8, top + cell_h * row + 30, eval::to_string(static_cast<eval::FaultType>(k)), 12, "start");
    svg.text(8, top + cell_h * row + 46, sn.clip + " @ " + std::to_string(sn.frame), 10, "start");
    char buf[96];
    std::snprintf(buf, sizeof buf, "raw %.0f mm, ours %.0f mm", sn.raw_mm, sn.ours_mm);
    svg.text(8, top + cell_h * row + 60, buf, 10, "start");
    GlobalPose ref;
    fk_rooted(cx.skeleton, sn.truth, ref);
    const std::vector<std::string> grey(static_cast<std::size_t>(cx.skeleton.joint_count()), kColourTruth);
    for (int v = 0; v < 2; ++v) {
      const double x0 = label_w + 3 * v * cell_w + 10 * v;
      draw_pose(svg, cx.skeleton, sn.truth, v, x0 + 0.5 * cell_w, base, scale, grey, cx.data_joint, &ref);
      draw_pose(svg, cx.skeleton, sn.input, v, x0 + 1.5 * cell_w, base, scale, label_colours(cx.skeleton, sn.labels), cx.data_joint, &ref);
      draw_pose(svg, cx.skeleton, sn.output, v, x0 + 2.5 * cell_w, base, scale, output_colours(cx.skeleton, sn.replaced), cx.data_joint, &ref);
    }
    ++row;
  }
  return svg;
}

// --- the leave-one-subject-out run ---------------------------------------------------------

struct ClipRecord {
  std::string name, subject;
  int frames = 0, faulty_frames = 0;
  std::vector<double> t_s;
  std::vector<eval::FaultEvent> events;
  std::array<std::vector<double>, kMethodCount> error_mm;  // only kPlotMethods filled
  int distinct_types = 0;
};

struct SubjectInfo {
  std::string subject;
  int clips = 0;
  long long frames = 0, faulty_frames = 0;
  int database_samples = 0;
};

/// Do-no-harm figures of posegraft (kOurs): what it does to motion that was fine.
struct Robustness {
  std::vector<double> clean_mm;                 // per clean frame: output error (raw input = truth there)
  struct CleanWorst {  // one clip's worst clean frame
    double mm, time_s;
    std::string clip;
  };
  std::vector<CleanWorst> clean_worst;  // per clip with clean frames, in the order evaluated
  /// The worst clean frame of all (the first clip's on a tie), nullptr when none changed.
  const CleanWorst* worst_clean() const {
    const CleanWorst* w = nullptr;
    for (const CleanWorst& x : clean_worst)
      if (x.mm > (w ? w->mm : 0.0)) w = &x;
    return w;
  }
  long long far_frames = 0, far_flagged = 0;    // frames farther than --far-s from every fault; with a flagged joint
  std::array<long long, kCues> far_by_cue{};    // far frames with a joint flagged by each Cue (index = Cue)
  std::array<long long, kMaxJoints> far_by_joint{};           // far frames on which each joint is flagged
  std::vector<std::pair<long long, std::string>> far_by_clip;  // far frames with a flagged joint, per clip
  std::vector<double> release_s;                // per event: data right again -> every joint of the event's limbs trusted
  std::array<std::vector<double>, kTypes> release_type_s;
  long long release_censored = 0;               // events whose flags outlasted the next fault or the clip
  int clips_with_faults = 0, clips_worse = 0;   // faulty-frame error above the raw input's
  std::vector<std::string> worse_clips;         // each with its faulty frames' mean error, raw -> repaired
  double worst_ratio = 0;
  std::string worst_clip;
  struct SlowRelease {  // one event's release, where to look
    double release_s, start_s, length_s;
    int type;
    std::string clip, joints;  // the event's limb joints still flagged when its data was right again
  };
  std::vector<SlowRelease> slowest;  // the kSlowest longest releases, longest first
  static constexpr std::size_t kSlowest = 5;
};

/// Adds one clip's release times and far-from-fault flags (the frames' flagged joints of kOurs).
void add_robustness(const Options& o, const Skeleton& s, const eval::FaultedSequence& input, const std::vector<std::bitset<kMaxJoints>>& flagged,
                    const std::vector<unsigned>& cues, const std::string& clip, Robustness& rb) {
  const std::size_t T = input.frames.size();
  // far frames: more than far_s from the nearest event's frames
  std::vector<double> start, end;
  for (const eval::FaultEvent& e : input.events) {
    if (e.frame_count <= 0) continue;
    start.push_back(input.frames[static_cast<std::size_t>(e.first_frame)].time_s);
    end.push_back(input.frames[std::min(T - 1, static_cast<std::size_t>(e.first_frame + e.frame_count - 1))].time_s);
  }
  long long clip_far_flagged = 0;
  for (std::size_t t = 0; t < T; ++t) {
    const double ts = input.frames[t].time_s;
    bool far = true;
    for (std::size_t k = 0; k < start.size() && far; ++k) far = ts < start[k] - o.far_s || ts > end[k] + o.far_s;
    if (!far) continue;
    ++rb.far_frames;
    clip_far_flagged += flagged[t].any();
    for (std::size_t c = 1; c < rb.far_by_cue.size(); ++c) rb.far_by_cue[c] += (cues[t] >> c) & 1u;
    for (std::size_t j = 0; j < kMaxJoints; ++j) rb.far_by_joint[j] += flagged[t].test(j);
  }
  rb.far_flagged += clip_far_flagged;
  if (clip_far_flagged > 0) rb.far_by_clip.emplace_back(clip_far_flagged, clip);
  // release: from the first frame after the event whose joints are all right again, to the
  // first frame with no flagged joint in the event's limbs (its joints and their descendants)
  for (const eval::FaultEvent& e : input.events) {
    if (e.frame_count <= 0 || e.joints.empty()) continue;
    std::bitset<kMaxJoints> limb;
    for (int j : e.joints) limb.set(static_cast<std::size_t>(j));
    for (int j = 0; j < s.joint_count(); ++j)
      if (s.parent(j) >= 0 && limb.test(static_cast<std::size_t>(s.parent(j)))) limb.set(static_cast<std::size_t>(j));
    std::size_t limit = T;  // the next event's start
    for (const eval::FaultEvent& n : input.events)
      if (n.first_frame >= e.first_frame + e.frame_count) limit = std::min(limit, static_cast<std::size_t>(n.first_frame));
    std::size_t f = static_cast<std::size_t>(e.first_frame + e.frame_count);
    auto right = [&](std::size_t t) {
      for (int j : e.joints)
        if (input.corrupted[t][static_cast<std::size_t>(j)]) return false;
      return true;
    };
    while (f < limit && !right(f)) ++f;
    if (f >= limit) continue;  // the data never came right before the next fault
    const double from = input.frames[f].time_s;
    while (f < limit && (flagged[f] & limb).any()) ++f;
    if (f >= limit) ++rb.release_censored;
    const double released = f < T ? input.frames[f].time_s : input.frames[T - 1].time_s;
    rb.release_s.push_back(released - from);
    rb.release_type_s[static_cast<std::size_t>(e.type)].push_back(released - from);
    if (released - from > 0.0) {
      Robustness::SlowRelease sr{released - from, input.frames[static_cast<std::size_t>(e.first_frame)].time_s,
                                 from - input.frames[static_cast<std::size_t>(e.first_frame)].time_s, static_cast<int>(e.type), clip, {}};
      for (int j = 0; j < s.joint_count(); ++j)
        if ((flagged[f - 1] & limb).test(static_cast<std::size_t>(j)))  // f > the frame the data was right again
          sr.joints += (sr.joints.empty() ? "" : " ") + s.joint_name(j);
      auto at = std::find_if(rb.slowest.begin(), rb.slowest.end(), [&](const Robustness::SlowRelease& x) { return x.release_s < sr.release_s; });
      rb.slowest.insert(at, std::move(sr));
      if (rb.slowest.size() > Robustness::kSlowest) rb.slowest.pop_back();
    }
  }
}

struct Results {
  Robustness robust;
  std::array<MethodStats, kMethodCount> methods;
  MethodStats truth;  // jitter, range of motion and penetration of the ground truth itself
  std::array<DetectionStats, kMethodCount> detection;
  std::array<long long, kTypes> events{}, faulty_frames_type{}, corrupted_type{};
  long long frames = 0, faulty_frames = 0;
  std::vector<SubjectInfo> subjects;
  std::vector<ClipRecord> clips;
  std::vector<std::string> other_convention;  // "clip hinge": a limb posegraft followed in the other roll convention
  std::array<Snapshot, kTypes> snapshots;
  double total_motion_s = 0;
  std::string trace;  // TSV of --trace
  /// Clean ground truth against the default limits at the range-of-motion cue's own entry
  /// threshold: per subject, frames and per-joint violating frames.
  std::map<std::string, std::pair<long long, std::array<long long, kMaxJoints>>> truth_rom_cue;
};

void run_loso(const Options& o, const Context& cx, const std::vector<Clip>& clips, Results& r) {
  std::vector<std::string> subjects;
  for (const Clip& c : clips)
    if (std::find(subjects.begin(), subjects.end(), c.subject) == subjects.end()) subjects.push_back(c.subject);
  std::sort(subjects.begin(), subjects.end());
  std::vector<std::string> held_out = subjects;
  if (!o.subjects.empty()) {
    held_out.clear();
    for (const std::string& s : o.subjects) {
      if (std::find(subjects.begin(), subjects.end(), s) == subjects.end()) throw Error(o.data, 0, "--subjects: no clip of subject '" + s + "'");
      held_out.push_back(s);
    }
  } else if (o.quick) {
    held_out.clear();
    for (const char* pref : {"07", "13"})
      if (std::find(subjects.begin(), subjects.end(), pref) != subjects.end()) held_out.push_back(pref);
    for (const std::string& s : subjects)
      if (held_out.size() < 2 && std::find(held_out.begin(), held_out.end(), s) == held_out.end()) held_out.push_back(s);
  }
  if (subjects.size() < 2) throw Error(o.data, 0, "leave-one-subject-out needs clips of at least two subjects");

  const Skeleton& s = cx.skeleton;
  for (const std::string& subject : held_out) {
    const auto t0 = Clock::now();
    std::vector<const Motion*> others;
    std::vector<const Clip*> tests;
    for (const Clip& c : clips) (c.subject == subject ? tests.push_back(&c) : others.push_back(&c.truth));
    if (o.max_clips_per_subject > 0 && static_cast<int>(tests.size()) > o.max_clips_per_subject) tests.resize(static_cast<std::size_t>(o.max_clips_per_subject));
    const std::vector<Motion> training = copy_motions(others);
    const PoseDatabase database = build_database(training);
    // The learned-limits variant learns from the database's subjects only (never the held-out one).
    const LimitTable learned = LimitTable::learn(s, training);
    std::array<std::unique_ptr<Pipeline<>>, kMethodCount> pipelines;
    for (int m = 0; m < kMethodCount; ++m)
      if (kMethods[static_cast<std::size_t>(m)].pipeline)
        pipelines[static_cast<std::size_t>(m)] = std::make_unique<Pipeline<>>(database, m == kOursLearned ? learned : cx.limits, pipeline_config(m, o.search_work_limit));
    ev::NearestPose nearest(database);
    SubjectInfo info;
    info.subject = subject;
    info.database_samples = database.sample_count();

    for (const Clip* clip : tests) {
      Motion truth = clip->truth;
      if (o.max_clip_s > 0.0) {
        const auto keep = static_cast<std::size_t>(std::floor(o.max_clip_s / truth.frame_time_s)) + 1;
        if (truth.frames.size() > keep) truth.frames.resize(keep);
      }
      eval::FaultedSequence input = eval::inject_faults(truth, o.faults, clip_seed(o.seed, clip->name));
      // --oracle-labels: perfect detection, as a sensor that marks every joint it got wrong
      // missing would give (the held-out evaluation's STATES with the injector's truth)
      if (o.oracle_labels)
        for (std::size_t t = 0; t < input.frames.size(); ++t)
          for (int j = 0; j < s.joint_count(); ++j)
            if (input.corrupted[t][static_cast<std::size_t>(j)]) input.frames[t].state[static_cast<std::size_t>(j)] = JointState::missing;
      const ClipTruth ct = make_truth(cx, truth, input);
      const std::size_t T = input.frames.size();
      ClipRecord rec;
      rec.name = clip->name;
      rec.subject = subject;
      rec.frames = static_cast<int>(T);
      rec.events = input.events;
      for (std::size_t t = 0; t < T; ++t) rec.t_s.push_back(input.frames[t].time_s);
      std::array<bool, kTypes> seen{};
      for (const eval::FaultEvent& e : input.events) {
        ++r.events[static_cast<std::size_t>(e.type)];
        seen[static_cast<std::size_t>(e.type)] = true;
      }
      for (bool b : seen) rec.distinct_types += b;
      for (std::size_t t = 0; t < T; ++t) {
        rec.faulty_frames += ct.faulty[t];
        if (ct.type[t] >= 0) ++r.faulty_frames_type[static_cast<std::size_t>(ct.type[t])];
        for (int j = 0; j < s.joint_count(); ++j)
          if (input.corrupted[t][static_cast<std::size_t>(j)] && input.fault_of[t][static_cast<std::size_t>(j)] >= 0)
            ++r.corrupted_type[static_cast<std::size_t>(input.fault_of[t][static_cast<std::size_t>(j)])];
      }
      r.frames += static_cast<long long>(T);
      r.faulty_frames += rec.faulty_frames;
      r.total_motion_s += truth.duration_s();
      info.frames += static_cast<long long>(T);
      info.faulty_frames += rec.faulty_frames;
      ++info.clips;

      // ground truth's own jitter, range of motion and penetrations
      {
        auto& tr = r.truth_rom_cue[subject];
        const float enter = ConfidenceConfig{}.range_enter_rad;
        for (std::size_t t = 0; t < T; ++t) {
          ++tr.first;
          for (int j = 0; j < s.joint_count(); ++j)
            if (cx.rom_joint[static_cast<std::size_t>(j)] && cx.limits.violation_rad(j, ct.pose[t]->local_rotations[static_cast<std::size_t>(j)]) > enter)
              ++tr.second[static_cast<std::size_t>(j)];
        }
      }
      {
        JitterState js;
        MethodStats scratch;
        for (std::size_t t = 0; t < T; ++t) {
          score_frame(cx, ct, t, ct.pose[t], ct.global[t], scratch, js, subject);
        }
        MethodStats& tr = r.truth;
        tr.jitter_sum += scratch.jitter_sum;
        tr.jitter_n += scratch.jitter_n;
        tr.jitter_faulty_sum += scratch.jitter_faulty_sum;
        tr.jitter_faulty_n += scratch.jitter_faulty_n;
        tr.rom_joint_frames += scratch.rom_joint_frames;
        tr.rom_violating += scratch.rom_violating;
        tr.frames += scratch.frames;
        tr.penetrating_frames += scratch.penetrating_frames;
      }

      Pose pose;
      GlobalPose g;
      std::vector<std::bitset<kMaxJoints>> ours_flagged(T);
      std::vector<unsigned> ours_cues(T, 0u);  // per frame: bit c set when a flagged joint was decided by Cue c
      for (int m = 0; m < kMethodCount; ++m) {
        const auto mu = static_cast<std::size_t>(m);
        MethodStats& ms = r.methods[mu];
        JitterState js;
        const bool keep_series = std::find(kPlotMethods.begin(), kPlotMethods.end(), m) != kPlotMethods.end();
        std::vector<double>& series = rec.error_mm[mu];
        ev::HoldLastTracked hold;
        std::vector<Pose> interpolated;
        if (m == kInterp || m == kInterpCubic)
          interpolated = ev::interpolate_untracked(input.frames, m == kInterp ? ev::Interpolation::slerp : ev::Interpolation::cubic);
        if (m == kOursOffline) {  // the live repair of the whole clip, then both sides
          Pipeline<>& live = *pipelines[kOurs];
          live.reset();
          OfflineRepair offline(s.joint_count());
          for (const Frame& f : input.frames) {
            const PipelineOutput& lo = live.process(f);
            offline.add(f, lo);
          }
          interpolated = offline.finish(live);
          live.reset();
        }
        ev::PositionFilter<ev::HoltFilter> holt(s, o.holt);
        ev::PositionFilter<ev::OneEuroFilter> one_euro(s, o.one_euro);
        nearest.reset();
        Pipeline<>* pipeline = pipelines[mu].get();
        if (pipeline) pipeline->reset();
        for (std::size_t t = 0; t < T; ++t) {
          const Frame& frame = input.frames[t];
          const Pose* out_pose = &pose;
          const PipelineOutput* out = nullptr;
          const auto step0 = Clock::now();
          switch (m) {
            case kRaw: out_pose = &frame.pose; break;
            case kHoldLast: hold.process(frame, pose); break;
            case kHolt: holt.process(frame, g); out_pose = nullptr; break;
            case kOneEuro: one_euro.process(frame, g); out_pose = nullptr; break;
            case kNearest: nearest.process(frame, pose); break;
            case kInterp:
            case kInterpCubic:
            case kOursOffline: out_pose = &interpolated[t]; break;
            default:
              out = &pipeline->process(frame);
              out_pose = &out->pose;
              break;
          }
          ms.seconds += seconds_since(step0);
          ++ms.timed_frames;
          if (out_pose) fk_rooted(s, *out_pose, g);
          const double err = score_frame(cx, ct, t, out_pose, g, ms, js, subject);
          if (keep_series) series.push_back(1000.0 * err);
          if (out) score_labels(ct, t, out->labels, r.detection[mu]);
          if (m == kOurs) {
            for (int j = 0; j < s.joint_count(); ++j) {
              const auto ju = static_cast<std::size_t>(j);
              ours_flagged[t][ju] = out->labels.evaluated[ju] && out->labels.label[ju] != Label::confident;
              if (ours_flagged[t][ju]) ours_cues[t] |= 1u << static_cast<unsigned>(out->labels.decided_by[ju]);
            }
            if (!ct.faulty[t]) {
              r.robust.clean_mm.push_back(1000.0 * err);
              std::vector<Robustness::CleanWorst>& cw = r.robust.clean_worst;
              if (cw.empty() || cw.back().clip != clip->name) cw.push_back({1000.0 * err, frame.time_s, clip->name});
              else if (1000.0 * err > cw.back().mm) cw.back() = {1000.0 * err, frame.time_s, clip->name};
            }
          }
          if (m == kOurs && (clip->name == o.trace_clip || o.trace_clip == "all")) {
            if (r.trace.empty()) r.trace = "frame\ttime_s\tevent\tcorrupted\traw_mm\tours_mm\tflagged (joint:cue)\treplaced\tclip\n";
            std::string flagged, replaced, corrupted;
            for (int j = 0; j < s.joint_count(); ++j) {
              const auto ju = static_cast<std::size_t>(j);
              // "~" shaking (ConfidenceLabels::noisy), "!" moving abruptly; "*" its own estimate shown
              if (out->labels.evaluated[ju] && out->labels.label[ju] != Label::confident)
                flagged += s.joint_name(j) + ":" + to_string(out->labels.decided_by[ju]) + (out->labels.noisy[ju] ? "~" : "") +
                           (out->labels.abrupt[ju] ? "!" : "") + " ";
              if (out->replaced[ju] && out->labels.evaluated[ju]) replaced += s.joint_name(j) + (out->own_estimate[ju] ? "*" : "") + " ";
              if (input.corrupted[t][ju]) corrupted += s.joint_name(j) + " ";
            }
            char head[160];
            std::snprintf(head, sizeof head, "%zu\t%.3f\t%s\t", t, frame.time_s, ct.event_type[t] >= 0 ? eval::to_string(static_cast<eval::FaultType>(ct.event_type[t])) : "-");
            char errs[64];
            std::snprintf(errs, sizeof errs, "\t%.1f\t%.1f\t", rec.error_mm[kRaw][t], 1000.0 * err);
            r.trace += head + corrupted + errs + flagged + "\t" + replaced + "\t" + clip->name + "\n";
          }
          if (m == kOurs) {
            for (int k = 0; k < kTypes; ++k) {
              Snapshot& sn = r.snapshots[static_cast<std::size_t>(k)];
              if (sn.valid && sn.clip == clip->name && sn.frame == static_cast<int>(t)) {
                sn.output = out->pose;
                sn.labels = out->labels;
                sn.replaced = out->replaced;
                sn.ours_mm = 1000.0 * err;
              }
            }
          }
        }
        if (m == kOurs)  // the hinges whose limb the stream followed in the other roll convention
          for (const LimbTurn& t : find_limb_turns(s))
            if (pipelines[kOurs]->follows_other_convention(t.hinge)) r.other_convention.push_back(clip->name + " " + s.joint_name(t.hinge));
        if (m == kRaw) {
          // Figure-2 candidates: per fault type the first event whose raw error peaks at
          // 60 mm or more (else the largest peak seen); the frame is that peak.
          for (const eval::FaultEvent& e : input.events) {
            Snapshot& sn = r.snapshots[static_cast<std::size_t>(e.type)];
            if (sn.fixed || e.frame_count <= 0) continue;
            int best = -1;
            for (int f = e.first_frame; f < e.first_frame + e.frame_count; ++f)
              if (ct.faulty[static_cast<std::size_t>(f)] && (best < 0 || series[static_cast<std::size_t>(f)] > series[static_cast<std::size_t>(best)])) best = f;
            if (best < 0 || series[static_cast<std::size_t>(best)] <= sn.raw_peak_mm) continue;
            sn.valid = true;
            sn.raw_peak_mm = series[static_cast<std::size_t>(best)];
            sn.fixed = sn.raw_peak_mm >= 60.0;
            sn.clip = clip->name;
            sn.frame = best;
            sn.time_s = input.frames[static_cast<std::size_t>(best)].time_s;
            sn.truth = *ct.pose[static_cast<std::size_t>(best)];
            sn.input = input.frames[static_cast<std::size_t>(best)].pose;
            sn.raw_mm = sn.raw_peak_mm;
          }
        }
      }
      add_robustness(o, s, input, ours_flagged, ours_cues, clip->name, r.robust);
      {
        double raw = 0, ours = 0;
        int faulty_frames = 0;
        for (std::size_t t = 0; t < T; ++t)
          if (ct.faulty[t]) {
            raw += rec.error_mm[kRaw][t];
            ours += rec.error_mm[kOurs][t];
            ++faulty_frames;
          }
        if (raw > 0) {
          ++r.robust.clips_with_faults;
          r.robust.clips_worse += ours > raw;
          if (ours > raw) {
            // the absolute figures beside the name: a clip whose faults barely show in the raw
            // input (a roll that moves no joint centre) is "worse" at any change
            char mm[64];
            std::snprintf(mm, sizeof mm, " (%.1f -> %.1f mm)", raw / faulty_frames, ours / faulty_frames);
            r.robust.worse_clips.push_back(clip->name + mm);
          }
          if (ours / raw > r.robust.worst_ratio) {
            r.robust.worst_ratio = ours / raw;
            r.robust.worst_clip = clip->name;
          }
        }
      }
      r.clips.push_back(std::move(rec));
    }
    r.subjects.push_back(info);
    if (!o.quiet)
      std::fprintf(stderr, "[posegraft-eval] subject %s: %d clips, %lld frames (%lld faulty), database %d samples, %.1f s\n",
                   subject.c_str(), info.clips, info.frames, info.faulty_frames, info.database_samples, seconds_since(t0));
  }
}

// --- real Kinect v2 recordings --------------------------------------------------------------

struct KinectResult {
  std::string name;
  int frames = 0;
  double duration_s = 0;
  double sensor_tracked = 0, sensor_inferred = 0, sensor_missing = 0;  // shares of joint-frames
  double bone_sd_mean_mm = 0, bone_sd_max_mm = 0;
  std::string bone_sd_max_name;
  double rom_raw = 0, rom_ours = 0;            // share of limited joint-frames above the threshold
  double pen_raw = 0, pen_ours = 0;            // share of frames above the threshold
  double jitter_sensor = 0, jitter_raw = 0, jitter_ours = 0;  // m/s^2
  double dev_raw_mm = 0, dev_ours_mm = 0, dev_raw_p95_mm = 0, dev_ours_p95_mm = 0;
  double confident = 0, low = 0, missing = 0, replaced = 0;
  std::array<long long, kCues> flagged_cue{};
  double seconds = 0;
};

struct KinectFrameKeep {
  Pose input, output;
  ConfidenceLabels labels;
  std::array<bool, kMaxJoints> replaced{};
  int replaced_count = 0;
  int frame = 0;
};

struct KinectPart {
  std::vector<KinectResult> recordings;
  int database_samples = 0;
  std::string strip_recording;
  Skeleton strip_skeleton;
  std::vector<KinectFrameKeep> strip;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

KinectPart run_kinect(const Options& o, const std::vector<Clip>& kinect_clips) {
  KinectPart part;
  const Skeleton layout = layouts::kinect_v2();
  std::vector<const Motion*> motions;
  for (const Clip& c : kinect_clips) motions.push_back(&c.truth);
  const PoseDatabase database = build_database(copy_motions(motions));
  part.database_samples = database.sample_count();
  const LimitTable limits = LimitTable::defaults_for(layout);
  Pipeline<> pipeline(database, limits);
  const adapters::SensorJointMap map(layout);
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(o.kinect))
    if (e.path().extension() == ".csv") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(o.kinect, 0, "no .csv recordings");
  const int n = layout.joint_count();
  double best_share = -1;
  for (const std::string& file : files) {
    const std::vector<io::Kinect2Frame> recording = io::read_kinect2_csv(file);
    std::vector<Frame> sensor;
    for (const io::Kinect2Frame& k : recording) {
      Frame f(n);
      adapters::set_sensor_positions(map, n, adapters::CameraToBody::kinect_v2(), k.position_m.data(), k.state.data(), nullptr,
                                     io::kKinect2JointCount, k.time_s, f);
      sensor.push_back(f);
    }
    if (sensor.size() < 3) continue;
    const Skeleton fitted = adapters::fit_proportions(layout, sensor);
    const adapters::PositionsToRotations solver(fitted);
    const CapsuleBody body(fitted);
    std::vector<bool> rom_joint(static_cast<std::size_t>(n));
    for (int j = 0; j < n; ++j) rom_joint[static_cast<std::size_t>(j)] = limits.limit(j).kind != LimitKind::free;
    KinectResult kr;
    kr.name = fs::path(file).filename().string();
    kr.frames = static_cast<int>(sensor.size());
    kr.duration_s = sensor.back().time_s - sensor.front().time_s;
    pipeline.reset();
    // bone lengths of the sensor's own positions
    std::vector<std::vector<double>> lengths(static_cast<std::size_t>(n));
    long long jf = 0, tracked = 0, inferred = 0, missing = 0, rom_n = 0, rom_raw = 0, rom_ours = 0, pen_raw = 0, pen_ours = 0;
    long long conf = 0, low = 0, miss = 0, repl = 0;
    std::vector<double> dev_raw, dev_ours;
    Context jitter_cx(layout, o);  // data joints: all, for the jitter helper
    JitterState js_sensor, js_raw, js_ours;
    double jit_sensor = 0, jit_raw = 0, jit_ours = 0;
    long long jit_n = 0;
    std::vector<KinectFrameKeep> keeps;
    Frame rotations;
    GlobalPose g_raw, g_ours, g_sensor;
    std::array<float, kMaxJoints> depth{};
    for (std::size_t t = 0; t < sensor.size(); ++t) {
      const Frame& f = sensor[t];
      solver.solve(f, rotations);
      const auto t0 = Clock::now();
      const PipelineOutput& out = pipeline.process(rotations);
      kr.seconds += seconds_since(t0);
      forward_kinematics(fitted, rotations.pose, g_raw);
      forward_kinematics(fitted, out.pose, g_ours);
      g_sensor = g_raw;
      for (int j = 0; j < n; ++j) g_sensor.positions_m[static_cast<std::size_t>(j)] = f.position_m[static_cast<std::size_t>(j)];
      int replaced_count = 0;
      for (int j = 0; j < n; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        ++jf;
        tracked += f.state[ju] == JointState::tracked;
        inferred += f.state[ju] == JointState::inferred;
        missing += f.state[ju] == JointState::missing;
        const int p = layout.parent(j);
        if (p >= 0 && f.state[ju] == JointState::tracked && f.state[static_cast<std::size_t>(p)] == JointState::tracked)
          lengths[ju].push_back(glm::length(f.position_m[ju] - f.position_m[static_cast<std::size_t>(p)]));
        if (rom_joint[ju]) {
          ++rom_n;
          rom_raw += limits.violation_rad(j, rotations.pose.local_rotations[ju]) > o.rom_threshold_rad;
          rom_ours += limits.violation_rad(j, out.pose.local_rotations[ju]) > o.rom_threshold_rad;
        }
        if (f.state[ju] == JointState::tracked) {
          dev_raw.push_back(glm::length(g_raw.positions_m[ju] - f.position_m[ju]));
          dev_ours.push_back(glm::length(g_ours.positions_m[ju] - f.position_m[ju]));
        }
        conf += out.labels.label[ju] == Label::confident;
        low += out.labels.label[ju] == Label::low;
        miss += out.labels.label[ju] == Label::missing;
        if (out.labels.label[ju] != Label::confident) ++kr.flagged_cue[static_cast<std::size_t>(out.labels.decided_by[ju])];
        repl += out.replaced[ju];
        replaced_count += out.replaced[ju];
      }
      pen_raw += body.evaluate(g_raw, depth) > o.penetration_threshold_m;
      pen_ours += body.evaluate(g_ours, depth) > o.penetration_threshold_m;
      const double a = js_sensor.add(jitter_cx, g_sensor, f.time_s);
      const double b = js_raw.add(jitter_cx, g_raw, f.time_s);
      const double c = js_ours.add(jitter_cx, g_ours, f.time_s);
      if (a >= 0 && b >= 0 && c >= 0) {
        jit_sensor += a;
        jit_raw += b;
        jit_ours += c;
        ++jit_n;
      }
      KinectFrameKeep keep;
      keep.input = rotations.pose;
      keep.output = out.pose;
      keep.labels = out.labels;
      keep.replaced = out.replaced;
      keep.replaced_count = replaced_count;
      keep.frame = static_cast<int>(t);
      keeps.push_back(keep);
    }
    double sd_sum = 0;
    int sd_n = 0;
    for (int j = 1; j < n; ++j) {
      const std::vector<double>& v = lengths[static_cast<std::size_t>(j)];
      if (v.size() < 10) continue;
      double mean = 0;
      for (double x : v) mean += x;
      mean /= static_cast<double>(v.size());
      double var = 0;
      for (double x : v) var += (x - mean) * (x - mean);
      const double sd = 1000.0 * std::sqrt(var / static_cast<double>(v.size()));
      sd_sum += sd;
      ++sd_n;
      if (sd > kr.bone_sd_max_mm) {
        kr.bone_sd_max_mm = sd;
        kr.bone_sd_max_name = layout.joint_name(layout.parent(j)) + "-" + layout.joint_name(j);
      }
    }
    kr.bone_sd_mean_mm = sd_n ? sd_sum / sd_n : 0.0;
    const double F = static_cast<double>(kr.frames);
    kr.sensor_tracked = static_cast<double>(tracked) / static_cast<double>(jf);
    kr.sensor_inferred = static_cast<double>(inferred) / static_cast<double>(jf);
    kr.sensor_missing = static_cast<double>(missing) / static_cast<double>(jf);
    kr.rom_raw = rom_n ? static_cast<double>(rom_raw) / static_cast<double>(rom_n) : 0.0;
    kr.rom_ours = rom_n ? static_cast<double>(rom_ours) / static_cast<double>(rom_n) : 0.0;
    kr.pen_raw = static_cast<double>(pen_raw) / F;
    kr.pen_ours = static_cast<double>(pen_ours) / F;
    kr.jitter_sensor = jit_n ? jit_sensor / static_cast<double>(jit_n) : 0.0;
    kr.jitter_raw = jit_n ? jit_raw / static_cast<double>(jit_n) : 0.0;
    kr.jitter_ours = jit_n ? jit_ours / static_cast<double>(jit_n) : 0.0;
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return v.empty() ? 0.0 : s / static_cast<double>(v.size());
    };
    kr.dev_raw_mm = 1000.0 * mean(dev_raw);
    kr.dev_ours_mm = 1000.0 * mean(dev_ours);
    kr.dev_raw_p95_mm = 1000.0 * percentile(dev_raw, 0.95);
    kr.dev_ours_p95_mm = 1000.0 * percentile(dev_ours, 0.95);
    kr.confident = static_cast<double>(conf) / static_cast<double>(jf);
    kr.low = static_cast<double>(low) / static_cast<double>(jf);
    kr.missing = static_cast<double>(miss) / static_cast<double>(jf);
    kr.replaced = static_cast<double>(repl) / static_cast<double>(jf);
    part.recordings.push_back(kr);
    // strip: the recording with the largest replaced share; its 4 frames with the most
    // replaced joints, at least 1 s apart
    if (kr.replaced > best_share) {
      best_share = kr.replaced;
      part.strip_recording = kr.name;
      part.strip_skeleton = fitted;
      std::vector<KinectFrameKeep> sorted = keeps;
      std::stable_sort(sorted.begin(), sorted.end(),
                       [](const KinectFrameKeep& a, const KinectFrameKeep& b) { return a.replaced_count > b.replaced_count; });
      part.strip.clear();
      for (const KinectFrameKeep& k : sorted) {
        if (part.strip.size() >= 4 || k.replaced_count == 0) break;
        bool far = true;
        for (const KinectFrameKeep& q : part.strip) far = far && std::abs(q.frame - k.frame) >= 30;
        if (far) part.strip.push_back(k);
      }
      std::sort(part.strip.begin(), part.strip.end(), [](const KinectFrameKeep& a, const KinectFrameKeep& b) { return a.frame < b.frame; });
    }
  }
  return part;
}

ex::Svg kinect_strip_svg(const KinectPart& part) {
  const Skeleton& s = part.strip_skeleton;
  const double cell_w = 130, cell_h = 210, top = 50;
  const std::size_t k = std::max<std::size_t>(1, part.strip.size());
  ex::Svg svg(2 * cell_w * static_cast<double>(k) + 20, top + cell_h + 30);
  svg.text(10, 18, "Kinect v2 " + part.strip_recording + ": input labels | output (front view)", 13, "start");
  const std::vector<bool> draw(static_cast<std::size_t>(s.joint_count()), true);
  for (std::size_t i = 0; i < part.strip.size(); ++i) {
    const KinectFrameKeep& f = part.strip[i];
    const double x0 = 10 + 2 * cell_w * static_cast<double>(i);
    svg.text(x0 + cell_w, top - 8, "frame " + std::to_string(f.frame), 11);
    // each figure stands on its own lowest point: input and output may differ a lot
    draw_pose(svg, s, f.input, 0, x0 + 0.5 * cell_w, top + cell_h - 20, 85, label_colours(s, f.labels), draw, nullptr);
    draw_pose(svg, s, f.output, 0, x0 + 1.5 * cell_w, top + cell_h - 20, 85, output_colours(s, f.replaced), draw, nullptr);
  }
  legend(svg, 10, top + cell_h + 20, false);
  return svg;
}

// --- report --------------------------------------------------------------------------------

/// Formats numbers for the report and records every deterministic one in numbers.tsv.
class Numbers {
 public:
  std::string operator()(const std::string& key, double v, int decimals) {
    const std::string s = fmt(v, decimals);
    lines_ += key + "\t" + s + "\n";
    return s;
  }
  std::string count(const std::string& key, long long v) {
    const std::string s = std::to_string(v);
    lines_ += key + "\t" + s + "\n";
    return s;
  }
  static std::string fmt(double v, int decimals) {
    if (!std::isfinite(v)) return "n/a";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
  }
  const std::string& text() const { return lines_; }

 private:
  std::string lines_;
};

double ratio(double a, long long n) { return n > 0 ? a / static_cast<double>(n) : NAN; }
double share(long long a, long long n) { return n > 0 ? 100.0 * static_cast<double>(a) / static_cast<double>(n) : NAN; }

void write_file(const fs::path& path, const std::string& text) { io::write_text_file_atomic(path.string(), text); }

std::string type_name(int k) { return eval::to_string(static_cast<eval::FaultType>(k)); }

/// The clip for the error-over-time plot: the most distinct fault types, then the most
/// faulty frames (ties: the first in name order).
const ClipRecord* plot_clip(const Results& r) {
  const ClipRecord* best = nullptr;
  for (const ClipRecord& c : r.clips)
    if (!best || c.distinct_types > best->distinct_types || (c.distinct_types == best->distinct_types && c.faulty_frames > best->faulty_frames))
      best = &c;
  return best;
}

struct Report {
  std::string markdown;
  std::string numbers;
};

/// The do-no-harm figures of posegraft (Robustness) as a report section and numbers.
void write_robustness(const Options& o, const Skeleton& skel, const Results& r, Numbers& N, std::ostringstream& md) {
  const Robustness& rb = r.robust;
  const DetectionStats& d = r.detection[kOurs];
  md << "## Do no harm (posegraft, at " << Numbers::fmt(o.rate_hz, 0) << " Hz)\n\n";
  md << "What the repair does to motion that was fine, worst cases beside the means. Clean frames: output error on frames "
        "without a corrupted joint (the raw input is the truth there). Far frames: farther than "
     << Numbers::fmt(o.far_s, 2) << " s from every fault event. Release: from the first frame after an event at which its "
        "joints are right again, to the first frame with no flagged joint in the event's limbs (its joints and their "
        "descendants); an event whose flags outlast the next event or the clip counts with the time it had (censored).\n\n";
  md << "| figure | value |\n|---|---:|\n";
  md << "| clean frames changed, mean mm | " << N("robust.clean_mean_mm", rb.clean_mm.empty() ? NAN : std::accumulate(rb.clean_mm.begin(), rb.clean_mm.end(), 0.0) / static_cast<double>(rb.clean_mm.size()), 2) << " |\n";
  md << "| clean frames changed, 99th percentile mm | " << N("robust.clean_p99_mm", percentile(rb.clean_mm, 0.99), 1) << " |\n";
  const Robustness::CleanWorst* worst = rb.worst_clean();
  md << "| clean frames changed, max mm | " << N("robust.clean_max_mm", rb.clean_mm.empty() ? NAN : worst ? worst->mm : 0.0, 1) << " ("
     << (worst ? worst->clip + " at " + Numbers::fmt(worst->time_s, 2) + " s" : "-") << ") |\n";
  {
    std::vector<Robustness::CleanWorst> cw = rb.clean_worst;
    std::sort(cw.begin(), cw.end(), [](const auto& a, const auto& b) { return a.mm != b.mm ? a.mm > b.mm : a.clip < b.clip; });
    long long over = 0;
    for (const Robustness::CleanWorst& x : cw) over += x.mm > 30.0;
    md << "| clips whose worst clean frame changed more than 30 mm | " << N.count("robust.clips_clean_over_30mm", over) << " of "
       << N.count("robust.clips_with_clean_frames", static_cast<long long>(cw.size()));
    for (std::size_t i = 0; i < cw.size() && i < 5 && cw[i].mm > 30.0; ++i)
      md << (i ? ", " : ": ") << cw[i].clip << " " << Numbers::fmt(cw[i].mm, 1) << " mm at " << Numbers::fmt(cw[i].time_s, 2) << " s";
    md << " |\n";
  }
  md << "| far frames with a flagged joint % | " << N("robust.far_flagged_pct", share(rb.far_flagged, rb.far_frames), 2) << " (of "
     << N.count("robust.far_frames", rb.far_frames) << "; by the cue of a flagged joint:";
  for (Cue c : {Cue::sensor, Cue::continuity, Cue::range_of_motion, Cue::interference, Cue::hierarchy})
    md << " " << to_string(c) << " " << N(std::string("robust.far_flagged_pct.") + to_string(c), share(rb.far_by_cue[static_cast<std::size_t>(c)], rb.far_frames), 2);
  md << ") |\n";
  md << "| far frames with a flagged joint, where | ";
  {
    std::vector<std::pair<long long, std::string>> clips = rb.far_by_clip;
    std::sort(clips.begin(), clips.end(), [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    for (std::size_t i = 0; i < clips.size() && i < 5; ++i) md << (i ? ", " : "clips: ") << clips[i].second << " " << clips[i].first;
    std::vector<std::pair<long long, int>> joints;
    for (int j = 0; j < skel.joint_count(); ++j)
      if (rb.far_by_joint[static_cast<std::size_t>(j)] > 0) joints.emplace_back(rb.far_by_joint[static_cast<std::size_t>(j)], j);
    std::sort(joints.begin(), joints.end(), [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    for (std::size_t i = 0; i < joints.size() && i < 6; ++i) md << (i ? ", " : "; joints: ") << skel.joint_name(joints[i].second) << " " << joints[i].first;
    if (clips.empty()) md << "-";
  }
  md << " |\n";
  md << "| release after a fault, median s | " << N("robust.release_median_s", rb.release_s.empty() ? NAN : percentile(rb.release_s, 0.5), 3) << " |\n";
  md << "| release after a fault, 95th percentile s | " << N("robust.release_p95_s", rb.release_s.empty() ? NAN : percentile(rb.release_s, 0.95), 3) << " |\n";
  md << "| release after a fault, max s | " << N("robust.release_max_s", rb.release_s.empty() ? NAN : *std::max_element(rb.release_s.begin(), rb.release_s.end()), 3)
     << " (" << N.count("robust.release_events", static_cast<long long>(rb.release_s.size())) << " events, "
     << N.count("robust.release_censored", rb.release_censored) << " censored) |\n";
  md << "| clips worse than their input on faulty frames | " << N.count("robust.clips_worse", rb.clips_worse) << " of "
     << N.count("robust.clips_with_faults", rb.clips_with_faults) << " (worst " << N("robust.worst_ratio", rb.worst_ratio, 2) << " x raw, "
     << (rb.worst_clip.empty() ? "-" : rb.worst_clip) << ")";
  for (std::size_t i = 0; i < rb.worse_clips.size(); ++i) md << (i ? ", " : ": ") << rb.worse_clips[i];
  md << " |\n";
  md << "| detection precision / recall % | " << N("robust.precision_pct", share(d.tp, d.tp + d.fp), 1) << " / "
     << N("robust.recall_pct", share(d.tp, d.tp + d.fn), 1) << " |\n\n";
  md << "| fault type | events | release median s | 95th percentile s | max s |\n|---|---:|---:|---:|---:|\n";
  for (int k = 0; k < kTypes; ++k) {
    const std::vector<double>& v = rb.release_type_s[static_cast<std::size_t>(k)];
    if (v.empty()) continue;
    const std::string key = "robust.release." + type_name(k);
    md << "| " << type_name(k) << " | " << N.count(key + ".events", static_cast<long long>(v.size())) << " | " << N(key + ".median_s", percentile(v, 0.5), 3)
       << " | " << N(key + ".p95_s", percentile(v, 0.95), 3) << " | " << N(key + ".max_s", *std::max_element(v.begin(), v.end()), 3) << " |\n";
  }
  md << "\n";
  if (!rb.slowest.empty()) {
    md << "Slowest releases (where to look: `--trace CLIP`), with the event's joints and descendants still flagged on the last flagged frame:\n\n"
       << "| clip | fault type | event from s | data right again after s | release s | still flagged |\n|---|---|---:|---:|---:|---|\n";
    for (const Robustness::SlowRelease& x : rb.slowest)
      md << "| " << x.clip << " | " << type_name(x.type) << " | " << Numbers::fmt(x.start_s, 2) << " | " << Numbers::fmt(x.length_s, 2) << " | " << Numbers::fmt(x.release_s, 3) << " | "
         << x.joints << " |\n";
    md << "\n";
  }
}

Report write_report(const Options& o, const Context& cx, const Results& r, const KinectPart* kinect, double wall_s,
                    const fs::path& out_dir) {
  Numbers N;
  std::ostringstream md;
  const auto& M = r.methods;
  md << "# posegraft evaluation report\n\n";
  md << "Command: `" << o.command_line << "`\n\n";
  md << "Skeleton: " << (o.layout == "cmu" ? "CMU BVH rig" : "CMU retargeted to the Kinect v2 layout") << " (" << cx.skeleton.joint_count()
     << " joints). Data: `" << o.data << "`" << (o.quick ? " (quick mode: a few subjects, clips cut short)" : "") << ".\n\n";

  // --- protocol and data
  md << "## Protocol\n\n";
  md << "Leave-one-subject-out: for every held-out subject the database holds all other subjects' clips (" << Numbers::fmt(o.rate_hz, 0)
     << " fps, mirrored); the input is the held-out subject's clips at " << Numbers::fmt(o.rate_hz, 0)
     << " fps, the conversion's T-pose and blend frames dropped, with injected faults. "
        "Position error = mean over the joints with data of |FK(output) - FK(truth)|, root translation excluded. "
        "A frame is faulty when any joint is corrupted (missing, or more than "
     << Numbers::fmt(o.faults.corrupt_threshold_rad * kRadToDeg, 0) << " degrees from the truth).\n\n";
  if (!o.faults_on.empty())
    md << "Cross-dataset (`--faults-on " << o.faults_on << "`): the one held-out subject is that folder's clips, mapped onto the Kinect v2 "
          "layout by their rig map (rig_map.hpp); the database holds every clip of `" << o.data << "`.\n\n";
  md << "Faults: seed " << o.seed << ", " << Numbers::fmt(o.faults.events_per_second, 2) << " events/s, durations "
     << Numbers::fmt(o.faults.min_duration_s, 2) << "-" << Numbers::fmt(o.faults.max_duration_s, 2) << " s, gap "
     << Numbers::fmt(o.faults.gap_s, 2) << " s, lead-in " << Numbers::fmt(o.faults.lead_in_s, 2) << " s, jitter "
     << Numbers::fmt(o.faults.jitter_amplitude_rad * kRadToDeg, 0) << " deg, hyperextension "
     << Numbers::fmt(o.faults.hyperextension_min_rad * kRadToDeg, 0) << "-" << Numbers::fmt(o.faults.hyperextension_max_rad * kRadToDeg, 0)
     << " deg, twist flips " << Numbers::fmt(o.faults.twist_flip_min_rad * kRadToDeg, 0) << "-"
     << Numbers::fmt(o.faults.twist_flip_max_rad * kRadToDeg, 0)
     << (o.faults.twist_flip_keeps_children ? " deg (global: children turned back, joint centres kept)" : " deg")
     << ", dropped frames "
     << Numbers::fmt(o.faults.drop_frame_probability, 3) << ", onset " << Numbers::fmt(o.faults.onset_s, 2)
     << " s (folds, hyperextensions, jitter and inferred guesses grow in and fade out over it); types:";
  for (int k = 0; k < kTypes; ++k)
    if (o.faults.enabled[static_cast<std::size_t>(k)]) md << " " << type_name(k) << "(" << Numbers::fmt(o.faults.weight[static_cast<std::size_t>(k)], 1) << ")";
  md << ".\n\n";
  md << "Thresholds: range-of-motion violation > " << Numbers::fmt(o.rom_threshold_rad * kRadToDeg, 1)
     << " deg (LimitTable::violation_rad, defaults_for), self-penetration > " << Numbers::fmt(o.penetration_threshold_m * 100, 1)
     << " cm (CapsuleBody::evaluate, deepest pair).\n\n";
  if (o.oracle_labels)
    md << "Oracle labels (`--oracle-labels`): every corrupted joint-frame is marked missing in the input, as perfect detection "
          "would; the figures judge the replacement alone.\n\n";
  md << "Eq. 1 search of every posegraft variant: "
     << (o.search_work_limit > 0 ? "work limit " + std::to_string(o.search_work_limit) + " per frame (PipelineConfig::search_work_limit)"
                                 : std::string("exact (--search-work-limit 0)"))
     << ".\n\n";
  md << "Baselines: Holt filter " << Numbers::fmt(o.holt.smoothing, 2) << "/" << Numbers::fmt(o.holt.correction, 2) << "/"
     << Numbers::fmt(o.holt.prediction, 2) << "/" << Numbers::fmt(o.holt.jitter_radius_m, 3) << " m/"
     << Numbers::fmt(o.holt.max_deviation_radius_m, 3) << " m (smoothing/correction/prediction/jitter radius/max deviation); "
     << "One Euro min cutoff " << Numbers::fmt(o.one_euro.min_cutoff_hz, 2) << " Hz, beta " << Numbers::fmt(o.one_euro.beta, 3)
     << " s/m, derivative cutoff " << Numbers::fmt(o.one_euro.d_cutoff_hz, 2) << " Hz.\n\n";

  md << "## Data\n\n";
  md << "| held-out subject | clips | frames | faulty frames | database samples |\n|---|---:|---:|---:|---:|\n";
  for (const SubjectInfo& s : r.subjects)
    md << "| " << s.subject << " | " << s.clips << " | " << N.count("subject." + s.subject + ".frames", s.frames) << " | "
       << N.count("subject." + s.subject + ".faulty_frames", s.faulty_frames) << " | " << s.database_samples << " |\n";
  md << "| **all** | " << r.clips.size() << " | " << N.count("frames", r.frames) << " | " << N.count("faulty_frames", r.faulty_frames)
     << " | |\n\n";
  md << N("motion_s", r.total_motion_s, 1) << " s of motion.\n\n";
  md << "| fault type | events | faulty frames | corrupted joint-frames |\n|---|---:|---:|---:|\n";
  for (int k = 0; k < kTypes; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    md << "| " << type_name(k) << " | " << N.count("events." + type_name(k), r.events[ku]) << " | "
       << N.count("faulty_frames." + type_name(k), r.faulty_frames_type[ku]) << " | "
       << N.count("corrupted." + type_name(k), r.corrupted_type[ku]) << " |\n";
  }
  md << "\n";
  md << "Limbs posegraft followed in the other roll convention at the end of their clip (upper bone turned by half a turn, "
        "hinge bent the other way; PipelineConfig::follow_limb_conventions): "
     << N.count("other_convention_limbs", static_cast<long long>(r.other_convention.size()));
  for (std::size_t i = 0; i < r.other_convention.size(); ++i) md << (i ? ", " : " (") << r.other_convention[i] << (i + 1 == r.other_convention.size() ? ")" : "");
  md << ".\n\n";

  // --- main table
  md << "## Results\n\n";
  md << "Position error in mm (faulty / clean frames), geodesic angle error in degrees on the corrupted joint-frames, jitter as "
        "the mean magnitude of the second difference of joint positions (m/s^2; ground truth in the first row), range-of-motion "
        "violations in % of limited joint-frames, self-penetration in % of frames. n/a: a position-only method has no rotations.\n\n";
  md << "| method | faulty mm | clean mm | angle err deg | jitter m/s^2 | jitter faulty frames | ROM viol. % | penetrating frames % |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|\n";
  md << "| ground truth | 0 | 0 | 0 | " << N("truth.jitter", ratio(r.truth.jitter_sum, r.truth.jitter_n), 2) << " | "
     << N("truth.jitter_faulty", ratio(r.truth.jitter_faulty_sum, r.truth.jitter_faulty_n), 2) << " | "
     << N("truth.rom_pct", share(r.truth.rom_violating, r.truth.rom_joint_frames), 2) << " | "
     << N("truth.penetration_pct", share(r.truth.penetrating_frames, r.truth.frames), 2) << " |\n";
  for (int m = 0; m < kMethodCount; ++m) {
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    const std::string k = kMethods[static_cast<std::size_t>(m)].key;
    md << "| " << (m == kOurs ? "**" : "") << kMethods[static_cast<std::size_t>(m)].name << (m == kOurs ? "**" : "") << " | "
       << N(k + ".faulty_mm", 1000.0 * ratio(s.faulty_sum, s.faulty_n), 1) << " | " << N(k + ".clean_mm", 1000.0 * ratio(s.clean_sum, s.clean_n), 2)
       << " | " << N(k + ".angle_deg", s.has_rotations ? kRadToDeg * ratio(s.angle_sum, s.angle_n) : NAN, 1) << " | "
       << N(k + ".jitter", ratio(s.jitter_sum, s.jitter_n), 2) << " | " << N(k + ".jitter_faulty", ratio(s.jitter_faulty_sum, s.jitter_faulty_n), 2)
       << " | " << N(k + ".rom_pct", s.has_rotations ? share(s.rom_violating, s.rom_joint_frames) : NAN, 2) << " | "
       << N(k + ".penetration_pct", share(s.penetrating_frames, s.frames), 2) << " |\n";
  }
  md << "\n";

  // --- per fault type
  md << "## Error per fault type\n\n";
  md << "Mean position error (mm) over the faulty frames of each fault type.\n\n";
  md << "| method |";
  for (int k = 0; k < kTypes; ++k) md << " " << type_name(k) << " |";
  md << "\n|---|";
  for (int k = 0; k < kTypes; ++k) md << "---:|";
  md << "\n";
  for (int m = 0; m < kMethodCount; ++m) {
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    md << "| " << kMethods[static_cast<std::size_t>(m)].name << " |";
    for (int k = 0; k < kTypes; ++k)
      md << " " << N(std::string(kMethods[static_cast<std::size_t>(m)].key) + ".type_mm." + type_name(k),
                     1000.0 * ratio(s.type_sum[static_cast<std::size_t>(k)], s.type_n[static_cast<std::size_t>(k)]), 1)
         << " |";
    md << "\n";
  }
  md << "\n## Error per gap length\n\n";
  md << "Mean position error (mm) over the faulty frames of the fault events lasting up to 0.3 s, 0.3-1 s, 1-3 s and "
        "3-10 s (an event's first to last frame plus one step). The two-sided methods are offline: they see the frames after "
        "each gap.\n\n| method |";
  for (int b = 0; b < kGapBuckets; ++b) md << " " << kGapBucketName[static_cast<std::size_t>(b)] << " |";
  md << "\n|---|";
  for (int b = 0; b < kGapBuckets; ++b) md << "---:|";
  md << "\n| faulty frames |";
  for (int b = 0; b < kGapBuckets; ++b) md << " " << N.count(std::string("gap_frames.") + kGapBucketName[static_cast<std::size_t>(b)], M[kRaw].gap_n[static_cast<std::size_t>(b)]) << " |";
  md << "\n";
  for (int m : kMainMethods) {
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    md << "| " << kMethods[static_cast<std::size_t>(m)].name << " |";
    for (int b = 0; b < kGapBuckets; ++b)
      md << " " << N(std::string(kMethods[static_cast<std::size_t>(m)].key) + ".gap_mm." + kGapBucketName[static_cast<std::size_t>(b)],
                     1000.0 * ratio(s.gap_sum[static_cast<std::size_t>(b)], s.gap_n[static_cast<std::size_t>(b)]), 1)
         << " |";
    md << "\n";
  }
  md << "\nGeodesic angle error (degrees) on the corrupted joint-frames of each fault type (rotation methods).\n\n";
  md << "| method |";
  for (int k = 0; k < kTypes; ++k) md << " " << type_name(k) << " |";
  md << "\n|---|";
  for (int k = 0; k < kTypes; ++k) md << "---:|";
  md << "\n";
  for (int m = 0; m < kMethodCount; ++m) {
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    if (!s.has_rotations) continue;
    md << "| " << kMethods[static_cast<std::size_t>(m)].name << " |";
    for (int k = 0; k < kTypes; ++k)
      md << " " << N(std::string(kMethods[static_cast<std::size_t>(m)].key) + ".type_deg." + type_name(k),
                     kRadToDeg * ratio(s.angle_type_sum[static_cast<std::size_t>(k)], s.angle_type_n[static_cast<std::size_t>(k)]), 1)
         << " |";
    md << "\n";
  }
  md << "\n![error per fault type](error_per_fault_type.svg)\n\n";
  {
    std::vector<std::string> groups;
    for (int k = 0; k < kTypes; ++k) groups.push_back(type_name(k));
    groups.push_back("all faulty");
    groups.push_back("clean");
    std::vector<ev::BarSeries> series;
    for (int m : kMainMethods) {
      const MethodStats& s = M[static_cast<std::size_t>(m)];
      ev::BarSeries b{kMethods[static_cast<std::size_t>(m)].name, kMethods[static_cast<std::size_t>(m)].colour, {}};
      for (int k = 0; k < kTypes; ++k) b.values.push_back(1000.0 * ratio(s.type_sum[static_cast<std::size_t>(k)], s.type_n[static_cast<std::size_t>(k)]));
      b.values.push_back(1000.0 * ratio(s.faulty_sum, s.faulty_n));
      b.values.push_back(1000.0 * ratio(s.clean_sum, s.clean_n));
      series.push_back(b);
    }
    ev::grouped_bar_chart("Mean joint position error per fault type (mm)", "mm", groups, series, 200.0)
        .save((out_dir / "error_per_fault_type.svg").string());
  }

  // --- per subject
  md << "## Per held-out subject\n\n";
  md << "Faulty-frame position error (mm); last column: posegraft on clean frames.\n\n| subject |";
  for (int m : kMainMethods) md << " " << kMethods[static_cast<std::size_t>(m)].name << " |";
  md << " posegraft clean |\n|---|";
  for (std::size_t i = 0; i < kMainMethods.size(); ++i) md << "---:|";
  md << "---:|\n";
  for (const SubjectInfo& si : r.subjects) {
    md << "| " << si.subject << " |";
    for (int m : kMainMethods) {
      const auto it = M[static_cast<std::size_t>(m)].subjects.find(si.subject);
      const double v = it == M[static_cast<std::size_t>(m)].subjects.end() ? NAN : 1000.0 * ratio(it->second.faulty_sum, it->second.faulty_n);
      md << " " << N(std::string(kMethods[static_cast<std::size_t>(m)].key) + ".subject." + si.subject + ".faulty_mm", v, 1) << " |";
    }
    const auto it = M[kOurs].subjects.find(si.subject);
    md << " " << N("ours.subject." + si.subject + ".clean_mm", it == M[kOurs].subjects.end() ? NAN : 1000.0 * ratio(it->second.clean_sum, it->second.clean_n), 2)
       << " |\n";
  }
  md << "\n";

  // --- detection
  md << "## Detection\n\n";
  md << "A joint-frame is flagged when posegraft labels it low or missing; it is corrupted per the ground truth above. "
        "Recall per fault type: flagged share of that type's corrupted joint-frames. Precision per fault type: corrupted share of the "
        "joint-frames flagged during that type's events. Outside events every flag is a false alarm.\n\n";
  const DetectionStats& d = r.detection[kOurs];
  md << "Overall: precision " << N("ours.precision_pct", share(d.tp, d.tp + d.fp), 1) << " %, recall "
     << N("ours.recall_pct", share(d.tp, d.tp + d.fn), 1) << " %, false alarms outside events "
     << N("ours.false_alarm_pct", share(d.flagged_outside, d.evaluated_outside), 2) << " % of joint-frames.\n\n";
  md << "| fault type | corrupted joint-frames | recall % | precision % |";
  for (int c = 1; c < kCues; ++c) md << " by " << to_string(static_cast<Cue>(c)) << " % |";
  md << "\n|---|---:|---:|---:|";
  for (int c = 1; c < kCues; ++c) md << "---:|";
  md << "\n";
  for (int k = 0; k < kTypes; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    md << "| " << type_name(k) << " | " << d.corrupted_type[ku] << " | "
       << N("ours.recall_pct." + type_name(k), share(d.detected_type[ku], d.corrupted_type[ku]), 1) << " | "
       << N("ours.precision_pct." + type_name(k), share(d.tp_in_type[ku], d.flagged_in_type[ku]), 1) << " |";
    for (int c = 1; c < kCues; ++c)
      md << " " << N("ours.recall_pct." + type_name(k) + "." + to_string(static_cast<Cue>(c)), share(d.detected_type_cue[ku][static_cast<std::size_t>(c)], d.corrupted_type[ku]), 1)
         << " |";
    md << "\n";
  }
  md << "\nPer cue (the cue that decided, ConfidenceLabels::decided_by: the first active one in the order sensor, continuity, "
        "range of motion, interference, hierarchy):\n\n";
  md << "| cue | flagged joint-frames | precision % | share of all corrupted joint-frames % |\n|---|---:|---:|---:|\n";
  for (int c = 1; c < kCues; ++c) {
    const auto cu = static_cast<std::size_t>(c);
    const std::string cn = to_string(static_cast<Cue>(c));
    md << "| " << cn << " | " << N.count("ours.flagged." + cn, d.flagged_cue[cu]) << " | " << N("ours.precision_pct.cue." + cn, share(d.tp_cue[cu], d.flagged_cue[cu]), 1)
       << " | " << N("ours.recall_pct.cue." + cn, share(d.tp_cue[cu], d.tp + d.fn), 1) << " |\n";
  }
  md << "\nAblation (each cue switched off in turn; beta = 0 leaves the labels unchanged):\n\n";
  md << "| variant | precision % | recall % | false alarms % | faulty mm | clean mm |\n|---|---:|---:|---:|---:|---:|\n";
  for (int m = kOurs; m < kMethodCount; ++m) {
    const DetectionStats& dm = r.detection[static_cast<std::size_t>(m)];
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    const std::string k = kMethods[static_cast<std::size_t>(m)].key;
    md << "| " << kMethods[static_cast<std::size_t>(m)].name << " | " << N(k + ".precision_pct", share(dm.tp, dm.tp + dm.fp), 1) << " | "
       << N(k + ".recall_pct", share(dm.tp, dm.tp + dm.fn), 1) << " | " << N(k + ".false_alarm_pct", share(dm.flagged_outside, dm.evaluated_outside), 2)
       << " | " << Numbers::fmt(1000.0 * ratio(s.faulty_sum, s.faulty_n), 1) << " | " << Numbers::fmt(1000.0 * ratio(s.clean_sum, s.clean_n), 2) << " |\n";
  }
  md << "\n";
  {
    // Where the false alarms come from: joint and deciding cue, outside every fault event.
    struct Row {
      int joint, cue;
      long long count;
    };
    std::vector<Row> rows;
    for (int j = 0; j < cx.skeleton.joint_count(); ++j)
      for (int c = 1; c < kCues; ++c)
        if (d.false_alarm_joint_cue[static_cast<std::size_t>(j)][static_cast<std::size_t>(c)] > 0)
          rows.push_back({j, c, d.false_alarm_joint_cue[static_cast<std::size_t>(j)][static_cast<std::size_t>(c)]});
    std::stable_sort(rows.begin(), rows.end(), [](const Row& a, const Row& b) { return a.count > b.count; });
    if (rows.size() > 12) rows.resize(12);
    md << "Most frequent false alarms of posegraft (flags outside every fault event, by joint and deciding cue; % of the joint's "
          "frames outside events):\n\n| joint | cue | false alarms | % of frames |\n|---|---|---:|---:|\n";
    for (const Row& row : rows) {
      const std::string jn = cx.skeleton.joint_name(row.joint), cn = to_string(static_cast<Cue>(row.cue));
      md << "| " << jn << " | " << cn << " | " << N.count("ours.false_alarms." + jn + "." + cn, row.count) << " | "
         << N("ours.false_alarm_pct." + jn + "." + cn, share(row.count, d.outside_joint[static_cast<std::size_t>(row.joint)]), 1) << " |\n";
    }
    md << "\n";
  }

  {
    // How often the CLEAN ground truth already lies outside the default limits by more than
    // the range-of-motion cue's entry threshold: every such frame is a false alarm waiting to happen.
    long long frames = 0;
    std::array<long long, kMaxJoints> total{};
    for (const auto& kv : r.truth_rom_cue) {
      frames += kv.second.first;
      for (int j = 0; j < kMaxJoints; ++j) total[static_cast<std::size_t>(j)] += kv.second.second[static_cast<std::size_t>(j)];
    }
    std::vector<int> joints;
    for (int j = 0; j < cx.skeleton.joint_count(); ++j)
      if (total[static_cast<std::size_t>(j)] > 0) joints.push_back(j);
    std::stable_sort(joints.begin(), joints.end(), [&](int a, int b) { return total[static_cast<std::size_t>(a)] > total[static_cast<std::size_t>(b)]; });
    if (joints.size() > 10) joints.resize(10);
    md << "Ground truth (clean motion) outside the default limits (LimitTable::defaults_for) by more than the range-of-motion cue's "
          "entry threshold (" << Numbers::fmt(ConfidenceConfig{}.range_enter_rad * kRadToDeg, 1) << " deg), % of frames, and the held-out subject where it is most frequent:\n\n"
          "| joint | % of truth frames | worst subject | % there |\n|---|---:|---|---:|\n";
    for (int j : joints) {
      const auto ju = static_cast<std::size_t>(j);
      std::string worst;
      double worst_pct = -1;
      for (const auto& kv : r.truth_rom_cue) {
        const double pct = share(kv.second.second[ju], kv.second.first);
        if (pct > worst_pct) {
          worst_pct = pct;
          worst = kv.first;
        }
      }
      const std::string jn = cx.skeleton.joint_name(j);
      md << "| " << jn << " | " << N("truth.rom_cue_pct." + jn, share(total[ju], frames), 1) << " | " << worst << " | "
         << N("truth.rom_cue_pct." + jn + ".worst", worst_pct, 1) << " |\n";
    }
    md << "\n";
  }

  // --- error over time
  md << "## Error over time\n\n";
  if (const ClipRecord* c = plot_clip(r)) {
    std::size_t T = c->t_s.size();
    const double window_s = 30.0;
    while (T > 0 && c->t_s[T - 1] > window_s) --T;
    std::vector<double> t(c->t_s.begin(), c->t_s.begin() + static_cast<std::ptrdiff_t>(T));
    std::vector<ev::LineSeries> lines;
    for (int m : kPlotMethods) {
      const std::vector<double>& e = c->error_mm[static_cast<std::size_t>(m)];
      lines.push_back({kMethods[static_cast<std::size_t>(m)].name, kMethods[static_cast<std::size_t>(m)].colour,
                       std::vector<double>(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(std::min(T, e.size()))), m == kOurs ? 2.2 : 1.3});
    }
    std::vector<ev::Interval> iv;
    for (const eval::FaultEvent& e : c->events) {
      if (e.frame_count <= 0 || static_cast<std::size_t>(e.first_frame) >= T) continue;
      const std::size_t last = std::min<std::size_t>(T - 1, static_cast<std::size_t>(e.first_frame + e.frame_count - 1));
      iv.push_back({c->t_s[static_cast<std::size_t>(e.first_frame)], c->t_s[last], type_name(static_cast<int>(e.type)),
                    kTypeColours[static_cast<std::size_t>(e.type)]});
    }
    ev::time_series_plot("Clip " + c->name + " (subject " + c->subject + "): joint position error, fault events shaded", "mm", t, lines, iv, 250.0)
        .save((out_dir / "error_over_time.svg").string());
    md << "Clip " << c->name << " (the clip with the most distinct fault types), first " << Numbers::fmt(t.empty() ? 0.0 : t.back(), 1)
       << " s.\n\n![error over time](error_over_time.svg)\n\n";
  }

  // --- strips
  md << "## Figure-2 strips\n\n";
  md << "Per fault type one frame (the first event whose raw error peaks at 60 mm or more; the peak frame): ground truth (grey), "
        "the input with posegraft's labels (blue confident, red low, yellow missing) and the output (green: replaced or completed "
        "from the database, blue: kept as measured), front and side view.\n\n";
  strips_svg(cx, r.snapshots).save((out_dir / "strips.svg").string());
  md << "![Figure-2 strips](strips.svg)\n\n";

  // --- Kinect
  md << "## Real Kinect v2 recordings\n\n";
  if (!kinect) {
    md << "Not run (--no-kinect).\n\n";
  } else {
    md << "Recordings of `" << o.kinect << "` -> body frame (CameraToBody::kinect_v2) -> fit_proportions -> PositionsToRotations "
          "(kinect_v2 layout) -> the pipeline with the database of every CMU clip of `" << o.data << "` retargeted to kinect_v2 ("
       << kinect->database_samples << " samples, mirrored). No ground truth: \"raw\" is the rotations solved from the sensor's "
          "positions, \"ours\" the pipeline's output, both posed on the person's fitted skeleton. Bone lengths of posed rotations are "
          "constant by construction; the sensor's own positions are not. Deviation: distance of the posed joints from the sensor's "
          "TRACKED joints. Jitter: mean second difference of all joint positions (m/s^2).\n\n";
    md << "| recording | frames | s | sensor tracked/inferred/missing % | sensor bone-length SD mm (max) | ROM viol. % raw / ours | "
          "penetrating frames % raw / ours | jitter sensor / raw / ours | deviation mm raw / ours (p95) | labels conf/low/missing % | replaced % |\n"
          "|---|---:|---:|---|---|---|---|---|---|---|---:|\n";
    for (const KinectResult& k : kinect->recordings) {
      const std::string p = "kinect." + k.name + ".";
      md << "| " << k.name << " | " << k.frames << " | " << Numbers::fmt(k.duration_s, 1) << " | " << N(p + "tracked_pct", 100 * k.sensor_tracked, 1) << " / "
         << N(p + "inferred_pct", 100 * k.sensor_inferred, 1) << " / " << N(p + "missing_pct", 100 * k.sensor_missing, 1) << " | "
         << N(p + "bone_sd_mm", k.bone_sd_mean_mm, 1) << " (" << N(p + "bone_sd_max_mm", k.bone_sd_max_mm, 1) << " " << k.bone_sd_max_name << ") | "
         << N(p + "rom_raw_pct", 100 * k.rom_raw, 2) << " / " << N(p + "rom_ours_pct", 100 * k.rom_ours, 2) << " | "
         << N(p + "pen_raw_pct", 100 * k.pen_raw, 1) << " / " << N(p + "pen_ours_pct", 100 * k.pen_ours, 1) << " | "
         << N(p + "jitter_sensor", k.jitter_sensor, 2) << " / " << N(p + "jitter_raw", k.jitter_raw, 2) << " / " << N(p + "jitter_ours", k.jitter_ours, 2)
         << " | " << N(p + "dev_raw_mm", k.dev_raw_mm, 1) << " (" << N(p + "dev_raw_p95_mm", k.dev_raw_p95_mm, 1) << ") / " << N(p + "dev_ours_mm", k.dev_ours_mm, 1)
         << " (" << N(p + "dev_ours_p95_mm", k.dev_ours_p95_mm, 1) << ") | " << N(p + "confident_pct", 100 * k.confident, 1) << " / "
         << N(p + "low_pct", 100 * k.low, 1) << " / " << N(p + "missing_label_pct", 100 * k.missing, 1) << " | " << N(p + "replaced_pct", 100 * k.replaced, 1)
         << " |\n";
    }
    md << "\nFlagged joint-frames by deciding cue:\n\n| recording |";
    for (int c = 1; c < kCues; ++c) md << " " << to_string(static_cast<Cue>(c)) << " |";
    md << "\n|---|";
    for (int c = 1; c < kCues; ++c) md << "---:|";
    md << "\n";
    for (const KinectResult& k : kinect->recordings) {
      md << "| " << k.name << " |";
      for (int c = 1; c < kCues; ++c) md << " " << N.count("kinect." + k.name + ".flagged." + to_string(static_cast<Cue>(c)), k.flagged_cue[static_cast<std::size_t>(c)]) << " |";
      md << "\n";
    }
    md << "\n";
    if (!kinect->strip.empty()) {
      kinect_strip_svg(*kinect).save((out_dir / "kinect_strip.svg").string());
      md << "Frames of " << kinect->strip_recording << " with the most replaced joints:\n\n![Kinect strip](kinect_strip.svg)\n\n";
    }
  }

  // --- acceptance
  md << "## Acceptance\n\n";
  const double ours_faulty = 1000.0 * ratio(M[kOurs].faulty_sum, M[kOurs].faulty_n);
  const double ours_clean = 1000.0 * ratio(M[kOurs].clean_sum, M[kOurs].clean_n);
  const double raw_clean = 1000.0 * ratio(M[kRaw].clean_sum, M[kRaw].clean_n);
  bool all_pass = true;
  md << "posegraft (default configuration: LimitTable::defaults_for, PipelineConfig{}) against every baseline and every "
        "ablation; TIE: within 0.05 mm (a switched-off cue that never fires on this data changes nothing), counted as a "
        "pass only for the cue ablations.\n\n";
  for (int m = 0; m < kMethodCount; ++m) {
    if (m == kOurs || m == kOursLearned) continue;
    const double v = 1000.0 * ratio(M[static_cast<std::size_t>(m)].faulty_sum, M[static_cast<std::size_t>(m)].faulty_n);
    const bool tie = std::fabs(ours_faulty - v) < 0.05;
    const bool ablation = m >= kNoSensor;
    const bool pass = ours_faulty < v && !tie;
    all_pass = all_pass && (pass || (tie && ablation));
    md << "- " << (tie ? "TIE" : pass ? "PASS" : "FAIL") << ": faulty-frame error, posegraft " << Numbers::fmt(ours_faulty, 1) << " mm vs "
       << kMethods[static_cast<std::size_t>(m)].name << " " << Numbers::fmt(v, 1) << " mm\n";
  }
  const bool clean_pass = ours_clean - raw_clean <= 5.0;
  all_pass = all_pass && clean_pass;
  md << "- " << (clean_pass ? "PASS" : "FAIL") << ": clean-frame error, posegraft " << Numbers::fmt(ours_clean, 2) << " mm vs raw input "
     << Numbers::fmt(raw_clean, 2) << " mm (limit: raw + 5 mm)\n";
  md << "\nPer fault type, the best method on faulty-frame error:\n\n";
  for (int k = 0; k < kTypes; ++k) {
    int best = -1;
    double bv = 0;
    for (int m = 0; m < kMethodCount; ++m) {
      const double v = ratio(M[static_cast<std::size_t>(m)].type_sum[static_cast<std::size_t>(k)], M[static_cast<std::size_t>(m)].type_n[static_cast<std::size_t>(k)]);
      if (std::isfinite(v) && (best < 0 || v < bv)) {
        best = m;
        bv = v;
      }
    }
    if (best < 0) continue;
    const double ours = 1000.0 * ratio(M[kOurs].type_sum[static_cast<std::size_t>(k)], M[kOurs].type_n[static_cast<std::size_t>(k)]);
    md << "- " << type_name(k) << ": " << kMethods[static_cast<std::size_t>(best)].name << " " << Numbers::fmt(1000.0 * bv, 1) << " mm (posegraft "
       << Numbers::fmt(ours, 1) << " mm)\n";
  }
  {
    const MethodStats& l = M[kOursLearned];
    md << "\nFor comparison (not part of the acceptance): posegraft with range-of-motion limits learned from the database's "
          "subjects (LimitTable::learn, never the held-out subject): faulty "
       << Numbers::fmt(1000.0 * ratio(l.faulty_sum, l.faulty_n), 1) << " mm, clean " << Numbers::fmt(1000.0 * ratio(l.clean_sum, l.clean_n), 2)
       << " mm.\n";
  }
  md << "\nOverall: " << (all_pass ? "all acceptance checks pass." : "NOT all acceptance checks pass (see the FAIL lines).") << "\n\n";
  N.count("acceptance.all_pass", all_pass ? 1 : 0);

  write_robustness(o, cx.skeleton, r, N, md);

  // --- timing
  md << "## Timing (not deterministic)\n\n";
  md << "Mean time per frame of each method's per-frame step on this machine (single thread), microseconds.\n\n| method | us/frame |\n|---|---:|\n";
  for (int m = 0; m < kMethodCount; ++m) {
    const MethodStats& s = M[static_cast<std::size_t>(m)];
    md << "| " << kMethods[static_cast<std::size_t>(m)].name << " | " << Numbers::fmt(1e6 * ratio(s.seconds, s.timed_frames), 1) << " |\n";
  }
  if (kinect)
    for (const KinectResult& k : kinect->recordings)
      md << "| posegraft on " << k.name << " (kinect_v2, " << kinect->database_samples << " samples) | " << Numbers::fmt(1e6 * k.seconds / std::max(1, k.frames), 1) << " |\n";
  md << "\nWall time of the whole evaluation: " << Numbers::fmt(wall_s, 1) << " s.\n";
  return {md.str(), N.text()};
}

int run(const Options& o) {
  const auto start = Clock::now();
  fs::create_directories(o.out);
  std::vector<Clip> cmu = load_cmu_clips(o.data, o.rate_hz);
  std::vector<Clip> kinect_clips;
  const bool kinect_layout = o.layout == "kinect_v2";
  if (kinect_layout || o.kinect_part) kinect_clips = retarget_clips(cmu, layouts::kinect_v2());
  std::vector<Clip>& clips = kinect_layout ? kinect_clips : cmu;
  // --faults-on: that folder's clips are the only held-out subject; the database of its
  // one fold holds every clip of --data (a subject name no CMU file has).
  Options eo = o;
  if (!o.faults_on.empty()) {
    fs::path folder = fs::path(o.faults_on).lexically_normal();
    if (folder.filename().empty()) folder = folder.parent_path();
    const std::string subject = "faults-on:" + folder.filename().string();
    for (Clip& c : load_mapped_clips(o.faults_on, layouts::kinect_v2(), o.rate_hz, subject)) clips.push_back(std::move(c));
    eo.subjects = {subject};
  }
  // The real Kinect v2 recordings run at 30 fps: their database too, whatever --rate says.
  std::vector<Clip> kinect_30;
  if (o.kinect_part && o.rate_hz != 30.0) kinect_30 = retarget_clips(load_cmu_clips(o.data, 30.0), layouts::kinect_v2());
  const Context cx(clips.front().truth.skeleton, o);
  if (!o.quiet)
    std::fprintf(stderr, "[posegraft-eval] %zu clips from %s, skeleton %s (%d joints), %.1f s to load\n", clips.size(), o.data.c_str(),
                 cx.skeleton.name().c_str(), cx.skeleton.joint_count(), seconds_since(start));
  auto results = std::make_unique<Results>();
  run_loso(eo, cx, clips, *results);
  std::unique_ptr<KinectPart> kinect;
  if (o.kinect_part) {
    const auto t0 = Clock::now();
    kinect = std::make_unique<KinectPart>(run_kinect(o, kinect_30.empty() ? kinect_clips : kinect_30));
    if (!o.quiet) std::fprintf(stderr, "[posegraft-eval] Kinect v2 recordings: %zu, %.1f s\n", kinect->recordings.size(), seconds_since(t0));
  }
  const fs::path out_dir(o.out);
  const Report report = write_report(eo, cx, *results, kinect.get(), seconds_since(start), out_dir);
  write_file(out_dir / "report.md", report.markdown);
  write_file(out_dir / "numbers.tsv", report.numbers);
  if (!o.trace_clip.empty()) {
    if (results->trace.empty()) throw Error(o.trace_clip, 0, "--trace: no such clip among the held-out clips evaluated (or \"all\")");
    write_file(out_dir / ("trace_" + o.trace_clip + ".tsv"), results->trace);
  }
  if (!o.quiet) {
    const Robustness& rb = results->robust;
    const DetectionStats& d = results->detection[kOurs];
    const MethodStats& ours = results->methods[kOurs];
    const Robustness::CleanWorst* worst = rb.worst_clean();
    std::fprintf(stderr,
                 "[posegraft-eval] %.0f Hz: faulty %.2f mm (raw %.2f); clean mean %.2f p99 %.1f max %.1f mm; far flagged %.2f %%; "
                 "release median %.3f p95 %.3f max %.3f s (%lld censored); clips worse %d/%d; precision %.1f recall %.1f %%; "
                 "worst clean frame %s at %.2f s\n",
                 o.rate_hz, 1000.0 * ratio(ours.faulty_sum, ours.faulty_n),
                 1000.0 * ratio(results->methods[kRaw].faulty_sum, results->methods[kRaw].faulty_n), 1000.0 * ratio(ours.clean_sum, ours.clean_n),
                 percentile(rb.clean_mm, 0.99), rb.clean_mm.empty() ? 0.0 : *std::max_element(rb.clean_mm.begin(), rb.clean_mm.end()),
                 share(rb.far_flagged, rb.far_frames), percentile(rb.release_s, 0.5), percentile(rb.release_s, 0.95),
                 rb.release_s.empty() ? 0.0 : *std::max_element(rb.release_s.begin(), rb.release_s.end()), rb.release_censored, rb.clips_worse,
                 rb.clips_with_faults, share(d.tp, d.tp + d.fp), share(d.tp, d.tp + d.fn), worst ? worst->clip.c_str() : "", worst ? worst->time_s : 0.0);
  }
  if (!o.quiet) std::fprintf(stderr, "[posegraft-eval] wrote %s (%.1f s)\n", (out_dir / "report.md").string().c_str(), seconds_since(start));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    options = parse_options(argc, argv);
  } catch (const UsageError& e) {
    if (e.message == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (e.message == "version") {
      std::printf("posegraft-eval %s\n", POSEGRAFT_VERSION);
      return 0;
    }
    std::fprintf(stderr, "posegraft-eval: %s\n%s", e.message.c_str(), kUsage);
    return 2;
  }
  try {
    return run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-eval: %s\n", e.what());
    return 1;
  }
}
