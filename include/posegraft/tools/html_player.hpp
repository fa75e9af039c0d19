// posegraft/tools/html_player.hpp -- a self-contained HTML player of input, labels and repaired output.
//
// write_html_player() writes ONE HTML file that plays a clip in any current browser
// opened from disk: no network, no CDN, no third-party script. The page embeds the
// clip as compact JSON and draws it with its own JavaScript on a 2D canvas (own
// perspective projection, depth-sorted shaded limbs, ground grid, orbit/zoom camera):
//
//   - the input figure (as the sensor gave it) and the output figure (repaired),
//     side by side or overlaid (toggle);
//   - joint colours as in Figure 2 of Tanaka et al.: blue confident, red low,
//     yellow missing, green replaced/completed (output figure); a legend;
//   - hover or click a joint: name, label, deciding cue and cue scores in that frame;
//   - a timeline (play/pause, stepping, speed) over a strip that marks, per limb,
//     the frames with flagged joints (and injected faults of evaluation clips);
//     clicking the strip jumps there.
//
// See docs/viewer.md for how to produce and use it.
//
// Setup time only: these functions allocate and throw posegraft::Error; nothing
// here is meant for the per-frame path.
//
// Thread safety: PlayerClip is a plain value. The functions are pure apart from
// write_html_player's file write and may be called concurrently on distinct paths.
//
// ## Embedded data (format "posegraft-player", version 1)
// The page carries `<script type="application/json" id="posegraft-data">` with:
//   title, fps, frames (count), joints (names), parents, limbs (per joint, index into
//   limb_names), tips (joints that have a bone tip; tip points follow the joints),
//   label_names, cue_names, score_names,
//   input:        a string holding frames * (joints + tips) * 3 integers, frame-major
//                 (frame, point, x/y/z): positions in millimetres, each channel as its
//                 change from the previous frame (the first frame from 0);
//   output:       the same for (output - decoded input): the change of that difference
//                 from the previous frame (an unchanged output is one run of zeros);
//                 both strings use one codec: zigzag each integer (0,-1,1,-2,... -> 0,1,2,3,...),
//                 write 2z for a value or 2L+1 for a run of L zeros, each token in base64url
//                 digits (A-Z a-z 0-9 - _) of 5 bits, least significant first, 32 added to
//                 every digit but the token's last (about 1.4 characters per value on CMU);
//   input_absent, output_absent: [[frame, point, point, ...], ...] points whose position
//                 was not finite (not drawn; their coded value repeats the last one);
//   states:       [[frame, joint, code, joint, code, ...], ...] for joints that are not
//                 "confident, not replaced, cue none"; code = label | replaced << 2 | cue << 3;
//   scores:       frames * joints * score_names.length numbers (null = not finite);
//   faults:       [[joint, first_frame, last_frame, kind], ...].
// Every '<', '>' and '&' inside JSON strings is written as \u003c, \u003e, \u0026, so no
// joint name or title can close the script element.
#pragma once

#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"

