// posegraft-repair: batch repair of a recorded motion with a BVH motion database.
//
//   posegraft-repair --database DIR --input IN.bvh [--states STATES.csv] --output OUT.bvh
//                    [--labels LABELS.csv] [options]
//
// This command line is relied upon: options are only ever added. See
// docs/pipeline.md#posegraft-repair for the contract (inputs, outputs, exit codes).
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/states_csv.hpp>
#include <posegraft/setup/offline.hpp>
#include <posegraft/runtime/pipeline.hpp>

#include "support/database_setup.hpp"
#include "support/kinect_input.hpp"
#include "support/run_record.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

const char* const kUsage =
    "usage: posegraft-repair --database DIR --input IN.bvh [--states STATES.csv] --output OUT.bvh\n"
    "                        [--input-format bvh|kinect2-csv] [--database DIR ...] [--rig-map FILE ...]\n"
    "                        [--labels LABELS.csv] [--limits LIMITS.txt] [--top-k K] [--search-top-k K]\n"
    "                        [--match-separation SAMPLES] [--alpha A] [--beta B]\n"
    "                        [--crossfade SECONDS] [--fade-in SECONDS] [--noisy-smoothing SECONDS] [--search-work-limit N]\n"
    "                        [--history-frames N] [--history-top-k K] [--history-separation FRAMES]\n"
    "                        [--noisy-history-weight W] [--no-undo-leg-swap] [--no-knee-bend-test]\n"
    "                        [--no-elbow-bend-test]\n"
    "                        [--no-mirror] [--floor] [--offline] [--html PLAYER.html] [--quiet] [--help] [--version]\n";

struct Options {
  std::vector<std::string> databases;  // --database, once or more (several rigs in one database)
  std::vector<std::string> rig_maps;   // --rig-map, tried before the built-in maps
  std::string input, states, output, labels, limits, html;
  std::string input_format = "bvh";
  int top_k = PipelineConfig{}.top_k;
  int search_top_k = PipelineConfig{}.search_top_k;
  int match_separation_samples = PipelineConfig{}.match_separation_samples;
  float alpha = ReplacementWeights{}.alpha;
  float beta = ReplacementWeights{}.beta;
  float crossfade_s = IntegratorConfig{}.crossfade_s;
  float fade_in_s = IntegratorConfig{}.fade_in_s;
  float noisy_smoothing_s = PipelineConfig{}.noisy_smoothing_s;
  long long search_work_limit = PipelineConfig{}.search_work_limit;  // 0 = exact
  int history_frames = PipelineConfig{}.history_frames;
  int history_top_k = PipelineConfig{}.history_top_k;
  int history_separation_frames = PipelineConfig{}.history_separation_frames;
  float noisy_history_weight = PipelineConfig{}.noisy_history_weight;
  bool mirror = true;
  bool undo_leg_swap = PipelineConfig{}.undo_leg_swap;
  bool knee_bend_test = PipelineConfig{}.knee_bend_test;
  bool elbow_bend_test = PipelineConfig{}.elbow_bend_test;
  bool quiet = false;
  bool offline = false;  // repair each fault from both sides (OfflineRepair)
  bool floor = false;
};

struct UsageError {
  std::string message;
};

double parse_number(const std::string& option, const std::string& value) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || !std::isfinite(v)) throw UsageError{option + ": expected a number, got '" + value + "'"};
  return v;
}

/// A whole number that fits in T; its range is PipelineConfig::validate()'s to check.
template <class T>
T parse_integer(const std::string& option, const std::string& value) {
  const double n = parse_number(option, value);
  if (n != std::floor(n)) throw UsageError{option + ": expected an integer, got '" + value + "'"};
  // the largest doubles that convert exactly and safely; validate() gives the real range
  const double limit = sizeof(T) >= 8 ? 9.0e18 : static_cast<double>(std::numeric_limits<T>::max());
  if (std::fabs(n) > limit) throw UsageError{option + ": " + value + " is out of range"};
  return static_cast<T>(n);
}

