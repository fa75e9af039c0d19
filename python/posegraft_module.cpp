// python/posegraft_module.cpp -- the posegraft Python module (pybind11 + numpy).
//
//   import posegraft as pg
//   clip = pg.read_kinect2_csv("examples/data/kinect/Ges01_wavehand.csv")
//   db = pg.Database.from_folders("examples/data/cmu", clip.skeleton)
//   model = pg.PipelineModel(db)                        # shared by every tracked person
//   result = pg.Pipeline(model).repair(clip.rotations, clip.states, times=clip.times,
//                                      root_translation=clip.root_translation, positions=clip.positions)
//
// Arrays: quaternions are (x, y, z, w) float32, scalar last (glm's memory order, scipy's
// Rotation.from_quat order); joints in the skeleton's order (parent before child); states
// and labels uint8 with the values of JointState / Label / Cue. An input array that is
// already C-contiguous of the right dtype is read in place; anything else (another dtype,
// a strided view, a list) is converted once. Outputs are new arrays written by the C++
// loop directly, or the caller's `out` array.
//
// Errors: posegraft::Error becomes posegraft.Error (a RuntimeError; `file` and `line`
// attributes); a wrong shape or dtype is a ValueError / TypeError naming the argument.
// Bad values inside well-formed arrays (NaN, zero quaternions, time going backwards) are
// not errors: the pipeline labels them, as in C++.
//
// Threads: the whole-clip call releases the GIL while the C++ loop runs; one Pipeline
// refuses a second concurrent call (RuntimeError) instead of racing; distinct Pipelines
// of one PipelineModel run in parallel.
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/states_csv.hpp>

#include "clip_loop.hpp"
#include "support/database_setup.hpp"
#include "support/kinect_input.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace py = pybind11;
namespace pg = posegraft;
namespace pgpy = posegraft_python;
using pgpy::write_quat;

namespace {

template <class T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// What a shape argument of as_array means: -1 = any extent.
std::string shape_words(const std::vector<py::ssize_t>& shape, const std::vector<const char*>& names) {
  std::string s = "(";
  for (std::size_t d = 0; d < shape.size(); ++d)
    s += (d ? ", " : "") + (shape[d] < 0 ? std::string(names[d]) : std::to_string(shape[d]));
  return s + (shape.size() == 1 ? ",)" : ")");
}

/// `object` as a C-contiguous array of T and the given shape (-1: any extent, named by
/// `names`): the array itself when it already is one, else one converted copy.
/// `integral`: only integer or boolean input is accepted (states). ValueError /
/// TypeError naming `what` otherwise.
template <class T>
CArray<T> as_array(py::handle object, const char* what, const std::vector<py::ssize_t>& shape,
                   const std::vector<const char*>& names, bool integral = false) {
  py::array any = py::array::ensure(object);
  if (!any) throw py::type_error(std::string(what) + ": expected an array (numpy or nested lists)");
  const char kind = any.dtype().kind();
  if (integral ? (kind != 'i' && kind != 'u' && kind != 'b') : (kind != 'f' && kind != 'i' && kind != 'u'))
    throw py::type_error(std::string(what) + ": expected " + (integral ? "integers" : "numbers") + ", got dtype " +
                         std::string(py::str(any.dtype())));
  bool fits = any.ndim() == static_cast<py::ssize_t>(shape.size());
  for (std::size_t d = 0; fits && d < shape.size(); ++d) fits = shape[d] < 0 || any.shape(static_cast<py::ssize_t>(d)) == shape[d];
  if (!fits)
    throw py::value_error(std::string(what) + ": expected shape " + shape_words(shape, names) + ", got " + shape_text(any));
  if (integral && any.size() > 0 && kind != 'b' && !any.dtype().is(py::dtype::of<std::uint8_t>())) {  // the cast would wrap (258 -> 2)
    const auto lo = any.attr("min")().cast<long long>(), hi = any.attr("max")().cast<long long>();
    if (lo < 0 || hi > 255)
      throw py::value_error(std::string(what) + ": values from " + std::to_string(lo) + " to " + std::to_string(hi) +
                            ", expected JointState values (0 tracked, 1 inferred, 2 missing)");
  }
  return CArray<T>::ensure(any);
}

/// The frames x joints x 4 rotations of a clip (frames may be 0).
CArray<float> rotations_array(py::handle object, int joints) {
  return as_array<float>(object, "rotations", {-1, joints, 4}, {"frames", "", ""});
}

/// JointState values of `states` checked (0 tracked, 1 inferred, 2 missing).
void check_states(const CArray<std::uint8_t>& states, const char* what) {
  const std::uint8_t* s = states.data();
  for (py::ssize_t i = 0; i < states.size(); ++i)
    if (s[i] > 2)
      throw py::value_error(std::string(what) + ": value " + std::to_string(s[i]) + " at flat index " + std::to_string(i) +
                            " is not a JointState (0 tracked, 1 inferred, 2 missing)");
}

/// The optional per-frame inputs of a clip or a frame, checked against their shapes
/// and read in place where numpy allows.
struct FrameInputs {
  CArray<float> rotations;
  std::optional<CArray<std::uint8_t>> states;
  std::optional<CArray<double>> times;
  std::optional<CArray<float>> root_translation, positions, confidence;
};

/// The raw pointers of `in` for the loop (clip_loop.hpp).
pgpy::ClipInputs pointers(const FrameInputs& in, py::ssize_t frames, int joints, double frame_rate_hz) {
  pgpy::ClipInputs c;
  c.frames = static_cast<std::size_t>(frames);
  c.joints = joints;
  c.rotations = in.rotations.data();
  c.states = in.states ? in.states->data() : nullptr;
  c.times = in.times ? in.times->data() : nullptr;
  c.frame_rate_hz = frame_rate_hz;
  c.root_translation = in.root_translation ? in.root_translation->data() : nullptr;
  c.positions = in.positions ? in.positions->data() : nullptr;
  c.confidence = in.confidence ? in.confidence->data() : nullptr;
  return c;
}

/// A new C-contiguous array of the given shape (uninitialised).
template <class T>
py::array_t<T> new_array(std::vector<py::ssize_t> shape) {
  return py::array_t<T>(std::move(shape));
}

// ---------------------------------------------------------------------------------
// Clips: a recorded motion as arrays
// ---------------------------------------------------------------------------------

struct Clip {
  pg::Skeleton skeleton;
  py::object rotations, root_translation, times, states, positions = py::none(), confidence = py::none();
  double frame_rate_hz = 30.0;
  double frame_time_s = 1.0 / 30.0;  // the file's own (frame_rate_hz = 1 / frame_time_s, rounded)
  int conversion_frames = 0;
  std::string source;
  std::shared_ptr<const pg::io::BvhLayout> bvh_layout;  // set by read_bvh: write_bvh(like=) reuses the channels