#include <glm/glm.hpp>

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace posegraft::io {

/// Joint labels as the player shows them (the paper's Figure 2). The values of
/// PlayerLabel and PlayerCue equal those of posegraft::Label and posegraft::Cue
/// (joint_confidence.hpp; checked in tests/test_html_player.cpp), so a static_cast
/// converts; they are repeated here so that this header does not need the stages.
enum class PlayerLabel : std::uint8_t {
  confident = 0,  ///< blue
  low = 1,        ///< red: low confidence
  missing = 2,    ///< yellow: not reported by the sensor
};

/// Which cue decided a joint's label. The values index PlayerClip::cue_names.
enum class PlayerCue : std::uint8_t {
  none = 0,             ///< nothing flagged the joint
  sensor = 1,           ///< the sensor's own state (inferred / not tracked)
  continuity = 2,       ///< cue 1: jump between frames
  range_of_motion = 3,  ///< cue 2: rotation outside the joint's limits
  interference = 4,     ///< cue 3: a limb passing through another body part
  hierarchy = 5,        ///< cue 4: under a broken parent
};

/// The names of PlayerCue, in value order.
inline std::vector<std::string> default_player_cue_names();

/// Limb groups of the player's fault strip, in the order of their rows.
enum class PlayerLimb : std::uint8_t { torso_head = 0, left_arm = 1, right_arm = 2, left_leg = 3, right_leg = 4 };
inline constexpr int kPlayerLimbCount = 5;
/// At most this many cue scores per joint and frame.
inline constexpr int kPlayerMaxScores = 4;

/// One frame of a PlayerClip. Positions are global (world) positions in metres,
/// +Y up. A non-finite position means "not there" (e.g. a joint the sensor did not
/// report): the page does not draw it.
struct PlayerFrame {
  std::vector<glm::vec3> input_m;        ///< joint_count positions, as the sensor gave them
  std::vector<glm::vec3> output_m;       ///< joint_count positions, repaired
  std::vector<glm::vec3> input_tips_m;   ///< one per PlayerClip::tip_joints (empty when there are none)
  std::vector<glm::vec3> output_tips_m;  ///< one per PlayerClip::tip_joints
  std::vector<PlayerLabel> label;        ///< joint_count labels, or empty = all confident
  std::vector<std::uint8_t> replaced;    ///< joint_count flags (0/1): replaced or completed, or empty = none
  std::vector<std::uint8_t> cue;         ///< joint_count indices into cue_names, or empty = all none
  std::vector<float> scores;             ///< joint_count * score_names.size() (joint-major), or empty
};

/// A known fault of an evaluation clip (injected with known truth): the page marks
/// it in the strip and names it when the joint is inspected inside the interval.
struct PlayerFault {
  int joint = 0;        ///< joint index
  int first_frame = 0;  ///< inclusive
  int last_frame = 0;   ///< inclusive
  std::string kind;     ///< e.g. "occlusion", "swap", "flip"
};

/// Everything the page shows. Plain data: fill it directly or start from
/// make_player_clip(); format_html_player() validates it.
struct PlayerClip {
  std::string title;
  double frame_rate_hz = 30.0;
  std::vector<std::string> joint_names;
  std::vector<int> parents;                 ///< -1 for the root; parents come before their children
  std::vector<PlayerLimb> limbs;            ///< per joint; empty = derived from parents and frame 0 (see below)
  std::vector<int> tip_joints;              ///< joints drawn with a bone tip (BVH end sites), ascending or not
  std::vector<std::string> cue_names = default_player_cue_names();
  std::vector<std::string> score_names;     ///< at most kPlayerMaxScores
  std::vector<PlayerFrame> frames;
  std::vector<PlayerFault> faults;          ///< optional
};

/// Limb of every joint of `skeleton`, from its hierarchy and rest pose (posegraft's
/// body frame: +Y up, left = +X). Walking down from the root along the torso, a
/// child subtree that reaches at least 0.2 m mostly sideways is an arm, one that
/// reaches at least 0.2 m mostly downwards is a leg (side from the sign of x);
/// everything else (spine, neck, head, eyes) stays torso/head.
inline std::vector<PlayerLimb> player_limbs(const Skeleton& skeleton);

/// Same rule on explicit joint positions of one pose in the body frame.
inline std::vector<PlayerLimb> player_limbs(const std::vector<int>& parents, const std::vector<glm::vec3>& positions_m);

/// A clip of `input` and `output` poses of `skeleton` (global positions by
/// forward_kinematics), every joint confident, nothing replaced, no scores. Bone tips
/// are the skeleton's end sites. Throws posegraft::Error when the two sequences
/// differ in length, are empty, or a pose's joint count is not the skeleton's.
inline PlayerClip make_player_clip(const Skeleton& skeleton, const std::vector<Pose>& input, const std::vector<Pose>& output,
                            double frame_rate_hz, std::string title = "");

/// The complete HTML page. Throws posegraft::Error("<title>", 0, ...) naming the
/// frame and joint of anything inconsistent: sizes, parents, labels, cue indices,
/// fault intervals, a frame rate that is not positive, |position| >= 1e6 m.
/// When clip.limbs is empty they are derived with player_limbs() from the first
/// frame's output positions, which assumes the figure faces +Z there.
inline std::string format_html_player(const PlayerClip& clip);

/// format_html_player() written atomically to `path` (temporary file + rename): on
/// any failure, including validation, `path` is left as it was.
inline void write_html_player(const std::string& path, const PlayerClip& clip);

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail {

/// JSON string literal, safe to embed in an HTML script element.
inline void append_player_json_string(std::string& out, const std::string& s) {
  static const char* hex = "0123456789abcdef";
  out += '"';
  for (std::size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c < 0x20 || c == '<' || c == '>' || c == '&' || c == 0x7f) {
      out += "\\u00";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else if (c == 0xE2 && i + 2 < s.size() && static_cast<unsigned char>(s[i + 1]) == 0x80 &&
               (static_cast<unsigned char>(s[i + 2]) == 0xA8 || static_cast<unsigned char>(s[i + 2]) == 0xA9)) {
      // U+2028 / U+2029 are line terminators for older JavaScript parsers.
      out += static_cast<unsigned char>(s[i + 2]) == 0xA8 ? "\\u2028" : "\\u2029";
      i += 2;
    } else {
      out += static_cast<char>(c);
    }
  }
  out += '"';
}

inline std::string player_html_escape(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

inline bool player_finite(const glm::vec3& v) noexcept {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

inline void append_player_strings(std::string& out, const std::vector<std::string>& names) {
  out += '[';
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i) out += ',';
    append_player_json_string(out, names[i]);
  }
  out += ']';
}

/// Rounds metres to integer millimetres; rejects absurd magnitudes so that the
/// integers stay far inside JavaScript's exact range even after delta coding.
inline long long player_mm(float v_m, const std::string& where, int frame, int point, const char* which) {
  if (!(std::fabs(v_m) < 1e6f))
    throw Error(where, 0,
                std::string(which) + " position of point " + std::to_string(point) + " in frame " +
                    std::to_string(frame) + " is out of range (|x| >= 1e6 m)");
  return std::llround(static_cast<double>(v_m) * 1000.0);
}

/// Writes integers as the page's stream codec: zigzag (0, -1, 1, -2, ... -> 0, 1, 2, 3, ...),
/// then tokens 2z (a value) or 2L+1 (a run of L zeros), each token in base64url digits
/// of 5 bits, least significant first, with 32 added to every digit but the last.
/// Values within +-7 take one character, within +-255 two.
struct PlayerStreamWriter {
  std::string& out;
  unsigned long long zeros = 0;

  void token(unsigned long long t) {
    static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    do {
      unsigned c = static_cast<unsigned>(t & 31u);
      t >>= 5;
      if (t != 0) c |= 32u;
      out += digits[c];
    } while (t != 0);
  }
  void put(long long v) {
    if (v == 0) {
      ++zeros;
      return;
    }
    flush();
    const unsigned long long z = v > 0 ? 2ull * static_cast<unsigned long long>(v) : 2ull * static_cast<unsigned long long>(-v) - 1ull;
    token(2ull * z);
  }
  void flush() {
    if (zeros != 0) token(2ull * zeros + 1ull);
    zeros = 0;
  }
};

inline const char* player_limb_name(int limb) {
  static const char* names[kPlayerLimbCount] = {"torso/head", "left arm", "right arm", "left leg", "right leg"};
  return names[limb];
}

}  // namespace detail

inline std::vector<std::string> default_player_cue_names() {
  return {"none", "sensor", "continuity", "range_of_motion", "interference", "hierarchy"};
}

inline std::vector<PlayerLimb> player_limbs(const std::vector<int>& parents, const std::vector<glm::vec3>& positions_m) {
  const int n = static_cast<int>(parents.size());
  std::vector<PlayerLimb> limb(static_cast<std::size_t>(n), PlayerLimb::torso_head);
  if (static_cast<int>(positions_m.size()) != n || n == 0) return limb;
  // Subtree centroid and farthest reach, accumulated child-to-parent (parents come first).
  std::vector<glm::vec3> sum(positions_m.begin(), positions_m.end());
  std::vector<int> count(static_cast<std::size_t>(n), 1);
  for (int j = n - 1; j > 0; --j) {
    const int p = parents[static_cast<std::size_t>(j)];
    if (p < 0 || p >= j) continue;
    sum[static_cast<std::size_t>(p)] += sum[static_cast<std::size_t>(j)];
    count[static_cast<std::size_t>(p)] += count[static_cast<std::size_t>(j)];
  }
  // Reach of subtree(c) relative to a point: farthest |dx| and farthest downward dy.
  const auto reach = [&](int c, const glm::vec3& from, float& lateral, float& down) {
    lateral = 0.f;
    down = 0.f;
    std::vector<char> inside(static_cast<std::size_t>(n), 0);
    inside[static_cast<std::size_t>(c)] = 1;
    for (int j = c; j < n; ++j) {
      if (j > c) {
        const int p = parents[static_cast<std::size_t>(j)];
        if (p < 0 || !inside[static_cast<std::size_t>(p)]) continue;
        inside[static_cast<std::size_t>(j)] = 1;
      }
      const glm::vec3 d = positions_m[static_cast<std::size_t>(j)] - from;
      lateral = std::fmax(lateral, std::fabs(d.x));
      down = std::fmax(down, -d.y);
    }
  };
  std::vector<char> torso(static_cast<std::size_t>(n), 0);
  torso[0] = 1;
  constexpr float kMinReach_m = 0.2f;  // longer than any hand or foot, shorter than any arm or leg
  for (int j = 1; j < n; ++j) {
    const int p = parents[static_cast<std::size_t>(j)];
    if (p < 0 || p >= j) continue;
    if (!torso[static_cast<std::size_t>(p)]) {
      limb[static_cast<std::size_t>(j)] = limb[static_cast<std::size_t>(p)];
      continue;
    }
    const glm::vec3& from = positions_m[static_cast<std::size_t>(p)];
    const glm::vec3 centre = sum[static_cast<std::size_t>(j)] / static_cast<float>(count[static_cast<std::size_t>(j)]);
    const glm::vec3 d = centre - from;
    float lateral = 0.f, down = 0.f;
    reach(j, from, lateral, down);
    const bool left = centre.x - positions_m[0].x > 0.f;
    if (std::fabs(d.x) > std::fabs(d.y) && lateral >= kMinReach_m) {
      limb[static_cast<std::size_t>(j)] = left ? PlayerLimb::left_arm : PlayerLimb::right_arm;
    } else if (d.y < 0.f && -d.y >= std::fabs(d.x) && down >= kMinReach_m) {
      limb[static_cast<std::size_t>(j)] = left ? PlayerLimb::left_leg : PlayerLimb::right_leg;
    } else {
      torso[static_cast<std::size_t>(j)] = 1;
    }
  }
  return limb;
}

inline std::vector<PlayerLimb> player_limbs(const Skeleton& skeleton) {
  const Pose rest(skeleton.joint_count());
  GlobalPose g;
  forward_kinematics(skeleton, rest, g);
  return player_limbs(skeleton.parents(),
                      std::vector<glm::vec3>(g.positions_m.begin(), g.positions_m.begin() + skeleton.joint_count()));
}

inline PlayerClip make_player_clip(const Skeleton& skeleton, const std::vector<Pose>& input,
                                   const std::vector<Pose>& output, double frame_rate_hz, std::string title) {
  const std::string where = title.empty() ? skeleton.name() : title;
  if (input.size() != output.size())
    throw Error(where, 0,
                "make_player_clip: " + std::to_string(input.size()) + " input poses but " +
                    std::to_string(output.size()) + " output poses");
  if (input.empty()) throw Error(where, 0, "make_player_clip: no frames");
  const int n = skeleton.joint_count();
  PlayerClip clip;
  clip.title = std::move(title);
  clip.frame_rate_hz = frame_rate_hz;
  for (int j = 0; j < n; ++j) {
    clip.joint_names.push_back(skeleton.joint_name(j));
    clip.parents.push_back(skeleton.parent(j));
    if (skeleton.joint(j).has_end_site) clip.tip_joints.push_back(j);
  }
  clip.limbs = player_limbs(skeleton);
  clip.frames.resize(input.size());
  GlobalPose g;
  for (std::size_t f = 0; f < input.size(); ++f) {
    PlayerFrame& frame = clip.frames[f];
    for (int side = 0; side < 2; ++side) {
      const Pose& pose = side == 0 ? input[f] : output[f];
      if (pose.joint_count != n)
        throw Error(where, 0,
                    std::string("make_player_clip: ") + (side == 0 ? "input" : "output") + " pose " + std::to_string(f) +
                        " has " + std::to_string(pose.joint_count) + " joints, the skeleton " + std::to_string(n));
      forward_kinematics(skeleton, pose, g);
      std::vector<glm::vec3>& pos = side == 0 ? frame.input_m : frame.output_m;
      std::vector<glm::vec3>& tips = side == 0 ? frame.input_tips_m : frame.output_tips_m;
      pos.assign(g.positions_m.begin(), g.positions_m.begin() + n);
      tips.clear();
      for (const int j : clip.tip_joints) tips.push_back(g.end_positions_m[static_cast<std::size_t>(j)]);
    }
  }
  return clip;
}

namespace detail {
inline std::string player_page_head();
inline std::string player_page_body();
inline std::string player_page_script();
}  // namespace detail

inline std::string format_html_player(const PlayerClip& clip) {
  const std::string where = clip.title.empty() ? std::string("html player") : clip.title;
  const int n = static_cast<int>(clip.joint_names.size());
  const int tips = static_cast<int>(clip.tip_joints.size());
  const int points = n + tips;
  const int frames = static_cast<int>(clip.frames.size());
  const int scores = static_cast<int>(clip.score_names.size());
  const int cues = static_cast<int>(clip.cue_names.size());

  // --- validation -----------------------------------------------------------------
  if (n == 0) throw Error(where, 0, "player clip has no joints");
  if (frames == 0) throw Error(where, 0, "player clip has no frames");
  if (!(clip.frame_rate_hz > 0.0) || !std::isfinite(clip.frame_rate_hz))
    throw Error(where, 0, "player clip frame rate must be positive, got " + std::to_string(clip.frame_rate_hz));
  if (static_cast<int>(clip.parents.size()) != n)
    throw Error(where, 0, "player clip has " + std::to_string(n) + " joint names but " +
                              std::to_string(clip.parents.size()) + " parents");
  for (int j = 0; j < n; ++j) {
    const int p = clip.parents[static_cast<std::size_t>(j)];
    if (clip.joint_names[static_cast<std::size_t>(j)].empty())
      throw Error(where, 0, "joint " + std::to_string(j) + " has an empty name");
    if ((j == 0 && p != -1) || (j > 0 && (p < 0 || p >= j)))
      throw Error(where, 0,
                  "joint " + std::to_string(j) + " ('" + clip.joint_names[static_cast<std::size_t>(j)] +
                      "') has parent " + std::to_string(p) + "; joint 0 must be the only root and parents come first");
  }
  if (!clip.limbs.empty() && static_cast<int>(clip.limbs.size()) != n)
    throw Error(where, 0, "player clip has " + std::to_string(clip.limbs.size()) + " limbs for " + std::to_string(n) + " joints");
  for (const PlayerLimb l : clip.limbs)
    if (static_cast<int>(l) >= kPlayerLimbCount) throw Error(where, 0, "limb index out of range");
  for (const int t : clip.tip_joints)
    if (t < 0 || t >= n) throw Error(where, 0, "tip joint index " + std::to_string(t) + " out of range");
  if (scores > kPlayerMaxScores)
    throw Error(where, 0, "player clip has " + std::to_string(scores) + " score names; at most " +
                              std::to_string(kPlayerMaxScores) + " are shown");
  if (cues == 0 || cues > 31) throw Error(where, 0, "player clip needs 1 to 31 cue names");
  for (int f = 0; f < frames; ++f) {
    const PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    const std::string at = "frame " + std::to_string(f) + ": ";
    if (static_cast<int>(fr.input_m.size()) != n || static_cast<int>(fr.output_m.size()) != n)
      throw Error(where, 0, at + "input has " + std::to_string(fr.input_m.size()) + " and output " +
                                std::to_string(fr.output_m.size()) + " positions for " + std::to_string(n) + " joints");
    if (static_cast<int>(fr.input_tips_m.size()) != tips || static_cast<int>(fr.output_tips_m.size()) != tips)
      throw Error(where, 0, at + "needs " + std::to_string(tips) + " input and output tip positions");
    if (!fr.label.empty() && static_cast<int>(fr.label.size()) != n)
      throw Error(where, 0, at + "has " + std::to_string(fr.label.size()) + " labels for " + std::to_string(n) + " joints");
    if (!fr.replaced.empty() && static_cast<int>(fr.replaced.size()) != n)
      throw Error(where, 0, at + "has " + std::to_string(fr.replaced.size()) + " replaced flags for " + std::to_string(n) + " joints");
    if (!fr.cue.empty() && static_cast<int>(fr.cue.size()) != n)
      throw Error(where, 0, at + "has " + std::to_string(fr.cue.size()) + " cues for " + std::to_string(n) + " joints");
    if (!fr.scores.empty() && static_cast<int>(fr.scores.size()) != n * scores)
      throw Error(where, 0, at + "has " + std::to_string(fr.scores.size()) + " scores, expected joints x score names = " +
                                std::to_string(n * scores));
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (!fr.label.empty() && static_cast<int>(fr.label[ju]) > 2)
        throw Error(where, 0, at + "joint " + std::to_string(j) + " has label " + std::to_string(static_cast<int>(fr.label[ju])) + " (0..2)");
      if (!fr.replaced.empty() && fr.replaced[ju] > 1)
        throw Error(where, 0, at + "joint " + std::to_string(j) + " has replaced flag " + std::to_string(fr.replaced[ju]) + " (0/1)");
      if (!fr.cue.empty() && fr.cue[ju] >= cues)
        throw Error(where, 0, at + "joint " + std::to_string(j) + " has cue " + std::to_string(fr.cue[ju]) +
                                  " but there are " + std::to_string(cues) + " cue names");
    }
  }
  for (const PlayerFault& fault : clip.faults) {
    if (fault.joint < 0 || fault.joint >= n || fault.first_frame < 0 || fault.last_frame < fault.first_frame ||
        fault.last_frame >= frames)
      throw Error(where, 0,
                  "fault '" + fault.kind + "' on joint " + std::to_string(fault.joint) + " frames " +
                      std::to_string(fault.first_frame) + ".." + std::to_string(fault.last_frame) + " is out of range");
  }

  std::vector<PlayerLimb> limbs = clip.limbs;
  if (limbs.empty()) limbs = player_limbs(clip.parents, clip.frames.front().output_m);

  // --- JSON -------------------------------------------------------------------------
  std::string json;
  json.reserve(static_cast<std::size_t>(frames) * static_cast<std::size_t>(points) * 3u * 4u + 4096u);
  json += "{\"format\":\"posegraft-player\",\"version\":1,\"title\":";
  detail::append_player_json_string(json, clip.title);
  json += ",\"fps\":";
  detail::append_number(json, clip.frame_rate_hz, 10);
  json += ",\"frames\":" + std::to_string(frames);
  json += ",\"joints\":";
  detail::append_player_strings(json, clip.joint_names);
  json += ",\"parents\":[";
  for (int j = 0; j < n; ++j) json += (j ? "," : "") + std::to_string(clip.parents[static_cast<std::size_t>(j)]);
  json += "],\"limbs\":[";
  for (int j = 0; j < n; ++j) json += (j ? "," : "") + std::to_string(static_cast<int>(limbs[static_cast<std::size_t>(j)]));
  json += "],\"limb_names\":[";
  for (int l = 0; l < kPlayerLimbCount; ++l) {
    if (l) json += ',';
    detail::append_player_json_string(json, detail::player_limb_name(l));
  }
  json += "],\"tips\":[";
  for (int t = 0; t < tips; ++t) json += (t ? "," : "") + std::to_string(clip.tip_joints[static_cast<std::size_t>(t)]);
  json += "],\"label_names\":[\"confident\",\"low\",\"missing\"],\"cue_names\":";
  detail::append_player_strings(json, clip.cue_names);
  json += ",\"score_names\":";
  detail::append_player_strings(json, clip.score_names);

  // Positions: integer mm. Input: per channel, the change from the previous frame.
  // Output: per channel, the change of (output - input) from the previous frame, so a
  // clip whose output equals its input costs a few characters. `held` is exactly what
  // the page decodes (an absent point repeats its last value), so all of it is exact.
  const std::size_t channels = static_cast<std::size_t>(points) * 3u;
  std::vector<long long> held(channels, 0), held_diff(channels, 0);
  std::string input_stream, output_stream, input_absent = "[", output_absent = "[";
  detail::PlayerStreamWriter input_writer{input_stream}, output_writer{output_stream};
  for (int f = 0; f < frames; ++f) {
    const PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    std::string absent_in, absent_out;
    for (int q = 0; q < points; ++q) {
      const glm::vec3& in = q < n ? fr.input_m[static_cast<std::size_t>(q)] : fr.input_tips_m[static_cast<std::size_t>(q - n)];
      const glm::vec3& out = q < n ? fr.output_m[static_cast<std::size_t>(q)] : fr.output_tips_m[static_cast<std::size_t>(q - n)];
      const bool in_ok = detail::player_finite(in), out_ok = detail::player_finite(out);
      if (!in_ok) absent_in += "," + std::to_string(q);
      if (!out_ok) absent_out += "," + std::to_string(q);
      for (int c = 0; c < 3; ++c) {
        const std::size_t k = static_cast<std::size_t>(q) * 3u + static_cast<std::size_t>(c);
        const long long v = in_ok ? detail::player_mm(in[c], where, f, q, "input") : held[k];
        input_writer.put(v - held[k]);
        held[k] = v;
        const long long d = out_ok ? detail::player_mm(out[c], where, f, q, "output") - v : held_diff[k];
        output_writer.put(d - held_diff[k]);
        held_diff[k] = d;
      }
    }
    const auto list = [f](std::string& to, const std::string& items) {
      if (items.empty()) return;
      if (to.size() > 1) to += ',';
      to += "[" + std::to_string(f) + items + "]";
    };
    list(input_absent, absent_in);
    list(output_absent, absent_out);
  }
  input_writer.flush();
  output_writer.flush();
  json += ",\"input\":\"" + input_stream + "\",\"output\":\"" + output_stream + "\",\"input_absent\":" + input_absent +
          "],\"output_absent\":" + output_absent + "]";

  json += ",\"states\":[";
  bool first_state = true;
  for (int f = 0; f < frames; ++f) {
    const PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    std::string items;
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const int label = fr.label.empty() ? 0 : static_cast<int>(fr.label[ju]);
      const int replaced = fr.replaced.empty() ? 0 : fr.replaced[ju];
      const int cue = fr.cue.empty() ? 0 : fr.cue[ju];
      const int code = label | (replaced << 2) | (cue << 3);
      if (code != 0) items += "," + std::to_string(j) + "," + std::to_string(code);
    }
    if (items.empty()) continue;
    if (!first_state) json += ',';
    first_state = false;
    json += "[" + std::to_string(f) + items + "]";
  }
  json += "],\"scores\":[";
  if (scores > 0) {
    bool first_score = true;
    for (int f = 0; f < frames; ++f) {
      const PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
      for (int k = 0; k < n * scores; ++k) {
        if (!first_score) json += ',';
        first_score = false;
        const float s = fr.scores.empty() ? std::nanf("") : fr.scores[static_cast<std::size_t>(k)];
        if (std::isfinite(s)) {
          // 4 significant digits: enough to compare a score with its threshold by eye.
          detail::append_number(json, static_cast<double>(s), 4);
        } else {
          json += "null";
        }
      }
    }
  }
  json += "],\"faults\":[";
  for (std::size_t i = 0; i < clip.faults.size(); ++i) {
    const PlayerFault& fault = clip.faults[i];
    if (i) json += ',';
    json += "[" + std::to_string(fault.joint) + "," + std::to_string(fault.first_frame) + "," +
            std::to_string(fault.last_frame) + ",";
    detail::append_player_json_string(json, fault.kind);
    json += "]";
  }
  json += "]}";

  std::string page;
  page.reserve(json.size() + 65536u);
  page += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>";
  page += detail::player_html_escape(clip.title.empty() ? std::string("posegraft player") : clip.title + " - posegraft player");
  page += "</title>\n";
  page += detail::player_page_head();
  page += detail::player_page_body();
  page += "<script type=\"application/json\" id=\"posegraft-data\">";
  page += json;
  page += "</script>\n<script>\n";
  page += detail::player_page_script();
  page += "</script>\n</body>\n</html>\n";
  return page;
}

