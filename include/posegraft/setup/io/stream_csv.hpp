// posegraft/setup/io/stream_csv.hpp -- the stream CSV format: recorded sensor input and
// pipeline output, one row per frame per joint (setup time).
//
// Format (full specification with an example in docs/formats.md#stream-csv):
//
//   # optional comment lines start with '#'; blank lines are ignored
//   frame,time_s,joint,state,qw,qx,qy,qz,px,py,pz,confidence
//   0,0,SpineBase,tracked,1,0,0,0,0.011,0.93,2.69,
//   ...
//
//   * The header line is required; it names the columns (any order). Required:
//     frame, time_s, joint, state, qw, qx, qy, qz. Optional: px, py, pz (all three
//     or none) and confidence.
//   * frame: non-negative integer; the rows of one frame are consecutive and frame
//     numbers strictly increase (gaps are allowed: a sensor may drop frames).
//     Every frame has exactly one row per skeleton joint, in any order.
//   * time_s: seconds, the same on every row of a frame, strictly increasing.
//   * joint: a joint name of the skeleton the file is read with.
//   * state: tracked | inferred | missing (posegraft::JointState).
//   * qw,qx,qy,qz: the joint's LOCAL rotation (relative to its parent; identity =
//     the skeleton's rest pose), Hamilton convention, scalar first. Must be finite
//     and of unit length within kStreamCsvUnitTolerance (|1 - |q|| <= 1e-3, loose
//     enough for 4-decimal files); normalised when off by more than float noise.
//     Rows of missing joints must hold a valid quaternion too (the writer puts
//     identity there when the frame's value is not one): the value is meaningless,
//     but the file stays checkable. The root row's position also fixes the root:
//     when has_positions, the writer writes Frame::position_m[0] for it.
//   * px,py,pz: the joint's GLOBAL position in metres (Frame::position_m, sets
//     Frame::has_positions). The root row's position is also the pose's root
//     placement: the reader sets pose.root_translation_m = p_root - skeleton.offset(0),
//     exactly what forward_kinematics needs to put the root joint at p_root.
//   * confidence: sensor confidence in [0,1]; an empty field = none (kNoConfidence).
//
// Errors: posegraft::Error "file:line: field 'name' (column k): what was expected".
//
// Thread safety: free functions on values; safe to call concurrently.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <array>
#include <cctype>
#include <cmath>
#include <string>
#include <string_view>
#include <vector>

