// posegraft/setup/io/bvh.hpp -- Biovision Hierarchy (BVH) reader and writer (setup time).
//
// Reading gives a Motion (skeleton + poses, offsets and root translation in metres)
// and a BvhLayout: the per-joint channel lists, the unit scale and anything else
// needed to write the same hierarchy back. Conventions (details in docs/formats.md):
//
//   * Channels: any subset of Xposition Yposition Zposition Xrotation Yrotation
//     Zrotation per joint, each at most once, in any order (so any of the 6
//     rotation orders; joints may have fewer than three rotation axes).
//   * Rotation: local = R(first listed rotation axis) * R(second) * R(third),
//     degrees, column vectors; composed in double, stored as a unit glm::quat.
//   * Root position channels become Pose::root_translation_m (scaled to metres);
//     FK places the root at root_translation_m + OFFSET, i.e. the file's channel
//     values are added to the root OFFSET (CMU roots have OFFSET 0 0 0).
//   * Position channels on non-root joints: forward kinematics ignores them (a
//     posegraft skeleton has rigid bones: the rest OFFSET is used in every frame).
//     Their values are kept, in file units, in BvhLayout::joint_position_values so
//     that writing reproduces the file.
//   * End Site -> JointDesc::has_end_site / end_site_m (at most one per joint).
//   * Units: BvhReadOptions::unit_scale_m metres per file unit; 0 = automatic from
//     the largest extent of the rest figure (all channels zero, end sites included):
//     <= 3 units -> metres (1), <= 300 -> centimetres (0.01), more -> millimetres
//     (0.001). CMU files are centimetres.
//   * Line endings: LF, CRLF or mixed; a UTF-8 byte order mark is skipped.
//     Keywords are matched case-insensitively ("End site" is accepted).
//   * Mirror twins are derived from joint names (lShldr/rShldr, LeftArm/RightArm,
//     leftEye/rightEye, Hand_L/Hand_R, L_Hand/R_Hand, ...); unmatched joints are
//     on the midline.
//
// Errors: every problem throws posegraft::Error "file:line: what was expected",
// before anything is returned (never a partial read). Sizes announced by the
// file (Frames:, CHANNELS) are checked against the bytes actually present
// before anything is allocated.
//
// Thread safety: free functions on values; safe to call concurrently.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

namespace posegraft::io {

enum class BvhChannel : std::uint8_t { x_position = 0, y_position, z_position, x_rotation, y_rotation, z_rotation };

/// "Xposition", ..., "Zrotation".
const char* to_string(BvhChannel) noexcept;
inline bool is_rotation(BvhChannel c) noexcept { return c >= BvhChannel::x_rotation; }
/// 0 = X, 1 = Y, 2 = Z.
inline int channel_axis(BvhChannel c) noexcept { return static_cast<int>(c) % 3; }

struct BvhReadOptions {
  /// Metres per file unit; 0 = automatic (see the header comment; CMU cm -> 0.01).
  double unit_scale_m = 0.0;
  /// Derive left/right mirror twins from the joint names.
  bool derive_mirrors = true;
};

/// What is needed to write a Motion back as the same BVH hierarchy.
struct BvhLayout {
  /// Per skeleton joint, its CHANNELS in file order.
  std::vector<std::vector<BvhChannel>> channels;
  /// Metres per file unit used for OFFSETs and position channels when writing.
  double unit_scale_m = 0.01;
  /// Values of the position channels of NON-root joints, in file units, frame-major:
  /// per frame, for each non-root joint with position channels (in joint order),
  /// its position values in channel order. Empty when no such channel exists.
  /// When its size does not match the motion being written, the writer writes each
  /// such joint at its rest OFFSET instead.
  std::vector<double> joint_position_values;