inline void write_html_player(const std::string& path, const PlayerClip& clip) {
  write_text_file_atomic(path, format_html_player(clip));
}

}  // namespace posegraft::io

// ---------------------------------------------------------------------------
// The page: style, markup and script, written for posegraft (no third-party code).
// The script is split into several raw literals because some compilers cap the
// length of one string literal.
// ---------------------------------------------------------------------------

namespace posegraft::io::detail {

// Rest of <head>: content security policy (no network at all), style.
inline std::string player_page_head() {
  std::string out;
  out += R"PGPAGE(<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data: blob:">
<meta name="generator" content="posegraft html_player">
<style>
:root { --bg: #121720; --panel: #1a202b; --line: #2a3140; --text: #dfe5ef; --muted: #8d97aa; }
* { box-sizing: border-box; }
html, body { margin: 0; height: 100%; background: var(--bg); color: var(--text);
  font: 13px/1.4 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; }
body { display: flex; flex-direction: column; overflow: hidden; }
header { display: flex; align-items: baseline; gap: 14px; padding: 7px 14px; border-bottom: 1px solid var(--line); }
header h1 { font-size: 15px; margin: 0; font-weight: 600; }
.muted, header .sub { color: var(--muted); }
#main { flex: 1; display: flex; min-height: 0; }
#view { position: relative; flex: 1; min-width: 0; }
#scene { position: absolute; left: 0; top: 0; width: 100%; height: 100%; cursor: grab; touch-action: none; display: block; }
#tooltip { position: absolute; display: none; pointer-events: none; background: rgba(14, 18, 26, 0.94);
  border: 1px solid #3a4356; border-radius: 5px; padding: 6px 9px; font-size: 12px; max-width: 320px; }
aside { width: 290px; flex: none; padding: 4px 14px 10px; background: var(--panel); border-left: 1px solid var(--line); overflow: auto; }
aside h2 { font-size: 11px; text-transform: uppercase; letter-spacing: 0.07em; color: var(--muted); margin: 14px 0 6px; }
.legend div { display: flex; align-items: center; gap: 8px; margin: 3px 0; }
.dot { width: 12px; height: 12px; border-radius: 50%; display: inline-block; flex: none; }
.bar { width: 14px; height: 5px; display: inline-block; flex: none; }
.jname { display: flex; align-items: center; gap: 7px; font-size: 14px; }
table { border-collapse: collapse; margin-top: 4px; width: 100%; table-layout: fixed; }
td { padding: 1px 6px 1px 0; vertical-align: top; overflow-wrap: anywhere; }
td:first-child { color: var(--muted); width: 52%; }
#tooltip table { width: 300px; }
aside label { display: block; margin: 4px 0; }
#timeline { padding: 7px 14px 9px; background: var(--panel); border-top: 1px solid var(--line); }
.controls { display: flex; align-items: center; gap: 6px; flex-wrap: wrap; }
button, select { background: #283041; color: var(--text); border: 1px solid #3a4356; border-radius: 4px;
  padding: 3px 9px; font: inherit; cursor: pointer; }
button:hover, select:hover { background: #334058; }
#play { min-width: 78px; }
#slider { flex: 1; min-width: 180px; }
#frame-label { min-width: 210px; font-variant-numeric: tabular-nums; color: var(--muted); }
#strip { display: block; width: 100%; height: 67px; margin-top: 7px; cursor: pointer; touch-action: none; }
#pg-status { position: fixed; left: 50%; top: 40%; transform: translateX(-50%); background: #5a1d1d; padding: 12px 16px; border-radius: 6px; }
#pg-status[hidden] { display: none; }
.small { font-size: 12px; }
</style>
</head>
)PGPAGE";
  return out;
}

// Markup of <body>, before the data block.
inline std::string player_page_body() {
  std::string out;
  out += R"PGPAGE(<body>
<header><h1 id="pg-title">posegraft player</h1><span class="sub" id="pg-sub"></span></header>
<div id="main">
<div id="view"><canvas id="scene"></canvas><div id="tooltip"></div></div>
<aside>
<h2>Joints</h2>
<div class="legend">
<div><span class="dot" style="background:rgb(61,126,255)"></span>confident</div>
<div><span class="dot" style="background:rgb(255,65,54)"></span>low confidence</div>
<div><span class="dot" style="background:rgb(255,220,0)"></span>missing (not reported)</div>
<div><span class="dot" style="background:rgb(46,204,64)"></span>replaced / completed (output)</div>
</div>
<h2>Strip under the timeline</h2>
<div class="legend small">
<div><span class="bar" style="background:rgb(255,65,54)"></span>a joint of the limb is low</div>
<div><span class="bar" style="background:rgb(255,220,0)"></span>a joint of the limb is missing</div>
<div><span class="bar" style="background:rgb(46,204,64)"></span>a joint of the limb was replaced</div>
<div><span class="bar" style="background:rgb(190,120,255)"></span>injected fault (evaluation clips)</div>
</div>
<h2>Inspect</h2>
<div id="joint-info"></div>
<h2>View</h2>
<label><input type="checkbox" id="overlay"> overlay input on output (O)</label>
<label><input type="checkbox" id="follow" checked> camera follows the figure</label>
<button id="reset" type="button">reset camera (R)</button>
<p class="muted small">Drag to orbit, wheel to zoom, double-click to reset. Space plays or pauses,
&larr;/&rarr; step (Shift: 10 frames), [ and ] jump to the previous or next flagged frames. Click the strip to jump.</p>
</aside>
</div>
<div id="timeline">
<div class="controls">
<button id="first" type="button" title="first frame (Home)">&#8676;</button>
<button id="prev" type="button" title="previous frame (&larr;)">&#9664;&#9474;</button>
<button id="play" type="button" title="play / pause (space)">&#9654; play</button>
<button id="next" type="button" title="next frame (&rarr;)">&#9474;&#9654;</button>
<button id="last" type="button" title="last frame (End)">&#8677;</button>
<button id="prevflag" type="button" title="previous flagged frames ([)">&#9664; flag</button>
<button id="nextflag" type="button" title="next flagged frames (])">flag &#9654;</button>
<input type="range" id="slider" min="0" max="0" value="0" step="1" aria-label="frame">
<span id="frame-label"></span>
<label>speed <select id="speed">
<option value="0.1">0.1&times;</option><option value="0.25">0.25&times;</option><option value="0.5">0.5&times;</option>
<option value="1" selected>1&times;</option><option value="2">2&times;</option><option value="4">4&times;</option>
</select></label>
</div>
<canvas id="strip"></canvas>
</div>
<div id="pg-status" hidden></div>
<noscript><p style="position:fixed;left:20px;top:60px">This player draws with JavaScript; please allow it for this file.</p></noscript>
)PGPAGE";
  return out;
}

// The player: decoding, projection, drawing, picking, timeline, ready marker.
inline std::string player_page_script() {
  std::string out;
  out += R"PGPAGE("use strict";
(function () {
const T0 = performance.now();
const statusEl = document.getElementById("pg-status");
function fail(msg) {
  document.body.dataset.ready = "error";
  statusEl.dataset.error = String(msg);
  statusEl.textContent = "The player could not start: " + msg;
  statusEl.hidden = false;
}
window.addEventListener("error", function (e) { fail(e.message); });

// Hot loops live in small functions: engines optimise them at once, where the same
// loop inside the long start() would run interpreted for a while.
// Decodes a position stream (codec in the header comment of html_player.hpp) into
// `count` integers, each the change from the value `stride` places before (the same
// channel one frame earlier); adds `base` when given. Integer millimetres fit 32 bits:
// the writer rejects |x| >= 1e6 m.
const DIGIT = new Int8Array(128).fill(-1);
for (let i = 0; i < 64; i++) DIGIT["ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_".charCodeAt(i)] = i;
function decodeStream(s, count, stride, base) {
  const d = new Int32Array(count), n = s.length;
  let k = 0, i = 0;
  while (i < n) {
    let code = s.charCodeAt(i++), c = code < 128 ? DIGIT[code] : -1, t = c;
    if (c < 0) throw new Error("bad character in a position stream");
    if (c >= 32) {  // a token of several digits (the common one-digit token skips this)
      t = c & 31;
      let mul = 32;
      do {
        if (i >= n) throw new Error("position stream ends inside a number");
        code = s.charCodeAt(i++);
        c = code < 128 ? DIGIT[code] : -1;
        if (c < 0) throw new Error("bad character in a position stream");
        t += (c & 31) * mul;
        mul *= 32;
      } while (c >= 32);
    }
    if (t % 2 === 1) {  // a run of zeros: the array holds them already
      k += (t - 1) / 2;
      if (k > count) break;
      continue;
    }
    if (k >= count) { k++; break; }
    const z = t / 2;
    d[k++] = z % 2 === 1 ? -(z + 1) / 2 : z / 2;
  }
  if (k !== count || i !== n) throw new Error("position stream does not hold the " + count + " values of frames x points x 3");
  for (let j = stride; j < count; j++) d[j] += d[j - stride];
  if (base) for (let j = 0; j < count; j++) d[j] += base[j];
  return d;
}
// Lowest point of (up to about 600 of) the frames: the floor is a low percentile of these.
function lowestPoints(outMM, absent, frames, points) {
  const minY = [], step = Math.max(1, Math.floor(frames / 600));
  for (let f = 0; f < frames; f += step) {
    let m = Infinity;
    for (let q = 0; q < points; q++) if (!absent[f * points + q]) m = Math.min(m, outMM[(f * points + q) * 3 + 1] * 0.001);
    if (m < Infinity) minY.push(m);
  }
  return minY;
}

function start() {
// ---------------------------------------------------------------- data
const D = JSON.parse(document.getElementById("posegraft-data").textContent);
const T_PARSED = performance.now();
if (D.format !== "posegraft-player" || D.version !== 1) throw new Error("not a posegraft-player version 1 data block");
const J = D.joints.length, NT = D.tips.length, P = J + NT, F = D.frames, S = D.score_names.length;
const STRIDE = P * 3;
if (!(F > 0) || !(J > 0)) throw new Error("clip has no frames or no joints");
if (D.parents.length !== J || D.limbs.length !== J) throw new Error("parents/limbs do not match the joints");
const parents = D.parents, limbs = D.limbs, tips = D.tips;
const NL = D.limb_names.length;

// Positions in integer millimetres; the output as input + its decoded difference.
const inMM = decodeStream(D.input, F * STRIDE, STRIDE, null);
const outMM = decodeStream(D.output, F * STRIDE, STRIDE, inMM);
D.input = D.output = null;  // the decoded arrays are all that is kept
const absent = [new Uint8Array(F * P), new Uint8Array(F * P)];
[D.input_absent, D.output_absent].forEach(function (list, side) {
  for (const rec of list) for (let i = 1; i < rec.length; i++) absent[side][rec[0] * P + rec[i]] = 1;
});
const mm = [inMM, outMM];

const label = new Uint8Array(F * J), repl = new Uint8Array(F * J), cue = new Uint8Array(F * J);
// Per frame and limb: bit 1 low, 2 missing, 4 replaced, 8 injected fault.
const sev = new Uint8Array(F * NL);
let flaggedCount = 0, replacedCount = 0;
for (const rec of D.states) {
  const f = rec[0];
  if (!(f >= 0 && f < F) || (rec.length - 1) % 2 !== 0) throw new Error("bad states record");
  for (let i = 1; i < rec.length; i += 2) {
    const j = rec[i], code = rec[i + 1], k = f * J + j;
    if (!(j >= 0 && j < J)) throw new Error("bad states joint " + j);
    label[k] = code & 3; repl[k] = (code >> 2) & 1; cue[k] = code >> 3;
    sev[f * NL + limbs[j]] |= (label[k] === 1 ? 1 : 0) | (label[k] === 2 ? 2 : 0) | (repl[k] ? 4 : 0);
    if (label[k]) flaggedCount++;
    if (repl[k]) replacedCount++;
  }
}
const scores = new Float32Array(S ? F * J * S : 0);
if (D.scores.length !== scores.length) throw new Error("scores hold " + D.scores.length + " values, expected " + scores.length);
for (let i = 0; i < scores.length; i++) scores[i] = D.scores[i] === null ? NaN : D.scores[i];
const faults = D.faults.map(function (a) { return { joint: a[0], first: a[1], last: a[2], kind: a[3] }; });

for (const ft of faults) for (let f = Math.max(0, ft.first); f <= Math.min(F - 1, ft.last); f++) sev[f * NL + limbs[ft.joint]] |= 8;
const flaggedFrames = [];
for (let f = 0; f < F; f++) {
  let any = 0;
  for (let l = 0; l < NL; l++) any |= sev[f * NL + l];
  if (any) flaggedFrames.push(f);
}

// Geometry: ground height, figure size, bone radii (from the output's first frame).
function pt(side, f, q, o) {
  const b = (f * P + q) * 3, a = mm[side];
  o[0] = a[b] * 0.001; o[1] = a[b + 1] * 0.001; o[2] = a[b + 2] * 0.001;
  return o;
}
const minY = lowestPoints(outMM, absent[1], F, P);
let topY = -Infinity;
for (let q = 0; q < P; q++) if (!absent[1][q]) topY = Math.max(topY, outMM[q * 3 + 1] * 0.001);
minY.sort(function (a, b) { return a - b; });
// A low percentile rather than the minimum: a few bad frames must not sink the floor.
const groundY = minY.length ? minY[Math.floor(0.02 * (minY.length - 1))] : 0;
const height = Math.max(0.5, isFinite(topY) ? topY - groundY : 1.7);
const boneR = new Float32Array(P);  // radius of the bone ending at point q (joint j from its parent; tip t from its joint)
{
  const a = [0, 0, 0], b = [0, 0, 0];
  for (let q = 1; q < P; q++) {
    const from = q < J ? parents[q] : tips[q - J];
    if (from < 0) continue;
    let len = 0, n = 0;
    for (let f = 0; f < F && n < 5; f += Math.max(1, Math.floor(F / 5))) {
      if (absent[1][f * P + q] || absent[1][f * P + from]) continue;
      pt(1, f, q, a); pt(1, f, from, b);
      len += Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); n++;
    }
    len = n ? len / n : 0.1;
    const lim = q < J ? limbs[q] : limbs[tips[q - J]];
    boneR[q] = lim === 0 ? Math.min(0.07, Math.max(0.012, 0.2 * len)) : Math.min(0.05, Math.max(0.007, 0.13 * len));
  }
}
const jointR = new Float32Array(J);
for (let j = 0; j < J; j++) jointR[j] = 0.012;
for (let q = 1; q < P; q++) {
  const from = q < J ? parents[q] : tips[q - J];
  if (from < 0) continue;
  if (q < J) jointR[q] = Math.max(jointR[q], boneR[q] * 1.15);
  jointR[from] = Math.max(jointR[from], Math.min(boneR[q] * 1.15, 0.06));
}
// A head ball (neutral colour, behind the head's joints) centred between the head joint
// and its children (eyes in the CMU skeleton); it only makes the figure readable.
const HEAD = D.joints.findIndex(function (n) { return /^head$/i.test(n); });
const headParts = HEAD < 0 ? [] : [HEAD].concat(parents.map(function (p, j) { return p === HEAD ? j : -1; }).filter(function (j) { return j >= 0; }));
const HEAD_R = 0.095;

// ---------------------------------------------------------------- colours
const COLORS = { confident: [61, 126, 255], low: [255, 65, 54], missing: [255, 220, 0], replaced: [46, 204, 64] };
const LABEL_COLORS = [COLORS.confident, COLORS.low, COLORS.missing];
const BONE = [[176, 184, 198], [206, 200, 190]];
function rgb(c, k, a) {
  const r = Math.max(0, Math.min(255, Math.round(c[0] * k))), g = Math.max(0, Math.min(255, Math.round(c[1] * k))),
        b = Math.max(0, Math.min(255, Math.round(c[2] * k)));
  return a === undefined ? "rgb(" + r + "," + g + "," + b + ")" : "rgba(" + r + "," + g + "," + b + "," + a + ")";
}
function mix(c, d, t) { return [c[0] + (d[0] - c[0]) * t, c[1] + (d[1] - c[1]) * t, c[2] + (d[2] - c[2]) * t]; }
const WHITE = [255, 255, 255];
// Colour class of joint j in frame f on figure side (0 input, 1 output): Figure 2 of the paper.
function colorClass(side, f, j) {
  const k = f * J + j;
  if (side === 1 && repl[k]) return "replaced";
  return D.label_names[label[k]] || "confident";
}

// ---------------------------------------------------------------- DOM
const $ = function (id) { return document.getElementById(id); };
const scene = $("scene"), ctx = scene.getContext("2d"), view = $("view"), tooltip = $("tooltip");
const strip = $("strip"), sctx = strip.getContext("2d"), slider = $("slider");
const info = $("joint-info"), frameLabel = $("frame-label");
$("pg-title").textContent = D.title || "posegraft player";
$("pg-sub").textContent = F + " frames at " + (+D.fps.toFixed(3)) + " fps (" + (F / D.fps).toFixed(1) + " s), " + J + " joints";
slider.max = String(F - 1);
function esc(s) { return String(s).replace(/[&<>"']/g, function (c) { return "&#" + c.charCodeAt(0) + ";"; }); }

// ---------------------------------------------------------------- state
const params = new URLSearchParams(location.hash.slice(1));
const num = function (k, d) { const v = parseFloat(params.get(k)); return isFinite(v) ? v : d; };
const CAM0 = { yaw: 0.55, pitch: 0.2, dist: 0.9 + 1.45 * height };
const cam = { yaw: num("yaw", CAM0.yaw), pitch: num("pitch", CAM0.pitch), dist: num("dist", CAM0.dist) };
let overlay = params.get("overlay") === "1", follow = params.get("follow") !== "0";
let frame = Math.max(0, Math.min(F - 1, Math.round(num("frame", 0))));
let playing = params.get("play") === "1", speed = 1, playhead = frame, lastT = null, dirty = true;
let hover = null, selected = null, hits = [];
$("overlay").checked = overlay; $("follow").checked = follow;
// #select=NAME (&side=0 for the input figure) pins a joint, e.g. in a link to a fault.
if (params.has("select")) {
  const j = D.joints.indexOf(params.get("select"));
  if (j >= 0) selected = { j: j, side: params.get("side") === "0" ? 0 : 1 };
}

// Follow target: the output root over the ground; fixed target = centre of its path.
const centre = [0, 0, 0];
{
  let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
  for (let f = 0; f < F; f++) {
    const x = outMM[f * STRIDE] * 0.001, z = outMM[f * STRIDE + 2] * 0.001;
    lo = [Math.min(lo[0], x), Math.min(lo[1], z)]; hi = [Math.max(hi[0], x), Math.max(hi[1], z)];
  }
  centre[0] = (lo[0] + hi[0]) / 2; centre[2] = (lo[1] + hi[1]) / 2;
}
function target(f) {
  const y = groundY + 0.48 * height;
  if (!follow) return [centre[0], y, centre[2]];
  return [outMM[f * STRIDE] * 0.001, y, outMM[f * STRIDE + 2] * 0.001];
}

// ---------------------------------------------------------------- camera and projection
const FOV = 0.8, NEAR = 0.05;
function camera(vp, tg) {
  const cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch), cy = Math.cos(cam.yaw), sy = Math.sin(cam.yaw);
  const fw = [-cp * sy, -sp, -cp * cy];
  const eye = [tg[0] + cam.dist * cp * sy, tg[1] + cam.dist * sp, tg[2] + cam.dist * cp * cy];
  let rx = -fw[2], rz = fw[0];
  const rl = Math.hypot(rx, rz) || 1; rx /= rl; rz /= rl;
  const up = [-rz * fw[1], rz * fw[0] - rx * fw[2], rx * fw[1]];
  // Light from the upper left, slightly behind the viewer.
  const L = norm([-0.45 * rx + 0.75 * up[0] - 0.5 * fw[0], 0.75 * up[1] - 0.5 * fw[1], -0.45 * rz + 0.75 * up[2] - 0.5 * fw[2]]);
  return { eye: eye, fw: fw, r: [rx, 0, rz], up: up, L: L, Ls: [L[0] * rx + L[2] * rz, -(L[0] * up[0] + L[1] * up[1] + L[2] * up[2])],
           focal: 0.5 * vp.h / Math.tan(FOV / 2), cx: vp.x + vp.w / 2, cy: vp.y + vp.h / 2 };
}
function norm(v) { const l = Math.hypot(v[0], v[1], v[2]) || 1; return [v[0] / l, v[1] / l, v[2] / l]; }
// Screen position, depth and pixels per metre of a world point; null behind the camera.
function project(C, p) {
  const dx = p[0] - C.eye[0], dy = p[1] - C.eye[1], dz = p[2] - C.eye[2];
  const z = dx * C.fw[0] + dy * C.fw[1] + dz * C.fw[2];
  if (z < NEAR) return null;
  const s = C.focal / z;
  return { x: C.cx + (dx * C.r[0] + dz * C.r[2]) * s, y: C.cy - (dx * C.up[0] + dy * C.up[1] + dz * C.up[2]) * s, z: z, s: s };
}

// ---------------------------------------------------------------- drawing
function viewports(W, H) {
  if (overlay) return [{ x: 0, y: 0, w: W, h: H, sides: [0, 1] }];
  const half = Math.floor(W / 2);
  return [{ x: 0, y: 0, w: half, h: H, sides: [0] }, { x: half, y: 0, w: W - half, h: H, sides: [1] }];
}
// World positions and projections of every point of one figure; null where absent.
function figurePoints(C, side, f) {
  const world = new Array(P), screen = new Array(P);
  for (let q = 0; q < P; q++) {
    if (absent[side][f * P + q]) { world[q] = null; screen[q] = null; continue; }
    const w = pt(side, f, q, [0, 0, 0]);
    world[q] = w; screen[q] = project(C, w);
  }
  return { world: world, screen: screen };
}
function boneFrom(q) { return q < J ? parents[q] : tips[q - J]; }
function colourJoint(q) { return q < J ? q : tips[q - J]; }
function collect(prims, C, side, f, alpha) {
  const fp = figurePoints(C, side, f);
  for (let q = 1; q < P; q++) {
    const from = boneFrom(q);
    if (from < 0) continue;
    const a = fp.screen[from], b = fp.screen[q], wa = fp.world[from], wb = fp.world[q];
    if (!a || !b) continue;
    const d = [wb[0] - wa[0], wb[1] - wa[1], wb[2] - wa[2]];
    const len = Math.hypot(d[0], d[1], d[2]);
    if (len < 0.001) continue;
    const cls = colorClass(side, f, colourJoint(q));
    const col = cls === "confident" ? BONE[side] : mix(BONE[side], COLORS[cls], 0.35);
    const dl = (d[0] * C.L[0] + d[1] * C.L[1] + d[2] * C.L[2]) / len;
)PGPAGE";
  out += R"PGPAGE(    // Brightest line of a lit cylinder: sin of the angle between its axis and the light.
    const shade = 0.5 + 0.5 * Math.sqrt(Math.max(0, 1 - dl * dl));
    prims.push({ kind: 0, z: 0.5 * (a.z + b.z), a: a, b: b, w: boneR[q] * (a.s + b.s), col: col, shade: shade, alpha: alpha });
  }
  if (HEAD >= 0 && fp.world[HEAD]) {
    const c = [0, 0, 0];
    let n = 0;
    for (const j of headParts) if (fp.world[j]) { c[0] += fp.world[j][0]; c[1] += fp.world[j][1]; c[2] += fp.world[j][2]; n++; }
    const a = project(C, [c[0] / n, c[1] / n, c[2] / n]);
    if (a) prims.push({ kind: 2, z: a.z + HEAD_R, x: a.x, y: a.y, R: HEAD_R * a.s, col: BONE[side], alpha: alpha });
  }
  for (let j = 0; j < J; j++) {
    const a = fp.screen[j];
    if (!a) continue;
    const cls = colorClass(side, f, j);
    prims.push({ kind: 1, z: a.z - jointR[j], x: a.x, y: a.y, R: Math.max(2.5, jointR[j] * a.s), col: COLORS[cls], cls: cls,
                 side: side, j: j, alpha: alpha });
  }
  return fp;
}
function line(g, a, b, ox, oy, w, style) {
  g.lineWidth = w; g.strokeStyle = style;
  g.beginPath(); g.moveTo(a.x + ox, a.y + oy); g.lineTo(b.x + ox, b.y + oy); g.stroke();
}
function drawBone(g, C, p) {
  const dx = p.b.x - p.a.x, dy = p.b.y - p.a.y, l = Math.hypot(dx, dy) || 1;
  let nx = -dy / l, ny = dx / l;
  if (nx * C.Ls[0] + ny * C.Ls[1] < 0) { nx = -nx; ny = -ny; }
  const w = Math.max(1.5, p.w);
  g.globalAlpha = p.alpha;
  line(g, p.a, p.b, 0, 0, w, rgb(p.col, p.shade * 0.55));
  line(g, p.a, p.b, nx * w * 0.1, ny * w * 0.1, w * 0.68, rgb(p.col, p.shade));
  line(g, p.a, p.b, nx * w * 0.22, ny * w * 0.22, w * 0.2, rgb(mix(p.col, WHITE, 0.55), p.shade));
  g.globalAlpha = 1;
}
function ball(g, C, p, inner) {
  const gr = g.createRadialGradient(p.x + C.Ls[0] * p.R * 0.4, p.y + C.Ls[1] * p.R * 0.4, p.R * 0.1, p.x, p.y, p.R);
  gr.addColorStop(0, rgb(mix(p.col, WHITE, 0.6), 1));
  gr.addColorStop(inner, rgb(p.col, 1));
  gr.addColorStop(1, rgb(p.col, 0.55));
  g.fillStyle = gr;
  g.beginPath(); g.arc(p.x, p.y, p.R, 0, 2 * Math.PI); g.fill();
  if (p.R > 4) { g.lineWidth = 1; g.strokeStyle = "rgba(0,0,0,0.35)"; g.stroke(); }
}
function drawHead(g, C, p) {
  g.globalAlpha = p.alpha;
  ball(g, C, p, 0.3);
  g.globalAlpha = 1;
}
function drawJoint(g, C, p) {
  g.globalAlpha = p.alpha;
  ball(g, C, p, 0.45);
  const sel = selected && selected.j === p.j, hov = hover && hover.j === p.j && hover.side === p.side;
  if (sel || hov) {
    g.lineWidth = 2; g.strokeStyle = sel ? "#ffffff" : "rgba(255,255,255,0.6)";
    g.beginPath(); g.arc(p.x, p.y, p.R + 3, 0, 2 * Math.PI); g.stroke();
  }
  g.globalAlpha = 1;
}
function drawGrid(g, C, tg) {
  const step = 0.5, n = 12, ext = n * step;
  const gx = Math.round(tg[0] / step) * step, gz = Math.round(tg[2] / step) * step;
  const buckets = [[], [], [], []];
  for (let i = -n; i <= n; i++) for (let k = -n; k < n; k++) for (let dir = 0; dir < 2; dir++) {
    const a = dir ? [gx + k * step, groundY, gz + i * step] : [gx + i * step, groundY, gz + k * step];
    const b = dir ? [gx + (k + 1) * step, groundY, gz + i * step] : [gx + i * step, groundY, gz + (k + 1) * step];
    const d = Math.hypot(0.5 * (a[0] + b[0]) - tg[0], 0.5 * (a[2] + b[2]) - tg[2]) / ext;
    if (d >= 1) continue;
    const pa = project(C, a), pb = project(C, b);
    if (!pa || !pb) continue;
    buckets[Math.min(3, Math.floor(d * 4))].push(pa, pb);
  }
  g.lineWidth = 1;
  for (let k = 0; k < 4; k++) {
    g.strokeStyle = "rgba(130,150,190," + (0.5 * (1 - k / 4)).toFixed(3) + ")";
    g.beginPath();
    const s = buckets[k];
    for (let i = 0; i < s.length; i += 2) { g.moveTo(s[i].x, s[i].y); g.lineTo(s[i + 1].x, s[i + 1].y); }
    g.stroke();
  }
}
function drawShadow(g, C, side, f) {
  g.strokeStyle = "rgba(0,0,0,0.2)"; g.lineCap = "round";
  for (let q = 1; q < P; q++) {
    const from = boneFrom(q);
    if (from < 0 || absent[side][f * P + q] || absent[side][f * P + from]) continue;
    const wa = pt(side, f, from, [0, 0, 0]), wb = pt(side, f, q, [0, 0, 0]);
    wa[1] = groundY; wb[1] = groundY;
    const a = project(C, wa), b = project(C, wb);
    if (!a || !b) continue;
    g.lineWidth = Math.max(1, boneR[q] * (a.s + b.s) * 1.2);
    g.beginPath(); g.moveTo(a.x, a.y); g.lineTo(b.x, b.y); g.stroke();
  }
}
const CAPTIONS = ["INPUT \u2014 as the sensor gave it", "OUTPUT \u2014 repaired"];
// Draws frame `frame` into g (W x H CSS pixels). Returns the drawn joints for picking.
function drawScene(g, W, H, opts) {
  const f = frame;
  if (opts.background) {
    const bg = g.createLinearGradient(0, 0, 0, H);
    bg.addColorStop(0, "#1b2130"); bg.addColorStop(1, "#0f131b");
    g.fillStyle = bg; g.fillRect(0, 0, W, H);
  } else {
    g.clearRect(0, 0, W, H);
  }
  g.lineCap = "round"; g.lineJoin = "round";
  const tg = target(f), picked = [];
  for (const vp of viewports(W, H)) {
    g.save();
    g.beginPath(); g.rect(vp.x, vp.y, vp.w, vp.h); g.clip();
    const C = camera(vp, tg);
    if (opts.grid) drawGrid(g, C, tg);
    const prims = [];
    for (const side of vp.sides) {
      if (!opts.figures[side]) continue;
      if (opts.grid && !(overlay && side === 0)) drawShadow(g, C, side, f);
      collect(prims, C, side, f, overlay && side === 0 ? 0.42 : 1);
    }
    prims.sort(function (a, b) { return b.z - a.z; });
    for (const p of prims) {
      if (p.kind === 0) drawBone(g, C, p);
      else if (p.kind === 2) drawHead(g, C, p);
      else { drawJoint(g, C, p); picked.push(p); }
    }
    if (opts.captions) {
      g.font = "600 12px system-ui, sans-serif"; g.fillStyle = "#9aa6bd";
      g.fillText(overlay ? "OUTPUT (solid) + INPUT (ghost)" : CAPTIONS[vp.sides[0]], vp.x + 12, vp.y + 20);
    }
    g.restore();
  }
  if (!overlay && opts.background) {
    g.fillStyle = "#2a3140"; g.fillRect(Math.floor(W / 2), 0, 1, H);
  }
  return picked;
}

// ---------------------------------------------------------------- fault strip
const ROW = 13, LABELW = 84;
let stripCache = null;
function stripGeom() { const W = strip.clientWidth; return { W: W, x0: LABELW, w: Math.max(1, W - LABELW - 6) }; }
function buildStrip() {
  const dpr = window.devicePixelRatio || 1, G = stripGeom(), H = NL * ROW + 2;
  strip.style.height = H + "px";
  strip.width = Math.max(1, Math.round(G.W * dpr)); strip.height = Math.round(H * dpr);
  const c = document.createElement("canvas");
  c.width = strip.width; c.height = strip.height;
  const g = c.getContext("2d");
  g.setTransform(dpr, 0, 0, dpr, 0, 0);
  g.font = "11px system-ui, sans-serif"; g.textBaseline = "middle";
  for (let l = 0; l < NL; l++) {
    const y = 1 + l * ROW;
    g.fillStyle = l % 2 ? "#222a38" : "#1c2330"; g.fillRect(G.x0, y, G.w, ROW - 1);
    g.fillStyle = "#9aa6bd"; g.fillText(D.limb_names[l], 4, y + ROW / 2);
  }
  for (let x = 0; x < G.w; x++) {
    const f0 = Math.floor(x * F / G.w), f1 = Math.max(f0 + 1, Math.floor((x + 1) * F / G.w));
    for (let l = 0; l < NL; l++) {
      let b = 0;
      for (let f = f0; f < f1 && f < F; f++) b |= sev[f * NL + l];
      if (!b) continue;
      const y = 1 + l * ROW;
      if (b & 3) { g.fillStyle = b & 2 ? "rgb(255,220,0)" : "rgb(255,65,54)"; g.fillRect(G.x0 + x, y + 3, 1, ROW - 7); }
      if (b & 4) { g.fillStyle = "rgb(46,204,64)"; g.fillRect(G.x0 + x, y + ROW - 4, 1, 3); }
      if (b & 8) { g.fillStyle = "rgb(190,120,255)"; g.fillRect(G.x0 + x, y, 1, 3); }
    }
  }
  stripCache = c;
}
function drawStrip() {
  if (!stripCache) buildStrip();
  const dpr = window.devicePixelRatio || 1, G = stripGeom();
  sctx.setTransform(1, 0, 0, 1, 0, 0);
  sctx.clearRect(0, 0, strip.width, strip.height);
  sctx.drawImage(stripCache, 0, 0);
  sctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  const x = G.x0 + (frame + 0.5) * G.w / F;
  sctx.fillStyle = "#ffffff"; sctx.fillRect(Math.round(x) - 1, 0, 2, NL * ROW + 2);
}
function stripFrame(e) {
  const r = strip.getBoundingClientRect(), G = stripGeom();
  return Math.floor((e.clientX - r.left - G.x0) / G.w * F);
}

// ---------------------------------------------------------------- inspection
function fmt(v) {
  if (!isFinite(v)) return "\u2014";
  const a = Math.abs(v);
  return a !== 0 && (a < 0.001 || a >= 1e5) ? v.toExponential(3) : String(+v.toPrecision(4));
}
function describe(side, j, f, full) {
  const k = f * J + j, cls = colorClass(side, f, j), c = COLORS[cls];
  let h = '<div class="jname"><span class="dot" style="background:' + rgb(c, 1) + '"></span><b>' + esc(D.joints[j]) +
          '</b></div><div class="muted">' + (side ? "output" : "input") + " figure \u00b7 frame " + f + " \u00b7 " +
          esc(D.limb_names[limbs[j]]) + "</div>";
  h += "<table>";
  h += "<tr><td>label</td><td>" + esc(D.label_names[label[k]]) + "</td></tr>";
  h += "<tr><td>replaced</td><td>" + (repl[k] ? "yes" : "no") + "</td></tr>";
  h += "<tr><td>deciding cue</td><td>" + esc(D.cue_names[cue[k]] !== undefined ? D.cue_names[cue[k]] : cue[k]) + "</td></tr>";
  for (let s = 0; s < S; s++) h += "<tr><td>" + esc(D.score_names[s]) + "</td><td>" + fmt(scores[k * S + s]) + "</td></tr>";
  if (full) {
    const ia = absent[0][f * P + j], oa = absent[1][f * P + j];
    if (ia) h += "<tr><td>input</td><td>not reported</td></tr>";
    if (!ia && !oa) {
      const a = pt(0, f, j, [0, 0, 0]), b = pt(1, f, j, [0, 0, 0]);
      h += "<tr><td>output \u2212 input</td><td>" + Math.round(1000 * Math.hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2])) + " mm</td></tr>";
    }
  }
  for (const ft of faults) if (ft.joint === j && f >= ft.first && f <= ft.last)
    h += '<tr><td>injected fault</td><td>' + esc(ft.kind) + " (frames " + ft.first + "\u2013" + ft.last + ")</td></tr>";
  return h + "</table>";
}
function updateInfo() {
  const t = selected || hover;
  info.innerHTML = t ? describe(t.side, t.j, frame, true) + (selected ? '<div class="muted">click empty space to release</div>' : "")
                     : '<span class="muted">Hover or click a joint to see its label, deciding cue and scores.</span>';
}
function hitAt(e) {
  const r = scene.getBoundingClientRect(), x = e.clientX - r.left, y = e.clientY - r.top;
  let best = null;
  for (const p of hits) {
    const d = Math.hypot(p.x - x, p.y - y);
    if (d <= Math.max(p.R, 7) && (!best || p.z < best.z)) best = p;
  }
  return best;
}
function showTooltip(e) {
  const h = hitAt(e);
  const same = (h && hover && h.j === hover.j && h.side === hover.side) || (!h && !hover);
  hover = h ? { j: h.j, side: h.side } : null;
  if (!h) { tooltip.style.display = "none"; }
  else {
    const r = view.getBoundingClientRect();
    tooltip.innerHTML = describe(h.side, h.j, frame, false);
    tooltip.style.display = "block";
    const x = e.clientX - r.left + 14, y = e.clientY - r.top + 14;
    tooltip.style.left = Math.min(x, r.width - tooltip.offsetWidth - 4) + "px";
    tooltip.style.top = Math.min(y, r.height - tooltip.offsetHeight - 4) + "px";
  }
  if (!same) { dirty = true; updateInfo(); }
}

// ---------------------------------------------------------------- frame loop and controls
function setFrame(f) {
  frame = Math.max(0, Math.min(F - 1, Math.round(f)));
  playhead = frame; dirty = true;
}
function setPlaying(p) {
  playing = p; lastT = null;
  $("play").innerHTML = p ? "&#10074;&#10074; pause" : "&#9654; play";
}
function resetCamera() { cam.yaw = CAM0.yaw; cam.pitch = CAM0.pitch; cam.dist = CAM0.dist; dirty = true; }
const runStarts = flaggedFrames.filter(function (f, i) { return i === 0 || flaggedFrames[i - 1] !== f - 1; });
// Jumps to the start of the next (dir > 0) or previous run of flagged frames, wrapping around.
function jumpFlag(dir) {
  if (!runStarts.length) return;
  let s;
  if (dir > 0) {
    s = runStarts.find(function (f) { return f > frame; });
    if (s === undefined) s = runStarts[0];
  } else {
    for (let k = runStarts.length - 1; k >= 0 && s === undefined; k--) if (runStarts[k] < frame) s = runStarts[k];
    if (s === undefined) s = runStarts[runStarts.length - 1];
  }
  setFrame(s);
}
let dpr = window.devicePixelRatio || 1;
function resize() {
  dpr = window.devicePixelRatio || 1;
  scene.width = Math.max(1, Math.round(scene.clientWidth * dpr));
  scene.height = Math.max(1, Math.round(scene.clientHeight * dpr));
  stripCache = null; dirty = true;
}
function render() {
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  hits = drawScene(ctx, scene.clientWidth, scene.clientHeight, { background: true, grid: true, captions: true, figures: [true, true] });
  drawStrip();
  slider.value = String(frame);
  let flagged = 0;
  for (let j = 0; j < J; j++) if (label[frame * J + j]) flagged++;
)PGPAGE";
  out += R"PGPAGE(  frameLabel.textContent = "frame " + frame + " / " + (F - 1) + " \u00b7 " + (frame / D.fps).toFixed(2) + " s" +
                           (flagged ? " \u00b7 " + flagged + " flagged" : "");
  updateInfo();
}
function tick(t) {
  if (playing) {
    if (lastT !== null) {
      playhead += (t - lastT) / 1000 * D.fps * speed;
      if (playhead >= F) playhead %= F;
      const f = Math.floor(playhead);
      if (f !== frame) { frame = f; dirty = true; }
    }
    lastT = t;
  }
  if (dirty) { dirty = false; render(); }
  requestAnimationFrame(tick);
}

$("play").addEventListener("click", function () { setPlaying(!playing); });
$("first").addEventListener("click", function () { setFrame(0); });
$("last").addEventListener("click", function () { setFrame(F - 1); });
$("prev").addEventListener("click", function () { setPlaying(false); setFrame(frame - 1); });
$("next").addEventListener("click", function () { setPlaying(false); setFrame(frame + 1); });
$("prevflag").addEventListener("click", function () { setPlaying(false); jumpFlag(-1); });
$("nextflag").addEventListener("click", function () { setPlaying(false); jumpFlag(1); });
$("reset").addEventListener("click", resetCamera);
$("speed").addEventListener("change", function (e) { speed = parseFloat(e.target.value) || 1; });
$("overlay").addEventListener("change", function (e) { overlay = e.target.checked; hover = null; dirty = true; });
$("follow").addEventListener("change", function (e) { follow = e.target.checked; dirty = true; });
slider.addEventListener("input", function () { setPlaying(false); setFrame(+slider.value); });
let stripDown = false;
strip.addEventListener("pointerdown", function (e) { stripDown = true; strip.setPointerCapture(e.pointerId); setPlaying(false); setFrame(stripFrame(e)); });
strip.addEventListener("pointermove", function (e) { if (stripDown) setFrame(stripFrame(e)); });
strip.addEventListener("pointerup", function () { stripDown = false; });
let drag = null;
scene.addEventListener("pointerdown", function (e) {
  drag = { x: e.clientX, y: e.clientY, yaw: cam.yaw, pitch: cam.pitch, moved: false };
  scene.setPointerCapture(e.pointerId);
});
scene.addEventListener("pointermove", function (e) {
  if (!drag) { showTooltip(e); return; }
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  if (Math.abs(dx) + Math.abs(dy) > 3) { drag.moved = true; scene.style.cursor = "grabbing"; tooltip.style.display = "none"; }
  if (drag.moved) {
    cam.yaw = drag.yaw - dx * 0.008;
    cam.pitch = Math.max(-0.15, Math.min(1.45, drag.pitch + dy * 0.006));
    dirty = true;
  }
});
scene.addEventListener("pointerup", function (e) {
  if (drag && !drag.moved) {
    const h = hitAt(e);
    selected = h ? { j: h.j, side: h.side } : null;
    dirty = true;
  }
  drag = null; scene.style.cursor = "";
});
scene.addEventListener("pointerleave", function () { if (hover) { hover = null; dirty = true; } tooltip.style.display = "none"; });
scene.addEventListener("wheel", function (e) {
  e.preventDefault();
  cam.dist = Math.max(0.6, Math.min(40, cam.dist * Math.exp(e.deltaY * 0.0012)));
  dirty = true;
}, { passive: false });
scene.addEventListener("dblclick", resetCamera);
document.addEventListener("keydown", function (e) {
  // Leave to a focused control what it does itself (a button's space, the slider's
  // arrows), so that one key press never acts twice.
  const tag = e.target && e.target.tagName, type = e.target && e.target.type;
  if (tag === "SELECT" || (tag === "INPUT" && type !== "range" && type !== "checkbox")) return;
  if ((tag === "BUTTON" || type === "checkbox") && (e.key === " " || e.key === "Enter")) return;
  if (type === "range" && /^(Arrow|Home|End|Page)/.test(e.key)) return;
  const step = e.shiftKey ? 10 : 1;
  switch (e.key) {
    case " ": setPlaying(!playing); break;
    case "ArrowLeft": setPlaying(false); setFrame(frame - step); break;
    case "ArrowRight": setPlaying(false); setFrame(frame + step); break;
    case "Home": setFrame(0); break;
    case "End": setFrame(F - 1); break;
    case "[": setPlaying(false); jumpFlag(-1); break;
    case "]": setPlaying(false); jumpFlag(1); break;
    case "r": case "R": resetCamera(); break;
    case "o": case "O": overlay = !overlay; $("overlay").checked = overlay; dirty = true; break;
    default: return;
  }
  e.preventDefault();
});
window.addEventListener("resize", resize);

// ---------------------------------------------------------------- first frame and the ready marker
const T_DECODED = performance.now();
resize();
setPlaying(playing);
render();
dirty = false;
const T_DRAWN = performance.now();
function figurePixels(side) {
  const W = Math.max(1, Math.round(scene.clientWidth)), H = Math.max(1, Math.round(scene.clientHeight));
  const c = document.createElement("canvas");
  c.width = W; c.height = H;
  const g = c.getContext("2d", { willReadFrequently: true });
  drawScene(g, W, H, { background: false, grid: false, captions: false, figures: [side === 0, side === 1] });
  const d = g.getImageData(0, 0, W, H).data;
  let n = 0;
  for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
  return n;
}
function sums(side) {
  let s = 0;
  const b = (F - 1) * STRIDE;
  for (let k = 0; k < STRIDE; k++) s += mm[side][b + k];
  return s;
}
// Load timing: up to the first frame drawn, which the browser shows once this script returns.
const ds = statusEl.dataset;
ds.parseMs = (T_PARSED - T0).toFixed(1);
ds.decodeMs = (T_DECODED - T_PARSED).toFixed(1);
ds.drawMs = (T_DRAWN - T_DECODED).toFixed(1);
ds.scriptMs = (T_DRAWN - T0).toFixed(1);
ds.loadMs = T_DRAWN.toFixed(1);
// What was parsed and drawn, for tests and for anyone who wants to check a page.
const colourCounts = [{}, {}];
for (const p of hits) colourCounts[p.side][p.cls] = (colourCounts[p.side][p.cls] || 0) + 1;
const sr = scene.getBoundingClientRect();
ds.frames = String(F);
ds.joints = String(J);
ds.tips = String(NT);
ds.frame = String(frame);
ds.flagged = String(flaggedCount);
ds.replaced = String(replacedCount);
ds.faults = String(faults.length);
ds.lastInputSumMm = String(sums(0));
ds.lastOutputSumMm = String(sums(1));
ds.jointColoursInput = JSON.stringify(colourCounts[0]);
ds.jointColoursOutput = JSON.stringify(colourCounts[1]);
ds.sceneRect = [sr.left, sr.top, sr.width, sr.height].map(Math.round).join(",");
// The read-back of each figure's pixels (and #bench) runs after the first picture is
// painted, so that it never delays it; the ready marker comes last.
function selfCheck() {
  try {
    const shown = frame;
    frame = Math.max(0, Math.min(F - 1, Math.round(num("frame", 0))));
    ds.figurePixelsInput = String(figurePixels(0));
    ds.figurePixelsOutput = String(figurePixels(1));
    // #bench=N: draw N consecutive frames as playback does and report the median and
    // the 95th percentile of the time per frame (docs/viewer.md).
    if (params.has("bench")) {
      const n = Math.max(1, Math.min(F, Math.round(num("bench", 120)))), times = [];
      const first = frame;
      for (let i = 0; i < n; i++) {
        frame = (first + i) % F;
        const t = performance.now();
        render();
        times.push(performance.now() - t);
      }
      times.sort(function (a, b) { return a - b; });
      ds.renderMedianMs = times[Math.floor(0.5 * (n - 1))].toFixed(2);
      ds.renderP95Ms = times[Math.floor(0.95 * (n - 1))].toFixed(2);
    }
    frame = shown;
    dirty = true;
    statusEl.textContent = "ready: " + F + " frames, " + J + " joints";
    document.body.dataset.ready = "1";
  } catch (e) {
    fail(e && e.message ? e.message : String(e));
  }
}
requestAnimationFrame(function () { setTimeout(selfCheck, 0); });
requestAnimationFrame(tick);
}

try { start(); } catch (e) { fail(e && e.message ? e.message : String(e)); }
})();
)PGPAGE";
  return out;
}

}  // namespace posegraft::io::detail