/// The PipelineConfig the options ask for (every field the command line does not name
/// keeps its default).
PipelineConfig config_of(const Options& o) {
  PipelineConfig config;
  config.top_k = o.top_k;
  config.weights.alpha = o.alpha;
  config.weights.beta = o.beta;
  config.integrator.crossfade_s = o.crossfade_s;
  config.integrator.fade_in_s = o.fade_in_s;
  config.noisy_smoothing_s = o.noisy_smoothing_s;
  config.undo_leg_swap = o.undo_leg_swap;
  config.knee_bend_test = o.knee_bend_test;
  config.elbow_bend_test = o.elbow_bend_test;
  // the tool has always run a --search-top-k below --top-k with --top-k's value (the command
  // line is relied upon): raised here, said on stderr by run()
  config.search_top_k = std::max(o.search_top_k, o.top_k);
  config.match_separation_samples = o.match_separation_samples;
  config.history_frames = o.history_frames;
  config.history_top_k = o.history_top_k;
  config.history_separation_frames = o.history_separation_frames;
  config.noisy_history_weight = o.noisy_history_weight;
  config.search_work_limit = o.search_work_limit;
  return config;
}

/// PipelineConfig::validate() on the options' config, as a usage error naming the option:
/// "--top-k: PipelineConfig::top_k = 0: expected an integer in 1..8 (kMaxTopK)".
void check_config(const Options& o) {
  const std::string problem = config_of(o).validate();
  if (problem.empty()) return;
  static const struct {
    const char* field;
    const char* option;
  } kOptionOf[] = {
      {"top_k", "--top-k"},
      {"search_top_k", "--search-top-k"},
      {"match_separation_samples", "--match-separation"},
      {"weights.alpha", "--alpha"},
      {"weights.beta", "--beta"},
      {"integrator.crossfade_s", "--crossfade"},
      {"integrator.fade_in_s", "--fade-in"},
      {"noisy_smoothing_s", "--noisy-smoothing"},
      {"search_work_limit", "--search-work-limit"},
      {"history_frames", "--history-frames"},
      {"history_top_k", "--history-top-k"},
      {"history_separation_frames", "--history-separation"},
      {"noisy_history_weight", "--noisy-history-weight"},
  };
  for (const auto& entry : kOptionOf)
    if (problem.rfind(std::string("PipelineConfig::") + entry.field + " = ", 0) == 0)
      throw UsageError{std::string(entry.option) + ": " + problem};
  throw UsageError{problem};  // a field no option sets: a default out of range, never expected
}

Options parse_options(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw UsageError{a + ": missing value"};
      return argv[++i];
    };
    if (a == "--help" || a == "-h") throw UsageError{"help"};
    if (a == "--version") throw UsageError{"version"};
    if (a == "--database") o.databases.push_back(value());
    else if (a == "--rig-map") o.rig_maps.push_back(value());
    else if (a == "--input") o.input = value();
    else if (a == "--states") o.states = value();
    else if (a == "--output") o.output = value();
    else if (a == "--labels") o.labels = value();
    else if (a == "--limits") o.limits = value();
    else if (a == "--html") o.html = value();
    else if (a == "--input-format") {
      o.input_format = value();
      if (o.input_format != "bvh" && o.input_format != "kinect2-csv")
        throw UsageError{"--input-format: expected 'bvh' or 'kinect2-csv', got '" + o.input_format + "'"};
    }
    else if (a == "--top-k") o.top_k = parse_integer<int>(a, value());
    else if (a == "--search-top-k") o.search_top_k = parse_integer<int>(a, value());
    else if (a == "--match-separation") o.match_separation_samples = parse_integer<int>(a, value());
    else if (a == "--alpha") o.alpha = static_cast<float>(parse_number(a, value()));
    else if (a == "--beta") o.beta = static_cast<float>(parse_number(a, value()));
    else if (a == "--crossfade") o.crossfade_s = static_cast<float>(parse_number(a, value()));
    else if (a == "--fade-in") o.fade_in_s = static_cast<float>(parse_number(a, value()));
    else if (a == "--noisy-smoothing") o.noisy_smoothing_s = static_cast<float>(parse_number(a, value()));
    else if (a == "--search-work-limit") o.search_work_limit = parse_integer<long long>(a, value());
    else if (a == "--history-frames") o.history_frames = parse_integer<int>(a, value());
    else if (a == "--history-top-k") o.history_top_k = parse_integer<int>(a, value());
    else if (a == "--history-separation") o.history_separation_frames = parse_integer<int>(a, value());
    else if (a == "--noisy-history-weight") o.noisy_history_weight = static_cast<float>(parse_number(a, value()));
    else if (a == "--no-mirror") o.mirror = false;
    else if (a == "--no-undo-leg-swap") o.undo_leg_swap = false;
    else if (a == "--floor") o.floor = true;
    else if (a == "--offline") o.offline = true;
    else if (a == "--no-knee-bend-test") o.knee_bend_test = false;
    else if (a == "--no-elbow-bend-test") o.elbow_bend_test = false;
    else if (a == "--quiet") o.quiet = true;
    else throw UsageError{"unknown option '" + a + "'"};
  }
  if (o.databases.empty()) throw UsageError{"--database is required"};
  if (o.input.empty()) throw UsageError{"--input is required"};
  if (o.output.empty()) throw UsageError{"--output is required"};
  check_config(o);  // the ranges are the library's (PipelineConfig::validate)
  return o;
}

