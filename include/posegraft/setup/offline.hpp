// posegraft/setup/offline.hpp -- repairing a whole recording from both sides of every fault.
//
// A live Pipeline sees only the past: while a joint is untrusted it shows a replacement
// (held value, the database's or its own estimate) that cannot know where the joint will
// be when the fault ends, and it fades back to the measurement after the fault. A
// recording has the frames after the fault too. OfflineRepair takes the live repair of
// every frame and, over each run of frames in which a joint is untrusted, combines two
// repairs that both use the other side:
//
//   bent(t)  = live(t) * slerp(c_a, c_b, u)       the live repair joined to both ends:
//              c_a = live(a)^-1 * measured(a),  c_b = live(b-1)^-1 * measured(b)
//   fb(t)    = slerp(live(t), back(t), u)         forward and backward repairs blended:
//              back = the same pipeline run over the recording backwards in time
//   out(t)   = slerp(bent(t), fb(t), 1/2)
//
// with a the run's last trusted frame before it, b the first trusted one after it and
// u = (t - t_a) / (t_b - t_a) (local rotations). A live repair that holds the last value
// makes both two-sided slerp (Harvey et al. 2020's interpolation baseline); one that
// follows the database's motion keeps that motion's shape. The two differ in what they
// trust: `bent` the live repair's shape, `fb` each pass near the side it started from;
// their errors are partly independent, so their mean is taken, with equal weights
// (figures: docs/pipeline.md, "Offline repair"). A run at the recording's start or end
// has one side: `bent` holds that side's offset, `fb` takes that side's pass.
//
// "Trusted" is the live labels' confident; trusted frames show the measurement (also
// where the live output was still fading back to it). Runs kept as the live repair made
// them: those where it used the joint's own measurement repaired in place
// (PipelineOutput::own_estimate: a flip turned back, shaking low-passed, legs exchanged
// back), which already follows the measured motion, and runs decided by the range of
// motion, which end where the measurement re-enters the range -- at its border, not at a
// known-good value. Root translation is the live output's.
//
// Setup-path code: add() and finish() allocate (the frames are kept: memory linear in
// the recording's length). Thread safety: one object per recording; finish() runs the
// given pipeline, which must not be used elsewhere meanwhile.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/error.hpp"
#include "posegraft/runtime/joint_confidence.hpp"
#include "posegraft/runtime/pipeline.hpp"
#include "posegraft/core/pose.hpp"

#include <cstddef>
#include <string>
#include <vector>

namespace posegraft {

class OfflineRepair {
 public:
  /// joint_count: of the pipeline's skeleton (1..kMaxJoints).
  explicit OfflineRepair(int joint_count) : n_(joint_count) {
    if (joint_count < 1 || joint_count > kMaxJoints) throw Error("", 0, "OfflineRepair: joint count out of range");
  }

  /// Appends one frame: the frame as given to the pipeline and the pipeline's output for
  /// it. Frames must come in time order.
  void add(const Frame& frame, const PipelineOutput& output) {
    const Pose& live = output.pose;
    const ConfidenceLabels& labels = output.labels;
    if (frame.pose.joint_count != n_ || live.joint_count != n_ || labels.joint_count != n_)
      throw Error("", 0, "OfflineRepair::add: frame " + std::to_string(frames_.size()) + " has another joint count");
    frames_.push_back(frame);
    roots_.push_back(live.root_translation_m);
    for (int j = 0; j < n_; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const bool trusted = labels.label[ju] == Label::confident;
      trusted_.push_back(trusted);
      keep_live_.push_back(!trusted && (output.own_estimate[ju] || labels.decided_by[ju] == Cue::range_of_motion));
      live_.push_back(live.local_rotations[ju]);
    }
  }

  std::size_t frame_count() const noexcept { return frames_.size(); }

