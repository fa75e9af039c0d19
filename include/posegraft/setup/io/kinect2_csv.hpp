// posegraft/setup/io/kinect2_csv.hpp -- reader for Kinect v2 body-tracker CSV recordings
// (the format of microsoft/LabanotationSuite's KinectReader; setup time).
//
// Format: one line per frame, no header, comma separated, a trailing comma:
//   ticks, then 25 x (X, Y, Z, TrackingState)   -> 101 values, 102 fields
//   * ticks: timestamp in 100-ns Kinect ticks; only differences matter. Must
//     increase by at least 10000 ticks (1 ms: at most 1000 Hz) from line to line,
//     stay within 2^50 ticks (3.5 years) of the first line, and the mean rate
//     over the file must be at least 1 Hz (kMinFrameRateHz, kMaxFrameRateHz).
//   * joints in Kinect v2 JointType order (SpineBase 0 ... ThumbRight 24; names in
//     kKinect2JointNames, the same as layouts::kinect_v2(), whose
//     JointDesc::source_index is this order).
//   * X, Y, Z: metres in Kinect CAMERA space: origin at the sensor, +Z away from
//     the sensor, +Y up, +X to the sensor's left -- so a person facing the sensor
//     has their left side at -X. This is not posegraft's body frame; the reader
//     does not transform the positions.
//   * TrackingState: 0 NotTracked -> JointState::missing, 1 Inferred ->
//     JointState::inferred, 2 Tracked -> JointState::tracked.
// The trailing comma is optional; blank lines are ignored; LF or CRLF.
// One person per file (the format has no body id): a torso that jumps between two
// places from line to line is refused (kKinect2MaxTorsoJump_m).
//
// Errors: posegraft::Error "file:line: field N (what): what was expected".
//
// Thread safety: free functions on values; safe to call concurrently.
#pragma once

#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <glm/glm.hpp>

#include <array>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