/// True when `a` and `b` name one file: by filesystem identity when both exist (hard
/// links, symbolic links, other spellings), else by their absolute lexical normal form.
bool same_file(const std::string& a, const std::string& b) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) {
    const bool same = fs::equivalent(a, b, ec);
    if (!ec) return same;
  }
  const fs::path pa = fs::absolute(a, ec).lexically_normal(), pb = fs::absolute(b, ec).lexically_normal();
  return pa == pb;
}

/// Every output differs from every input and from the other outputs; else a usage
/// error naming both (nothing is read or written before this check).
void check_outputs(const Options& o) {
  struct Named {
    const char* option;
    std::string path;
  };
  std::vector<Named> outputs = {{"--output", o.output}};
  if (!o.labels.empty()) outputs.push_back({"--labels", o.labels});
  if (!o.html.empty()) outputs.push_back({"--html", o.html});
  std::vector<Named> inputs = {{"--input", o.input}};
  if (!o.states.empty()) inputs.push_back({"--states", o.states});
  if (!o.limits.empty()) inputs.push_back({"--limits", o.limits});
  for (const std::string& m : o.rig_maps) inputs.push_back({"--rig-map", m});
  std::error_code ec;
  for (const std::string& database : o.databases)
    if (std::filesystem::is_directory(database, ec))
      for (const auto& entry : std::filesystem::directory_iterator(database, ec))
        if (entry.path().extension() == ".bvh") inputs.push_back({"a database file of --database", entry.path().string()});
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    for (const Named& in : inputs)
      if (same_file(outputs[i].path, in.path))
        throw UsageError{std::string(outputs[i].option) + " '" + outputs[i].path + "' is " + in.option + " '" + in.path +
                         "': an output must not replace an input"};
    for (std::size_t k = 0; k < i; ++k)
      if (same_file(outputs[i].path, outputs[k].path))
        throw UsageError{std::string(outputs[i].option) + " '" + outputs[i].path + "' and " + outputs[k].option + " '" +
                         outputs[k].path + "' name the same file"};
  }
}

/// The skeleton of a BVH file without parsing its motion (the hierarchy and an empty
/// MOTION section); a file without one is read whole (and its error reported).
Skeleton bvh_skeleton(const std::string& path) {
  const std::string text = io::read_text_file(path);
  const std::size_t motion = text.find("\nMOTION");
  if (motion == std::string::npos) return io::read_bvh(path).motion.skeleton;
  return io::parse_bvh(text.substr(0, motion) + "\nMOTION\nFrames: 0\nFrame Time: 0.0333333\n", path).motion.skeleton;
}