  /// The repaired recording, one pose per frame added. `pipeline` (the one that made the
  /// live outputs, or one built like it) runs over the recording backwards in time; it is
  /// reset before and after.
  template <class P>
  std::vector<Pose> finish(P& pipeline) const {
    const std::size_t T = frames_.size();
    std::vector<glm::quat> back(T * static_cast<std::size_t>(n_));
    std::vector<bool> back_trusted(T * static_cast<std::size_t>(n_));
    pipeline.reset();
    for (std::size_t i = 0; i < T; ++i) {
      const std::size_t t = T - 1 - i;
      Frame f = frames_[t];
      f.time_s = frames_[T - 1].time_s - frames_[t].time_s;
      const auto& o = pipeline.process(f);
      for (int j = 0; j < n_; ++j) {
        back[at(t, j)] = o.pose.local_rotations[static_cast<std::size_t>(j)];
        back_trusted[at(t, j)] = o.labels.label[static_cast<std::size_t>(j)] == Label::confident;
      }
    }
    pipeline.reset();

    std::vector<Pose> out(T);
    for (std::size_t t = 0; t < T; ++t) {
      out[t].joint_count = n_;
      out[t].root_translation_m = roots_[t];
    }
    for (int j = 0; j < n_; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      std::size_t t = 0;
      while (t < T) {
        if (trusted_[at(t, j)]) {
          out[t].local_rotations[ju] = measured(t, j);
          ++t;
          continue;
        }
        std::size_t e = t;
        bool keep = false;
        for (; e < T && !trusted_[at(e, j)]; ++e) keep = keep || keep_live_[at(e, j)];  // [t, e) untrusted
        const bool has_a = t > 0, has_b = e < T;
        if (keep || (!has_a && !has_b)) {
          for (std::size_t f = t; f < e; ++f) out[f].local_rotations[ju] = live_[at(f, j)];
        } else {
          fill_run(j, t, e, back, back_trusted, out);
        }
        t = e;
      }
    }
    return out;
  }

 private:
  std::size_t at(std::size_t t, int j) const noexcept { return t * static_cast<std::size_t>(n_) + static_cast<std::size_t>(j); }
  /// Joint j's measurement at trusted frame t, as the pipeline passed it through.
  glm::quat measured(std::size_t t, int j) const noexcept {
    return as_measured(frames_[t].pose.local_rotations[static_cast<std::size_t>(j)]);
  }

  /// Frames [s, e) of joint j are untrusted, with a trusted frame on at least one side.
  void fill_run(int j, std::size_t s, std::size_t e, const std::vector<glm::quat>& back, const std::vector<bool>& back_trusted,
                std::vector<Pose>& out) const noexcept {
    const std::size_t T = frames_.size();
    const bool has_a = s > 0, has_b = e < T;
    const auto ju = static_cast<std::size_t>(j);
    const glm::quat c_a = has_a ? glm::conjugate(live_[at(s - 1, j)]) * measured(s - 1, j) : glm::quat();
    const glm::quat c_b = has_b ? glm::conjugate(live_[at(e - 1, j)]) * measured(e, j) : glm::quat();
    const glm::quat from = has_a ? c_a : c_b, to = has_b ? c_b : c_a;
    const double t_a = has_a ? frames_[s - 1].time_s : frames_[s].time_s;
    const double t_b = has_b ? frames_[e].time_s : frames_[e - 1].time_s;
    for (std::size_t t = s; t < e; ++t) {
      const glm::quat& live = live_[at(t, j)];
      const float u = t_b > t_a ? static_cast<float>((frames_[t].time_s - t_a) / (t_b - t_a)) : 1.f;
      const glm::quat bent = math::normalize_or_identity(live * math::slerp(from, to, u));
      // where the backward pass trusted the measurement it made no repair: the forward one
      const glm::quat& backward = back_trusted[at(t, j)] ? live : back[at(t, j)];
      const glm::quat fb = math::slerp(live, backward, !has_a ? 1.f : !has_b ? 0.f : u);
      out[t].local_rotations[ju] = math::slerp(bent, fb, 0.5f);
    }
  }

  int n_;
  std::vector<Frame> frames_;
  std::vector<glm::vec3> roots_;
  std::vector<bool> trusted_, keep_live_;
  std::vector<glm::quat> live_;
};

}  // namespace posegraft