  /// Total channels per motion line.
  int channel_count() const noexcept;
  /// Position channels on non-root joints, per frame.
  int joint_position_channel_count() const noexcept;
};

struct BvhFile {
  Motion motion;     ///< offsets and root translation in metres
  BvhLayout layout;
};

/// Reads a BVH file. Throws posegraft::Error naming file, line and what was expected.
BvhFile read_bvh(const std::string& path, const BvhReadOptions& options = {});
/// Parses BVH text; `name` is used as the file name in error messages and as Motion::source.
BvhFile parse_bvh(std::string_view text, const std::string& name, const BvhReadOptions& options = {});

/// Memory bound of the reader: the frames of a file of S bytes take at most
/// kBvhMemoryFactor x S + kBvhMemoryAllowanceBytes (every frame is a fixed-size Pose of
/// about 1 KB, however few channels it has in the file); a `Frames:` count beyond that
/// is refused before anything is allocated. A frame of C values needs at least 2C bytes
/// of the file, so skeletons of 44 or more channels never reach the bound (CMU files
/// have 96 or more); any file may hold 64k frames.
inline constexpr unsigned long long kBvhMemoryFactor = 16;
inline constexpr unsigned long long kBvhMemoryAllowanceBytes = 64ULL << 20;

/// Root: Xposition Yposition Zposition Zrotation Xrotation Yrotation; every other
/// joint: Zrotation Xrotation Yrotation; centimetres (the most common BVH habit).
BvhLayout default_bvh_layout(const Skeleton& skeleton);

/// BVH text of `motion` in `layout`. Joints are written depth first (children in
/// index order), which is the order read_bvh gives back. Rotations are converted to
/// Euler angles in each joint's own channel order (math::euler_deg_from_quat_d),
/// numbers with 9 significant digits. Throws posegraft::Error when the layout does
/// not fit the motion (joint count, invalid channels, a joint name with white space,
/// a root translation or rotation the channels cannot express).
std::string format_bvh(const Motion& motion, const BvhLayout& layout);
/// format_bvh written atomically to `path` (temporary file + rename).
void write_bvh(const std::string& path, const Motion& motion, const BvhLayout& layout);

/// Left/right twin names derived from the joint names (see header comment); an
/// entry is empty for a midline joint. Exposed for other skeleton sources.
std::vector<std::string> derive_mirror_names(const std::vector<std::string>& names);

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(BvhChannel c) noexcept {
  switch (c) {
    case BvhChannel::x_position: return "Xposition";
    case BvhChannel::y_position: return "Yposition";
    case BvhChannel::z_position: return "Zposition";
    case BvhChannel::x_rotation: return "Xrotation";
    case BvhChannel::y_rotation: return "Yrotation";
    case BvhChannel::z_rotation: return "Zrotation";
  }
  return "?";
}

inline int BvhLayout::channel_count() const noexcept {
  std::size_t n = 0;
  for (const auto& c : channels) n += c.size();
  return static_cast<int>(n);
}

inline int BvhLayout::joint_position_channel_count() const noexcept {
  int n = 0;
  for (std::size_t j = 1; j < channels.size(); ++j)
    for (BvhChannel c : channels[j]) n += is_rotation(c) ? 0 : 1;
  return n;
}

namespace detail {

/// Magnitude above which a BVH number is rejected as absurd (any unit, any angle):
/// keeps every value representable after scaling to float metres.
inline constexpr double kAbsurdValue = 1e12;

/// Token scanner over the HIERARCHY part with line tracking.
class BvhLexer {
 public:
  BvhLexer(std::string_view text, const std::string& file)
      : begin_(text.data()), p_(text.data()), end_(text.data() + text.size()), file_(file) {
    if (end_ - p_ >= 3 && std::memcmp(p_, "\xEF\xBB\xBF", 3) == 0) p_ += 3;
  }

  /// Next token anywhere (crossing lines); false at end of file.
  bool next(std::string_view& token) {
    for (;;) {
      while (p_ < end_ && is_blank(*p_)) ++p_;
      if (p_ < end_ && *p_ == '\n') {
        ++p_;
        ++line_;
        continue;
      }
      break;
    }
    if (p_ == end_) return false;
    const char* start = p_;
    while (p_ < end_ && !is_blank(*p_) && *p_ != '\n') ++p_;
    token = std::string_view(start, static_cast<std::size_t>(p_ - start));
    token_line_ = line_;
    return true;
  }

  /// Next token, which must exist; `expected` says what for the message.
  std::string_view require(const char* expected) {
    std::string_view t;
    if (!next(t)) fail_eof(expected);
    return t;
  }

  /// Next token on the current line, or false at the line end (the newline is not consumed).
  bool next_on_line(std::string_view& token) {
    while (p_ < end_ && is_blank(*p_)) ++p_;
    if (p_ == end_ || *p_ == '\n') return false;
    return next(token);
  }

  /// The rest of the current line must be blank.
  void require_line_end(const char* after) {
    std::string_view t;
    if (next_on_line(t)) fail(std::string("unexpected ") + quote(t) + " after " + after + ": expected the end of the line");
  }

  double require_number_on_line(const char* what) {
    std::string_view t;
    if (!next_on_line(t)) fail(std::string("expected ") + what + " on this line, found the end of the line");
    double v = 0.0;
    if (!parse_double(t.data(), t.data() + t.size(), v)) fail(std::string("expected ") + what + ", found " + quote(t));
    if (!std::isfinite(v)) fail(std::string(what) + " is not finite: " + quote(t));
    if (std::fabs(v) > kAbsurdValue) fail(std::string(what) + " is absurdly large: " + quote(t));
    return v;
  }

  [[noreturn]] void fail(const std::string& problem) const { throw Error(file_, token_line_, problem); }
  [[noreturn]] void fail_eof(const std::string& expected) const {
    throw Error(file_, last_line(), "unexpected end of file (truncated?): expected " + expected);
  }
  /// Number of the last line that has content (a final '\n' opens no new line).
  long long last_line() const noexcept {
    return (p_ == end_ && line_ > 1 && begin_ < end_ && end_[-1] == '\n') ? line_ - 1 : line_;
  }

  long long line() const noexcept { return line_; }
  long long token_line() const noexcept { return token_line_; }
  const char* position() const noexcept { return p_; }
  const char* end() const noexcept { return end_; }
  /// Skips to the start of the next line (after the current line's '\n').
  void skip_line() {
    while (p_ < end_ && *p_ != '\n') ++p_;
    if (p_ < end_) {
      ++p_;
      ++line_;
    }
  }
  const std::string& file() const noexcept { return file_; }