  int frame_count() const { return static_cast<int>(py::len(rotations)); }
};

/// rotations, root translations and times of `poses` (times: t[f] or f x frame_time_s).
void set_clip_poses(Clip& clip, const std::vector<pg::Pose>& poses, const std::vector<double>& times) {
  const auto n = static_cast<py::ssize_t>(poses.size());
  const auto nj = static_cast<py::ssize_t>(clip.skeleton.joint_count());
  auto rotations = new_array<float>({n, nj, 4});
  auto translation = new_array<float>({n, 3});
  auto t = new_array<double>({n});
  float* r = rotations.mutable_data();
  for (const pg::Pose& p : poses)
    for (py::ssize_t j = 0; j < nj; ++j, r += 4) write_quat(p.local_rotations[static_cast<std::size_t>(j)], r);
  for (py::ssize_t f = 0; f < n; ++f) {
    const glm::vec3& v = poses[static_cast<std::size_t>(f)].root_translation_m;
    translation.mutable_data()[3 * f] = v.x;
    translation.mutable_data()[3 * f + 1] = v.y;
    translation.mutable_data()[3 * f + 2] = v.z;
    t.mutable_data()[f] = times[static_cast<std::size_t>(f)];
  }
  clip.rotations = rotations;
  clip.root_translation = translation;
  clip.times = t;
}

Clip read_bvh_clip(const std::string& path) {
  pg::io::BvhFile file = pg::io::read_bvh(path);
  Clip clip;
  clip.skeleton = file.motion.skeleton;
  clip.frame_rate_hz = file.motion.frame_rate_hz();
  clip.frame_time_s = file.motion.frame_time_s;
  clip.conversion_frames = pg::conversion_frames(file.motion);
  clip.source = path;
  std::vector<double> times(file.motion.frames.size());
  for (std::size_t f = 0; f < times.size(); ++f) times[f] = static_cast<double>(f) * file.motion.frame_time_s;  // as posegraft-repair
  set_clip_poses(clip, file.motion.frames, times);
  auto states = new_array<std::uint8_t>({static_cast<py::ssize_t>(times.size()), clip.skeleton.joint_count()});
  std::fill(states.mutable_data(), states.mutable_data() + states.size(), std::uint8_t{0});
  clip.states = states;
  clip.bvh_layout = std::make_shared<const pg::io::BvhLayout>(std::move(file.layout));
  return clip;
}

/// A clip of sensor frames (times, states, positions when the frames have them, confidence
/// when any is given); the frame time is the mean step, as posegraft-repair takes it.
Clip clip_of_frames(const pg::Skeleton& skeleton, const std::vector<pg::Frame>& frames, const std::string& source) {
  if (frames.empty()) throw pg::Error(source, 0, "no frames");
  Clip clip;
  clip.skeleton = skeleton;
  clip.source = source;
  std::vector<pg::Pose> poses;
  std::vector<double> times;
  poses.reserve(frames.size());
  bool positions = true, confidence = false;
  for (const pg::Frame& f : frames) {
    poses.push_back(f.pose);
    times.push_back(f.time_s);
    positions = positions && f.has_positions;
    for (int j = 0; j < skeleton.joint_count(); ++j) confidence = confidence || f.confidence[static_cast<std::size_t>(j)] != pg::kNoConfidence;
  }
  const double span = times.back() - times.front();
  const double frame_time_s = times.size() > 1 ? span / static_cast<double>(times.size() - 1) : 1.0 / 30.0;
  clip.frame_rate_hz = frame_time_s > 0.0 ? 1.0 / frame_time_s : 30.0;
  clip.frame_time_s = frame_time_s > 0.0 ? frame_time_s : 1.0 / 30.0;
  set_clip_poses(clip, poses, times);
  const auto n = static_cast<py::ssize_t>(frames.size());
  const int nj = skeleton.joint_count();
  auto states = new_array<std::uint8_t>({n, nj});
  auto p = new_array<float>({positions ? n : 0, nj, 3});
  auto c = new_array<float>({confidence ? n : 0, nj});
  for (py::ssize_t f = 0; f < n; ++f) {
    const pg::Frame& fr = frames[static_cast<std::size_t>(f)];
    for (int j = 0; j < nj; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const py::ssize_t i = f * nj + j;
      states.mutable_data()[i] = static_cast<std::uint8_t>(fr.state[ju]);
      if (confidence) c.mutable_data()[i] = fr.confidence[ju];
      if (positions)
        for (int k = 0; k < 3; ++k) p.mutable_data()[i * 3 + k] = fr.position_m[ju][k];
    }
  }
  clip.states = states;
  if (positions) clip.positions = p;
  if (confidence) clip.confidence = c;
  return clip;
}

Clip read_kinect2_clip(const std::string& path) {
  const posegraft_examples::KinectInput in = posegraft_examples::load_kinect2_recording(path);
  return clip_of_frames(in.skeleton, in.frames, path);
}

/// Poses of arrays (rotations frames x joints x 4, root translation frames x 3 or None).
std::vector<pg::Pose> poses_of(const pg::Skeleton& skeleton, py::handle rotations_object, py::handle translation_object) {
  FrameInputs in{rotations_array(rotations_object, skeleton.joint_count()), {}, {}, {}, {}, {}};
  const py::ssize_t n = in.rotations.shape(0);
  if (!translation_object.is_none())
    in.root_translation = as_array<float>(translation_object, "root_translation", {n, 3}, {"frames", ""});
  std::vector<pg::Pose> poses(static_cast<std::size_t>(n));
  pg::Frame frame(skeleton.joint_count());
  const pgpy::ClipInputs c = pointers(in, n, skeleton.joint_count(), 30.0);
  for (std::size_t f = 0; f < poses.size(); ++f) {
    pgpy::fill_frame(c, f, frame);
    poses[f] = frame.pose;
  }
  return poses;
}

Clip make_clip(const pg::Skeleton& skeleton, const py::object& rotations, const py::object& root_translation, double frame_rate_hz,
               const py::object& states, const py::object& times, const py::object& positions, const std::string& source) {
  if (!(frame_rate_hz > 0.0) || !std::isfinite(frame_rate_hz)) throw py::value_error("frame_rate_hz: expected a positive number");
  const int nj = skeleton.joint_count();
  Clip clip;
  clip.skeleton = skeleton;
  clip.frame_rate_hz = frame_rate_hz;
  clip.frame_time_s = 1.0 / frame_rate_hz;
  clip.source = source;
  std::vector<pg::Pose> poses = poses_of(skeleton, rotations, root_translation);
  const auto n = static_cast<py::ssize_t>(poses.size());
  std::vector<double> t(poses.size());
  if (!times.is_none()) {
    const CArray<double> given = as_array<double>(times, "times", {n}, {"frames"});
    std::copy(given.data(), given.data() + n, t.begin());
  } else {
    for (std::size_t f = 0; f < t.size(); ++f) t[f] = static_cast<double>(f) * (1.0 / frame_rate_hz);
  }
  set_clip_poses(clip, poses, t);
  if (!states.is_none()) {
    CArray<std::uint8_t> s = as_array<std::uint8_t>(states, "states", {n, nj}, {"frames", ""}, true);
    check_states(s, "states");
    clip.states = s;
  } else {
    auto s = new_array<std::uint8_t>({n, nj});
    std::fill(s.mutable_data(), s.mutable_data() + s.size(), std::uint8_t{0});
    clip.states = s;
  }
  if (!positions.is_none()) clip.positions = as_array<float>(positions, "positions", {n, nj, 3}, {"frames", "", ""});
  pg::Motion m;
  m.skeleton = skeleton;
  m.frames = std::move(poses);
  m.frame_time_s = 1.0 / frame_rate_hz;
  clip.conversion_frames = pg::conversion_frames(m);
  return clip;
}

// ---------------------------------------------------------------------------------
// Database, model, pipeline
// ---------------------------------------------------------------------------------

/// A PoseDatabase and the limits that go with it: learned from the database's motions
/// (as posegraft-repair does) when built from folders, the layout's literature table when
/// loaded from a cache.
struct Database {
  pg::PoseDatabase database;
  pg::LimitTable limits;
  std::vector<std::string> files, skipped;
};

/// out.database and out.limits from `motions` (conversion frames already cut), as
/// posegraft-repair builds them.
void build_database(const pg::Skeleton& skeleton, const std::vector<pg::Motion>& motions, double frame_rate_hz, bool mirror,
                    Database& out) {
  pg::DatabaseOptions options;
  options.frame_rate_hz = frame_rate_hz;
  options.skip_leading_frames = 0;  // the conversion frames are cut by detection
  options.mirror = mirror;
  out.database = pg::PoseDatabase::build(skeleton, motions, options);
  out.limits = posegraft_examples::limits_for(skeleton, motions);
}

Database database_from_folders(const std::vector<std::string>& folders, const pg::Skeleton& skeleton, double frame_rate_hz,
                               bool mirror, const std::vector<std::string>& exclude, bool skip_bad_files) {
  if (folders.empty()) throw py::value_error("folders: expected at least one folder of .bvh files");
  Database out;
  std::vector<pg::Motion> motions;
  {
    py::gil_scoped_release release;
    for (const std::string& dir : folders) {
      std::vector<std::string>* skipped = skip_bad_files ? &out.skipped : nullptr;
      const std::vector<std::string> files = posegraft_examples::bvh_files(dir, exclude, skipped);
      std::vector<pg::Motion> m = posegraft_examples::load_motions_for(skeleton, files, skipped);
      for (pg::Motion& x : m) {
        out.files.push_back(x.source);
        motions.push_back(std::move(x));
      }
    }
    if (motions.empty()) throw pg::Error(folders.front(), 0, "no usable .bvh file in the database folder(s)");
    build_database(skeleton, motions, frame_rate_hz, mirror, out);
  }
  return out;
}

/// A database of clips in memory: each on `skeleton` as it is or retargeted (CMU rig ->
/// sensor layout), its leading conversion frames cut, as from_folders does with files.
Database database_from_clips(const std::vector<const Clip*>& clips, const pg::Skeleton& skeleton, double frame_rate_hz,
                             bool mirror) {
  std::vector<pg::Motion> motions;
  for (std::size_t i = 0; i < clips.size(); ++i) {
    if (!clips[i]) throw py::type_error("clips: expected posegraft.Clip objects, got None at " + std::to_string(i));
    const Clip& c = *clips[i];
    pg::Motion m;
    m.skeleton = c.skeleton;
    m.frame_time_s = c.frame_time_s;
    m.source = c.source.empty() ? "clip " + std::to_string(i) : c.source;
    m.frames = poses_of(c.skeleton, c.rotations, c.root_translation);
    pg::drop_conversion_frames(m);
    if (!posegraft_examples::same_skeleton(m.skeleton, skeleton)) {
      try {
        m = pg::retarget(m, skeleton, pg::cmu_joint_map(skeleton));
      } catch (const pg::Error& e) {
        throw pg::Error(m.source, 0, "skeleton '" + c.skeleton.name() + "' is not the database's ('" + skeleton.name() +
                                         "') and cannot be retargeted to it: " + e.what());
      }
    }
    motions.push_back(std::move(m));
  }
  if (motions.empty()) throw py::value_error("clips: expected at least one clip");
  Database out;
  {
    py::gil_scoped_release release;
    build_database(skeleton, motions, frame_rate_hz, mirror, out);
  }
  for (const pg::Motion& m : motions) out.files.push_back(m.source);
  return out;
}

struct Model {
  std::shared_ptr<const Database> database;  // the model borrows it: kept alive here
  pg::PipelineModel<> model;
};

/// `config`: a PipelineConfig (the expert layer) or Settings; checked by the C++ constructor
/// (posegraft.Error naming the field).
using AnyConfig = std::optional<std::variant<pg::PipelineConfig, pg::Settings>>;

std::shared_ptr<Model> make_model(std::shared_ptr<const Database> database, std::optional<pg::LimitTable> limits,
                                  AnyConfig config) {
  if (!database) throw py::value_error("database: expected a posegraft.Database");
  pg::LimitTable l = limits ? std::move(*limits) : database->limits;
  const pg::Settings* settings = config ? std::get_if<pg::Settings>(&*config) : nullptr;
  if (settings) return std::make_shared<Model>(Model{database, pg::PipelineModel<>(database->database, std::move(l), *settings)});
  const pg::PipelineConfig c = config ? std::get<pg::PipelineConfig>(*config) : pg::PipelineConfig{};
  pg::PipelineModel<> m(database->database, std::move(l), c);
  return std::make_shared<Model>(Model{std::move(database), std::move(m)});
}

/// A settings class built from keyword arguments: each sets the attribute of that name;
/// an unknown one is a TypeError naming it.
template <class T>
T from_keywords(const py::object& cls, const char* name, const py::kwargs& kwargs) {
  py::object self = py::cast(T{});
  for (const auto& item : kwargs) {
    const std::string key = py::str(item.first);
    if (!py::hasattr(cls, key.c_str()) || key.rfind("__", 0) == 0) throw py::type_error(std::string(name) + ": no setting '" + key + "'");
    self.attr(key.c_str()) = item.second;
  }
  return self.cast<T>();
}

/// Per-frame results of a whole clip, written by the C++ loop.
struct RepairResult {
  py::array_t<float> rotations, root_translation, replacement_weight;
  py::array_t<std::uint8_t> labels, decided_by;
  py::array_t<bool> replaced, search_complete, from_history, legs_exchanged;
  double loop_seconds = 0.0;
  /// The inputs that were not read in place (another dtype, not C-contiguous, not an array).
  std::vector<std::string> converted;
};

/// One frame's results (copies: the pipeline's output changes with the next frame).
struct FrameResult {
  py::array_t<float> rotations, root_translation, replacement_weight, continuity, range_of_motion, interference, sensor;
  py::array_t<std::uint8_t> labels, decided_by;
  py::array_t<bool> replaced, noisy;
  bool search_complete = true, from_history = false, legs_exchanged = false;
  std::vector<std::pair<int, float>> matches;
};

class PipelineHandle {
 public:
  explicit PipelineHandle(std::shared_ptr<const Model> model)
      : model_(std::move(model)), pipeline_(model_->model), frame_(model_->model.skeleton().joint_count()) {}