namespace posegraft::io {

/// Largest accepted |1 - |q|| of a quaternion in a stream CSV.
inline constexpr float kStreamCsvUnitTolerance = 1e-3f;

/// "tracked", "inferred", "missing".
const char* to_string(JointState state) noexcept;
/// Parses a state word (case-insensitive); false when it is none of the three.
bool parse_joint_state(std::string_view word, JointState& state) noexcept;

/// Whether the writer emits an optional column group.
enum class CsvColumns : std::uint8_t {
  automatic = 0,  ///< positions: when any frame has_positions or translates its root; confidence: when any is given
  always = 1,
  never = 2,
};

struct StreamCsvWriteOptions {
  CsvColumns positions = CsvColumns::automatic;
  CsvColumns confidence = CsvColumns::automatic;
};

/// Reads a stream CSV for `skeleton`. Throws posegraft::Error naming file, line, field.
std::vector<Frame> read_stream_csv(const std::string& path, const Skeleton& skeleton);
/// Parses stream CSV text; `name` stands for the file in messages.
std::vector<Frame> parse_stream_csv(std::string_view text, const std::string& name, const Skeleton& skeleton);

/// Stream CSV text of `frames`: frame numbers 0..n-1, rows in skeleton joint order,
/// numbers in the shortest form that reads back to the same float (double for
/// time). When positions are written for a frame without has_positions, they are
/// the forward-kinematics positions of its pose. Throws posegraft::Error when a
/// frame does not fit the skeleton, times do not strictly increase, a non-missing
/// joint's quaternion is not unit, a value is not finite, a confidence is outside
/// [0,1], a joint name contains ',' or starts with '#', or a root translation must
/// be dropped because positions are CsvColumns::never.
std::string format_stream_csv(const Skeleton& skeleton, const std::vector<Frame>& frames,
                              const StreamCsvWriteOptions& options = {});
/// format_stream_csv written atomically (temporary file + rename).
void write_stream_csv(const std::string& path, const Skeleton& skeleton, const std::vector<Frame>& frames,
                      const StreamCsvWriteOptions& options = {});

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(JointState state) noexcept {
  switch (state) {
    case JointState::tracked: return "tracked";
    case JointState::inferred: return "inferred";
    case JointState::missing: return "missing";
  }
  return "?";
}

inline bool parse_joint_state(std::string_view word, JointState& state) noexcept {
  const auto is = [&](const char* w) { return detail::iequals(word, w); };
  if (is("tracked")) state = JointState::tracked;
  else if (is("inferred")) state = JointState::inferred;
  else if (is("missing")) state = JointState::missing;
  else return false;
  return true;
}

namespace detail {

enum StreamColumn : int { c_frame = 0, c_time, c_joint, c_state, c_qw, c_qx, c_qy, c_qz, c_px, c_py, c_pz, c_confidence, c_count };

inline const char* stream_column_name(int c) noexcept {
  static constexpr const char* names[c_count] = {"frame", "time_s", "joint", "state", "qw", "qx",
                                                 "qy",    "qz",     "px",    "py",    "pz", "confidence"};
  return names[c];
}

inline void append_shortest(std::string& out, float v) {
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, v);
  out.append(buffer, r.ptr);
}

inline void append_shortest(std::string& out, double v) {
  char buffer[64];
  const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, v);
  out.append(buffer, r.ptr);
}

}  // namespace detail

/// Memory bound of the reader: the frames read from a text of S bytes take at most
/// kStreamCsvMemoryFactor x S + kStreamCsvMemoryAllowanceBytes (a Frame is a few KB
/// whatever the joint count, while a small skeleton's frame takes a few rows in the file);
/// a file with more frames than that is refused at the line of the first frame beyond.
/// The same bound as the BVH reader's (docs/formats.md).
inline constexpr unsigned long long kStreamCsvMemoryFactor = 16;
inline constexpr unsigned long long kStreamCsvMemoryAllowanceBytes = 64ULL << 20;