 private:
  const char* begin_;
  const char* p_;
  const char* end_;
  const std::string& file_;
  long long line_ = 1;
  long long token_line_ = 1;
};

struct BvhRawJoint {
  std::string name;
  int parent = -1;
  glm::dvec3 offset{0.0};
  std::vector<BvhChannel> channels;
  bool has_end_site = false;
  glm::dvec3 end_site{0.0};
};

inline bool parse_channel_name(std::string_view t, BvhChannel& c) noexcept {
  static constexpr const char* names[6] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};
  for (int i = 0; i < 6; ++i)
    if (iequals(t, names[i])) {
      c = static_cast<BvhChannel>(i);
      return true;
    }
  return false;
}

inline glm::dvec3 read_offset(BvhLexer& lx, const std::string& joint) {
  const std::string what = "OFFSET value of '" + joint + "'";
  glm::dvec3 o;
  o.x = lx.require_number_on_line(what.c_str());
  o.y = lx.require_number_on_line(what.c_str());
  o.z = lx.require_number_on_line(what.c_str());
  lx.require_line_end("the three OFFSET values");
  return o;
}

// Parses the body of a ROOT/JOINT after its keyword. Recursion depth is bounded
// by kMaxJoints (checked before descending).
inline void parse_bvh_joint(BvhLexer& lx, int parent, std::vector<BvhRawJoint>& joints,
                            std::unordered_map<std::string, long long>& name_lines) {
  std::string_view t;
  if (!lx.next_on_line(t)) lx.fail("expected a joint name after ROOT/JOINT on the same line");
  const std::string name(t);
  // A brace inside a name would make the file ambiguous to write back (format_bvh
  // refuses it); it is a damaged file (fuzzing finding,
  // tests/fuzz/corpus/bvh/finding-brace_in_joint_name.bvh).
  if (name.find_first_of("{}") != std::string::npos)
    lx.fail("joint name " + quote(name) + " contains a brace: expected '{' on the next line, or a name without braces");
  if (static_cast<int>(joints.size()) >= kMaxJoints)
    lx.fail("joint '" + name + "' would be joint number " + std::to_string(joints.size() + 1) +
            "; posegraft is configured for at most " + std::to_string(kMaxJoints) +
            " joints (define POSEGRAFT_MAX_JOINTS to raise it)");
  const auto seen = name_lines.emplace(name, lx.token_line());
  if (!seen.second)
    lx.fail("duplicate joint name '" + name + "' (first defined at line " + std::to_string(seen.first->second) + ")");
  lx.require_line_end("the joint name (names must not contain white space)");
  const long long open_line = lx.token_line();
  t = lx.require(("'{' opening joint '" + name + "'").c_str());
  if (t != "{") lx.fail("expected '{' opening joint '" + name + "', found " + quote(t));
  const int self = static_cast<int>(joints.size());
  joints.push_back(BvhRawJoint{});
  joints.back().name = name;
  joints.back().parent = parent;
  bool has_offset = false, has_channels = false;
  const std::string expected_in_joint =
      "OFFSET, CHANNELS, JOINT, End Site or '}' in joint '" + name + "' (opened at line " + std::to_string(open_line) + ")";
  for (;;) {
    t = lx.require(expected_in_joint.c_str());
    if (iequals(t, "OFFSET")) {
      if (has_offset) lx.fail("second OFFSET in joint '" + name + "'");
      joints[static_cast<std::size_t>(self)].offset = read_offset(lx, name);
      has_offset = true;
    } else if (iequals(t, "CHANNELS")) {
      if (has_channels) lx.fail("second CHANNELS in joint '" + name + "'");
      std::string_view count_text;
      if (!lx.next_on_line(count_text)) lx.fail("expected the channel count after CHANNELS");
      unsigned long long count = 0;
      bool overflow = false;
      if (!parse_uint(count_text.data(), count_text.data() + count_text.size(), count, overflow) || count > 6)
        lx.fail("bad channel count " + quote(count_text) + " for joint '" + name +
                "': expected 0 to 6 (each of X/Y/Z position and rotation at most once)");
      std::vector<BvhChannel> channels;
      std::string_view ct;
      while (lx.next_on_line(ct)) {
        BvhChannel c;
        if (!parse_channel_name(ct, c))
          lx.fail("unknown channel " + quote(ct) + " in joint '" + name +
                  "': expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation");
        for (BvhChannel d : channels)
          if (d == c) lx.fail(std::string("channel ") + to_string(c) + " listed twice in joint '" + name + "'");
        channels.push_back(c);
      }
      if (channels.size() != count)
        lx.fail("CHANNELS of joint '" + name + "' announces " + std::to_string(count) + " channels but lists " +
                std::to_string(channels.size()));
      joints[static_cast<std::size_t>(self)].channels = std::move(channels);
      has_channels = true;
    } else if (iequals(t, "JOINT")) {
      parse_bvh_joint(lx, self, joints, name_lines);
    } else if (iequals(t, "End")) {
      std::string_view site;
      if (!lx.next_on_line(site) || !iequals(site, "Site")) lx.fail("expected 'Site' after 'End'");
      lx.require_line_end("End Site");
      if (joints[static_cast<std::size_t>(self)].has_end_site)
        lx.fail("second End Site in joint '" + name + "'; posegraft keeps one end site per joint");
      t = lx.require("'{' opening the End Site");
      if (t != "{") lx.fail("expected '{' opening the End Site of '" + name + "', found " + quote(t));
      t = lx.require("OFFSET in the End Site");
      if (!iequals(t, "OFFSET")) lx.fail("expected OFFSET in the End Site of '" + name + "', found " + quote(t));
      joints[static_cast<std::size_t>(self)].end_site = read_offset(lx, name + " End Site");
      joints[static_cast<std::size_t>(self)].has_end_site = true;
      t = lx.require("'}' closing the End Site");
      if (t != "}") lx.fail("expected '}' closing the End Site of '" + name + "', found " + quote(t));
    } else if (t == "}") {
      break;
    } else {
      lx.fail("unexpected " + quote(t) + ": expected " + expected_in_joint);
    }
  }
  if (!has_offset) lx.fail("joint '" + name + "' has no OFFSET");
  if (!has_channels) lx.fail("joint '" + name + "' has no CHANNELS line");
}

/// Automatic unit: largest extent of the rest figure in file units.
inline double auto_unit_scale(const std::vector<BvhRawJoint>& joints) {
  std::vector<glm::dvec3> pos(joints.size());
  glm::dvec3 lo(0.0), hi(0.0);
  bool first = true;
  auto take = [&](const glm::dvec3& p) {
    if (first) {
      lo = hi = p;
      first = false;
    }
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  };
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const BvhRawJoint& r = joints[j];
    pos[j] = (r.parent < 0 ? glm::dvec3(0.0) : pos[static_cast<std::size_t>(r.parent)]) + r.offset;
    take(pos[j]);
    if (r.has_end_site) take(pos[j] + r.end_site);
  }
  const glm::dvec3 e = hi - lo;
  const double extent = std::max(e.x, std::max(e.y, e.z));
  if (extent <= 3.0) return 1.0;
  if (extent <= 300.0) return 0.01;
  return 0.001;
}

}  // namespace detail