  const pg::Skeleton& skeleton() const { return model_->model.skeleton(); }
  std::shared_ptr<const Model> model() const { return model_; }
  long long frames_processed() const { return frames_; }

  void reset() {
    Busy busy(*this);
    pipeline_.reset();
    frames_ = 0;
  }

  FrameResult process(const py::object& rotations, double time_s, const py::object& states, const py::object& root_translation,
                      const py::object& positions, const py::object& confidence) {
    Busy busy(*this);  // first: numpy may release the GIL while it converts an argument
    const int nj = skeleton().joint_count();
    FrameInputs in{as_array<float>(rotations, "rotations", {nj, 4}, {"", ""}), {}, {}, {}, {}, {}};
    if (!states.is_none()) {
      in.states = as_array<std::uint8_t>(states, "states", {nj}, {""}, true);
      check_states(*in.states, "states");
    }
    if (!root_translation.is_none()) in.root_translation = as_array<float>(root_translation, "root_translation", {3}, {""});
    if (!positions.is_none()) in.positions = as_array<float>(positions, "positions", {nj, 3}, {"", ""});
    if (!confidence.is_none()) in.confidence = as_array<float>(confidence, "confidence", {nj}, {""});
    pgpy::fill_frame(pointers(in, 1, nj, 30.0), 0, frame_);
    frame_.time_s = time_s;
    const pg::PipelineOutput& out = pipeline_.process(frame_);
    ++frames_;
    FrameResult r;
    r.rotations = new_array<float>({nj, 4});
    r.root_translation = new_array<float>({3});
    r.labels = new_array<std::uint8_t>({nj});
    r.decided_by = new_array<std::uint8_t>({nj});
    r.replaced = new_array<bool>({nj});
    r.noisy = new_array<bool>({nj});
    r.replacement_weight = new_array<float>({nj});
    r.continuity = new_array<float>({nj});
    r.range_of_motion = new_array<float>({nj});
    r.interference = new_array<float>({nj});
    r.sensor = new_array<float>({nj});
    for (int j = 0; j < nj; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      write_quat(out.pose.local_rotations[ju], r.rotations.mutable_data() + 4 * j);
      r.labels.mutable_data()[j] = static_cast<std::uint8_t>(out.labels.label[ju]);
      r.decided_by.mutable_data()[j] = static_cast<std::uint8_t>(out.labels.decided_by[ju]);
      r.replaced.mutable_data()[j] = out.replaced[ju];
      r.noisy.mutable_data()[j] = out.labels.noisy[ju];
      r.replacement_weight.mutable_data()[j] = out.replacement_weight[ju];
      r.continuity.mutable_data()[j] = out.labels.continuity[ju];
      r.range_of_motion.mutable_data()[j] = out.labels.range_of_motion[ju];
      r.interference.mutable_data()[j] = out.labels.interference[ju];
      r.sensor.mutable_data()[j] = out.labels.sensor[ju];
    }
    for (int k = 0; k < 3; ++k) r.root_translation.mutable_data()[k] = out.pose.root_translation_m[k];
    r.search_complete = out.search_complete;
    r.from_history = out.from_history;
    r.legs_exchanged = out.legs_exchanged;
    for (int i = 0; i < out.match_count; ++i)
      r.matches.emplace_back(out.matches[static_cast<std::size_t>(i)].sample, out.matches[static_cast<std::size_t>(i)].cost);
    return r;
  }