namespace posegraft::io {

inline constexpr int kKinect2JointCount = 25;
/// Consecutive timestamps at least 1 ms (10000 ticks) apart: at most kMaxFrameRateHz.
inline constexpr long long kKinect2MinTickSpacing = 10000;
/// One person per file: the format carries no body id, so a file holding two people
/// (a recorder writing every tracked body, or one that switched bodies) cannot be
/// split. It shows as a torso (mean of the SpineBase, SpineMid and SpineShoulder rows
/// that are not NotTracked) moving more than kKinect2MaxTorsoJump_m and faster than
/// kKinect2MaxTorsoSpeed_m_s between consecutive lines; such a file is refused. (The
/// four sample recordings move their torso at most 0.047 m and 1.4 m/s per frame.)
inline constexpr double kKinect2MaxTorsoJump_m = 0.5;
inline constexpr double kKinect2MaxTorsoSpeed_m_s = 10.0;

/// Kinect v2 JointType names, in JointType order.
inline constexpr std::array<const char*, kKinect2JointCount> kKinect2JointNames = {
    "SpineBase",  "SpineMid",   "Neck",      "Head",      "ShoulderLeft", "ElbowLeft",     "WristLeft",
    "HandLeft",   "ShoulderRight", "ElbowRight", "WristRight", "HandRight",  "HipLeft",       "KneeLeft",
    "AnkleLeft",  "FootLeft",   "HipRight",  "KneeRight", "AnkleRight",   "FootRight",     "SpineShoulder",
    "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight"};

/// One recorded Kinect v2 body frame.
struct Kinect2Frame {
  /// Seconds since the first frame of the file (0 for the first frame).
  double time_s = 0.0;
  /// Joint positions in Kinect camera space, metres, JointType order.
  std::array<glm::vec3, kKinect2JointCount> position_m{};
  /// Tracking state per joint, JointType order.
  std::array<JointState, kKinect2JointCount> state{};
};

/// Reads a Kinect v2 CSV recording. Throws posegraft::Error naming file, line, field.
std::vector<Kinect2Frame> read_kinect2_csv(const std::string& path);
/// Parses Kinect v2 CSV text; `name` stands for the file in messages.
std::vector<Kinect2Frame> parse_kinect2_csv(std::string_view text, const std::string& name);

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline std::vector<Kinect2Frame> parse_kinect2_csv(std::string_view text, const std::string& name) {
  using namespace detail;
  constexpr int values = 1 + 4 * kKinect2JointCount;
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  std::vector<Kinect2Frame> frames;
  long long first_ticks = 0, previous_ticks = 0, last_line = 0;
  const auto describe = [](int k) {  // k: 0-based field index
    if (k == 0) return std::string("field 1 (timestamp)");
    const int j = (k - 1) / 4, c = (k - 1) % 4;
    static constexpr const char* what[4] = {"X", "Y", "Z", "TrackingState"};
    return "field " + std::to_string(k + 1) + " (" + kKinect2JointNames[static_cast<std::size_t>(j)] + " " + what[c] + ")";
  };
  while (lines.next(line)) {
    if (trim(line).empty()) continue;
    split_fields(line, ',', fields);
    if (static_cast<int>(fields.size()) == values + 1 && fields.back().empty()) fields.pop_back();  // trailing comma
    if (static_cast<int>(fields.size()) != values)
      throw Error(name, lines.number(),
                  "expected " + std::to_string(values) + " values (timestamp + 25 joints x X,Y,Z,TrackingState), found " +
                      std::to_string(fields.size()));
    const auto fail = [&](int k, const std::string& problem) {
      throw Error(name, lines.number(), describe(k) + ": " + problem);
    };
    Kinect2Frame frame;
    unsigned long long ticks = 0;
    bool overflow = false;
    if (!parse_uint(fields[0].data(), fields[0].data() + fields[0].size(), ticks, overflow) || ticks > (1ULL << 62))
      fail(0, "expected a non-negative whole number of 100-ns ticks, found " + quote(fields[0]));
    const auto t = static_cast<long long>(ticks);
    if (frames.empty()) {
      first_ticks = t;
    } else if (t <= previous_ticks) {
      fail(0, "timestamp " + std::string(fields[0]) + " does not increase (previous line: " + std::to_string(previous_ticks) +
                  (t == previous_ticks ? "; two bodies of one frame? this format has no body id: one person per file)" : ")"));
    } else if (t - previous_ticks < kKinect2MinTickSpacing) {
      fail(0, "timestamp " + std::string(fields[0]) + " is only " + std::to_string(t - previous_ticks) +
                  " ticks after the previous line's: a frame rate above 1000 Hz (a Kinect v2 delivers 30 Hz, at "
                  "least 10000 ticks = 1 ms apart expected)");
    }
    // Times are seconds since the first frame, in double: beyond 2^50 ticks (3.5 years)
    // consecutive ticks could round to the same time (fuzzing finding,
    // tests/fuzz/corpus/kinect2_csv/seed-bad_ticks_span.csv), so such a span is no recording.
    if (t - first_ticks >= (1LL << 50))
      fail(0, "timestamp " + std::string(fields[0]) + " is more than 2^50 ticks (3.5 years) after the first frame (" +
                  std::to_string(first_ticks) + ")");
    previous_ticks = t;
    frame.time_s = static_cast<double>(t - first_ticks) * 1e-7;
    for (int j = 0; j < kKinect2JointCount; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      for (int c = 0; c < 3; ++c) {
        const int k = 1 + 4 * j + c;
        const std::string_view f = fields[static_cast<std::size_t>(k)];
        double v = 0.0;
        if (!parse_double(f.data(), f.data() + f.size(), v)) fail(k, "expected a number (metres), found " + quote(f));
        if (!std::isfinite(v) || std::fabs(v) > 1e6) fail(k, "value is not finite or absurd: " + quote(f));
        frame.position_m[ju][c] = static_cast<float>(v);
      }
      const int k = 4 + 4 * j;
      const std::string_view f = fields[static_cast<std::size_t>(k)];
      if (f == "0") frame.state[ju] = JointState::missing;
      else if (f == "1") frame.state[ju] = JointState::inferred;
      else if (f == "2") frame.state[ju] = JointState::tracked;
      else fail(k, "expected a tracking state 0 (not tracked), 1 (inferred) or 2 (tracked), found " + quote(f));
    }
    if (!frames.empty()) {
      glm::vec3 now(0.f), before(0.f);
      int n = 0;
      for (const std::size_t j : {std::size_t(0), std::size_t(1), std::size_t(20)}) {  // SpineBase, SpineMid, SpineShoulder
        if (frame.state[j] == JointState::missing || frames.back().state[j] == JointState::missing) continue;
        now += frame.position_m[j];
        before += frames.back().position_m[j];
        ++n;
      }
      if (n > 0) {
        const double jump_m = glm::length(now - before) / static_cast<double>(n);
        const double dt_s = frame.time_s - frames.back().time_s;
        if (jump_m > kKinect2MaxTorsoJump_m && jump_m > kKinect2MaxTorsoSpeed_m_s * dt_s) {
          std::string m = "the torso is ";
          append_number(m, jump_m, 3);
          m += " m from the previous line's, ";
          append_number(m, dt_s, 3);
          m += " s later: two people in one file (interleaved, or the tracker switched bodies); this format has no "
               "body id to split them by, so cut the recording per person";
          throw Error(name, lines.number(), m);
        }
      }
    }
    frames.push_back(frame);
    last_line = lines.number();
  }
  // The mean rate (what posegraft-repair resamples its database to) at least 1 Hz.
  if (frames.size() > 1 && frames.back().time_s > static_cast<double>(frames.size() - 1) / kMinFrameRateHz) {
    std::string m = std::to_string(frames.size()) + " frames over ";
    append_number(m, frames.back().time_s, 6);
    m += " s: a mean frame rate below 1 Hz (expected 1 to 1000 Hz; a Kinect v2 delivers 30 Hz)";
    throw Error(name, last_line, m);
  }
  return frames;
}

inline std::vector<Kinect2Frame> read_kinect2_csv(const std::string& path) {
  const std::string text = read_text_file(path);
  return parse_kinect2_csv(text, path);
}

}  // namespace posegraft::io