namespace detail {

/// Appends a float-derived quantity in file units (value_m / scale) with the fewest
/// significant digits (6..9) that read back to the same float: CMU's "28.1742"
/// comes back as "28.1742", not "28.1741993".
inline void append_float_quantity(std::string& out, float value_m, double scale) {
  const double v = static_cast<double>(value_m) / scale;
  char buffer[64];
  for (int digits = 6; digits < 9; ++digits) {
    const std::to_chars_result r = std::to_chars(buffer, buffer + sizeof buffer, v, std::chars_format::general, digits);
    double back = 0.0;
    if (std::from_chars(buffer, r.ptr, back).ec == std::errc() && static_cast<float>(back * scale) == value_m) {
      out.append(buffer, r.ptr);
      return;
    }
  }
  append_number(out, v, 9);
}

}  // namespace detail

inline std::vector<std::string> derive_mirror_names(const std::vector<std::string>& names) {
  std::unordered_map<std::string, int> index;
  for (std::size_t i = 0; i < names.size(); ++i) index.emplace(names[i], static_cast<int>(i));
  const auto is_upper = [](char c) { return c >= 'A' && c <= 'Z'; };
  // Candidate twin names of n, most specific rule first.
  const auto candidates = [&](const std::string& n) {
    std::vector<std::string> out;
    static const std::pair<const char*, const char*> words[] = {
        {"Left", "Right"}, {"left", "right"}, {"LEFT", "RIGHT"}};
    for (const auto& w : words) {
      for (int dir = 0; dir < 2; ++dir) {
        const std::string from = dir ? w.second : w.first, to = dir ? w.first : w.second;
        const std::size_t at = n.find(from);
        if (at != std::string::npos) out.push_back(n.substr(0, at) + to + n.substr(at + from.size()));
      }
    }
    // Suffixes _L/_R, .L/.R, _l/_r, -L/-R and prefixes L_/R_, l_/r_.
    static const std::pair<const char*, const char*> affixes[] = {{"_L", "_R"}, {".L", ".R"}, {"_l", "_r"}, {"-L", "-R"}};
    for (const auto& a : affixes)
      for (int dir = 0; dir < 2; ++dir) {
        const std::string from = dir ? a.second : a.first, to = dir ? a.first : a.second;
        if (n.size() > from.size() && n.compare(n.size() - from.size(), from.size(), from) == 0)
          out.push_back(n.substr(0, n.size() - from.size()) + to);
      }
    static const std::pair<const char*, const char*> prefixes[] = {{"L_", "R_"}, {"l_", "r_"}};
    for (const auto& a : prefixes)
      for (int dir = 0; dir < 2; ++dir) {
        const std::string from = dir ? a.second : a.first, to = dir ? a.first : a.second;
        if (n.size() > from.size() && n.compare(0, from.size(), from) == 0) out.push_back(to + n.substr(from.size()));
      }
    // CMU style lShldr/rShldr and LHand/RHand: one-letter prefix before an upper-case letter.
    if (n.size() >= 2 && is_upper(n[1])) {
      const char c = n[0];
      const char twin = c == 'l' ? 'r' : c == 'r' ? 'l' : c == 'L' ? 'R' : c == 'R' ? 'L' : '\0';
      if (twin) out.push_back(std::string(1, twin) + n.substr(1));
    }
    return out;
  };
  std::vector<int> twin(names.size(), -1);
  for (std::size_t i = 0; i < names.size(); ++i)
    for (const std::string& c : candidates(names[i])) {
      const auto it = index.find(c);
      if (it != index.end() && it->second != static_cast<int>(i)) {
        twin[i] = it->second;
        break;
      }
    }
  std::vector<std::string> out(names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    const int t = twin[i];
    if (t >= 0 && twin[static_cast<std::size_t>(t)] == static_cast<int>(i)) out[i] = names[static_cast<std::size_t>(t)];
  }
  return out;
}