  RepairResult repair(const py::object& rotations, const py::object& states, const py::object& times, double frame_rate_hz,
                      const py::object& root_translation, const py::object& positions, const py::object& confidence,
                      const py::object& out_object, bool offline = false) {
    Busy busy(*this);  // first: numpy may release the GIL while it converts an argument
    const int nj = skeleton().joint_count();
    FrameInputs in{rotations_array(rotations, nj), {}, {}, {}, {}, {}};
    const py::ssize_t n = in.rotations.shape(0);
    if (!states.is_none()) {
      in.states = as_array<std::uint8_t>(states, "states", {n, nj}, {"frames", ""}, true);
      check_states(*in.states, "states");
    }
    if (!times.is_none()) {
      in.times = as_array<double>(times, "times", {n}, {"frames"});
    } else if (!(frame_rate_hz > 0.0) || !std::isfinite(frame_rate_hz)) {
      throw py::value_error("frame_rate_hz: expected a positive number, got " + std::to_string(frame_rate_hz));
    }
    if (!root_translation.is_none())
      in.root_translation = as_array<float>(root_translation, "root_translation", {n, 3}, {"frames", ""});
    if (!positions.is_none()) in.positions = as_array<float>(positions, "positions", {n, nj, 3}, {"frames", "", ""});
    if (!confidence.is_none()) in.confidence = as_array<float>(confidence, "confidence", {n, nj}, {"frames", ""});

    RepairResult r;
    auto note = [&](const char* name, py::handle given, const py::array* used) {
      if (used && used->ptr() != given.ptr()) r.converted.emplace_back(name);
    };
    note("rotations", rotations, &in.rotations);
    note("states", states, in.states ? &*in.states : nullptr);
    note("times", times, in.times ? &*in.times : nullptr);
    note("root_translation", root_translation, in.root_translation ? &*in.root_translation : nullptr);
    note("positions", positions, in.positions ? &*in.positions : nullptr);
    note("confidence", confidence, in.confidence ? &*in.confidence : nullptr);
    if (out_object.is_none()) {
      r.rotations = new_array<float>({n, nj, 4});
    } else {
      r.rotations = checked_out(out_object, in.rotations, n, nj);
    }
    r.root_translation = new_array<float>({n, 3});
    r.labels = new_array<std::uint8_t>({n, nj});
    r.decided_by = new_array<std::uint8_t>({n, nj});
    r.replaced = new_array<bool>({n, nj});
    r.replacement_weight = new_array<float>({n, nj});
    r.search_complete = new_array<bool>({n});
    r.from_history = new_array<bool>({n});
    r.legs_exchanged = new_array<bool>({n});
    const pgpy::ClipOutputs o{r.rotations.mutable_data(), r.root_translation.mutable_data(), r.replacement_weight.mutable_data(),
                              r.labels.mutable_data(), r.decided_by.mutable_data(), r.replaced.mutable_data(),
                              r.search_complete.mutable_data(), r.from_history.mutable_data(), r.legs_exchanged.mutable_data()};
    const pgpy::ClipInputs c = pointers(in, n, nj, frame_rate_hz);

    {
      py::gil_scoped_release release;  // the loop touches no Python object
      const auto t0 = std::chrono::steady_clock::now();
      if (offline)
        pgpy::repair_clip_offline(pipeline_, frame_, c, o);  // then a backward pass: the stream is reset after it
      else
        pgpy::repair_clip(pipeline_, frame_, c, o);
      r.loop_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    frames_ += n;
    return r;
  }

 private:
  /// One call at a time per pipeline: a second thread gets an error, not a data race.
  struct Busy {
    explicit Busy(PipelineHandle& h) : handle(h) {
      if (handle.busy_.exchange(true))
        throw std::runtime_error("posegraft.Pipeline: already running in another thread (one pipeline serves one stream; "
                                 "make one Pipeline per thread from the shared PipelineModel)");
    }
    ~Busy() { handle.busy_.store(false); }
    Busy(const Busy&) = delete;
    Busy& operator=(const Busy&) = delete;
    PipelineHandle& handle;
  };

  /// `out` as the rotations' destination: a writeable C-contiguous float32 array of the
  /// input's shape, never a partial overlap of the input (the input itself is fine: frame
  /// f is read before it is written).
  static py::array_t<float> checked_out(py::handle out_object, const CArray<float>& input, py::ssize_t n, int nj) {
    const std::string expected = "out: expected a writeable C-contiguous float32 array of shape (" + std::to_string(n) + ", " +
                                 std::to_string(nj) + ", 4)";
    if (!py::isinstance<py::array>(out_object)) throw py::type_error(expected);
    py::array out = py::reinterpret_borrow<py::array>(out_object);
    if (!out.dtype().is(py::dtype::of<float>()) || !(out.flags() & py::array::c_style) || !out.writeable() || out.ndim() != 3 ||
        out.shape(0) != n || out.shape(1) != nj || out.shape(2) != 4)
      throw py::value_error(expected + ", got dtype " + std::string(py::str(out.dtype())) + ", shape " + shape_text(out) +
                            (out.writeable() ? "" : ", read-only") + ((out.flags() & py::array::c_style) ? "" : ", not C-contiguous"));
    const auto* a = static_cast<const char*>(out.data());
    const auto* b = reinterpret_cast<const char*>(input.data());
    const auto bytes = static_cast<std::ptrdiff_t>(out.nbytes());
    if (a != b && a < b + bytes && b < a + bytes)
      throw py::value_error("out: overlaps the rotations partially (the same array is fine, a shifted view is not)");
    return py::reinterpret_borrow<py::array_t<float>>(out);
  }

  std::shared_ptr<const Model> model_;
  pg::Pipeline<> pipeline_;
  pg::Frame frame_;
  long long frames_ = 0;
  std::atomic<bool> busy_{false};
};

// ---------------------------------------------------------------------------------
// Small helpers
// ---------------------------------------------------------------------------------

py::array_t<float> vec3_rows(const std::vector<glm::vec3>& v) {
  auto a = new_array<float>({static_cast<py::ssize_t>(v.size()), 3});
  for (std::size_t i = 0; i < v.size(); ++i)
    for (int k = 0; k < 3; ++k) a.mutable_data()[3 * i + static_cast<std::size_t>(k)] = v[i][k];
  return a;
}

/// value(j) for every joint of `s`, in joint order.
template <class Value>
auto per_joint(const pg::Skeleton& s, Value value) {
  std::vector<std::decay_t<decltype(value(0))>> v;
  for (int j = 0; j < s.joint_count(); ++j) v.push_back(value(j));
  return v;
}

/// A py::enum_ of the values 0..last of E named by name_of, and a tuple of the names
/// (`names_attr`) indexable by the values.
template <class E, class NameOf>
void bind_enum(py::module_& m, const char* name, const char* names_attr, const char* doc, E last, NameOf name_of) {
  py::enum_<E> e(m, name, doc);
  py::list names;
  for (int v = 0; v <= static_cast<int>(last); ++v) {
    e.value(name_of(static_cast<E>(v)), static_cast<E>(v));
    names.append(name_of(static_cast<E>(v)));
  }
  m.attr(names_attr) = py::tuple(names);
}

int checked_joint(const pg::Skeleton& s, int j) {
  if (j < 0 || j >= s.joint_count())
    throw py::index_error("joint " + std::to_string(j) + " out of range 0.." + std::to_string(s.joint_count() - 1));
  return j;
}

/// Joint positions (metres) by forward kinematics: (..., joints, 3) for (..., joints, 4).
py::array_t<float> forward_kinematics_array(const pg::Skeleton& skeleton, const py::object& rotations,
                                            const py::object& root_translation) {
  const int nj = skeleton.joint_count();
  py::array r = py::array::ensure(rotations);
  const bool single = r && r.ndim() == 2;
  if (single) r = r[py::make_tuple(py::none())];  // one frame as a clip of one
  py::handle t = root_translation;
  py::object t1;
  if (single && !root_translation.is_none()) {
    t1 = py::array::ensure(root_translation)[py::make_tuple(py::none())];
    t = t1;
  }
  const std::vector<pg::Pose> poses = poses_of(skeleton, r ? py::handle(r) : py::handle(rotations), t);
  const auto n = static_cast<py::ssize_t>(poses.size());
  auto out = single ? new_array<float>({nj, 3}) : new_array<float>({n, nj, 3});
  pg::GlobalPose g;
  for (std::size_t f = 0; f < poses.size(); ++f) {
    pg::forward_kinematics(skeleton, poses[f], g);
    for (int j = 0; j < nj; ++j)
      for (int k = 0; k < 3; ++k)
        out.mutable_data()[(f * static_cast<std::size_t>(nj) + static_cast<std::size_t>(j)) * 3 + static_cast<std::size_t>(k)] =
            g.positions_m[static_cast<std::size_t>(j)][k];
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(posegraft, m) {
  m.doc() =
      "posegraft: repair depth-sensor skeleton motion from a motion-capture database.\n\n"
      "Load a Database (BVH folders or a cache), make one PipelineModel, one Pipeline per tracked\n"
      "person, then Pipeline.process() per frame or Pipeline.repair() for a whole clip.\n"
      "Quaternions are (x, y, z, w) float32, local to the parent joint; see docs/python.md.";
  m.attr("__version__") = POSEGRAFT_VERSION;

  static py::exception<pg::Error> error_type(m, "Error", PyExc_RuntimeError);
  error_type.doc() = "A posegraft::Error: bad input on the setup path. The message starts with 'file:line:'; "
                     "attributes `file` (str, may be empty) and `line` (int, 0 when unknown).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const pg::Error& e) {
      py::object exc = py::reinterpret_borrow<py::object>(error_type)(e.what());
      exc.attr("file") = e.file();
      exc.attr("line") = e.line();
      PyErr_SetObject(error_type.ptr(), exc.ptr());
    }
  });

