// python/clip_loop.hpp -- the per-frame loop behind posegraft.Pipeline.repair(): a clip
// in flat arrays (numpy's memory) through Pipeline::process, outputs into flat arrays.
// No Python here, so that a C++ test (tests/python/test_clip_loop.cpp) can count its heap
// allocations (none) and compare it with process() called by hand.
//
// Layouts (C order): rotations frames x joints x (x, y, z, w) float; states frames x
// joints uint8 (JointState values); times frames doubles; root translation frames x 3;
// positions frames x joints x 3; confidence frames x joints. Optional inputs are null.
//
// Thread safety: as Pipeline::process (one pipeline, one thread at a time).
#pragma once

#include <posegraft/core/math.hpp>
#include <posegraft/core/pose.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/setup/offline.hpp>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace posegraft_python {

struct ClipInputs {
  std::size_t frames = 0;
  int joints = 0;
  const float* rotations = nullptr;
  const std::uint8_t* states = nullptr;         ///< null: every joint tracked
  const double* times = nullptr;                ///< null: f / frame_rate_hz
  double frame_rate_hz = 30.0;
  const float* root_translation = nullptr;      ///< null: zero
  const float* positions = nullptr;             ///< null: Frame::has_positions false
  const float* confidence = nullptr;            ///< null: kNoConfidence
};

struct ClipOutputs {
  float* rotations;           ///< frames x joints x 4 (may be ClipInputs::rotations itself)
  float* root_translation;    ///< frames x 3
  float* replacement_weight;  ///< frames x joints
  std::uint8_t* labels;       ///< frames x joints, Label values
  std::uint8_t* decided_by;   ///< frames x joints, Cue values
  bool* replaced;             ///< frames x joints
  bool* search_complete;      ///< frames
  bool* from_history;         ///< frames
  bool* legs_exchanged;       ///< frames
};

/// Frame f of `in` into `frame`: every field the pipeline reads. No allocation.
inline void fill_frame(const ClipInputs& in, std::size_t f, posegraft::Frame& frame) noexcept {
  const auto nj = static_cast<std::size_t>(in.joints);
  frame.time_s = in.times ? in.times[f] : static_cast<double>(f) * (1.0 / in.frame_rate_hz);
  frame.pose.joint_count = in.joints;
  const float* q = in.rotations + f * nj * 4;
  for (std::size_t j = 0; j < nj; ++j, q += 4) frame.pose.local_rotations[j] = posegraft::math::quat_wxyz(q[3], q[0], q[1], q[2]);
  const float* t = in.root_translation ? in.root_translation + f * 3 : nullptr;
  frame.pose.root_translation_m = t ? glm::vec3(t[0], t[1], t[2]) : glm::vec3(0.f);
  for (std::size_t j = 0; j < nj; ++j) {
    frame.state[j] = in.states ? static_cast<posegraft::JointState>(in.states[f * nj + j]) : posegraft::JointState::tracked;
    frame.confidence[j] = in.confidence ? in.confidence[f * nj + j] : posegraft::kNoConfidence;
  }
  frame.has_positions = in.positions != nullptr;
  if (frame.has_positions) {
    const float* p = in.positions + f * nj * 3;
    for (std::size_t j = 0; j < nj; ++j, p += 3) frame.position_m[j] = glm::vec3(p[0], p[1], p[2]);
  }
}

inline void write_quat(const glm::quat& q, float* out) noexcept {
  out[0] = q.x;
  out[1] = q.y;
  out[2] = q.z;
  out[3] = q.w;
}

/// Every frame of `in`, in order, through `pipeline` (continuing its stream), using
/// `frame` as the scratch frame; `each(frame, output)` sees every frame's input and output.
/// No allocation and no exceptions of its own.
template <class Pipeline, class Each>
void repair_clip(Pipeline& pipeline, posegraft::Frame& frame, const ClipInputs& in, const ClipOutputs& o, Each&& each) {
  const auto nj = static_cast<std::size_t>(in.joints);
  for (std::size_t f = 0; f < in.frames; ++f) {
    fill_frame(in, f, frame);  // before the outputs of frame f are written: `out` may be the input
    const posegraft::PipelineOutput& out = pipeline.process(frame);
    each(frame, out);
    for (std::size_t j = 0; j < nj; ++j) {
      const std::size_t i = f * nj + j;
      write_quat(out.pose.local_rotations[j], o.rotations + 4 * i);
      o.labels[i] = static_cast<std::uint8_t>(out.labels.label[j]);
      o.decided_by[i] = static_cast<std::uint8_t>(out.labels.decided_by[j]);
      o.replaced[i] = out.replaced[j];
      o.replacement_weight[i] = out.replacement_weight[j];
    }
    for (std::size_t k = 0; k < 3; ++k) o.root_translation[f * 3 + k] = out.pose.root_translation_m[static_cast<int>(k)];
    o.search_complete[f] = out.search_complete;
    o.from_history[f] = out.from_history;
    o.legs_exchanged[f] = out.legs_exchanged;
  }
}

template <class Pipeline>
void repair_clip(Pipeline& pipeline, posegraft::Frame& frame, const ClipInputs& in, const ClipOutputs& o) noexcept {
  repair_clip(pipeline, frame, in, o, [](const posegraft::Frame&, const posegraft::PipelineOutput&) noexcept {});
}

/// repair_clip, then every fault repaired again from both sides of it (posegraft::
/// OfflineRepair: a backward pass over the clip, which resets `pipeline`); the rotations
/// become the offline repair's, the labels and flags stay the live pass's. Allocates.
template <class Pipeline>
void repair_clip_offline(Pipeline& pipeline, posegraft::Frame& frame, const ClipInputs& in, const ClipOutputs& o) {
  posegraft::OfflineRepair offline(in.joints);
  repair_clip(pipeline, frame, in, o, [&](const posegraft::Frame& f, const posegraft::PipelineOutput& out) { offline.add(f, out); });
  const std::vector<posegraft::Pose> both = offline.finish(pipeline);
  const auto nj = static_cast<std::size_t>(in.joints);
  for (std::size_t f = 0; f < in.frames; ++f)
    for (std::size_t j = 0; j < nj; ++j) write_quat(both[f].local_rotations[j], o.rotations + 4 * (f * nj + j));
}

}  // namespace posegraft_python