inline BvhFile parse_bvh(std::string_view text, const std::string& name, const BvhReadOptions& options) {
  using detail::iequals;
  using detail::quote;
  if (!(options.unit_scale_m >= 0.0) || !std::isfinite(options.unit_scale_m))
    throw Error(name, 0, "BvhReadOptions::unit_scale_m must be >= 0 (0 = automatic)");
  detail::BvhLexer lx(text, name);
  std::string_view t;
  if (!lx.next(t)) throw Error(name, 1, "empty file: expected HIERARCHY");
  if (!iequals(t, "HIERARCHY")) lx.fail("expected HIERARCHY at the start of the file, found " + quote(t));
  lx.require_line_end("HIERARCHY");
  t = lx.require("ROOT");
  if (!iequals(t, "ROOT")) lx.fail("expected ROOT, found " + quote(t));
  std::vector<detail::BvhRawJoint> raw;
  std::unordered_map<std::string, long long> name_lines;
  detail::parse_bvh_joint(lx, -1, raw, name_lines);
  t = lx.require("MOTION");
  const long long motion_line = lx.token_line();
  if (iequals(t, "ROOT")) lx.fail("a second ROOT: posegraft reads one skeleton per file");
  if (!iequals(t, "MOTION")) lx.fail("expected MOTION after the hierarchy, found " + quote(t));
  lx.require_line_end("MOTION");

  // Frames: N
  t = lx.require("'Frames:'");
  const long long frames_line = lx.token_line();
  std::string_view count_text;
  if (iequals(t, "Frames:")) {
    if (!lx.next_on_line(count_text)) lx.fail("expected the frame count after 'Frames:'");
  } else if (t.size() > 7 && iequals(t.substr(0, 7), "Frames:")) {
    count_text = t.substr(7);
  } else {
    lx.fail("expected 'Frames:', found " + quote(t));
  }
  unsigned long long frames = 0;
  bool overflow = false;
  if (!detail::parse_uint(count_text.data(), count_text.data() + count_text.size(), frames, overflow))
    lx.fail(overflow ? "absurd frame count " + quote(count_text)
                     : "expected a non-negative whole frame count after 'Frames:', found " + quote(count_text));
  lx.require_line_end("the frame count");
  // Frame Time: t
  t = lx.require("'Frame Time:'");
  std::string_view time_word;
  if (!iequals(t, "Frame") || !lx.next_on_line(time_word) || !iequals(time_word, "Time:"))
    lx.fail("expected 'Frame Time:', found " + quote(t));
  const double frame_time = lx.require_number_on_line("the frame time in seconds");
  if (!(frame_time > 0.0)) lx.fail("frame time must be positive, found " + std::to_string(frame_time));
  if (!plausible_frame_time(frame_time)) {
    std::string m = "frame time ";
    detail::append_number(m, frame_time);
    m += " s is a frame rate of ";
    detail::append_number(m, 1.0 / frame_time);
    m += " Hz: expected 1 to 1000 Hz (Frame Time 0.001 to 1 s)";
    lx.fail(m);
  }
  lx.require_line_end("the frame time");
  lx.skip_line();

  // Channel map.
  const int joint_count = static_cast<int>(raw.size());
  int channel_count = 0;
  for (const auto& r : raw) channel_count += static_cast<int>(r.channels.size());
  if (channel_count == 0) throw Error(name, motion_line, "the hierarchy has no channels: no motion can be stored");

  // Bound the announced size by the bytes actually present, before allocating: a
  // frame line needs at least one character and one separator per value.
  const auto remaining = static_cast<unsigned long long>(lx.end() - lx.position());
  const unsigned long long min_bytes = 2ULL * static_cast<unsigned long long>(channel_count);
  if (frames > (remaining + 1) / min_bytes)
    throw Error(name, frames_line,
                "'Frames: " + std::to_string(frames) + "' cannot fit in the " + std::to_string(remaining) +
                    " bytes that follow (each frame of " + std::to_string(channel_count) +
                    " values needs at least " + std::to_string(min_bytes) + " bytes): truncated file or wrong frame count");

  const double scale = options.unit_scale_m > 0.0 ? options.unit_scale_m : detail::auto_unit_scale(raw);

  // Skeleton.
  std::vector<std::string> names;
  names.reserve(raw.size());
  for (const auto& r : raw) names.push_back(r.name);
  const std::vector<std::string> mirrors =
      options.derive_mirrors ? derive_mirror_names(names) : std::vector<std::string>(names.size());
  std::vector<JointDesc> descs;
  descs.reserve(raw.size());
  for (std::size_t j = 0; j < raw.size(); ++j) {
    JointDesc d;
    d.name = raw[j].name;
    d.parent = raw[j].parent;
    d.offset_m = glm::vec3(raw[j].offset * scale);
    d.mirror = mirrors[j];
    d.has_end_site = raw[j].has_end_site;
    d.end_site_m = glm::vec3(raw[j].end_site * scale);
    descs.push_back(std::move(d));
  }

  BvhFile out;
  out.motion.skeleton = Skeleton(std::move(descs), "bvh", name);
  out.motion.frame_time_s = frame_time;
  out.motion.source = name;
  out.layout.unit_scale_m = scale;
  out.layout.channels.reserve(raw.size());
  for (auto& r : raw) out.layout.channels.push_back(std::move(r.channels));
  const int extra_count = out.layout.joint_position_channel_count();

  // Per joint: where its values are in a motion line.
  struct JointSlots {
    int first = 0;
    int count = 0;
  };
  std::vector<JointSlots> slots(static_cast<std::size_t>(joint_count));
  {
    int at = 0;
    for (int j = 0; j < joint_count; ++j) {
      slots[static_cast<std::size_t>(j)] = {at, static_cast<int>(out.layout.channels[static_cast<std::size_t>(j)].size())};
      at += slots[static_cast<std::size_t>(j)].count;
    }
  }

  // A Pose is ~1 KB whatever the joint count, much more than the few bytes a
  // small-skeleton frame needs in the file: bound the memory by the file's size
  // (kBvhMemoryFactor), then reserve exactly what the count announces.
  {
    const unsigned long long per_frame = sizeof(Pose) + 8ULL * static_cast<unsigned long long>(extra_count);
    const unsigned long long budget = kBvhMemoryFactor * static_cast<unsigned long long>(text.size()) + kBvhMemoryAllowanceBytes;
    if (frames > budget / per_frame) {
      std::string m = "'Frames: " + std::to_string(frames) + "' would take ";
      detail::append_number(m, static_cast<double>(frames) * static_cast<double>(per_frame) / 1e6, 4);
      m += " MB in memory (" + std::to_string(per_frame) + " bytes per frame, " + std::to_string(channel_count) +
           " values each in the file): more than " + std::to_string(kBvhMemoryFactor) + " x the file's " +
           std::to_string(text.size()) + " bytes + 64 MiB, so at most " + std::to_string(budget / per_frame) +
           " frames are read from a file of this size";
      throw Error(name, frames_line, m);
    }
  }
  const auto reserve_frames = static_cast<std::size_t>(frames);
  out.motion.frames.reserve(reserve_frames);
  if (extra_count > 0) out.layout.joint_position_values.reserve(reserve_frames * static_cast<std::size_t>(extra_count));
  std::vector<double> values(static_cast<std::size_t>(channel_count));
  const char* p = lx.position();
  const char* const end = lx.end();
  long long line = lx.line();
  unsigned long long read = 0;
  // Channel description for messages.
  const auto describe = [&](int k) {
    for (int j = 0; j < joint_count; ++j) {
      const JointSlots s = slots[static_cast<std::size_t>(j)];
      if (k >= s.first && k < s.first + s.count)
        return std::string("value ") + std::to_string(k + 1) + " (" +
               to_string(out.layout.channels[static_cast<std::size_t>(j)][static_cast<std::size_t>(k - s.first)]) +
               " of joint '" + raw[static_cast<std::size_t>(j)].name + "')";
    }
    return std::string("value ") + std::to_string(k + 1);
  };
  while (p < end) {
    const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
    const char* line_end = nl ? nl : end;
    int k = 0;
    const char* q = p;
    for (;;) {
      while (q < line_end && detail::is_blank(*q)) ++q;
      if (q == line_end) break;
      const char* start = q;
      while (q < line_end && !detail::is_blank(*q)) ++q;
      if (k >= channel_count) {
        // Count the rest for the message.
        int extra = 1;
        for (;;) {
          while (q < line_end && detail::is_blank(*q)) ++q;
          if (q == line_end) break;
          while (q < line_end && !detail::is_blank(*q)) ++q;
          ++extra;
        }
        if (read >= frames)
          throw Error(name, line,
                      "'Frames: " + std::to_string(frames) + "' but the file has more motion lines (this is motion line " +
                          std::to_string(read + 1) + ")");
        throw Error(name, line,
                    "expected " + std::to_string(channel_count) + " values on motion line " + std::to_string(read + 1) +
                        " (frame " + std::to_string(read) + "), found " + std::to_string(channel_count + extra));
      }
      double v = 0.0;
      if (!detail::parse_double(start, q, v))
        throw Error(name, line,
                    "expected a number for " + describe(k) + " of frame " + std::to_string(read) + ", found " +
                        quote(std::string_view(start, static_cast<std::size_t>(q - start))));
      if (!std::isfinite(v))
        throw Error(name, line, describe(k) + " of frame " + std::to_string(read) + " is not finite: " +
                                    quote(std::string_view(start, static_cast<std::size_t>(q - start))));
      if (std::fabs(v) > detail::kAbsurdValue)
        throw Error(name, line, describe(k) + " of frame " + std::to_string(read) + " is absurdly large: " +
                                    quote(std::string_view(start, static_cast<std::size_t>(q - start))));
      values[static_cast<std::size_t>(k++)] = v;
    }
    if (k > 0) {
      if (read >= frames)
        throw Error(name, line,
                    "'Frames: " + std::to_string(frames) + "' but the file has more motion lines (this is motion line " +
                        std::to_string(read + 1) + ")");
      if (k != channel_count)
        throw Error(name, line,
                    "expected " + std::to_string(channel_count) + " values on motion line " + std::to_string(read + 1) +
                        " (frame " + std::to_string(read) + "), found " + std::to_string(k) +
                        (nl ? "" : " (file truncated?)"));
      Pose pose(joint_count);
      for (int j = 0; j < joint_count; ++j) {
        const JointSlots s = slots[static_cast<std::size_t>(j)];
        const auto& ch = out.layout.channels[static_cast<std::size_t>(j)];
        glm::dquat r;  // identity, set by member (never GLM's four-scalar constructor)
        r.w = 1.0;
        r.x = r.y = r.z = 0.0;
        bool rotated = false;
        for (int c = 0; c < s.count; ++c) {
          const BvhChannel kind = ch[static_cast<std::size_t>(c)];
          const double v = values[static_cast<std::size_t>(s.first + c)];
          if (is_rotation(kind)) {
            r = r * math::axis_rotation_d(channel_axis(kind), v);
            rotated = true;
          } else if (j == 0) {
            pose.root_translation_m[channel_axis(kind)] = static_cast<float>(v * scale);
          } else {
            out.layout.joint_position_values.push_back(v);
          }
        }
        if (rotated) {
          const double n = std::sqrt(r.w * r.w + r.x * r.x + r.y * r.y + r.z * r.z);
          pose.local_rotations[static_cast<std::size_t>(j)] = math::quat_wxyz(
              static_cast<float>(r.w / n), static_cast<float>(r.x / n), static_cast<float>(r.y / n), static_cast<float>(r.z / n));
        }
      }
      out.motion.frames.push_back(pose);
      ++read;
    }
    if (!nl) break;
    p = nl + 1;
    ++line;
  }
  if (read < frames)
    throw Error(name, (line > 1 && !text.empty() && text.back() == '\n') ? line - 1 : line,
                "unexpected end of file (truncated?): 'Frames: " + std::to_string(frames) + "' but only " +
                    std::to_string(read) + " motion lines");
  return out;
}

