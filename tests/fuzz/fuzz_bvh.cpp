// Fuzz target: io::parse_bvh.
//
// Accepted input: the motion is well formed (joint counts, finite unit rotations,
// finite root translations, positive frame time), format_bvh can write it with the
// layout it was read with, and reading that text back gives the same skeleton and
// channels exactly, root translations exactly, rotations within 2e-5 rad (the text
// has 9 significant digits of Euler angles in degrees) and the frame time and extra
// position channels within 1e-8 relative.
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/setup/io/bvh.hpp>

using namespace posegraft;

namespace {

void check_motion(const io::BvhFile& b, const std::string& what) {
  const Motion& m = b.motion;
  const int n = m.skeleton.joint_count();
  FUZZ_CHECK(n >= 1 && n <= kMaxJoints, what + ": joint count " + std::to_string(n));
  FUZZ_CHECK(static_cast<int>(b.layout.channels.size()) == n, what + ": layout channels do not match the skeleton");
  FUZZ_CHECK(plausible_frame_time(m.frame_time_s), what + ": frame time " + fuzz::str(m.frame_time_s) + " outside 1..1000 Hz");
  FUZZ_CHECK(b.layout.unit_scale_m > 0.0 && std::isfinite(b.layout.unit_scale_m), what + ": unit scale");
  const std::size_t extra = static_cast<std::size_t>(b.layout.joint_position_channel_count());
  FUZZ_CHECK(b.layout.joint_position_values.size() == extra * m.frames.size(),
             what + ": joint_position_values has " + std::to_string(b.layout.joint_position_values.size()) + " values");
  for (std::size_t f = 0; f < m.frames.size(); ++f) {
    const Pose& p = m.frames[f];
    FUZZ_CHECK(p.joint_count == n, what + ": frame " + std::to_string(f) + " joint count");
    FUZZ_CHECK(fuzz::finite(p.root_translation_m), what + ": frame " + std::to_string(f) + " root translation not finite");
    for (int j = 0; j < n; ++j) {
      const glm::quat& q = p.local_rotations[static_cast<std::size_t>(j)];
      FUZZ_CHECK(fuzz::finite(q) && std::fabs(fuzz::norm(q) - 1.f) <= 1e-5f,
                 what + ": frame " + std::to_string(f) + " joint " + std::to_string(j) + " rotation not unit");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string name = "fuzz-input.bvh";
  io::BvhFile first;
  try {
    first = io::parse_bvh(fuzz::as_text(data, size), name);
  } catch (const Error& e) {
    fuzz::check_rejection(e, name);
    return 0;
  }
  check_motion(first, "first read");

  std::string text;
  try {
    text = io::format_bvh(first.motion, first.layout);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("format_bvh cannot write what parse_bvh accepted: ") + e.what());
  }
  io::BvhFile second;
  try {
    second = io::parse_bvh(text, "rewritten.bvh");
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("parse_bvh rejects what format_bvh wrote: ") + e.what());
  }
  check_motion(second, "second read");

  const Motion& a = first.motion;
  const Motion& b = second.motion;
  fuzz::check_same_skeleton(a.skeleton, b.skeleton, "round trip");
  FUZZ_CHECK(first.layout.channels == second.layout.channels, "round trip changed the channels");
  FUZZ_CHECK(fuzz::same_bits(first.layout.unit_scale_m, second.layout.unit_scale_m),
             "round trip changed the unit scale: " + fuzz::str(first.layout.unit_scale_m) + " -> " +
                 fuzz::str(second.layout.unit_scale_m));
  FUZZ_CHECK(fuzz::close(a.frame_time_s, b.frame_time_s, 1e-8),
             "round trip changed the frame time: " + fuzz::str(a.frame_time_s) + " -> " + fuzz::str(b.frame_time_s));
  FUZZ_CHECK(a.frames.size() == b.frames.size(), "round trip changed the frame count");
  const std::vector<double>& xa = first.layout.joint_position_values;
  const std::vector<double>& xb = second.layout.joint_position_values;
  FUZZ_CHECK(xa.size() == xb.size(), "round trip changed the number of joint position values");
  for (std::size_t i = 0; i < xa.size(); ++i)
    FUZZ_CHECK(fuzz::close(xa[i], xb[i], 1e-8, 1e-300), "round trip changed joint position value " + std::to_string(i) + ": " +
                                                           fuzz::str(xa[i]) + " -> " + fuzz::str(xb[i]));
  for (std::size_t f = 0; f < a.frames.size(); ++f) {
    const Pose& p = a.frames[f];
    const Pose& q = b.frames[f];
    FUZZ_CHECK(fuzz::same_bits(p.root_translation_m, q.root_translation_m),
               "round trip changed the root translation of frame " + std::to_string(f));
    for (int j = 0; j < p.joint_count; ++j) {
      const double angle = fuzz::angle_between(p.local_rotations[static_cast<std::size_t>(j)], q.local_rotations[static_cast<std::size_t>(j)]);
      FUZZ_CHECK(angle <= 2e-5, "round trip rotated joint " + std::to_string(j) + " of frame " + std::to_string(f) + " by " +
                                    fuzz::str(angle) + " rad");
    }
  }
  return 0;
}
