// Fuzz target: io::parse_stream_csv, against the CMU skeleton (43 joints) and the
// Kinect v2 layout (25 joints).
//
// Accepted input: every frame has the skeleton's joint count, strictly increasing
// finite times, unit rotations, finite positions, confidences in [0,1] or none; and
// format_stream_csv -> parse_stream_csv gives back exactly the same frames (the
// format promises bit-exact round trips: shortest float/double text).
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/setup/io/stream_csv.hpp>

#include <vector>

using namespace posegraft;

namespace {

void check_frames(const Skeleton& s, const std::vector<Frame>& frames, const std::string& what) {
  const int n = s.joint_count();
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const Frame& fr = frames[f];
    const std::string at = what + ": frame " + std::to_string(f);
    FUZZ_CHECK(fr.joint_count() == n, at + " joint count " + std::to_string(fr.joint_count()));
    FUZZ_CHECK(std::isfinite(fr.time_s), at + " time not finite");
    if (f > 0) FUZZ_CHECK(fr.time_s > frames[f - 1].time_s, at + " time does not increase");
    FUZZ_CHECK(fuzz::finite(fr.pose.root_translation_m), at + " root translation not finite");
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const glm::quat& q = fr.pose.local_rotations[ju];
      FUZZ_CHECK(fuzz::finite(q) && std::fabs(fuzz::norm(q) - 1.f) <= 1e-5f, at + " joint " + std::to_string(j) + " rotation not unit");
      if (fr.has_positions) FUZZ_CHECK(fuzz::finite(fr.position_m[ju]), at + " position not finite");
      const float c = fr.confidence[ju];
      FUZZ_CHECK(c == kNoConfidence || (c >= 0.f && c <= 1.f), at + " confidence " + fuzz::str(c));
      const auto st = static_cast<int>(fr.state[ju]);
      FUZZ_CHECK(st >= 0 && st <= 2, at + " state out of range");
    }
  }
}

void check_one(const Skeleton& s, std::string_view text) {
  const std::string name = "fuzz-input-" + s.name() + ".csv";
  std::vector<Frame> first;
  try {
    first = io::parse_stream_csv(text, name, s);
  } catch (const Error& e) {
    fuzz::check_rejection(e, name);
    return;
  }
  check_frames(s, first, "first read");
  std::string written;
  try {
    written = io::format_stream_csv(s, first);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("format_stream_csv cannot write what parse_stream_csv accepted: ") + e.what());
  }
  std::vector<Frame> second;
  try {
    second = io::parse_stream_csv(written, "rewritten.csv", s);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("parse_stream_csv rejects what format_stream_csv wrote: ") + e.what());
  }
  FUZZ_CHECK(first.size() == second.size(), "round trip changed the frame count");
  for (std::size_t f = 0; f < first.size(); ++f) {
    const Frame& a = first[f];
    const Frame& b = second[f];
    const std::string at = "round trip, frame " + std::to_string(f) + ": ";
    FUZZ_CHECK(fuzz::same_bits(a.time_s, b.time_s), at + "time " + fuzz::str(a.time_s) + " -> " + fuzz::str(b.time_s));
    FUZZ_CHECK(a.has_positions == b.has_positions, at + "has_positions changed");
    FUZZ_CHECK(fuzz::same_bits(a.pose.root_translation_m, b.pose.root_translation_m), at + "root translation changed");
    for (int j = 0; j < s.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const std::string jat = at + "joint " + s.joint_name(j) + ": ";
      FUZZ_CHECK(a.state[ju] == b.state[ju], jat + "state changed");
      FUZZ_CHECK(fuzz::same_bits(a.pose.local_rotations[ju], b.pose.local_rotations[ju]), jat + "rotation changed");
      if (a.has_positions) FUZZ_CHECK(fuzz::same_bits(a.position_m[ju], b.position_m[ju]), jat + "position changed");
      FUZZ_CHECK(fuzz::same_bits(a.confidence[ju], b.confidence[ju]), jat + "confidence changed");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text = fuzz::as_text(data, size);
  check_one(fuzz::cmu_skeleton(), text);
  check_one(fuzz::kinect_v2_skeleton(), text);
  return 0;
}