  // The enums' names are the library's own words (to_string), and so are LABEL_NAMES /
  // CUE_NAMES / STATE_NAMES, indexable by the uint8 values of the arrays.
  bind_enum<pg::Label>(m, "Label", "LABEL_NAMES", "A joint's label in a frame (the uint8 values of the `labels` arrays).",
                       pg::Label::missing, [](pg::Label v) { return pg::to_string(v); });
  bind_enum<pg::Cue>(m, "Cue", "CUE_NAMES", "The cue that made a joint low or missing (the `decided_by` arrays).",
                     pg::Cue::hierarchy, [](pg::Cue v) { return pg::to_string(v); });
  bind_enum<pg::JointState>(m, "JointState", "STATE_NAMES", "What the sensor said about a joint (the `states` arrays).",
                            pg::JointState::missing, [](pg::JointState v) { return pg::io::to_string(v); });

  // --- Skeleton and layouts ------------------------------------------------------
  py::class_<pg::Skeleton>(m, "Skeleton", "A joint layout: names, parents (parent before child), rest offsets in metres.")
      .def_property_readonly("name", &pg::Skeleton::name)
      .def_property_readonly("joint_count", &pg::Skeleton::joint_count)
      .def("__len__", &pg::Skeleton::joint_count)
      .def_property_readonly("joint_names",
                             [](const pg::Skeleton& s) { return per_joint(s, [&](int j) { return s.joint_name(j); }); })
      .def_property_readonly("parents", &pg::Skeleton::parents, "Parent index of every joint, -1 for the root.")
      .def_property_readonly("mirrors",
                             [](const pg::Skeleton& s) { return per_joint(s, [&](int j) { return s.mirror(j); }); },
                             "Index of every joint's left/right twin (itself on the midline).")
      .def_property_readonly("offsets_m",
                             [](const pg::Skeleton& s) { return vec3_rows(per_joint(s, [&](int j) { return s.offset(j); })); },
                             "(joints, 3) rest offset of every joint from its parent, metres.")
      .def_property_readonly("rest_positions_m",
                             [](const pg::Skeleton& s) { return vec3_rows(per_joint(s, [&](int j) { return s.rest_position(j); })); },
                             "(joints, 3) joint positions of the rest pose, metres.")
      .def("find", &pg::Skeleton::find, py::arg("name"), "Index of the joint called `name`, -1 when there is none.")
      .def("index_of", &pg::Skeleton::index_of, py::arg("name"), "Index of the joint called `name`; posegraft.Error when absent.")
      .def("children", [](const pg::Skeleton& s, int j) { return s.children(checked_joint(s, j)); }, py::arg("joint"))
      .def("__repr__", [](const pg::Skeleton& s) {
        return "<posegraft.Skeleton '" + s.name() + "' of " + std::to_string(s.joint_count()) + " joints>";
      });

  py::module_ layouts = m.def_submodule("layouts", "posegraft's built-in sensor layouts.");
  layouts.def("nite2", &pg::layouts::nite2, "OpenNI2 / NiTE2, 15 joints.");
  layouts.def("kinect_v2", &pg::layouts::kinect_v2, "Kinect v2, 25 joints.");
  layouts.def("azure_kinect", &pg::layouts::azure_kinect, "Azure Kinect, 32 joints.");

  m.def("forward_kinematics", &forward_kinematics_array, py::arg("skeleton"), py::arg("rotations"),
        py::arg("root_translation") = py::none(),
        "Joint positions in metres: (frames, joints, 3) for rotations (frames, joints, 4), or (joints, 3) for one\n"
        "frame (joints, 4). root_translation: (frames, 3) / (3,) or None (the root at its rest offset).");

  // --- clips and files -------------------------------------------------------------
  py::class_<Clip>(m, "Clip",
                   "A recorded motion as arrays: rotations (frames, joints, 4) float32 (x, y, z, w), root_translation\n"
                   "(frames, 3) metres, times (frames,) seconds, states (frames, joints) uint8, positions (frames,\n"
                   "joints, 3) metres or None, and its skeleton.")
      .def(py::init(&make_clip), py::arg("skeleton"), py::arg("rotations"), py::arg("root_translation") = py::none(),
           py::arg("frame_rate_hz") = 30.0, py::arg("states") = py::none(), py::arg("times") = py::none(),
           py::arg("positions") = py::none(), py::arg("source") = "",
           "A clip of your own arrays (e.g. for Database.from_clips): rotations (frames, joints, 4) on `skeleton`;\n"
           "root_translation zero, states tracked and times f / frame_rate_hz unless given.")
      .def_readonly("skeleton", &Clip::skeleton)
      .def_readwrite("rotations", &Clip::rotations)
      .def_readwrite("root_translation", &Clip::root_translation)
      .def_readwrite("times", &Clip::times)
      .def_readwrite("states", &Clip::states)
      .def_readwrite("positions", &Clip::positions)
      .def_readwrite("confidence", &Clip::confidence, "(frames, joints) float32 sensor confidence, or None.")
      .def_readonly("frame_rate_hz", &Clip::frame_rate_hz)
      .def_readonly("frame_time_s", &Clip::frame_time_s, "Seconds per frame (a BVH file's Frame Time).")
      .def_readonly("conversion_frames", &Clip::conversion_frames,
                    "Leading frames of a converted BVH file that are no motion (a T-pose and its blend; posegraft-repair\n"
                    "passes them through unrepaired).")
      .def_readonly("source", &Clip::source)
      .def_property_readonly("frame_count", &Clip::frame_count)
      .def("__len__", &Clip::frame_count)
      .def("__repr__", [](const Clip& c) {
        return "<posegraft.Clip '" + c.source + "': " + std::to_string(c.frame_count()) + " frames of " +
               std::to_string(c.skeleton.joint_count()) + " joints>";
      });