/// `m` with its root's rest OFFSET moved into the root translation (FK unchanged), when
/// the root has all three position channels in `layout`. Readers differ on a root OFFSET
/// under position channels: posegraft adds the channels to it, Assimp (and so the glTF
/// route, docs/formats.md) takes the channels as the position; with OFFSET 0 they agree.
Motion root_offset_in_channels(const Motion& m, const io::BvhLayout& layout) {
  int positions = 0;
  for (const io::BvhChannel c : layout.channels.front()) positions += !io::is_rotation(c);
  const glm::vec3 offset = m.skeleton.offset(0);
  if (positions != 3 || offset == glm::vec3(0.f)) return m;
  std::vector<JointDesc> joints = m.skeleton.joints();
  joints.front().offset_m = glm::vec3(0.f);
  Motion out = m;
  out.skeleton = Skeleton(std::move(joints), m.skeleton.name(), m.source);
  for (Pose& p : out.frames) p.root_translation_m += offset;
  return out;
}

/// Real sensor input has no ground truth: compare raw against repaired on what a
/// viewer sees -- bone lengths, joint limits, self-penetration, jitter.
template <class Confidence>
void print_plausibility(const Skeleton& skeleton, const std::vector<Frame>& sensor, const Motion& raw,
                        const Motion& repaired, const Confidence& confidence) {
  const LimitTable& limits = confidence.limits();
  const CapsuleBody& body = confidence.body();
  double length_sd_raw = 0.0;
  int bones = 0;
  for (int j = 1; j < skeleton.joint_count(); ++j) {  // the tracker's own bone lengths, tracked ends only
    const auto ju = static_cast<std::size_t>(j), pu = static_cast<std::size_t>(skeleton.parent(j));
    double sum = 0.0, sum2 = 0.0;
    int n = 0;
    for (const Frame& f : sensor) {
      if (f.state[ju] != JointState::tracked || f.state[pu] != JointState::tracked) continue;
      const double l = glm::length(f.position_m[ju] - f.position_m[pu]);
      sum += l;
      sum2 += l * l;
      ++n;
    }
    if (n < 2) continue;
    length_sd_raw += std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
    ++bones;
  }
  auto count = [&](const Motion& m, long long& rom, long long& pen, double& jitter_mm) {
    rom = pen = 0;
    jitter_mm = 0.0;
    GlobalPose g, g1, g2;
    std::array<float, kMaxJoints> depth{};
    long long terms = 0;
    for (std::size_t f = 0; f < m.frames.size(); ++f) {
      for (int j = 0; j < skeleton.joint_count(); ++j)
        rom += limits.violation_rad(j, m.frames[f].local_rotations[static_cast<std::size_t>(j)]) > 0.0873f;  // 5 degrees
      forward_kinematics(skeleton, m.frames[f], g);
      pen += body.evaluate(g, depth) > 0.01f;
      if (f >= 2) {
        forward_kinematics(skeleton, m.frames[f - 1], g1);
        forward_kinematics(skeleton, m.frames[f - 2], g2);
        for (int j = 0; j < skeleton.joint_count(); ++j) {
          const auto ju = static_cast<std::size_t>(j);
          jitter_mm += 1000.0 * glm::length(g.positions_m[ju] - 2.f * g1.positions_m[ju] + g2.positions_m[ju]);
          ++terms;
        }
      }
    }
    if (terms) jitter_mm /= static_cast<double>(terms);
  };
  long long rom_raw, pen_raw, rom_out, pen_out;
  double jitter_raw, jitter_out;
  count(raw, rom_raw, pen_raw, jitter_raw);
  count(repaired, rom_out, pen_out, jitter_out);
  std::printf(
      "posegraft-repair: kinect2 plausibility, raw -> repaired: bone-length s.d. %.1f mm -> 0.0 mm (rigid avatar); "
      "joint-frames beyond the limits by > 5 deg %lld -> %lld; self-penetrating frames (> 1 cm) %lld -> %lld; "
      "jitter (mean |second difference|) %.2f -> %.2f mm\n",
      bones ? 1000.0 * length_sd_raw / bones : 0.0, rom_raw, rom_out, pen_raw, pen_out, jitter_raw, jitter_out);
}

