// posegraft/tools/states_csv.hpp -- the sensor-state and label tables of posegraft-repair
// (setup time).
//
// STATES.csv (input): header `frame,joint,state`; one row per (0-based motion-frame
// index, joint name) that the sensor did NOT track; state is `inferred` or
// `missing`. A joint-frame without a row is tracked. Rows may come in any order; a
// joint-frame given twice, an unknown joint, a frame outside the motion, a bad state
// word or a wrong column count is an error naming file:line.
//
// LABELS.csv (output): header `frame,joint,label`; one row per frame per joint, in
// frame then joint order; label is `confident`, `low` or `missing`.
//
// Thread safety: free functions on values; safe to call concurrently.
#pragma once

#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <array>
#include <string>
#include <string_view>
#include <vector>

namespace posegraft::io {

using JointStates = std::array<JointState, kMaxJoints>;

/// Per frame, the state of every joint of `skeleton` (tracked where no row says otherwise).
std::vector<JointStates> parse_states_csv(std::string_view text, const std::string& name, const Skeleton& skeleton,
                                          int frame_count);
std::vector<JointStates> read_states_csv(const std::string& path, const Skeleton& skeleton, int frame_count);

/// LABELS.csv text: `labels[f][j]` is "confident", "low" or "missing" for joint
/// `joints[k]` (the joints to list, e.g. those with rotation channels).
std::string format_labels_csv(const Skeleton& skeleton, const std::vector<int>& joints,
                              const std::vector<std::array<const char*, kMaxJoints>>& labels);

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline std::vector<JointStates> parse_states_csv(std::string_view text, const std::string& name,
                                                 const Skeleton& skeleton, int frame_count) {
  JointStates tracked;
  tracked.fill(JointState::tracked);
  std::vector<JointStates> states(static_cast<std::size_t>(frame_count > 0 ? frame_count : 0), tracked);
  std::vector<unsigned char> seen(states.size() * static_cast<std::size_t>(skeleton.joint_count()), 0);
  detail::LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  bool header = false;
  while (lines.next(line)) {
    const long long n = lines.number();
    if (detail::trim(line).empty()) continue;
    detail::split_fields(line, ',', fields);
    if (!header) {
      if (fields.size() != 3 || fields[0] != "frame" || fields[1] != "joint" || fields[2] != "state")
        throw Error(name, n, "expected the header 'frame,joint,state', got " + detail::quote(line));
      header = true;
      continue;
    }
    if (fields.size() != 3)
      throw Error(name, n, "expected 3 fields (frame,joint,state), got " + std::to_string(fields.size()));
    unsigned long long frame = 0;
    bool overflow = false;
    if (!detail::parse_uint(fields[0].data(), fields[0].data() + fields[0].size(), frame, overflow) || overflow)
      throw Error(name, n, "field 'frame': expected a non-negative integer, got " + detail::quote(fields[0]));
    if (frame >= states.size())
      throw Error(name, n, "field 'frame': " + std::to_string(frame) + " is outside the motion (" +
                               std::to_string(frame_count) + " frames)");
    const int joint = skeleton.find(std::string(fields[1]));
    if (joint < 0) throw Error(name, n, "field 'joint': no joint named " + detail::quote(fields[1]));
    JointState state;
    if (fields[2] == "inferred") {
      state = JointState::inferred;
    } else if (fields[2] == "missing") {
      state = JointState::missing;
    } else {
      throw Error(name, n, "field 'state': expected 'inferred' or 'missing', got " + detail::quote(fields[2]));
    }
    unsigned char& s = seen[frame * static_cast<std::size_t>(skeleton.joint_count()) + static_cast<std::size_t>(joint)];
    if (s) throw Error(name, n, "joint " + detail::quote(fields[1]) + " of frame " + std::to_string(frame) + " is given twice");
    s = 1;
    states[frame][static_cast<std::size_t>(joint)] = state;
  }
  if (!header) throw Error(name, 0, "empty file: expected the header 'frame,joint,state'");
  return states;
}

inline std::vector<JointStates> read_states_csv(const std::string& path, const Skeleton& skeleton, int frame_count) {
  return parse_states_csv(read_text_file(path), path, skeleton, frame_count);
}

inline std::string format_labels_csv(const Skeleton& skeleton, const std::vector<int>& joints,
                                     const std::vector<std::array<const char*, kMaxJoints>>& labels) {
  std::string out = "frame,joint,label\n";
  out.reserve(labels.size() * joints.size() * 20);
  for (std::size_t f = 0; f < labels.size(); ++f) {
    for (const int j : joints) {
      out += std::to_string(f);
      out += ',';
      out += skeleton.joint_name(j);
      out += ',';
      out += labels[f][static_cast<std::size_t>(j)];
      out += '\n';
    }
  }
  return out;
}

}  // namespace posegraft::io