inline BvhFile read_bvh(const std::string& path, const BvhReadOptions& options) {
  const std::string text = read_text_file(path);
  return parse_bvh(text, path, options);
}

inline BvhLayout default_bvh_layout(const Skeleton& skeleton) {
  BvhLayout layout;
  layout.unit_scale_m = 0.01;
  layout.channels.resize(static_cast<std::size_t>(skeleton.joint_count()));
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    auto& c = layout.channels[static_cast<std::size_t>(j)];
    if (j == 0) c = {BvhChannel::x_position, BvhChannel::y_position, BvhChannel::z_position};
    c.insert(c.end(), {BvhChannel::z_rotation, BvhChannel::x_rotation, BvhChannel::y_rotation});
  }
  return layout;
}

inline std::string format_bvh(const Motion& motion, const BvhLayout& layout) {
  const std::string& where = motion.source;
  const Skeleton& sk = motion.skeleton;
  const int n = sk.joint_count();
  if (n == 0) throw Error(where, 0, "format_bvh: the motion has no skeleton");
  if (static_cast<int>(layout.channels.size()) != n)
    throw Error(where, 0, "format_bvh: layout has channels for " + std::to_string(layout.channels.size()) +
                              " joints, skeleton has " + std::to_string(n));
  if (!(layout.unit_scale_m > 0.0) || !std::isfinite(layout.unit_scale_m))
    throw Error(where, 0, "format_bvh: layout unit_scale_m must be positive");
  if (!(motion.frame_time_s > 0.0) || !std::isfinite(motion.frame_time_s))
    throw Error(where, 0, "format_bvh: frame_time_s must be positive");
  for (int j = 0; j < n; ++j) {
    const std::string& nm = sk.joint_name(j);
    for (char c : nm)
      if (detail::is_blank(c) || c == '\n' || c == '{' || c == '}')
        throw Error(where, 0, "format_bvh: joint name '" + nm + "' contains white space or a brace; BVH cannot store it");
    const auto& ch = layout.channels[static_cast<std::size_t>(j)];
    if (ch.size() > 6) throw Error(where, 0, "format_bvh: joint '" + nm + "' has more than 6 channels");
    for (std::size_t a = 0; a < ch.size(); ++a)
      for (std::size_t b = a + 1; b < ch.size(); ++b)
        if (ch[a] == ch[b]) throw Error(where, 0, std::string("format_bvh: channel ") + to_string(ch[a]) + " twice in joint '" + nm + "'");
  }
  if (layout.channel_count() == 0) throw Error(where, 0, "format_bvh: the layout has no channels");
  const std::size_t frame_count = motion.frames.size();
  for (std::size_t f = 0; f < frame_count; ++f)
    if (motion.frames[f].joint_count != n)
      throw Error(where, 0, "format_bvh: frame " + std::to_string(f) + " has " + std::to_string(motion.frames[f].joint_count) +
                                " joints, skeleton has " + std::to_string(n));
  const int extra_count = layout.joint_position_channel_count();
  const bool use_extra = extra_count > 0 && layout.joint_position_values.size() == frame_count * static_cast<std::size_t>(extra_count);
  const double inv_scale = 1.0 / layout.unit_scale_m;

  // Depth-first order, children in index order (what read_bvh returns).
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(n));
  {
    std::vector<int> stack{0};
    while (!stack.empty()) {
      const int j = stack.back();
      stack.pop_back();
      order.push_back(j);
      const auto& kids = sk.children(j);
      for (auto it = kids.rbegin(); it != kids.rend(); ++it) stack.push_back(*it);
    }
  }
  // Offset of each joint's first non-root position value within a frame's extra block.
  std::vector<int> extra_first(static_cast<std::size_t>(n), 0);
  {
    int at = 0;
    for (int j = 1; j < n; ++j) {
      extra_first[static_cast<std::size_t>(j)] = at;
      for (BvhChannel c : layout.channels[static_cast<std::size_t>(j)]) at += is_rotation(c) ? 0 : 1;
    }
  }
  // Per joint: the rotation order completed with the axes it has no channel for.
  struct RotationPlan {
    int axes[3];
    int present = 0;
  };
  std::vector<RotationPlan> plans(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    RotationPlan& pl = plans[static_cast<std::size_t>(j)];
    bool used[3] = {false, false, false};
    for (BvhChannel c : layout.channels[static_cast<std::size_t>(j)])
      if (is_rotation(c)) {
        pl.axes[pl.present++] = channel_axis(c);
        used[channel_axis(c)] = true;
      }
    int k = pl.present;
    for (int a = 0; a < 3; ++a)
      if (!used[a]) pl.axes[k++] = a;
  }

  std::string out;
  out.reserve(2048 + frame_count * static_cast<std::size_t>(layout.channel_count()) * 12);
  out += "HIERARCHY\n";
  std::vector<int> depth(static_cast<std::size_t>(n), 0);
  std::vector<int> open;  // joints whose '}' is pending
  const auto indent = [&](int d) { out.append(static_cast<std::size_t>(d), '\t'); };
  const auto close_to = [&](int parent) {
    while (!open.empty() && open.back() != parent) {
      const int c = open.back();
      open.pop_back();
      const JointDesc& d = sk.joint(c);
      const int dd = depth[static_cast<std::size_t>(c)];
      if (d.has_end_site) {
        indent(dd + 1);
        out += "End Site\n";
        indent(dd + 1);
        out += "{\n";
        indent(dd + 2);
        out += "OFFSET";
        for (int a = 0; a < 3; ++a) {
          out += ' ';
          detail::append_float_quantity(out, d.end_site_m[a], layout.unit_scale_m);
        }
        out += '\n';
        indent(dd + 1);
        out += "}\n";
      }
      indent(dd);
      out += "}\n";
    }
  };
  for (int j : order) {
    const int p = sk.parent(j);
    close_to(p);
    const int d = p < 0 ? 0 : depth[static_cast<std::size_t>(p)] + 1;
    depth[static_cast<std::size_t>(j)] = d;
    indent(d);
    out += p < 0 ? "ROOT " : "JOINT ";
    out += sk.joint_name(j);
    out += '\n';
    indent(d);
    out += "{\n";
    indent(d + 1);
    out += "OFFSET";
    for (int a = 0; a < 3; ++a) {
      out += ' ';
      detail::append_float_quantity(out, sk.offset(j)[a], layout.unit_scale_m);
    }
    out += '\n';
    indent(d + 1);
    out += "CHANNELS ";
    const auto& ch = layout.channels[static_cast<std::size_t>(j)];
    out += std::to_string(ch.size());
    for (BvhChannel c : ch) {
      out += ' ';
      out += to_string(c);
    }
    out += '\n';
    open.push_back(j);
  }
  close_to(-2);
  out += "MOTION\nFrames: ";
  out += std::to_string(frame_count);
  out += "\nFrame Time: ";
  detail::append_number(out, motion.frame_time_s);
  out += '\n';

  const double tolerance_deg = 1e-3;  // float quaternions carry ~4e-6 degrees of noise
  for (std::size_t f = 0; f < frame_count; ++f) {
    const Pose& pose = motion.frames[f];
    bool first_value = true;
    for (int j : order) {
      const auto& ch = layout.channels[static_cast<std::size_t>(j)];
      const RotationPlan& pl = plans[static_cast<std::size_t>(j)];
      const glm::quat& qf = pose.local_rotations[static_cast<std::size_t>(j)];
      glm::dquat q;
      q.w = qf.w;
      q.x = qf.x;
      q.y = qf.y;
      q.z = qf.z;
      glm::dvec3 e;
      if (pl.present == 2) {
        // Two channels: solve for those two angles only. The three-angle decomposition
        // is ill-conditioned at its gimbal lock (second angle +-90 degrees), where float
        // noise in q moved a tenth of a degree from the first axis to the absent third
        // (fuzzing finding, tests/fuzz/corpus/bvh/seed-two_axes_gimbal.bvh).
        double residual_deg = 0.0;
        const glm::dvec2 ab = math::two_axis_deg_from_quat_d(q, pl.axes[0], pl.axes[1], &residual_deg);
        e = glm::dvec3(ab.x, ab.y, 0.0);
        if (residual_deg > tolerance_deg)
          throw Error(where, 0, "format_bvh: frame " + std::to_string(f) + ": joint '" + sk.joint_name(j) + "' rotates " +
                                    std::to_string(residual_deg) + " degrees away from what its two rotation CHANNELS can express");
      } else {
        e = math::euler_deg_from_quat_d(q, pl.axes[0], pl.axes[1], pl.axes[2]);
        for (int k = pl.present; k < 3; ++k)
          if (std::fabs(e[k]) > tolerance_deg)
            throw Error(where, 0, "format_bvh: frame " + std::to_string(f) + ": joint '" + sk.joint_name(j) + "' rotates " +
                                      std::to_string(e[k]) + " degrees about " + std::string(1, "XYZ"[pl.axes[k]]) +
                                      ", an axis its CHANNELS cannot express");
      }
      int rotation_k = 0, extra_k = 0;
      bool root_axis_written[3] = {false, false, false};
      for (BvhChannel c : ch) {
        double v;
        if (is_rotation(c)) {
          v = e[rotation_k++];
        } else if (j == 0) {
          root_axis_written[channel_axis(c)] = true;
          if (!first_value) out += ' ';
          first_value = false;
          detail::append_float_quantity(out, pose.root_translation_m[channel_axis(c)], layout.unit_scale_m);
          continue;
        } else if (use_extra) {
          v = layout.joint_position_values[f * static_cast<std::size_t>(extra_count) +
                                           static_cast<std::size_t>(extra_first[static_cast<std::size_t>(j)] + extra_k++)];
        } else {
          v = static_cast<double>(sk.offset(j)[channel_axis(c)]) * inv_scale;
        }
        if (!first_value) out += ' ';
        first_value = false;
        detail::append_number(out, v);
      }
      if (j == 0)
        for (int a = 0; a < 3; ++a)
          if (!root_axis_written[a] && std::fabs(pose.root_translation_m[a]) > 1e-6f)
            throw Error(where, 0, "format_bvh: frame " + std::to_string(f) + ": the root translates along " + std::string(1, "XYZ"[a]) +
                                      " but the layout has no " + std::string(1, "XYZ"[a]) + "position channel on the root");
    }
    out += '\n';
  }
  return out;
}

inline void write_bvh(const std::string& path, const Motion& motion, const BvhLayout& layout) {
  write_text_file_atomic(path, format_bvh(motion, layout));
}

}  // namespace posegraft::io
