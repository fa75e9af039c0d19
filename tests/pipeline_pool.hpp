// The pipeline's held-out protocol (tests/test_pipeline.cpp), shared by the tests and by
// posegraft-pipeline-pool (tests/tools/pipeline_pool.cpp, docs/pipeline.md).
//
// Held out: the database is the sample clips minus the clip under test (CMU skeleton,
// 30 fps, mirrored); the input is that clip resampled to 30 fps with the conversion's
// leading frames dropped. The pool: every clip held out in turn, `draws` fault
// sequences each (seed_base + 1000 k + the clip's index, k < draws, 1.5 onsets per second),
// the faulty frames pooled. Error = mean joint position error (FK) over the joints with data.
//
// Every figure is also given without the truth frames that lie in a defect of the raw CMU
// data (confidence_test::defect_mask, the oracle of the confidence tests: joint flips and
// twist spins of the capture solver, frozen joints, rolls moved along a limb, rigs with a
// hinge bent backwards). There the truth itself is wrong, and a repair that refuses to
// follow a flip is counted as an error; docs/pipeline.md reports both figures.
#pragma once

#include <posegraft/posegraft.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/tools/metrics.hpp>

#include "confidence_data.hpp"
#include "test_support.hpp"

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace pipeline_pool {

struct HeldOut {
  posegraft::Motion truth;              // 30 fps, the conversion's frames dropped
  posegraft::PoseDatabase database;     // every other clip of the directory
  posegraft::LimitTable limits;         // literature table widened by what the database's motions do
  std::vector<bool> truth_defect;       // per truth frame: some joint lies in a data defect (defect_mask)
};

/// `clip` (a file stem) of the *.bvh files of `dir` held out. Throws posegraft::Error when
/// `dir` has no such clip.
inline HeldOut make_held_out(const std::string& dir, const std::string& clip) {
  using namespace posegraft;
  std::vector<Motion> motions;
  HeldOut h;
  for (const std::string& f : test_support::sorted_files(dir, ".bvh")) {
    io::BvhFile b = io::read_bvh(f);
    if (std::filesystem::path(f).stem() == clip) {
      Motion m = b.motion;
      m.frames.erase(m.frames.begin(), m.frames.begin() + std::min<std::ptrdiff_t>(kCmuConversionFrames, m.frame_count()));
      h.truth = resample(m, 30.0);
      const std::vector<std::vector<bool>> defects = confidence_test::defect_mask(m, h.truth);
      h.truth_defect.assign(defects.size(), false);
      for (std::size_t t = 0; t < defects.size(); ++t)
        for (bool d : defects[t]) h.truth_defect[t] = h.truth_defect[t] || d;
    } else {
      motions.push_back(std::move(b.motion));
    }
  }
  if (h.truth.frames.empty() || motions.empty())
    throw Error(dir, 0, "held-out protocol: no clip '" + clip + "' with motion, or no other clip for the database");
  DatabaseOptions options;
  options.frame_rate_hz = 30.0;
  h.database = PoseDatabase::build(motions.front().skeleton, motions, options);
  LearnOptions learn;
  learn.widen_only = true;
  learn.skip_leading_frames = kCmuConversionFrames;
  h.limits = LimitTable::learn(h.database.skeleton(), motions, LimitTable::defaults_for(h.database.skeleton()), learn);
  return h;
}

/// Sums over the faulty frames (raw input and repaired) and the clean frames, in metres x
/// frames.
struct Figures {
  long long faulty_frames = 0, clean_frames = 0;
  double raw = 0.0, repaired = 0.0, clean = 0.0;
  double raw_mm() const { return faulty_frames ? 1000.0 * raw / faulty_frames : 0.0; }
  double repaired_mm() const { return faulty_frames ? 1000.0 * repaired / faulty_frames : 0.0; }
  double clean_mm() const { return clean_frames ? 1000.0 * clean / clean_frames : 0.0; }
  void add(const Figures& o) {
    faulty_frames += o.faulty_frames;
    clean_frames += o.clean_frames;
    raw += o.raw;
    repaired += o.repaired;
    clean += o.clean;
  }
};

/// One clip or the whole pool: every frame (the inherited figures), and the same without
/// the frames whose truth lies in a data defect.
struct Sums : Figures {
  std::string clip;
  Figures outside_defects;
  long long defect_frames = 0;  // input frames (over all draws) whose truth lies in a data defect
};

/// The faulty frames of one fault type: a frame belongs to the type that corrupted most
/// of its joints (the lower FaultType on a tie). Detection counts the corrupted joint-frames
/// of that type and those the pipeline flagged (label not confident) or replaced;
/// `undetected` sums the frames in which one of them was not.
struct TypeFigures {
  Figures all, outside_defects, undetected;
  long long corrupted_joint_frames = 0, detected_joint_frames = 0;
  double recall() const { return corrupted_joint_frames ? static_cast<double>(detected_joint_frames) / corrupted_joint_frames : 0.0; }
};

struct Pool {
  Sums all;
  std::vector<Sums> clips;  // in file order
  std::array<TypeFigures, posegraft::eval::kFaultTypeCount> by_type;
};

/// Faulty frame `fu` of `input` (figures `f`, repaired as `out`) into the figures of its
/// fault type (TypeFigures).
inline void add_by_type(std::array<TypeFigures, posegraft::eval::kFaultTypeCount>& by_type,
                        const posegraft::eval::FaultedSequence& input, std::size_t fu, int joint_count,
                        const posegraft::PipelineOutput& out, const Figures& f, bool defect) {
  const auto& corrupted = input.corrupted[fu];
  const auto& fault_of = input.fault_of[fu];
  std::array<int, posegraft::eval::kFaultTypeCount> joints{};
  for (int j = 0; j < joint_count; ++j)
    if (corrupted[static_cast<std::size_t>(j)] && fault_of[static_cast<std::size_t>(j)] >= 0)
      ++joints[static_cast<std::size_t>(fault_of[static_cast<std::size_t>(j)])];
  const auto type = static_cast<std::int8_t>(std::max_element(joints.begin(), joints.end()) - joints.begin());
  TypeFigures& tf = by_type[static_cast<std::size_t>(type)];
  tf.all.add(f);
  if (!defect) tf.outside_defects.add(f);
  bool missed = false;
  for (int j = 0; j < joint_count; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (!corrupted[ju] || fault_of[ju] != type) continue;
    const bool detected = out.labels.label[ju] != posegraft::Label::confident || out.replaced[ju];
    ++tf.corrupted_joint_frames;
    tf.detected_joint_frames += detected;
    missed = missed || !detected;
  }
  if (missed) tf.undetected.add(f);
}

/// The pool over every clip of `dir` (see the top of this file), each pipeline with `config`.
inline Pool run_pool(const std::string& dir, std::uint64_t seed_base, int draws,
                     const posegraft::PipelineConfig& config = posegraft::PipelineConfig{}) {
  using namespace posegraft;
  Pool pool;
  std::uint64_t clip_index = 0;
  for (const std::string& path : test_support::sorted_files(dir, ".bvh")) {
    Sums c;
    c.clip = std::filesystem::path(path).stem().string();
    const HeldOut h = make_held_out(dir, c.clip);
    const Skeleton& s = h.truth.skeleton;
    for (int k = 0; k < draws; ++k) {
      eval::FaultConfig faults;
      faults.events_per_second = 1.5;  // short clips: make sure most clips have faults
      const eval::FaultedSequence input = eval::inject_faults(h.truth, faults, seed_base + 1000 * static_cast<std::uint64_t>(k) + clip_index);
      Pipeline<> pipeline(h.database, h.limits, config);
      for (std::size_t fu = 0; fu < input.frames.size(); ++fu) {
        const Pose& truth = h.truth.frames[static_cast<std::size_t>(input.truth_frame[fu])];
        const PipelineOutput& out = pipeline.process(input.frames[fu]);
        bool faulty = false;
        for (int j = 0; j < s.joint_count(); ++j) faulty = faulty || input.corrupted[fu][static_cast<std::size_t>(j)];
        const double ours = eval::mean_joint_position_error_m(s, out.pose, truth);
        const bool defect = h.truth_defect[static_cast<std::size_t>(input.truth_frame[fu])];
        Figures f;
        if (faulty) {
          f.raw = eval::mean_joint_position_error_m(s, input.frames[fu].pose, truth);
          f.repaired = ours;
          f.faulty_frames = 1;
          add_by_type(pool.by_type, input, fu, s.joint_count(), out, f, defect);
        } else {
          f.clean = ours;
          f.clean_frames = 1;
        }
        c.add(f);
        if (defect) ++c.defect_frames;
        else c.outside_defects.add(f);
      }
    }
    ++clip_index;
    pool.all.add(c);
    pool.all.outside_defects.add(c.outside_defects);
    pool.all.defect_frames += c.defect_frames;
    pool.clips.push_back(std::move(c));
  }
  return pool;
}

}  // namespace pipeline_pool