  m.def("read_bvh", &read_bvh_clip, py::arg("path"),
        "A BVH file as a Clip (every joint tracked; times f x frame time). posegraft.Error naming file and line.");
  m.def("read_kinect2_csv", &read_kinect2_clip, py::arg("path"),
        "A Kinect v2 recording (docs/formats.md) as a Clip of the kinect_v2 layout fitted to the person's\n"
        "proportions: rotations solved from the positions, positions (body frame), tracking states, times;\n"
        "exactly what posegraft-repair --input-format kinect2-csv repairs.");
  m.def(
      "read_stream_csv",
      [](const std::string& path, const pg::Skeleton& skeleton) {
        return clip_of_frames(skeleton, pg::io::read_stream_csv(path, skeleton), path);
      },
      py::arg("path"), py::arg("skeleton"),
      "A stream CSV (docs/formats.md: recorded sensor input, one row per frame per joint) as a Clip.");
  m.def(
      "write_stream_csv",
      [](const std::string& path, const Clip& clip) {
        const int nj = clip.skeleton.joint_count();
        FrameInputs in{rotations_array(clip.rotations, nj), {}, {}, {}, {}, {}};
        const py::ssize_t n = in.rotations.shape(0);
        in.states = as_array<std::uint8_t>(clip.states, "states", {n, nj}, {"frames", ""}, true);
        check_states(*in.states, "states");
        in.times = as_array<double>(clip.times, "times", {n}, {"frames"});
        in.root_translation = as_array<float>(clip.root_translation, "root_translation", {n, 3}, {"frames", ""});
        if (!clip.positions.is_none()) in.positions = as_array<float>(clip.positions, "positions", {n, nj, 3}, {"frames", "", ""});
        if (!clip.confidence.is_none()) in.confidence = as_array<float>(clip.confidence, "confidence", {n, nj}, {"frames", ""});
        const pgpy::ClipInputs c = pointers(in, n, nj, clip.frame_rate_hz);
        std::vector<pg::Frame> frames(static_cast<std::size_t>(n), pg::Frame(nj));
        for (std::size_t f = 0; f < frames.size(); ++f) pgpy::fill_frame(c, f, frames[f]);
        pg::io::write_stream_csv(path, clip.skeleton, frames, {});
      },
      py::arg("path"), py::arg("clip"), "Writes a Clip as a stream CSV (atomically).");
  m.def(
      "read_states_csv",
      [](const std::string& path, const pg::Skeleton& skeleton, int frame_count) {
        const std::vector<pg::io::JointStates> s = pg::io::read_states_csv(path, skeleton, frame_count);
        auto a = new_array<std::uint8_t>({static_cast<py::ssize_t>(s.size()), skeleton.joint_count()});
        for (std::size_t f = 0; f < s.size(); ++f)
          for (int j = 0; j < skeleton.joint_count(); ++j)
            a.mutable_data()[f * static_cast<std::size_t>(skeleton.joint_count()) + static_cast<std::size_t>(j)] =
                static_cast<std::uint8_t>(s[f][static_cast<std::size_t>(j)]);
        return a;
      },
      py::arg("path"), py::arg("skeleton"), py::arg("frame_count"),
      "posegraft-repair's STATES.csv as a (frames, joints) uint8 array of JointState values.");
  m.def(
      "write_bvh",
      [](const std::string& path, const pg::Skeleton& skeleton, const py::object& rotations, const py::object& root_translation,
         double frame_rate_hz, const Clip* like) {
        if (!(frame_rate_hz > 0.0) || !std::isfinite(frame_rate_hz)) throw py::value_error("frame_rate_hz: expected a positive number");
        pg::Motion motion;
        motion.skeleton = skeleton;
        motion.frame_time_s = 1.0 / frame_rate_hz;
        motion.source = path;
        motion.frames = poses_of(skeleton, rotations, root_translation);
        const bool same_rig = like && like->bvh_layout && posegraft_examples::same_skeleton(like->skeleton, skeleton);
        pg::io::write_bvh(path, motion, same_rig ? *like->bvh_layout : pg::io::default_bvh_layout(skeleton));
      },
      py::arg("path"), py::arg("skeleton"), py::arg("rotations"), py::arg("root_translation") = py::none(),
      py::arg("frame_rate_hz") = 30.0, py::arg("like") = nullptr,
      "Writes a BVH file (atomically). like: a Clip from read_bvh of the same skeleton whose channel layout is\n"
      "reused; else every joint gets three rotation channels and the root three position channels.");

  // --- limits, config, database --------------------------------------------------------
  py::class_<pg::LimitTable>(m, "LimitTable", "Range-of-motion limits per joint (docs/confidence.md).")
      .def_static("defaults_for", &pg::LimitTable::defaults_for, py::arg("skeleton"), "The literature table of a layout.")
      .def_static("load", &pg::LimitTable::load, py::arg("path"), py::arg("skeleton"))
      .def("save", &pg::LimitTable::save, py::arg("path"))
      .def_property_readonly("joint_count", &pg::LimitTable::joint_count)
      .def(
          "violation_rad",
          [](const pg::LimitTable& l, int joint, const py::object& quat) {
            auto q = as_array<float>(quat, "quat", {4}, {""});
            if (joint < 0 || joint >= l.joint_count()) throw py::index_error("joint " + std::to_string(joint) + " out of range");
            const float* p = q.data();
            return l.violation_rad(joint, pg::math::quat_wxyz(p[3], p[0], p[1], p[2]));
          },
          py::arg("joint"), py::arg("quat"), "Radians by which a local rotation (x, y, z, w) leaves the joint's limits.");

  py::class_<pg::PipelineConfig> config(m, "PipelineConfig",
                                        "The pipeline's settings (pipeline.hpp, PipelineConfig); keyword arguments set fields:\n"
                                        "PipelineConfig(search_work_limit=0, history_frames=0).");
  config.def(py::init<>());
  config.def(py::init([config](const py::kwargs& kwargs) { return from_keywords<pg::PipelineConfig>(config, "PipelineConfig", kwargs); }));
  config.def("validate", &pg::PipelineConfig::validate,
             "'' when every field is in range, else one line naming the field, its value and the range.");
  config.def("__repr__", [](const py::object& self) {
    std::string s = "posegraft.PipelineConfig(";
    const char* names[] = {"top_k", "search_top_k", "match_separation_samples", "search_work_limit", "history_frames",
                           "noisy_smoothing_s", "undo_leg_swap", "knee_bend_test", "elbow_bend_test", "alpha", "beta",
                           "crossfade_s", "fade_in_s", "range_of_motion_cue"};
    for (const char* n : names) {
      const py::object v = self.attr(n);  // float fields are float32: 6 digits say them
      const std::string text = py::isinstance<py::float_>(v) ? py::str(py::module_::import("builtins").attr("format")(v, ".6g"))
                                                             : py::repr(v);
      s += std::string(n == names[0] ? "" : ", ") + n + "=" + text;
    }
    return s + ", ...)";
  });
#define POSEGRAFT_FIELD(name, doc) config.def_readwrite(#name, &pg::PipelineConfig::name, doc)
  POSEGRAFT_FIELD(top_k, "Matches blended into a replacement (1..8).");
  POSEGRAFT_FIELD(search_top_k, "Matches Eq. 1 returns, of which top_k are taken apart in time.");
  POSEGRAFT_FIELD(match_separation_samples, "Database samples between two blended matches of one clip.");
  POSEGRAFT_FIELD(search_work_limit, "Work bound of the Eq. 1 search per frame; 0 = exact.");
  POSEGRAFT_FIELD(blend_softness, "How evenly the top_k matches are averaged.");
  POSEGRAFT_FIELD(noisy_smoothing_s, "Longest time constant of a noisy joint's low-passed measurement, and the window of its noise and speed estimates; 0 = off.");
  POSEGRAFT_FIELD(noisy_history_weight, "Share of the stream's history in a noisy joint's estimate (0..1).");
  POSEGRAFT_FIELD(fade_back_speed_quantile,
                  "Quantile of each joint's speed in the database at which a joint trusted again closes on its measurement at least (0..1; 0 = crossfade_s alone).");
  POSEGRAFT_FIELD(undo_leg_swap, "Exchange swapped legs back.");
  POSEGRAFT_FIELD(turn_flips_back, "Turn a roll flip back in place instead of taking the joint from the database.");
  POSEGRAFT_FIELD(follow_limb_conventions, "Turn the database's rotations of a limb into the stream's roll convention (half-turned upper bone, hinge bent the other way).");
  POSEGRAFT_FIELD(knee_bend_test, "Judge the knees' hinge bend.");
  POSEGRAFT_FIELD(elbow_bend_test, "Judge the elbows' backward bend.");
  POSEGRAFT_FIELD(history_frames, "Frames of the stream's own history searched beside the database; 0 = off.");
  POSEGRAFT_FIELD(history_top_k, "History frames blended.");
  POSEGRAFT_FIELD(history_separation_frames, "Frames between two blended history frames.");
#undef POSEGRAFT_FIELD
  config.def_property(
      "alpha", [](const pg::PipelineConfig& c) { return c.weights.alpha; }, [](pg::PipelineConfig& c, float v) { c.weights.alpha = v; },
      "Eq. 1 weight of the distance to the trusted joints.");
  config.def_property(
      "beta", [](const pg::PipelineConfig& c) { return c.weights.beta; }, [](pg::PipelineConfig& c, float v) { c.weights.beta = v; },
      "Eq. 1 weight of the difference from the previous output.");
  config.def_property(
      "crossfade_s", [](const pg::PipelineConfig& c) { return c.integrator.crossfade_s; },
      [](pg::PipelineConfig& c, float v) { c.integrator.crossfade_s = v; }, "Cross-fade back to the measurement, seconds.");
  config.def_property(
      "fade_in_s", [](const pg::PipelineConfig& c) { return c.integrator.fade_in_s; },
      [](pg::PipelineConfig& c, float v) { c.integrator.fade_in_s = v; }, "Fade into a replacement, seconds.");
  config.def_property(
      "range_of_motion_cue", [](const pg::PipelineConfig& c) { return c.confidence.range_of_motion_enabled; },
      [](pg::PipelineConfig& c, bool v) { c.confidence.range_of_motion_enabled = v; },
      "The range-of-motion cue on every joint (off by default; the bend tests judge knees and elbows).");

