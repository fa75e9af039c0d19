// Fuzz target: io::parse_states_csv (posegraft-repair's STATES.csv), against the CMU
// skeleton and a motion of 40 frames.
//
// The table has no writer in posegraft (LABELS.csv is a different table), so the
// round trip goes through a canonical re-emission written here: one row per
// non-tracked joint-frame, in frame then joint order. Accepted input must give one
// state array per motion frame with states in range and the re-emitted text must
// read back to exactly the same states.
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/tools/states_csv.hpp>

#include <vector>

using namespace posegraft;

namespace {

constexpr int kFrames = 40;

std::string emit(const Skeleton& s, const std::vector<io::JointStates>& states) {
  std::string out = "frame,joint,state\n";
  for (std::size_t f = 0; f < states.size(); ++f)
    for (int j = 0; j < s.joint_count(); ++j) {
      const JointState st = states[f][static_cast<std::size_t>(j)];
      if (st == JointState::tracked) continue;
      out += std::to_string(f) + "," + s.joint_name(j) + "," + (st == JointState::missing ? "missing" : "inferred") + "\n";
    }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Skeleton& s = fuzz::cmu_skeleton();
  const std::string name = "fuzz-STATES.csv";
  std::vector<io::JointStates> first;
  try {
    first = io::parse_states_csv(fuzz::as_text(data, size), name, s, kFrames);
  } catch (const Error& e) {
    fuzz::check_rejection(e, name);
    return 0;
  }
  FUZZ_CHECK(first.size() == static_cast<std::size_t>(kFrames), "got " + std::to_string(first.size()) + " frames");
  for (const io::JointStates& f : first)
    for (int j = 0; j < kMaxJoints; ++j) {
      const auto st = static_cast<int>(f[static_cast<std::size_t>(j)]);
      FUZZ_CHECK(st >= 0 && st <= 2, "state out of range");
      if (j >= s.joint_count()) FUZZ_CHECK(st == 0, "a joint beyond the skeleton is not tracked");
    }
  std::vector<io::JointStates> second;
  try {
    second = io::parse_states_csv(emit(s, first), "rewritten-STATES.csv", s, kFrames);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("re-emitted states rejected: ") + e.what());
  }
  FUZZ_CHECK(first == second, "round trip changed the states");
  return 0;
}