int run(const Options& o) {
  // --- setup: everything that can fail happens before anything is written ---------
  // The input: a BVH motion (its skeleton is the pipeline's), or a Kinect v2 recording
  // (positions + tracking states) solved into rotations of the kinect_v2 layout with
  // the person's proportions (docs/sensors.md).
  const bool kinect = o.input_format == "kinect2-csv";
  io::BvhFile input;
  posegraft_examples::KinectInput sensor;
  if (kinect) {
    sensor = posegraft_examples::load_kinect2_recording(o.input);
    input.motion.skeleton = sensor.skeleton;
    input.motion.source = o.input;
    const double span = sensor.frames.back().time_s - sensor.frames.front().time_s;
    input.motion.frame_time_s = sensor.frames.size() > 1 ? span / static_cast<double>(sensor.frames.size() - 1) : 1.0 / 30.0;
    for (const Frame& f : sensor.frames) input.motion.frames.push_back(f.pose);
    input.layout = io::default_bvh_layout(sensor.skeleton);
  } else {
    try {
      input = io::read_bvh(o.input);
    } catch (const Error& e) {
      // a Kinect v2 recording given without its format: say which option reads it
      if (std::filesystem::path(o.input).extension() != ".csv") throw;
      throw Error("", 0, std::string(e.what()) + " (a .csv input: for a Kinect v2 recording pass --input-format kinect2-csv)");
    }
  }
  if (input.motion.frames.empty()) throw Error(o.input, 0, "the motion has no frames");
  std::vector<RigMap> user_maps;
  for (const std::string& m : o.rig_maps) user_maps.push_back(load_rig_map(m));

  // The input itself never joins the database (it would match itself exactly). A file
  // of the folders that cannot be used (unreadable, broken, a folder named x.bvh, a rig no
  // map fits) is skipped with a warning naming it: the other files still make a database.
  std::vector<std::string> skipped, files;
  for (const std::string& database : o.databases) {
    const std::size_t before = files.size(), skipped_before = skipped.size();
    for (std::string& f : posegraft_examples::bvh_files(database, {o.input}, &skipped)) files.push_back(std::move(f));
    if (files.size() == before && skipped.size() == skipped_before)
      throw Error(database, 0, "no .bvh files (other than the input) in the database folder");
  }

  // The skeleton the pipeline runs on: the input's own when it is a built-in layout (a
  // Kinect recording, or a layout's BVH this tool wrote), or when every database file
  // has the input's skeleton and no rig map other than CMU's (a T-pose in posegraft's
  // body frame) speaks for it. Otherwise the input's rig is mapped onto the Kinect v2
  // layout (rig_map.hpp), the database files too, and the output is mapped back onto the
  // input's rig.
  const RigMap* input_map = nullptr;
  std::unique_ptr<RigAdapter> adapter;
  Motion mapped;
  if (!builtin_layout_name(input.motion.skeleton).empty()) {
    input.motion.skeleton = as_builtin_layout(input.motion.skeleton);
  } else {
    input_map = rig_map_for(input.motion.skeleton, user_maps);
    bool direct = !input_map || input_map->name == "cmu";
    for (std::size_t i = 0; direct && i < files.size(); ++i) {
      try {
        direct = posegraft_examples::same_skeleton(bvh_skeleton(files[i]), input.motion.skeleton);
      } catch (const Error&) {
        // unreadable: load_motions_for skips it with its message
      }
    }
    if (!direct && !input_map)
      throw Error(o.input, 0, "the database holds other rigs and no rig map fits the input's joint names (built in: cmu, "
                              "bandai, mixamo, ue_mannequin); pass --rig-map FILE (docs/formats.md, \"Rig maps\")");
    if (!direct) {
      adapter = std::make_unique<RigAdapter>(input.motion.skeleton, *input_map, layouts::kinect_v2());
      mapped = adapter->to_layout(input.motion);
    }
  }
  const Motion& rig_motion = input.motion;              // what is read and written
  const Motion& motion = adapter ? mapped : rig_motion;  // what the pipeline sees
  const Skeleton& skeleton = motion.skeleton;
  std::vector<io::JointStates> states;
  if (!o.states.empty()) {
    const std::vector<io::JointStates> rig_states = io::read_states_csv(o.states, rig_motion.skeleton, rig_motion.frame_count());
    states = rig_states;
    if (adapter)  // a layout joint takes the state of the rig joint that carries it
      for (std::size_t f = 0; f < states.size(); ++f)
        for (int j = 0; j < skeleton.joint_count(); ++j)
          states[f][static_cast<std::size_t>(j)] = rig_states[f][static_cast<std::size_t>(adapter->anchor(j))];
  }

  const std::vector<Motion> motions = posegraft_examples::load_motions_for(skeleton, files, &skipped, user_maps);
  for (const std::string& s : skipped) std::fprintf(stderr, "posegraft-repair: warning: database file skipped: %s\n", s.c_str());
  if (!skipped.empty())
    std::fprintf(stderr, "posegraft-repair: warning: %zu of %zu database files skipped\n", skipped.size(), skipped.size() + motions.size());
  if (motions.empty())
    throw Error(o.databases.front(), 0, "no usable .bvh file in the database folder" + std::string(o.databases.size() > 1 ? "s" : "") +
                                            " (all " + std::to_string(skipped.size()) + " skipped)");
  DatabaseOptions db_options;
  db_options.frame_rate_hz = motion.frame_rate_hz();  // the database runs at the input's rate
  db_options.skip_leading_frames = 0;                 // load_motions_for cut the conversion frames
  db_options.mirror = o.mirror;
  const PoseDatabase database = PoseDatabase::build(skeleton, motions, db_options);
  LimitTable limits = o.limits.empty() ? posegraft_examples::limits_for(skeleton, motions) : LimitTable::load(o.limits, skeleton);

  const PipelineConfig config = config_of(o);
  if (o.search_top_k < o.top_k)
    std::fprintf(stderr, "posegraft-repair: --search-top-k %d is below --top-k %d: searching for %d\n", o.search_top_k, o.top_k, o.top_k);
  Pipeline<> pipeline(database, std::move(limits), config);

  // --- the per-frame loop ------------------------------------------------------------
  Motion repaired;
  repaired.skeleton = rig_motion.skeleton;  // written in the input's own rig
  repaired.frame_time_s = motion.frame_time_s;
  repaired.source = o.output;
  repaired.frames.reserve(motion.frames.size());
  std::vector<std::array<const char*, kMaxJoints>> labels(motion.frames.size());
  std::array<long long, 6> flagged_by_cue{};
  long long replaced_joint_frames = 0, searches_cut = 0, from_history = 0;
  double seconds = 0.0;
  Frame frame(skeleton.joint_count());
  posegraft_examples::RunRecord record;
  // A converted file's leading T-pose and blend (conversion_frames) are no motion of the
  // person: they pass through unchanged and never reach the pipeline, whose stream starts
  // after them. Their labels are the input's own states (tracked: confident, inferred:
  // low, missing: missing): the output is the input there, judged by nothing else.
  const auto passed = static_cast<std::size_t>(conversion_frames(rig_motion));
  OfflineRepair offline(skeleton.joint_count());  // --offline: the live repair, then both sides
  PipelineOutput through;
  through.labels.joint_count = skeleton.joint_count();
  through.replaced.fill(false);
  through.replacement_weight.fill(0.f);
  // The input's states of frame f: the tracker's (a Kinect CSV) or tracked, with the
  // STATES.csv rows on top (a row holds for its own frame only).
  auto input_states = [&](std::size_t f, std::array<JointState, kMaxJoints>& state) {
    if (kinect)
      state = sensor.frames[f].state;
    else
      state.fill(JointState::tracked);
    if (states.empty()) return;
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (states[f][ju] != JointState::tracked) state[ju] = states[f][ju];
    }
  };
  std::array<JointState, kMaxJoints> given{};
  for (std::size_t f = 0; f < passed; ++f) {
    frame.time_s = static_cast<double>(f) * motion.frame_time_s;
    frame.pose = motion.frames[f];
    through.pose = motion.frames[f];
    input_states(f, given);
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      Label& label = through.labels.label[ju];
      label = given[ju] == JointState::missing ? Label::missing : given[ju] == JointState::inferred ? Label::low : Label::confident;
      through.labels.decided_by[ju] = label == Label::confident ? Cue::none : Cue::sensor;
    }
    if (!o.html.empty()) record.add(frame, through);
    repaired.frames.push_back(rig_motion.frames[f]);
    for (int j = 0; j < repaired.skeleton.joint_count(); ++j)  // a rig joint speaks with its layout joint's label
      labels[f][static_cast<std::size_t>(j)] =
          to_string(through.labels.label[static_cast<std::size_t>(adapter ? adapter->representative(j) : j)]);
  }
  // A repaired pose of the layout as frame f of the output: the input's root translation,
  // and back onto the input's rig, whose joints turn as the layout's did.
  auto output_frame = [&](std::size_t f, const Pose& repaired_pose) {
    Pose pose = repaired_pose;
    pose.root_translation_m = motion.frames[f].root_translation_m;
    if (!adapter) return pose;
    Pose rig_pose;
    adapter->to_rig(rig_motion.frames[f], motion.frames[f], pose, rig_pose);
    return rig_pose;
  };
  for (std::size_t f = passed; f < motion.frames.size(); ++f) {
    if (kinect) {
      frame = sensor.frames[f];  // real time stamps and the tracker's states
    } else {
      frame.time_s = static_cast<double>(f) * motion.frame_time_s;
      frame.pose = motion.frames[f];
    }
    input_states(f, frame.state);
    const auto t0 = std::chrono::steady_clock::now();
    const PipelineOutput& out = pipeline.process(frame);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    searches_cut += !out.search_complete;
    from_history += out.from_history;
    if (!o.html.empty()) record.add(frame, out);
    if (o.offline) offline.add(frame, out);
    repaired.frames.push_back(output_frame(f, out.pose));
    for (int j = 0; j < repaired.skeleton.joint_count(); ++j)  // a rig joint speaks with its layout joint's label
      labels[f][static_cast<std::size_t>(j)] = to_string(out.labels.label[static_cast<std::size_t>(adapter ? adapter->representative(j) : j)]);
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (out.labels.label[ju] != Label::confident) ++flagged_by_cue[static_cast<std::size_t>(out.labels.decided_by[ju])];
      if (out.replaced[ju]) ++replaced_joint_frames;
    }
  }

  // The hinges (elbows, knees) whose limb the stream writes in the other roll convention
  // (PipelineConfig::follow_limb_conventions), as the live pass ended.
  std::string other_convention;
  for (const LimbTurn& t : find_limb_turns(skeleton))
    if (pipeline.follows_other_convention(t.hinge)) other_convention += (other_convention.empty() ? "" : ", ") + skeleton.joint_name(t.hinge);

  // --offline: every fault of every joint repaired again from both sides of it (the frames
  // after it too); the labels stay the live pass's.
  if (o.offline) {
    const std::vector<Pose> both_sides = offline.finish(pipeline);
    for (std::size_t i = 0; i < both_sides.size(); ++i) {
      const std::size_t f = passed + i;
      if (!o.html.empty()) record.output[f].local_rotations = both_sides[i].local_rotations;
      repaired.frames[f] = output_frame(f, both_sides[i]);
    }
  }

  // --- outputs: formatted in memory first, then written as one set ------------------
  // --floor: the whole output moved up or down so that the feet stand on y = 0 (a camera-space
  // recording has its floor wherever the sensor stood): the lowest joint of each frame, its
  // 5th percentile over the frames (a jump or a glitch does not lift the floor).
  double floor_shift_m = 0.0;
  if (o.floor && !repaired.frames.empty()) {
    std::vector<double> lowest;
    lowest.reserve(repaired.frames.size());
    GlobalPose g;
    for (const Pose& p : repaired.frames) {
      forward_kinematics(repaired.skeleton, p, g);
      double y = g.positions_m[0].y;
      for (int j = 0; j < repaired.skeleton.joint_count(); ++j)
        y = std::min({y, static_cast<double>(g.positions_m[static_cast<std::size_t>(j)].y),
                      static_cast<double>(g.end_positions_m[static_cast<std::size_t>(j)].y)});
      lowest.push_back(y);
    }
    const std::size_t k = lowest.size() / 20;
    std::nth_element(lowest.begin(), lowest.begin() + static_cast<std::ptrdiff_t>(k), lowest.end());
    floor_shift_m = -lowest[k];
    for (Pose& p : repaired.frames) p.root_translation_m.y += static_cast<float>(floor_shift_m);
  }
  const std::string bvh_text = io::format_bvh(root_offset_in_channels(repaired, input.layout), input.layout);
  std::string html_text;
  if (!o.html.empty()) {
    html_text = io::format_html_player(posegraft_examples::to_player_clip(
        skeleton, record, motion.frame_rate_hz(), std::filesystem::path(o.input).filename().string() + " repaired by posegraft"));
  }
  // Every output goes to a temporary first; they are renamed into place only when all
  // are complete, so a failure (a full disk, a signal) leaves the old outputs untouched.
  io::AtomicOutputs outputs;
  outputs.add(o.output, bvh_text);
  if (!o.labels.empty()) {
    std::vector<int> rotating;
    for (int j = 0; j < repaired.skeleton.joint_count(); ++j) {
      bool any = false;
      for (const io::BvhChannel c : input.layout.channels[static_cast<std::size_t>(j)]) any = any || io::is_rotation(c);
      if (any) rotating.push_back(j);
    }
    outputs.add(o.labels, io::format_labels_csv(repaired.skeleton, rotating, labels));
  }
  if (!o.html.empty()) outputs.add(o.html, html_text);
  outputs.commit();

  if (!o.quiet) {
    std::printf(
        "posegraft-repair: %d frames, %d joints, database %d samples; flagged joint-frames by cue: sensor %lld, "
        "continuity %lld, range_of_motion %lld, interference %lld, hierarchy %lld; replaced joint-frames %lld; "
        "%.1f us/frame",
        motion.frame_count(), skeleton.joint_count(), database.sample_count(),
        flagged_by_cue[static_cast<std::size_t>(Cue::sensor)], flagged_by_cue[static_cast<std::size_t>(Cue::continuity)],
        flagged_by_cue[static_cast<std::size_t>(Cue::range_of_motion)],
        flagged_by_cue[static_cast<std::size_t>(Cue::interference)],
        flagged_by_cue[static_cast<std::size_t>(Cue::hierarchy)], replaced_joint_frames,
        1e6 * seconds / static_cast<double>(std::max<std::size_t>(1, motion.frames.size() - passed)));
    if (o.search_work_limit > 0) std::printf("; searches cut by the work limit %lld", searches_cut);
    if (o.history_frames > 0) std::printf("; frames replaced from the stream's own history %lld", from_history);
    if (adapter) std::printf("; input rig '%s' mapped onto %s and back", adapter->map().name.c_str(), skeleton.name().c_str());
    if (passed > 0) std::printf("; leading conversion frames (T-pose and blend) passed through unrepaired %zu", passed);
    if (o.floor) std::printf("; --floor moved the output up by %.3f m", floor_shift_m);
    if (o.offline) std::printf("; --offline: faults repaired from both sides");
    if (!other_convention.empty())
      std::printf("; limbs written in the other roll convention (upper bone turned by half a turn), the database's turned into it: %s",
                  other_convention.c_str());
    std::printf("\n");
    if (kinect) print_plausibility(skeleton, sensor.frames, motion, repaired, pipeline.confidence());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  io::clean_up_temp_files_on_signals();  // an interrupted run leaves no temporary file
  Options options;
  try {
    options = parse_options(argc, argv);
    check_outputs(options);
  } catch (const UsageError& e) {
    if (e.message == "help") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (e.message == "version") {
      std::printf("posegraft-repair %s\n", POSEGRAFT_VERSION);
      return 0;
    }
    std::fprintf(stderr, "posegraft-repair: %s\n%s", e.message.c_str(), kUsage);
    return 2;
  }
  try {
    return run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-repair: %s\n", e.what());
    return 1;
  }
}