  bind_enum<pg::RangeOfMotionTest>(m, "RangeOfMotionTest", "RANGE_OF_MOTION_TEST_NAMES",
                                   "Which joints the range-of-motion cue judges (Settings.range_of_motion).",
                                   pg::RangeOfMotionTest::every_joint, [](pg::RangeOfMotionTest t) {
                                     const char* names[] = {"off", "knees", "knees_and_elbows", "every_joint"};
                                     return names[static_cast<int>(t)];
                                   });
  py::class_<pg::Settings> settings(m, "Settings",
                                    "The settings a user turns (settings.hpp); keyword arguments set fields:\n"
                                    "Settings(frame_rate_hz=60, history_s=0). Presets: Settings.defaults(), Settings.paper().");
  settings.def(py::init<>());
  settings.def(py::init([settings](const py::kwargs& kwargs) { return from_keywords<pg::Settings>(settings, "Settings", kwargs); }));
  settings.def_static("defaults", &pg::Settings::defaults, "posegraft's defaults (PipelineConfig() at 30 fps).");
  settings.def_static("paper", &pg::Settings::paper, "Tanaka et al.'s method without posegraft's extensions.");
  settings.def("validate", &pg::Settings::validate,
               "'' when every field is in range, else one line naming the field, its value and the range.");
  settings.def("to_config", &pg::Settings::to_config, "The PipelineConfig these settings stand for.");
#define POSEGRAFT_FIELD(name, doc) settings.def_readwrite(#name, &pg::Settings::name, doc)
  POSEGRAFT_FIELD(frame_rate_hz, "The stream's frame rate, Hz (1..1000).");
  POSEGRAFT_FIELD(search_budget, "Eq. 1 search work per frame (>= 0; 0 = exact).");
  POSEGRAFT_FIELD(blended_matches, "Database matches blended into a replacement (1..8).");
  POSEGRAFT_FIELD(history_s, "Seconds of the stream's own history searched (0..3600; 0 = off).");
  POSEGRAFT_FIELD(fade_in_s, "Fade into a replacement, seconds (0..10).");
  POSEGRAFT_FIELD(crossfade_s, "Cross-fade back to the measurement, seconds (0..10).");
  POSEGRAFT_FIELD(noisy_smoothing_s, "Longest time constant of a noisy joint's low-passed measurement and the window of its noise and speed estimates, seconds (0..10; 0 = off).");
  POSEGRAFT_FIELD(range_of_motion, "Which joints the range-of-motion cue judges (RangeOfMotionTest).");
  POSEGRAFT_FIELD(undo_leg_swap, "Exchange swapped legs back.");
  POSEGRAFT_FIELD(turn_flips_back, "Turn a roll flip back in place instead of taking the joint from the database.");
  POSEGRAFT_FIELD(follow_limb_conventions, "Turn the database's rotations of a limb into the stream's roll convention (half-turned upper bone, hinge bent the other way).");
#undef POSEGRAFT_FIELD

  py::class_<Database, std::shared_ptr<Database>>(m, "Database",
                                                   "A pose database (PoseDatabase) and the limits that go with it.")
      .def_static(
          "from_folders",
          [](const std::vector<std::string>& folders, const pg::Skeleton& skeleton, double frame_rate_hz, bool mirror,
             const std::vector<std::string>& exclude, bool skip_bad_files) {
            return std::make_shared<Database>(database_from_folders(folders, skeleton, frame_rate_hz, mirror, exclude, skip_bad_files));
          },
          py::arg("folders"), py::arg("skeleton"), py::arg("frame_rate_hz") = 30.0, py::arg("mirror") = true,
          py::arg("exclude") = std::vector<std::string>{}, py::arg("skip_bad_files") = true,
          "Every .bvh of the folders (a list, or one folder) on `skeleton` (CMU clips retargeted to a sensor\n"
          "layout), their leading conversion frames cut, resampled to frame_rate_hz, mirrored; limits learned\n"
          "from them -- what posegraft-repair builds. exclude: files left out (the clip to repair). A file that\n"
          "cannot be used is skipped and described in `skipped` (skip_bad_files=False: posegraft.Error).")
      .def_static(
          "from_folders",
          [](const std::string& folder, const pg::Skeleton& skeleton, double frame_rate_hz, bool mirror,
             const std::vector<std::string>& exclude, bool skip_bad_files) {
            return std::make_shared<Database>(database_from_folders({folder}, skeleton, frame_rate_hz, mirror, exclude, skip_bad_files));
          },
          py::arg("folders"), py::arg("skeleton"), py::arg("frame_rate_hz") = 30.0, py::arg("mirror") = true,
          py::arg("exclude") = std::vector<std::string>{}, py::arg("skip_bad_files") = true)
      .def_static(
          "from_clips",
          [](const std::vector<const Clip*>& clips, const pg::Skeleton& skeleton, double frame_rate_hz, bool mirror) {
            return std::make_shared<Database>(database_from_clips(clips, skeleton, frame_rate_hz, mirror));
          },
          py::arg("clips"), py::arg("skeleton"), py::arg("frame_rate_hz") = 30.0, py::arg("mirror") = true,
          "A database of Clips in memory (read_bvh's, or Clip(skeleton, rotations, ...) of your own arrays),\n"
          "each on `skeleton` or retargeted to it (CMU rig -> sensor layout), built as from_folders builds.")
      .def_static(
          "load",
          [](const std::string& path) {
            Database d;
            {
              py::gil_scoped_release release;
              d.database = pg::PoseDatabase::load(path);
              d.limits = pg::LimitTable::defaults_for(d.database.skeleton());
            }
            return std::make_shared<Database>(std::move(d));
          },
          py::arg("path"),
          "A database cache written by save() (docs/database.md); its limits are the layout's literature table\n"
          "(a cache holds no motions to learn from: pass LimitTable.load(...) to the model for others).")
      .def(
          "save", [](const Database& d, const std::string& path) { d.database.save(path); }, py::arg("path"),
          "Writes the cache atomically.")
      .def_property_readonly("skeleton", [](const Database& d) { return d.database.skeleton(); })
      .def_property_readonly("sample_count", [](const Database& d) { return d.database.sample_count(); })
      .def_property_readonly("frame_rate_hz", [](const Database& d) { return d.database.options().frame_rate_hz; })
      .def_property_readonly("clip_names",
                             [](const Database& d) {
                               std::vector<std::string> v;
                               for (int c = 0; c < d.database.clip_count(); ++c) v.push_back(d.database.clip_name(c));
                               return v;
                             })
      .def_readwrite("limits", &Database::limits, "The limits a model of this database uses unless given others.")
      .def_readonly("files", &Database::files, "The files the database was built from.")
      .def_readonly("skipped", &Database::skipped, "Why each skipped file was skipped.")
      .def(
          "sample_rotations",
          [](const Database& d, int sample) {
            if (sample < 0 || sample >= d.database.sample_count()) throw py::index_error("sample out of range");
            auto a = new_array<float>({d.database.joint_count(), 4});
            const glm::quat* q = d.database.sample_rotations(sample);
            for (int j = 0; j < d.database.joint_count(); ++j) write_quat(q[j], a.mutable_data() + 4 * j);
            return a;
          },
          py::arg("sample"), "(joints, 4) local rotations of a sample (root: heading removed).")
      .def(
          "source",
          [](const Database& d, int sample) {
            if (sample < 0 || sample >= d.database.sample_count()) throw py::index_error("sample out of range");
            const pg::SampleSource s = d.database.source(sample);
            return py::make_tuple(d.database.clip_name(s.clip), s.frame, s.mirrored);
          },
          py::arg("sample"), "(clip file, frame, mirrored) a sample came from.")
      .def("__repr__", [](const Database& d) {
        return "<posegraft.Database of " + std::to_string(d.database.sample_count()) + " poses on '" + d.database.skeleton().name() + "'>";
      });

