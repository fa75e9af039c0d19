// examples/support/run_record.hpp -- what a pipeline run produced, frame by frame,
// and its conversion to the HTML player's clip (shared by posegraft-repair, the demo
// and the evaluation). Not part of the library: examples only.
#pragma once

#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/tools/html_player.hpp>

#include <limits>
#include <string>
#include <vector>

namespace posegraft_examples {

struct RunRecord {
  std::vector<posegraft::Frame> input;
  std::vector<posegraft::Pose> output;
  std::vector<posegraft::ConfidenceLabels> labels;
  std::vector<std::array<bool, posegraft::kMaxJoints>> replaced;

  void add(const posegraft::Frame& frame, const posegraft::PipelineOutput& out) {
    input.push_back(frame);
    output.push_back(out.pose);
    labels.push_back(out.labels);
    replaced.push_back(out.replaced);
  }
};

/// The player clip of a run: input figure as the sensor gave it (a missing joint is
/// drawn in yellow where its meaningless value puts it), repaired output, labels, replaced flags, deciding cue and the continuity /
/// range / interference / sensor scores.
inline posegraft::io::PlayerClip to_player_clip(const posegraft::Skeleton& skeleton, const RunRecord& run,
                                                double frame_rate_hz, const std::string& title) {
  using namespace posegraft;
  std::vector<Pose> input;
  input.reserve(run.input.size());
  for (const Frame& f : run.input) input.push_back(f.pose);
  io::PlayerClip clip = io::make_player_clip(skeleton, input, run.output, frame_rate_hz, title);
  clip.score_names = {"continuity", "range_of_motion", "interference", "sensor"};
  const int n = skeleton.joint_count();
  for (std::size_t f = 0; f < clip.frames.size(); ++f) {
    io::PlayerFrame& pf = clip.frames[f];
    const ConfidenceLabels& l = run.labels[f];
    pf.label.resize(static_cast<std::size_t>(n));
    pf.replaced.resize(static_cast<std::size_t>(n));
    pf.cue.resize(static_cast<std::size_t>(n));
    pf.scores.resize(static_cast<std::size_t>(n) * 4);
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      pf.label[ju] = static_cast<io::PlayerLabel>(static_cast<int>(l.label[ju]));
      pf.replaced[ju] = run.replaced[f][ju] ? 1 : 0;
      pf.cue[ju] = static_cast<std::uint8_t>(l.decided_by[ju]);
      pf.scores[4 * ju + 0] = l.continuity[ju];
      pf.scores[4 * ju + 1] = l.range_of_motion[ju];
      pf.scores[4 * ju + 2] = l.interference[ju];
      pf.scores[4 * ju + 3] = l.sensor[ju];
    }
  }
  return clip;
}

}  // namespace posegraft_examples