inline std::vector<Frame> parse_stream_csv(std::string_view text, const std::string& name, const Skeleton& skeleton) {
  using namespace detail;
  const unsigned long long frame_budget =
      (kStreamCsvMemoryFactor * static_cast<unsigned long long>(text.size()) + kStreamCsvMemoryAllowanceBytes) / sizeof(Frame);
  const int joint_count = skeleton.joint_count();
  if (joint_count == 0) throw Error(name, 0, "stream CSV: the skeleton has no joints");
  LineReader lines(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  const auto skippable = [](std::string_view l) {
    const std::string_view t = trim(l);
    return t.empty() || t.front() == '#';
  };

  // Header.
  bool have_header = false;
  while (lines.next(line)) {
    if (skippable(line)) continue;
    have_header = true;
    break;
  }
  if (!have_header)
    throw Error(name, lines.number() > 0 ? lines.number() : 1,
                "no header line: expected 'frame,time_s,joint,state,qw,qx,qy,qz' (+ optional px,py,pz and confidence)");
  const long long header_line = lines.number();
  std::array<int, c_count> column;
  column.fill(-1);
  split_fields(line, ',', fields);
  const int field_count = static_cast<int>(fields.size());
  for (int k = 0; k < field_count; ++k) {
    int kind = -1;
    for (int c = 0; c < c_count; ++c)
      if (iequals(fields[static_cast<std::size_t>(k)], stream_column_name(c))) kind = c;
    if (kind < 0)
      throw Error(name, header_line,
                  "header column " + std::to_string(k + 1) + ": unknown column " + quote(fields[static_cast<std::size_t>(k)]) +
                      " (expected frame, time_s, joint, state, qw, qx, qy, qz, px, py, pz, confidence)");
    if (column[static_cast<std::size_t>(kind)] >= 0)
      throw Error(name, header_line, std::string("header column ") + std::to_string(k + 1) + ": column '" +
                                         stream_column_name(kind) + "' appears twice");
    column[static_cast<std::size_t>(kind)] = k;
  }
  for (int c = c_frame; c <= c_qz; ++c)
    if (column[static_cast<std::size_t>(c)] < 0)
      throw Error(name, header_line, std::string("header: required column '") + stream_column_name(c) + "' is missing");
  const bool has_positions = column[c_px] >= 0 || column[c_py] >= 0 || column[c_pz] >= 0;
  if (has_positions && (column[c_px] < 0 || column[c_py] < 0 || column[c_pz] < 0))
    throw Error(name, header_line, "header: position columns must be px, py and pz together");
  const bool has_confidence = column[c_confidence] >= 0;

  std::vector<Frame> frames;
  Frame current;
  bool in_frame = false;
  unsigned long long frame_number = 0;
  std::array<bool, kMaxJoints> seen{};
  int rows_in_frame = 0;
  long long last_row_line = 0;

  const auto field = [&](int c) { return fields[static_cast<std::size_t>(column[static_cast<std::size_t>(c)])]; };
  const auto fail = [&](int c, const std::string& problem) -> void {
    throw Error(name, lines.number(),
                std::string("field '") + stream_column_name(c) + "' (column " +
                    std::to_string(column[static_cast<std::size_t>(c)] + 1) + "): " + problem);
  };
  const auto number = [&](int c) {
    const std::string_view t = field(c);
    double v = 0.0;
    if (!parse_double(t.data(), t.data() + t.size(), v)) fail(c, "expected a number, found " + quote(t));
    if (!std::isfinite(v) || std::fabs(v) > 3.0e38) fail(c, "value is not finite (or beyond float range): " + quote(t));
    return v;
  };
  const auto finish = [&]() {
    if (rows_in_frame != joint_count) {
      std::string missing;
      int listed = 0;
      for (int j = 0; j < joint_count && listed < 5; ++j)
        if (!seen[static_cast<std::size_t>(j)]) {
          missing += (listed++ ? ", " : "") + skeleton.joint_name(j);
        }
      throw Error(name, last_row_line,
                  "frame " + std::to_string(frame_number) + " has " + std::to_string(rows_in_frame) +
                      " joint rows, skeleton '" + skeleton.name() + "' has " + std::to_string(joint_count) +
                      " joints (missing: " + missing + (joint_count - rows_in_frame > 5 ? ", ..." : "") + ")");
    }
    if (has_positions) current.pose.root_translation_m = current.position_m[0] - skeleton.offset(0);
    frames.push_back(current);
  };

  while (lines.next(line)) {
    if (skippable(line)) continue;
    split_fields(line, ',', fields);
    if (static_cast<int>(fields.size()) != field_count)
      throw Error(name, lines.number(),
                  "expected " + std::to_string(field_count) + " fields (the columns of the header at line " +
                      std::to_string(header_line) + "), found " + std::to_string(fields.size()));
    unsigned long long f = 0;
    bool overflow = false;
    {
      const std::string_view t = field(c_frame);
      if (!parse_uint(t.data(), t.data() + t.size(), f, overflow))
        fail(c_frame, "expected a non-negative whole frame number, found " + quote(t));
    }
    const double time = number(c_time);
    if (!in_frame || f != frame_number) {
      if (in_frame) {
        if (f < frame_number)
          fail(c_frame, "frame " + std::to_string(f) + " after frame " + std::to_string(frame_number) +
                            ": frames must be in increasing order, each frame's rows together");
        finish();
        if (!(time > frames.back().time_s))
          fail(c_time, "time " + std::string(quote(field(c_time))) + " of frame " + std::to_string(f) +
                           " does not increase (previous frame at " + std::to_string(frames.back().time_s) + " s)");
      }
      if (frames.size() + 1 > frame_budget)
        fail(c_frame, "frame " + std::to_string(f) + " is frame " + std::to_string(frames.size() + 1) + " of a " +
                          std::to_string(text.size()) + "-byte file: more than " + std::to_string(frame_budget) +
                          " frames (" + std::to_string(sizeof(Frame)) + " bytes each) would take more than " +
                          std::to_string(kStreamCsvMemoryFactor) + " x the file's size + 64 MiB");
      in_frame = true;
      frame_number = f;
      current = Frame(joint_count);
      current.time_s = time;
      current.has_positions = has_positions;
      seen.fill(false);
      rows_in_frame = 0;
    } else if (time != current.time_s) {
      fail(c_time, "time " + std::string(quote(field(c_time))) + " differs from the first row of frame " +
                       std::to_string(f) + " (" + std::to_string(current.time_s) + " s)");
    }
    const std::string_view jname = field(c_joint);
    const int j = skeleton.find(std::string(jname));
    if (j < 0) fail(c_joint, "unknown joint " + quote(jname) + " for skeleton '" + skeleton.name() + "'");
    const auto ju = static_cast<std::size_t>(j);
    if (seen[ju]) fail(c_joint, "joint " + quote(jname) + " appears twice in frame " + std::to_string(f));
    seen[ju] = true;
    ++rows_in_frame;
    last_row_line = lines.number();
    JointState state;
    if (!parse_joint_state(field(c_state), state))
      fail(c_state, "expected tracked, inferred or missing, found " + quote(field(c_state)));
    current.state[ju] = state;
    const glm::quat q = math::quat_wxyz(static_cast<float>(number(c_qw)), static_cast<float>(number(c_qx)),
                                        static_cast<float>(number(c_qy)), static_cast<float>(number(c_qz)));
    if (!math::is_unit(q, kStreamCsvUnitTolerance)) {
      const float n = std::sqrt(math::dot(q, q));
      fail(c_qw, "quaternion (qw,qx,qy,qz) has length " + std::to_string(n) + "; expected unit length within " +
                     std::to_string(kStreamCsvUnitTolerance));
    }
    // Normalise only beyond float noise, so that a file written by posegraft reads
    // back bit for bit.
    const float norm_error = std::fabs(std::sqrt(math::dot(q, q)) - 1.f);
    current.pose.local_rotations[ju] = norm_error > 1e-6f ? math::normalize_or_identity(q) : q;
    if (has_positions)
      current.position_m[ju] = glm::vec3(static_cast<float>(number(c_px)), static_cast<float>(number(c_py)),
                                         static_cast<float>(number(c_pz)));
    if (has_confidence) {
      if (field(c_confidence).empty()) {
        current.confidence[ju] = kNoConfidence;
      } else {
        const double c = number(c_confidence);
        if (!(c >= 0.0 && c <= 1.0)) fail(c_confidence, "expected a confidence in [0,1] or an empty field, found " + quote(field(c_confidence)));
        current.confidence[ju] = static_cast<float>(c);
      }
    }
  }
  if (in_frame) finish();
  return frames;
}

inline std::vector<Frame> read_stream_csv(const std::string& path, const Skeleton& skeleton) {
  const std::string text = read_text_file(path);
  return parse_stream_csv(text, path, skeleton);
}

inline std::string format_stream_csv(const Skeleton& skeleton, const std::vector<Frame>& frames,
                                     const StreamCsvWriteOptions& options) {
  const std::string where = "format_stream_csv";
  const int n = skeleton.joint_count();
  for (int j = 0; j < n; ++j) {
    const std::string& nm = skeleton.joint_name(j);
    if (nm.find(',') != std::string::npos || nm.find('\n') != std::string::npos || detail::trim(nm) != nm ||
        nm.front() == '#')
      throw Error(where, 0, "joint name '" + nm + "' cannot be stored in a CSV field");
  }
  bool any_positions = false, any_translation = false, any_confidence = false;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const Frame& fr = frames[f];
    const std::string at = "frame " + std::to_string(f) + ": ";
    if (fr.joint_count() != n)
      throw Error(where, 0, at + "has " + std::to_string(fr.joint_count()) + " joints, skeleton '" + skeleton.name() +
                                "' has " + std::to_string(n));
    if (!std::isfinite(fr.time_s)) throw Error(where, 0, at + "time is not finite");
    if (f > 0 && !(fr.time_s > frames[f - 1].time_s)) throw Error(where, 0, at + "time does not increase");
    if (!math::is_finite(fr.pose.root_translation_m)) throw Error(where, 0, at + "root translation is not finite");
    any_positions = any_positions || fr.has_positions;
    any_translation = any_translation || fr.pose.root_translation_m != glm::vec3(0.f);
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (fr.state[ju] != JointState::missing && !math::is_unit(fr.pose.local_rotations[ju], kStreamCsvUnitTolerance))
        throw Error(where, 0, at + "joint '" + skeleton.joint_name(j) + "' has a non-unit or non-finite rotation");
      if (fr.has_positions && !math::is_finite(fr.position_m[ju]))
        throw Error(where, 0, at + "joint '" + skeleton.joint_name(j) + "' has a non-finite position");
      const float c = fr.confidence[ju];
      if (c != kNoConfidence) {
        if (!(c >= 0.f && c <= 1.f))
          throw Error(where, 0, at + "joint '" + skeleton.joint_name(j) + "' has confidence " + std::to_string(c) + " outside [0,1]");
        any_confidence = true;
      }
    }
  }
  const bool write_positions =
      options.positions == CsvColumns::always || (options.positions == CsvColumns::automatic && (any_positions || any_translation));
  const bool write_confidence =
      options.confidence == CsvColumns::always || (options.confidence == CsvColumns::automatic && any_confidence);
  if (!write_positions && any_translation)
    throw Error(where, 0, "a frame translates its root but positions are disabled (CsvColumns::never): it would be lost");

  std::string out;
  out.reserve(128 + frames.size() * static_cast<std::size_t>(n) * (write_positions ? 110 : 70));
  out += "# posegraft stream CSV; skeleton '" + skeleton.name() + "', " + std::to_string(n) + " joints\n";
  out += "frame,time_s,joint,state,qw,qx,qy,qz";
  if (write_positions) out += ",px,py,pz";
  if (write_confidence) out += ",confidence";
  out += '\n';
  GlobalPose fk;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const Frame& fr = frames[f];
    const bool computed = write_positions && !fr.has_positions;
    if (computed) forward_kinematics(skeleton, fr.pose, fk);
    const std::string frame_prefix = std::to_string(f) + ",";
    std::string time_text;
    detail::append_shortest(time_text, fr.time_s);
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      out += frame_prefix;
      out += time_text;
      out += ',';
      out += skeleton.joint_name(j);
      out += ',';
      out += to_string(fr.state[ju]);
      glm::quat q = fr.pose.local_rotations[ju];
      if (!math::is_unit(q, kStreamCsvUnitTolerance)) q = math::identity();  // a missing joint's meaningless value
      for (float v : {q.w, q.x, q.y, q.z}) {
        out += ',';
        detail::append_shortest(out, v);
      }
      if (write_positions) {
        const glm::vec3 p = computed ? fk.positions_m[ju] : fr.position_m[ju];
        for (int a = 0; a < 3; ++a) {
          out += ',';
          detail::append_shortest(out, p[a]);
        }
      }
      if (write_confidence) {
        out += ',';
        if (fr.confidence[ju] != kNoConfidence) detail::append_shortest(out, fr.confidence[ju]);
      }
      out += '\n';
    }
  }
  return out;
}

inline void write_stream_csv(const std::string& path, const Skeleton& skeleton, const std::vector<Frame>& frames,
                             const StreamCsvWriteOptions& options) {
  write_text_file_atomic(path, format_stream_csv(skeleton, frames, options));
}

}  // namespace posegraft::io