  py::class_<Model, std::shared_ptr<Model>>(m, "PipelineModel",
                                             "What every tracked person shares: database, limits, body model, config and\n"
                                             "one search index. Immutable; make one Pipeline per person from it.")
      .def(py::init(&make_model), py::arg("database"), py::arg("limits") = py::none(), py::arg("config") = py::none(),
           "limits: the database's (learned from its folders, or the layout's table) unless given.\n"
           "config: a PipelineConfig or Settings; a value out of range is a posegraft.Error naming the field.")
      .def_property_readonly("skeleton", [](const Model& x) { return x.model.skeleton(); })
      .def_property_readonly("config", [](const Model& x) { return x.model.config(); },
                             "The config every pipeline runs, as given (checked, never clamped; a copy).")
      .def_property_readonly("database", [](const Model& x) { return std::const_pointer_cast<Database>(x.database); })
      .def_property_readonly("limits", [](const Model& x) { return x.model.limits(); });

  py::class_<FrameResult>(m, "FrameResult", "One frame repaired (arrays are copies).")
      .def_readonly("rotations", &FrameResult::rotations, "(joints, 4) output local rotations (x, y, z, w).")
      .def_readonly("root_translation", &FrameResult::root_translation)
      .def_readonly("labels", &FrameResult::labels, "(joints,) uint8 Label values.")
      .def_readonly("decided_by", &FrameResult::decided_by, "(joints,) uint8 Cue values.")
      .def_readonly("replaced", &FrameResult::replaced)
      .def_readonly("replacement_weight", &FrameResult::replacement_weight)
      .def_readonly("noisy", &FrameResult::noisy)
      .def_readonly("continuity", &FrameResult::continuity, "Continuity score per joint (>= 1 fires).")
      .def_readonly("range_of_motion", &FrameResult::range_of_motion, "Radians outside the limits.")
      .def_readonly("interference", &FrameResult::interference, "Penetration depth blamed on the joint, metres.")
      .def_readonly("sensor", &FrameResult::sensor, "Sensor score in [0, 1].")
      .def_readonly("search_complete", &FrameResult::search_complete)
      .def_readonly("from_history", &FrameResult::from_history)
      .def_readonly("legs_exchanged", &FrameResult::legs_exchanged)
      .def_readonly("matches", &FrameResult::matches, "[(database sample, Eq. 1 cost)] blended, ascending cost.")
      .def_property_readonly("label_names", [](const FrameResult& r) {
        std::vector<std::string> v;
        for (py::ssize_t j = 0; j < r.labels.size(); ++j) v.emplace_back(pg::to_string(static_cast<pg::Label>(r.labels.data()[j])));
        return v;
      });

  py::class_<RepairResult>(m, "RepairResult", "A whole clip repaired: arrays written by the C++ loop (no copies).")
      .def_readonly("rotations", &RepairResult::rotations, "(frames, joints, 4) output local rotations (x, y, z, w).")
      .def_readonly("root_translation", &RepairResult::root_translation, "(frames, 3).")
      .def_readonly("labels", &RepairResult::labels, "(frames, joints) uint8 Label values.")
      .def_readonly("decided_by", &RepairResult::decided_by, "(frames, joints) uint8 Cue values.")
      .def_readonly("replaced", &RepairResult::replaced, "(frames, joints) bool.")
      .def_readonly("replacement_weight", &RepairResult::replacement_weight, "(frames, joints) float32 in 0..1.")
      .def_readonly("search_complete", &RepairResult::search_complete, "(frames,) bool.")
      .def_readonly("from_history", &RepairResult::from_history, "(frames,) bool.")
      .def_readonly("legs_exchanged", &RepairResult::legs_exchanged, "(frames,) bool.")
      .def_readonly("loop_seconds", &RepairResult::loop_seconds, "Time of the C++ loop alone.")
      .def_readonly("converted", &RepairResult::converted,
                    "Names of the inputs that were converted (copied) before the loop: another dtype, not\n"
                    "C-contiguous, or not a numpy array. Empty when every input was read in place.");

  py::class_<PipelineHandle>(m, "Pipeline",
                             "One tracked person's per-frame state over a PipelineModel. Frames in time order;\n"
                             "reset() before another person or sequence.")
      .def(py::init([](std::shared_ptr<Model> model) { return std::make_unique<PipelineHandle>(std::move(model)); }),
           py::arg("model"))
      .def(py::init([](std::shared_ptr<const Database> database, std::optional<pg::LimitTable> limits, AnyConfig config) {
             return std::make_unique<PipelineHandle>(make_model(std::move(database), std::move(limits), std::move(config)));
           }),
           py::arg("database"), py::arg("limits") = py::none(), py::arg("config") = py::none(),
           "A pipeline with a model of its own (one stream; for several, share one PipelineModel).")
      .def("process", &PipelineHandle::process, py::arg("rotations"), py::arg("time_s"), py::arg("states") = py::none(),
           py::arg("root_translation") = py::none(), py::arg("positions") = py::none(), py::arg("confidence") = py::none(),
           "One frame: rotations (joints, 4) (x, y, z, w) local, time_s seconds, states (joints,) JointState values\n"
           "(None: all tracked), root_translation (3,), positions (joints, 3) metres in the body frame, confidence\n"
           "(joints,) in [0, 1]. Returns a FrameResult.")
      .def("repair", &PipelineHandle::repair, py::arg("rotations"), py::arg("states") = py::none(), py::kw_only(),
           py::arg("times") = py::none(), py::arg("frame_rate_hz") = 30.0, py::arg("root_translation") = py::none(),
           py::arg("positions") = py::none(), py::arg("confidence") = py::none(), py::arg("out") = py::none(),
           py::arg("offline") = false,
           "A whole clip, frame by frame in C++ with the GIL released: rotations (frames, joints, 4), states\n"
           "(frames, joints), times (frames,) seconds (None: f / frame_rate_hz), root_translation (frames, 3),\n"
           "positions (frames, joints, 3), confidence (frames, joints). C-contiguous inputs of the right dtype are\n"
           "read in place. out: a float32 (frames, joints, 4) array for the rotations (may be `rotations` itself).\n"
           "Continues the pipeline's stream: call reset() first for a new clip. offline=True: the recording is\n"
           "then repaired again from both sides of every fault (posegraft-repair --offline, OfflineRepair; a\n"
           "backward pass that leaves the pipeline reset); labels and flags stay the live pass's.\n"
           "Returns a RepairResult.")
      .def(
          "repair_clip",
          [](PipelineHandle& p, const Clip& c, const py::object& out, bool offline) {
            return p.repair(c.rotations, c.states, c.times, c.frame_rate_hz, c.root_translation, c.positions, c.confidence, out,
                            offline);
          },
          py::arg("clip"), py::kw_only(), py::arg("out") = py::none(), py::arg("offline") = false,
          "repair() of a Clip's arrays (rotations, states, times, root_translation, positions, confidence).")
      .def("reset", &PipelineHandle::reset)
      .def_property_readonly("skeleton", &PipelineHandle::skeleton)
      .def_property_readonly("model", [](const PipelineHandle& p) { return std::const_pointer_cast<Model>(p.model()); })
      .def_property_readonly("frames_processed", &PipelineHandle::frames_processed);
}
