// Fuzz target: io::parse_kinect2_csv.
//
// The format has no writer in posegraft (it is a third-party recording format), so
// the round trip goes through a canonical re-emission written here: ticks from
// time_s (the first frame at tick 0), positions in shortest float text, states as
// digits. Accepted input must give finite positions, states in range, a first time
// of 0, times at least 1 ms apart (at most 1000 Hz) and a mean rate of at least 1 Hz,
// and the re-emitted text must read back to exactly the same frames.
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/setup/io/kinect2_csv.hpp>

#include <charconv>
#include <vector>

using namespace posegraft;

namespace {

std::string emit(const std::vector<io::Kinect2Frame>& frames) {
  std::string out;
  char buffer[64];
  for (const io::Kinect2Frame& f : frames) {
    const long long ticks = std::llround(f.time_s * 1e7);
    out += std::to_string(ticks);
    for (int j = 0; j < io::kKinect2JointCount; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      for (int c = 0; c < 3; ++c) {
        const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, f.position_m[ju][c]);
        out += ',';
        out.append(buffer, r.ptr);
      }
      out += ',';
      out += f.state[ju] == JointState::missing ? '0' : f.state[ju] == JointState::inferred ? '1' : '2';
    }
    out += ",\n";
  }
  return out;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string name = "fuzz-input-kinect.csv";
  std::vector<io::Kinect2Frame> first;
  try {
    first = io::parse_kinect2_csv(fuzz::as_text(data, size), name);
  } catch (const Error& e) {
    fuzz::check_rejection(e, name);
    return 0;
  }
  for (std::size_t f = 0; f < first.size(); ++f) {
    const io::Kinect2Frame& k = first[f];
    const std::string at = "frame " + std::to_string(f);
    FUZZ_CHECK(std::isfinite(k.time_s), at + ": time not finite");
    if (f == 0) FUZZ_CHECK(k.time_s == 0.0, at + ": first time is " + fuzz::str(k.time_s) + ", not 0");
    if (f > 0)  // at most 1000 Hz: 10000 ticks apart (the difference of two rounded times)
      FUZZ_CHECK(k.time_s - first[f - 1].time_s >= 1e-3 * (1.0 - 1e-6), at + ": time " + fuzz::str(k.time_s) +
                                                                          " less than 1 ms after the previous " +
                                                                          fuzz::str(first[f - 1].time_s));
    for (int j = 0; j < io::kKinect2JointCount; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      FUZZ_CHECK(fuzz::finite(k.position_m[ju]), at + ": position not finite");
      const auto st = static_cast<int>(k.state[ju]);
      FUZZ_CHECK(st >= 0 && st <= 2, at + ": state out of range");
    }
  }
  if (first.size() > 1)  // a mean rate of at least 1 Hz
    FUZZ_CHECK(first.back().time_s <= static_cast<double>(first.size() - 1),
               std::to_string(first.size()) + " frames over " + fuzz::str(first.back().time_s) + " s: below 1 Hz");
  std::vector<io::Kinect2Frame> second;
  try {
    second = io::parse_kinect2_csv(emit(first), "rewritten-kinect.csv");
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("re-emitted frames rejected: ") + e.what());
  }
  FUZZ_CHECK(first.size() == second.size(), "round trip changed the frame count");
  for (std::size_t f = 0; f < first.size(); ++f) {
    const std::string at = "round trip, frame " + std::to_string(f) + ": ";
    FUZZ_CHECK(fuzz::same_bits(first[f].time_s, second[f].time_s),
               at + "time " + fuzz::str(first[f].time_s) + " -> " + fuzz::str(second[f].time_s));
    for (int j = 0; j < io::kKinect2JointCount; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      FUZZ_CHECK(fuzz::same_bits(first[f].position_m[ju], second[f].position_m[ju]), at + "position changed");
      FUZZ_CHECK(first[f].state[ju] == second[f].state[ju], at + "state changed");
    }
  }
  return 0;
}
