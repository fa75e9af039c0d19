// posegraft/setup/rig_map.hpp -- rig maps: any motion-capture or game rig onto posegraft's
// layouts and back, described as data (setup time).
//
// A rig map is a small text file (docs/formats.md, "Rig maps") that names, for each
// body landmark posegraft needs (pelvis, chest, left elbow, right toe, ...), the joint
// of a rig that carries it, plus what differs between the rig and posegraft's
// conventions: a point beside the joint (a tip, an offset), a roll about a limb bone,
// and whether the rig's rest pose is a T-pose in posegraft's body frame ("rest tpose")
// or has to be brought there ("rest auto": the rest pose of many rigs is an A-pose, or
// every bone along its joint's X axis, as in the Bandai Namco rig).
//
// Four maps are built in and recognised from the joint names alone (rig_map_for):
// the CMU BVH rig, the Bandai Namco Research Motion Dataset rig, Mixamo and the Unreal
// Engine mannequin. A map from a file (load_rig_map) is tried before them.
//
// How a rig reaches a layout and comes back (RigAdapter):
//   * rest normalisation: per rig joint a constant reference orientation Gref_j (the
//     rig's own T-pose, identity for "rest tpose"); the motion is re-expressed on a
//     skeleton whose rest pose is that T-pose, L'_j = Gref_parent L_j Gref_j^-1. This
//     changes no joint position and is undone exactly;
//   * retargeting onto the layout with a JointMap built from the landmarks
//     (joint_map_for; retarget.hpp does the work);
//   * back to the rig by delta transfer: a rig joint that carries a layout joint's
//     rotation ("owner") turns by the same world rotation the layout joint turned by
//     between the layout pose made from the input and the pose given back (a repaired
//     pose); every other rig joint (collars, fingers, joints between landmarks) keeps
//     its local rotation from the input. An unchanged layout pose gives the input back.
//
// Thread safety: RigMap is a plain value; builtin_rig_maps() returns a static table
// built on first use (thread-safe initialisation). A constructed RigAdapter is
// immutable; its const members may be called concurrently.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/layouts.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/setup/io/text_file.hpp"
#include "posegraft/setup/retarget.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace posegraft {

/// How the rig's rest pose (all local rotations identity) relates to posegraft's.
enum class RigRest : unsigned char {
  tpose,      ///< already a T-pose in the body frame (+Y up, facing +Z, left +X): used as it is
  automatic,  ///< brought to a T-pose by aiming the landmark bones (see RigAdapter)
};

/// One landmark of a rig map: the rig joint that carries it and the point on it.
struct RigLandmark {
  std::string role;          ///< a name of rig_map_roles(), e.g. "elbow_left"
  std::string joint;         ///< rig joint (a "prefix:" namespace on the rig's names is ignored)
  std::string tip;           ///< optional: the rest position of this joint, or "joint/end" (its end site)
  float tip_fraction = 1.f;  ///< how far towards the tip (0.5 = half way)
  glm::vec3 offset_m{0.f};   ///< added to the point: metres, body frame of the T-pose (+Y up, +Z forward, +X left)
  float roll_rad = 0.f;      ///< roll about the layout bone this landmark turns (JointMapEntry::roll_rad)
  /// "rest auto" only: turns the joint's T-pose frame about its bone (radians), which the
  /// joints below it on a straight limb inherit: the rig's own roll convention.
  float rest_roll_rad = 0.f;
  int line = 0;              ///< line in the map's text, for messages
};

/// A rig map: a name, the rest convention and the landmarks.
struct RigMap {
  std::string name;    ///< e.g. "cmu", "bandai"
  std::string source;  ///< file the map was read from ("built-in" for the shipped ones)
  RigRest rest = RigRest::tpose;
  std::vector<RigLandmark> landmarks;

  /// The landmark called `role`, or nullptr.
  const RigLandmark* find(const std::string& role) const noexcept;
};

/// Every landmark name a map may give; the ones every map must give are listed by
/// rig_map_required_roles() (the rest are needed by the Azure Kinect layout only).
const std::vector<std::string>& rig_map_roles();
const std::vector<std::string>& rig_map_required_roles();

/// Parses the text format (docs/formats.md, "Rig maps"). `name` is the file name in
/// messages. Throws posegraft::Error "name:line: field 'f': ..." on any problem.
RigMap parse_rig_map(std::string_view text, const std::string& name);
/// Reads and parses a rig map file.
RigMap load_rig_map(const std::string& path);

/// The shipped maps, in the order they are tried: cmu, bandai, mixamo, ue_mannequin.
const std::vector<RigMap>& builtin_rig_maps();
/// The shipped text of a built-in map (as documented in docs/formats.md); empty if unknown.
std::string_view builtin_rig_map_text(const std::string& name);

/// The skeleton's joint called `name`, also when the rig prefixes its names with a
/// namespace ("mixamorig:LeftArm" for "LeftArm"); -1 when absent or ambiguous.
int find_rig_joint(const Skeleton& rig, const std::string& name);
/// True when every joint the map names exists in `rig`; otherwise false, and `missing`
/// (when given) names the first absent joint.
bool rig_map_fits(const RigMap& map, const Skeleton& rig, std::string* missing = nullptr);
/// The first of `user_maps`, then of builtin_rig_maps(), that fits `rig`; nullptr if none.
const RigMap* rig_map_for(const Skeleton& rig, const std::vector<RigMap>& user_maps = {});

/// The built-in layout ("nite2", "kinect_v2", "azure_kinect") whose joint names and
/// parents `skeleton` has in the same order (e.g. a layout's BVH read back), else "".
std::string builtin_layout_name(const Skeleton& skeleton);
/// `skeleton` (a built-in layout by builtin_layout_name) under the layout's own name,
/// mirror pairs and sensor indices, keeping its offsets; throws posegraft::Error if it
/// is none.
Skeleton as_builtin_layout(const Skeleton& skeleton);
/// The built-in layout called `name`; throws posegraft::Error for another name.
Skeleton builtin_layout(const std::string& name);

/// The JointMap from a rig (already rest-normalised, see RigAdapter) onto a built-in
/// layout, built from the map's landmarks with the rig's own joint names. Throws
/// posegraft::Error naming the map and the landmark a layout needs and the map lacks.
JointMap joint_map_for(const RigMap& map, const Skeleton& rig, const Skeleton& layout);

/// A rig mapped onto one built-in layout and back (see the header comment).
class RigAdapter {
 public:
  /// Throws posegraft::Error when the map does not fit the rig, the layout is not
  /// built in, or the rest normalisation or retargeting meets a degenerate bone.
  RigAdapter(const Skeleton& rig, const RigMap& map, const Skeleton& layout);

  const Skeleton& rig() const noexcept { return rig_; }
  const Skeleton& layout() const noexcept { return retargeter_->target(); }
  /// The rig with its T-pose as rest pose (the same names, parents and positions).
  const Skeleton& normalised() const noexcept { return retargeter_->source(); }
  const RigMap& map() const noexcept { return map_; }

  /// Rig pose -> the same joints' pose on normalised() and back. Allocation-free.
  void normalise(const Pose& rig_pose, Pose& out) const noexcept;
  void denormalise(const Pose& normalised_pose, Pose& out) const noexcept;
  /// Rig pose -> layout pose (normalise + retarget). Allocation-free.
  void to_layout(const Pose& rig_pose, Pose& layout_pose) const noexcept;
  /// The rig pose `rig_pose` changed as the layout pose changed from `layout_before`
  /// (to_layout of rig_pose) to `layout_after` (delta transfer; root translation kept
  /// from rig_pose). Allocation-free.
  void to_rig(const Pose& rig_pose, const Pose& layout_before, const Pose& layout_after, Pose& out) const noexcept;
  /// Every frame of a motion of rig() on the layout.
  Motion to_layout(const Motion& rig_motion) const;

  /// The layout joint whose rotation rig joint `j` follows in to_rig, or -1 (it keeps
  /// its own local rotation).
  int owner(int rig_joint) const noexcept { return owner_[static_cast<std::size_t>(rig_joint)]; }
  /// The layout joint that speaks for rig joint `j` (labels): its owner, else its nearest
  /// owned ancestor's, else the layout's root.
  int representative(int rig_joint) const noexcept { return representative_[static_cast<std::size_t>(rig_joint)]; }
  /// The rig joint that carries layout joint `t`'s point (states of a rig's STATES file).
  int anchor(int layout_joint) const noexcept { return anchor_[static_cast<std::size_t>(layout_joint)]; }
  /// Reference orientation of rig joint j (its T-pose global rotation; identity for "rest tpose").
  const glm::quat& reference(int rig_joint) const noexcept { return reference_[static_cast<std::size_t>(rig_joint)]; }

 private:
  Skeleton rig_;
  RigMap map_;
  std::vector<glm::quat> reference_;
  std::unique_ptr<Retargeter> retargeter_;
  std::vector<int> owner_, representative_, anchor_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

namespace detail_rig {

// The shipped maps. Joint names of the rigs: CMU from the cgspeed BVH files
// (shared/data/mocap/cmu/SOURCES.md); Bandai from the dataset's BVH hierarchy
// (shared/data/mocap/bandai/SOURCES.md); Mixamo from its auto-rigger's skeleton
// (Hips, Spine, Spine1, Spine2, LeftShoulder, LeftArm, ...); the UE mannequin from
// Epic's UE4/UE5 skeleton (pelvis, spine_01, clavicle_l, upperarm_l, ...). Offsets
// for points a rig has no joint for (eye height, finger tips of a rig without
// fingers) are estimates from the posegraft figure (docs/formats.md, "Built-in layouts").

inline constexpr const char* kCmuMap = R"(# CMU Graphics Lab BVH rig (cgspeed conversion), 43 joints, cm, T-pose rest.
rig cmu
rest tpose
pelvis         hip
spine          abdomen
chest          chest
neck           neck
head           head
# head centre at eye height: the eyes sit 8.05 cm above the head joint, which is 0.24 cm right of the midline
head_centre    head  offset 0.0024384 0.0804674 0
nose           head  offset 0.0024384 0.04 0.09
eye_left       head  tip leftEye
eye_right      head  tip rightEye
ear_left       head  offset 0.0724384 0.07 0
ear_right      head  offset -0.0675616 0.07 0
collar_left    lCollar
collar_right   rCollar
# the arms' roll onto the layouts' elbow hinge plane (docs/database.md, "The arms' roll")
shoulder_left  lShldr    roll -27.5
shoulder_right rShldr    roll 27.5
elbow_left     lForeArm  roll -27.5
elbow_right    rForeArm  roll 27.5
wrist_left     lHand
wrist_right    rHand
hand_left      lHand  tip lMid1 fraction 0.5
hand_right     rHand  tip rMid1 fraction 0.5
hand_tip_left  lHand  tip lMid2/end
hand_tip_right rHand  tip rMid2/end
thumb_left     lHand  tip lThumb2/end
thumb_right    rHand  tip rThumb2/end
hip_left       lThigh
hip_right      rThigh
knee_left      lShin
knee_right     rShin
ankle_left     lFoot
ankle_right    rFoot
foot_left      lFoot  tip lFoot/end
foot_right     rFoot  tip rFoot/end
)";

inline constexpr const char* kBandaiMap = R"(# Bandai Namco Research Motion Dataset 1 rig, 22 joints, cm; every bone along its joint's X axis at rest.
rig bandai
rest auto
pelvis         Hips
spine          Spine
chest          Chest
neck           Neck
head           Head
head_centre    Head  offset 0 0.08 0.02
nose           Head  offset 0 0.04 0.1
eye_left       Head  offset 0.032 0.08 0.08
eye_right      Head  offset -0.032 0.08 0.08
ear_left       Head  offset 0.075 0.07 0
ear_right      Head  offset -0.075 0.07 0
collar_left    Shoulder_L
collar_right   Shoulder_R
# the rig's roll about its limb bones (rest_roll, inherited down each straight limb): the
# rig's elbows and knees are exact hinges, and these put every bend in the layouts' hinge
# plane (docs/formats.md, "Rig maps")
shoulder_left  UpperArm_L  rest_roll -90
shoulder_right UpperArm_R  rest_roll -90
elbow_left     LowerArm_L
elbow_right    LowerArm_R
wrist_left     Hand_L
wrist_right    Hand_R
# the rig has no fingers: palm, finger tip and thumb tip of a palm-down T-pose hand
hand_left      Hand_L  offset 0.092 0 0
hand_right     Hand_R  offset -0.092 0 0
hand_tip_left  Hand_L  offset 0.184 0 0
hand_tip_right Hand_R  offset -0.184 0 0
thumb_left     Hand_L  offset 0.064 0 0.064
thumb_right    Hand_R  offset -0.064 0 0.064
hip_left       UpperLeg_L
hip_right      UpperLeg_R  rest_roll 180
knee_left      LowerLeg_L
knee_right     LowerLeg_R
ankle_left     Foot_L
ankle_right    Foot_R
foot_left      Toes_L
foot_right     Toes_R
)";

inline constexpr const char* kMixamoMap = R"(# Mixamo auto-rigger skeleton (names also with a "mixamorig:" prefix).
rig mixamo
rest auto
pelvis         Hips
spine          Spine
chest          Spine2
neck           Neck
head           Head
head_centre    Head  offset 0 0.08 0.02
nose           Head  offset 0 0.04 0.1
eye_left       Head  offset 0.032 0.08 0.08
eye_right      Head  offset -0.032 0.08 0.08
ear_left       Head  offset 0.075 0.07 0
ear_right      Head  offset -0.075 0.07 0
collar_left    LeftShoulder
collar_right   RightShoulder
shoulder_left  LeftArm
shoulder_right RightArm
elbow_left     LeftForeArm
elbow_right    RightForeArm
wrist_left     LeftHand
wrist_right    RightHand
hand_left      LeftHand  tip LeftHandMiddle1 fraction 0.5
hand_right     RightHand tip RightHandMiddle1 fraction 0.5
hand_tip_left  LeftHand  tip LeftHandMiddle1 offset 0.09 0 0
hand_tip_right RightHand tip RightHandMiddle1 offset -0.09 0 0
thumb_left     LeftHand  tip LeftHandThumb2
thumb_right    RightHand tip RightHandThumb2
hip_left       LeftUpLeg
hip_right      RightUpLeg
knee_left      LeftLeg
knee_right     RightLeg
ankle_left     LeftFoot
ankle_right    RightFoot
foot_left      LeftToeBase
foot_right     RightToeBase
)";

inline constexpr const char* kUeMannequinMap = R"(# Unreal Engine mannequin (UE4 and UE5 skeletons; A-pose rest).
rig ue_mannequin
rest auto
pelvis         pelvis
spine          spine_01
chest          spine_03
neck           neck_01
head           head
head_centre    head  offset 0 0.08 0.02
nose           head  offset 0 0.04 0.1
eye_left       head  offset 0.032 0.08 0.08
eye_right      head  offset -0.032 0.08 0.08
ear_left       head  offset 0.075 0.07 0
ear_right      head  offset -0.075 0.07 0
collar_left    clavicle_l
collar_right   clavicle_r
shoulder_left  upperarm_l
shoulder_right upperarm_r
elbow_left     lowerarm_l
elbow_right    lowerarm_r
wrist_left     hand_l
wrist_right    hand_r
hand_left      hand_l  tip middle_01_l fraction 0.5
hand_right     hand_r  tip middle_01_r fraction 0.5
hand_tip_left  hand_l  tip middle_01_l offset 0.09 0 0
hand_tip_right hand_r  tip middle_01_r offset -0.09 0 0
thumb_left     hand_l  tip thumb_02_l
thumb_right    hand_r  tip thumb_02_r
hip_left       thigh_l
hip_right      thigh_r
knee_left      calf_l
knee_right     calf_r
ankle_left     foot_l
ankle_right    foot_r
foot_left      ball_l
foot_right     ball_r
)";

inline std::vector<std::string> sided(std::initializer_list<const char*> base) {
  std::vector<std::string> out;
  for (const char* b : base) {
    out.push_back(std::string(b) + "_left");
    out.push_back(std::string(b) + "_right");
  }
  return out;
}

// Auto rest: the T-pose direction of each landmark bone (body frame), from a landmark
// to the next one down its chain. The foot points forward and 14 degrees down, the
// posegraft figure's ankle -> foot (layouts.hpp).
struct AimRule {
  const char* from;
  const char* to;
  glm::vec3 direction;
};
inline const std::vector<AimRule>& aim_rules() {
  static const std::vector<AimRule> rules = [] {
    std::vector<AimRule> r = {{"spine", "chest", {0.f, 1.f, 0.f}}, {"neck", "head", {0.f, 1.f, 0.f}}};
    const glm::vec3 down(0.f, -1.f, 0.f), foot = glm::normalize(glm::vec3(0.f, -0.25f, 1.f));
    const glm::vec3 left(1.f, 0.f, 0.f), right(-1.f, 0.f, 0.f);
    r.push_back({"collar_left", "shoulder_left", left});
    r.push_back({"shoulder_left", "elbow_left", left});
    r.push_back({"elbow_left", "wrist_left", left});
    r.push_back({"wrist_left", "hand_tip_left", left});
    r.push_back({"collar_right", "shoulder_right", right});
    r.push_back({"shoulder_right", "elbow_right", right});
    r.push_back({"elbow_right", "wrist_right", right});
    r.push_back({"wrist_right", "hand_tip_right", right});
    for (const bool l : {true, false}) {
      r.push_back({l ? "hip_left" : "hip_right", l ? "knee_left" : "knee_right", down});
      r.push_back({l ? "knee_left" : "knee_right", l ? "ankle_left" : "ankle_right", down});
      r.push_back({l ? "ankle_left" : "ankle_right", l ? "foot_left" : "foot_right", foot});
    }
    return r;
  }();
  return rules;
}

}  // namespace detail_rig

inline const RigLandmark* RigMap::find(const std::string& role) const noexcept {
  for (const RigLandmark& l : landmarks)
    if (l.role == role) return &l;
  return nullptr;
}

inline const std::vector<std::string>& rig_map_required_roles() {
  static const std::vector<std::string> roles = [] {
    std::vector<std::string> r = {"pelvis", "spine", "chest", "neck", "head", "head_centre"};
    for (const std::string& s : detail_rig::sided({"shoulder", "elbow", "wrist", "hand", "hand_tip", "thumb", "hip", "knee",
                                                   "ankle", "foot"}))
      r.push_back(s);
    return r;
  }();
  return roles;
}

inline const std::vector<std::string>& rig_map_roles() {
  static const std::vector<std::string> roles = [] {
    std::vector<std::string> r = rig_map_required_roles();
    r.push_back("nose");
    for (const std::string& s : detail_rig::sided({"collar", "eye", "ear"})) r.push_back(s);
    return r;
  }();
  return roles;
}

inline RigMap parse_rig_map(std::string_view text, const std::string& name) {
  using io::detail::quote;
  RigMap m;
  m.source = name;
  bool have_rig = false, have_rest = false;
  int line_no = 0;
  std::size_t pos = 0;
  std::vector<std::string> words;
  while (pos <= text.size()) {
    const std::size_t eol = std::min(text.find('\n', pos), text.size());
    std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    words.clear();
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && io::detail::is_blank(line[i])) ++i;
      const std::size_t start = i;
      while (i < line.size() && !io::detail::is_blank(line[i])) ++i;
      if (i > start) words.emplace_back(line.substr(start, i - start));
    }
    if (eol == text.size() && words.empty()) break;
    if (words.empty()) continue;
    for (const std::string& w : words)
      for (const char c : w)
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
          throw Error(name, line_no, "field 'line': control character in " + quote(w));
    const std::string& key = words[0];
    if (!have_rig) {
      if (key != "rig") throw Error(name, line_no, "field 'rig': the first line must be 'rig NAME', got " + quote(key));
      if (words.size() != 2) throw Error(name, line_no, "field 'rig': expected 'rig NAME' (one word)");
      m.name = words[1];
      have_rig = true;
      continue;
    }
    if (key == "rig") throw Error(name, line_no, "field 'rig': given twice");
    if (key == "rest") {
      if (have_rest) throw Error(name, line_no, "field 'rest': given twice");
      if (words.size() != 2 || (words[1] != "tpose" && words[1] != "auto"))
        throw Error(name, line_no, "field 'rest': expected 'rest tpose' or 'rest auto'");
      m.rest = words[1] == "tpose" ? RigRest::tpose : RigRest::automatic;
      have_rest = true;
      continue;
    }
    const std::vector<std::string>& roles = rig_map_roles();
    if (std::find(roles.begin(), roles.end(), key) == roles.end())
      throw Error(name, line_no, "field 'role': unknown landmark " + quote(key) + " (docs/formats.md lists them, e.g. pelvis, elbow_left)");
    if (m.find(key)) throw Error(name, line_no, "field 'role': landmark " + quote(key) + " given twice");
    if (words.size() < 2) throw Error(name, line_no, "field 'joint': landmark " + quote(key) + " names no rig joint");
    RigLandmark l;
    l.role = key;
    l.joint = words[1];
    l.line = line_no;
    bool have_tip = false, have_fraction = false, have_offset = false, have_roll = false, have_rest_roll = false;
    auto number = [&](std::size_t i, const char* field, double limit) {
      if (i >= words.size()) throw Error(name, line_no, std::string("field '") + field + "': missing number");
      double v = 0.0;
      const std::string& w = words[i];
      if (!io::detail::parse_double(w.data(), w.data() + w.size(), v) || !std::isfinite(v))
        throw Error(name, line_no, std::string("field '") + field + "': expected a finite number, got " + quote(w));
      if (std::fabs(v) > limit)
        throw Error(name, line_no, std::string("field '") + field + "': " + quote(w) + " is beyond +-" + std::to_string(static_cast<int>(limit)));
      return v;
    };
    for (std::size_t i = 2; i < words.size();) {
      const std::string& opt = words[i];
      auto once = [&](bool& seen) {
        if (seen) throw Error(name, line_no, "field '" + opt + "': given twice");
        seen = true;
      };
      if (opt == "tip") {
        once(have_tip);
        if (i + 1 >= words.size()) throw Error(name, line_no, "field 'tip': missing joint name");
        l.tip = words[i + 1];
        if (l.tip == "/end") throw Error(name, line_no, "field 'tip': expected JOINT or JOINT/end");
        i += 2;
      } else if (opt == "fraction") {
        once(have_fraction);
        const double v = number(i + 1, "fraction", 1e3);
        if (!(v > 0.0) || v > 1.0) throw Error(name, line_no, "field 'fraction': expected a number in (0, 1], got " + quote(words[i + 1]));
        l.tip_fraction = static_cast<float>(v);
        i += 2;
      } else if (opt == "offset") {
        once(have_offset);
        for (int k = 0; k < 3; ++k) l.offset_m[k] = static_cast<float>(number(i + 1 + static_cast<std::size_t>(k), "offset", 10.0));
        i += 4;
      } else if (opt == "roll") {
        once(have_roll);
        l.roll_rad = static_cast<float>(number(i + 1, "roll", 180.0)) * 3.14159265358979f / 180.f;
        i += 2;
      } else if (opt == "rest_roll") {
        once(have_rest_roll);
        if (m.rest != RigRest::automatic) throw Error(name, line_no, "field 'rest_roll': only with 'rest auto' (given before the landmarks)");
        l.rest_roll_rad = static_cast<float>(number(i + 1, "rest_roll", 180.0)) * 3.14159265358979f / 180.f;
        i += 2;
      } else {
        throw Error(name, line_no, "field 'option': expected tip, fraction, offset, roll or rest_roll, got " + quote(opt));
      }
    }
    if (have_fraction && !have_tip) throw Error(name, line_no, "field 'fraction': needs a tip");
    m.landmarks.push_back(std::move(l));
  }
  if (!have_rig) throw Error(name, line_no, "field 'rig': no 'rig NAME' line (empty map)");
  for (const std::string& r : rig_map_required_roles())
    if (!m.find(r)) throw Error(name, line_no, "field 'role': landmark " + quote(r) + " is missing (every map needs it)");
  return m;
}

inline RigMap load_rig_map(const std::string& path) { return parse_rig_map(io::read_text_file(path), path); }

inline std::string_view builtin_rig_map_text(const std::string& name) {
  if (name == "cmu") return detail_rig::kCmuMap;
  if (name == "bandai") return detail_rig::kBandaiMap;
  if (name == "mixamo") return detail_rig::kMixamoMap;
  if (name == "ue_mannequin") return detail_rig::kUeMannequinMap;
  return {};
}

inline const std::vector<RigMap>& builtin_rig_maps() {
  static const std::vector<RigMap> maps = [] {
    std::vector<RigMap> m;
    for (const char* n : {"cmu", "bandai", "mixamo", "ue_mannequin"}) {
      m.push_back(parse_rig_map(builtin_rig_map_text(n), std::string("built-in rig map ") + n));
      m.back().source = "built-in";
    }
    return m;
  }();
  return maps;
}

inline int find_rig_joint(const Skeleton& rig, const std::string& name) {
  const int exact = rig.find(name);
  if (exact >= 0) return exact;
  int found = -1;
  for (int j = 0; j < rig.joint_count(); ++j) {
    const std::string& n = rig.joint_name(j);
    const std::size_t colon = n.rfind(':');
    if (colon == std::string::npos || n.compare(colon + 1, std::string::npos, name) != 0) continue;
    if (found >= 0) return -1;  // two namespaces: ambiguous
    found = j;
  }
  return found;
}

namespace detail_rig {
/// The rig joint named by a tip ("name" or "name/end"); end_site set for "/end".
inline int tip_joint(const Skeleton& rig, const std::string& tip, bool& end_site) {
  std::string n = tip;
  end_site = n.size() > 4 && n.compare(n.size() - 4, 4, "/end") == 0;
  if (end_site) n.resize(n.size() - 4);
  return find_rig_joint(rig, n);
}
}  // namespace detail_rig

inline bool rig_map_fits(const RigMap& map, const Skeleton& rig, std::string* missing) {
  for (const RigLandmark& l : map.landmarks) {
    if (find_rig_joint(rig, l.joint) < 0) {
      if (missing) *missing = l.joint;
      return false;
    }
    bool end = false;
    const int t = l.tip.empty() ? 0 : detail_rig::tip_joint(rig, l.tip, end);
    if (t < 0 || (end && !rig.joint(t).has_end_site)) {
      if (missing) *missing = l.tip;
      return false;
    }
  }
  return true;
}

inline const RigMap* rig_map_for(const Skeleton& rig, const std::vector<RigMap>& user_maps) {
  for (const RigMap& m : user_maps)
    if (rig_map_fits(m, rig)) return &m;
  for (const RigMap& m : builtin_rig_maps())
    if (rig_map_fits(m, rig)) return &m;
  return nullptr;
}

inline Skeleton builtin_layout(const std::string& name) {
  if (name == "nite2") return layouts::nite2();
  if (name == "kinect_v2") return layouts::kinect_v2();
  if (name == "azure_kinect") return layouts::azure_kinect();
  throw Error("", 0, "no built-in layout '" + name + "' (built in: nite2, kinect_v2, azure_kinect)");
}

inline std::string builtin_layout_name(const Skeleton& s) {
  for (const char* n : {"nite2", "kinect_v2", "azure_kinect"}) {
    const Skeleton l = builtin_layout(n);
    if (l.joint_count() != s.joint_count()) continue;
    bool same = true;
    for (int j = 0; j < s.joint_count() && same; ++j) same = l.joint_name(j) == s.joint_name(j) && l.parent(j) == s.parent(j);
    if (same) return n;
  }
  return "";
}

inline Skeleton as_builtin_layout(const Skeleton& s) {
  const std::string name = builtin_layout_name(s);
  if (name.empty()) throw Error("", 0, "skeleton '" + s.name() + "' is no built-in layout");
  std::vector<JointDesc> joints = builtin_layout(name).joints();
  for (int j = 0; j < s.joint_count(); ++j) {
    JointDesc& d = joints[static_cast<std::size_t>(j)];
    d.offset_m = s.offset(j);
    d.has_end_site = s.joint(j).has_end_site;
    d.end_site_m = s.joint(j).end_site_m;
  }
  return Skeleton(std::move(joints), name, s.name());
}

inline JointMap joint_map_for(const RigMap& map, const Skeleton& rig, const Skeleton& layout) {
  const std::string where = map.source == "built-in" ? "built-in rig map " + map.name : map.source;
  JointMap m;
  m.name = map.name + "->" + layout.name();
  auto landmark = [&](const std::string& role) -> const RigLandmark& {
    const RigLandmark* l = map.find(role);
    if (!l) throw Error(where, 0, "rig map '" + map.name + "' has no landmark '" + role + "', which layout '" + layout.name() + "' needs");
    return *l;
  };
  auto real_name = [&](const std::string& n) {
    const int j = find_rig_joint(rig, n);
    if (j < 0) throw Error(where, 0, "rig map '" + map.name + "': no joint '" + n + "' in skeleton '" + rig.name() + "'");
    return rig.joint_name(j);
  };
  auto point = [&](JointMapEntry& e, const RigLandmark& l) {
    e.source = real_name(l.joint);
    if (!l.tip.empty()) {
      bool end = false;
      const int t = detail_rig::tip_joint(rig, l.tip, end);
      if (t < 0) throw Error(where, l.line, "rig map '" + map.name + "': no tip joint '" + l.tip + "' in skeleton '" + rig.name() + "'");
      e.source_tip = rig.joint_name(t) + (end ? "/end" : "");
      e.tip_fraction = l.tip_fraction;
    }
    e.source_offset_m = l.offset_m;
  };
  // A layout joint at landmark `at`, turned by the joint of landmark `twist` (empty: none).
  auto add = [&](const std::string& target, const std::string& at, const std::string& twist) {
    JointMapEntry e;
    e.target = target;
    const RigLandmark& l = landmark(at);
    point(e, l);
    if (!twist.empty()) {
      const RigLandmark& t = landmark(twist);
      e.twist_source = real_name(t.joint);
      const int tj = layout.find(target);
      if (twist == at && tj >= 0 && !layout.children(tj).empty()) e.roll_rad = l.roll_rad;
    }
    m.entries.push_back(e);
  };
  auto add_side = [&](const std::string& target, const std::string& at, const char* left, const char* right) {
    JointMapEntry e;
    e.target = target;
    point(e, landmark(at));
    e.side_left = left;
    e.side_right = right;
    m.entries.push_back(e);
  };
  const std::string& n = layout.name();
  if (n == "kinect_v2") {
    add_side("SpineBase", "pelvis", "HipLeft", "HipRight");
    add("SpineMid", "spine", "chest");
    add_side("SpineShoulder", "neck", "ShoulderLeft", "ShoulderRight");
    add("Neck", "head", "head");
    add("Head", "head_centre", "");
    for (const std::string s : {"left", "right"}) {
      const std::string S = s == "left" ? "Left" : "Right";
      add("Shoulder" + S, "shoulder_" + s, "shoulder_" + s);
      add("Elbow" + S, "elbow_" + s, "elbow_" + s);
      add("Wrist" + S, "wrist_" + s, "wrist_" + s);
      add("Hand" + S, "hand_" + s, "wrist_" + s);
      add("HandTip" + S, "hand_tip_" + s, "");
      add("Thumb" + S, "thumb_" + s, "");
      add("Hip" + S, "hip_" + s, "hip_" + s);
      add("Knee" + S, "knee_" + s, "knee_" + s);
      add("Ankle" + S, "ankle_" + s, "ankle_" + s);
      add("Foot" + S, "foot_" + s, "");
    }
  } else if (n == "nite2") {
    add_side("TORSO", "chest", "LEFT_HIP", "RIGHT_HIP");
    add_side("NECK", "neck", "LEFT_SHOULDER", "RIGHT_SHOULDER");
    add("HEAD", "head_centre", "head");
    for (const std::string s : {"left", "right"}) {
      const std::string S = s == "left" ? "LEFT" : "RIGHT";
      add(S + "_SHOULDER", "shoulder_" + s, "shoulder_" + s);
      add(S + "_ELBOW", "elbow_" + s, "elbow_" + s);
      add(S + "_HAND", "hand_" + s, "wrist_" + s);
      add(S + "_HIP", "hip_" + s, "hip_" + s);
      add(S + "_KNEE", "knee_" + s, "knee_" + s);
      add(S + "_FOOT", "ankle_" + s, "ankle_" + s);
    }
  } else if (n == "azure_kinect") {
    add_side("PELVIS", "pelvis", "HIP_LEFT", "HIP_RIGHT");
    add("SPINE_NAVAL", "spine", "spine");
    add("SPINE_CHEST", "chest", "chest");
    add("NECK", "neck", "neck");
    add("HEAD", "head", "head");
    add("NOSE", "nose", "");
    for (const std::string s : {"left", "right"}) {
      const std::string S = s == "left" ? "LEFT" : "RIGHT";
      add("CLAVICLE_" + S, "collar_" + s, "collar_" + s);
      add("SHOULDER_" + S, "shoulder_" + s, "shoulder_" + s);
      add("ELBOW_" + S, "elbow_" + s, "elbow_" + s);
      add("WRIST_" + S, "wrist_" + s, "wrist_" + s);
      add("HAND_" + S, "hand_" + s, "wrist_" + s);
      add("HANDTIP_" + S, "hand_tip_" + s, "");
      add("THUMB_" + S, "thumb_" + s, "");
      add("HIP_" + S, "hip_" + s, "hip_" + s);
      add("KNEE_" + S, "knee_" + s, "knee_" + s);
      add("ANKLE_" + S, "ankle_" + s, "ankle_" + s);
      add("FOOT_" + S, "foot_" + s, "");
      add("EYE_" + S, "eye_" + s, "");
      add("EAR_" + S, "ear_" + s, "");
    }
  } else {
    throw Error(where, 0, "no built-in layout '" + n + "' to map rig '" + map.name + "' onto (built in: nite2, kinect_v2, azure_kinect)");
  }
  return m;
}

namespace detail_rig {

/// The T-pose orientation of every rig joint for RigRest::automatic: joints in
/// parent-first order inherit their parent's reference; the pelvis and chest take the
/// TRIAD of their up bone and their left/right line; every limb and spine landmark is
/// turned by the shortest rotation that aims its bone at the T-pose direction.
inline std::vector<glm::quat> auto_reference(const Skeleton& rig, const RigMap& map, const std::string& where) {
  const int n = rig.joint_count();
  std::vector<glm::quat> ref(static_cast<std::size_t>(n), math::identity());
  GlobalPose rest;
  forward_kinematics(rig, Pose(n), rest);  // rest frames are world-aligned
  auto joint_of = [&](const char* role) {
    const RigLandmark* l = map.find(role);
    return l ? find_rig_joint(rig, l->joint) : -1;
  };
  // The rest point a landmark bone from `from` aims at: the next landmark's joint, or
  // its tip when it sits on the same joint (none: -1 / false).
  auto aim_point = [&](int from, const char* to_role, glm::vec3& p) {
    const RigLandmark* l = map.find(to_role);
    if (!l) return false;
    const int j = find_rig_joint(rig, l->joint);
    if (j < 0) return false;
    if (j != from) {
      p = rest.positions_m[static_cast<std::size_t>(j)];
      return true;
    }
    if (l->tip.empty()) return false;
    bool end = false;
    const int t = tip_joint(rig, l->tip, end);
    if (t < 0 || t == from) return false;
    p = end ? rest.end_positions_m[static_cast<std::size_t>(t)] : rest.positions_m[static_cast<std::size_t>(t)];
    return true;
  };
  const int pelvis = joint_of("pelvis"), chest = joint_of("chest");
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    ref[ju] = j == 0 ? math::identity() : ref[static_cast<std::size_t>(rig.parent(j))];
    const glm::vec3 pj = rest.positions_m[ju];
    glm::vec3 target(0.f);
    if (j == pelvis || j == chest) {
      const char* up_role = j == pelvis ? "spine" : "neck";
      const int l = joint_of(j == pelvis ? "hip_left" : "collar_left"), r = joint_of(j == pelvis ? "hip_right" : "collar_right");
      const int l2 = l >= 0 ? l : joint_of("shoulder_left"), r2 = r >= 0 ? r : joint_of("shoulder_right");
      if (!aim_point(j, up_role, target) || l2 < 0 || r2 < 0) continue;
      const glm::vec3 up = ref[ju] * (target - pj);
      const glm::vec3 side = ref[ju] * (rest.positions_m[static_cast<std::size_t>(l2)] - rest.positions_m[static_cast<std::size_t>(r2)]);
      if (!detail::usable_direction(glm::cross(up, side)))
        throw Error(where, 0, "rig joint '" + rig.joint_name(j) + "': its up bone and left/right line are parallel at rest");
      ref[ju] = math::normalize_or_identity(detail::triad(glm::normalize(up), glm::normalize(side), glm::vec3(0.f, 1.f, 0.f),
                                                  glm::vec3(1.f, 0.f, 0.f)) * ref[ju]);
      continue;
    }
    for (const AimRule& rule : aim_rules()) {
      if (joint_of(rule.from) != j || !aim_point(j, rule.to, target)) continue;
      const glm::vec3 d = ref[ju] * (target - pj);
      if (!detail::usable_direction(d)) continue;  // a zero-length bone keeps its parent's frame
      ref[ju] = math::normalize_or_identity(math::rotation_between(glm::normalize(d), glm::normalize(rule.direction)) * ref[ju]);
      const RigLandmark* l = map.find(rule.from);
      if (l->rest_roll_rad != 0.f) ref[ju] = math::normalize_or_identity(math::from_axis_angle(glm::normalize(rule.direction), l->rest_roll_rad) * ref[ju]);
      break;
    }
  }
  return ref;
}

}  // namespace detail_rig

inline RigAdapter::RigAdapter(const Skeleton& rig, const RigMap& map, const Skeleton& layout) : rig_(rig), map_(map) {
  const std::string where = map.source == "built-in" ? "built-in rig map " + map.name : map.source;
  std::string missing;
  if (!rig_map_fits(map, rig, &missing))
    throw Error(where, 0, "rig map '" + map.name + "' does not fit skeleton '" + rig.name() + "': no joint '" + missing + "'");
  const int n = rig.joint_count();
  reference_.assign(static_cast<std::size_t>(n), math::identity());
  if (map.rest == RigRest::automatic) reference_ = detail_rig::auto_reference(rig, map, where);
  // The normalised rig: offsets turned into the T-pose (world-aligned) frames.
  std::vector<JointDesc> joints = rig.joints();
  for (int j = 0; j < n; ++j) {
    JointDesc& d = joints[static_cast<std::size_t>(j)];
    if (j > 0) d.offset_m = reference_[static_cast<std::size_t>(rig.parent(j))] * d.offset_m;
    d.end_site_m = reference_[static_cast<std::size_t>(j)] * d.end_site_m;
  }
  const Skeleton normalised(std::move(joints), rig.name(), where);
  try {  // the Retargeter names its JointMap; a user reads the map's file
    retargeter_ = std::make_unique<Retargeter>(normalised, layout, joint_map_for(map, normalised, layout));
  } catch (const Error& e) {
    const std::string what = e.what();
    if (what.find(where) != std::string::npos) throw;
    throw Error(where, 0, "rig map '" + map.name + "' onto '" + layout.name() + "': " + what);
  }
  const int t = layout.joint_count();
  anchor_.assign(static_cast<std::size_t>(t), 0);
  owner_.assign(static_cast<std::size_t>(n), -1);
  const JointMap jm = joint_map_for(map, normalised, layout);
  for (const JointMapEntry& e : jm.entries) {
    const int tj = layout.find(e.target), a = rig.find(e.source);
    anchor_[static_cast<std::size_t>(tj)] = a;
  }
  // Owner: the first layout joint (in joint order) anchored at the rig joint that takes
  // its rotation from the rig (a twist source or a side line; not a rigid leaf).
  for (int tj = 0; tj < t; ++tj) {
    const JointMapEntry* e = nullptr;
    for (const JointMapEntry& x : jm.entries)
      if (x.target == layout.joint_name(tj)) e = &x;
    if (!e || (e->twist_source.empty() && e->side_left.empty())) continue;
    const int a = anchor_[static_cast<std::size_t>(tj)];
    if (owner_[static_cast<std::size_t>(a)] < 0) owner_[static_cast<std::size_t>(a)] = tj;
  }
  representative_.assign(static_cast<std::size_t>(n), 0);
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    representative_[ju] = owner_[ju] >= 0 ? owner_[ju] : (j == 0 ? 0 : representative_[static_cast<std::size_t>(rig.parent(j))]);
  }
}

inline void RigAdapter::normalise(const Pose& p, Pose& out) const noexcept {
  const int n = rig_.joint_count();
  out = p;
  if (map_.rest == RigRest::tpose) return;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const glm::quat parent = j == 0 ? math::identity() : reference_[static_cast<std::size_t>(rig_.parent(j))];
    out.local_rotations[ju] = math::normalize_or_identity(parent * p.local_rotations[ju] * glm::conjugate(reference_[ju]));
  }
}

inline void RigAdapter::denormalise(const Pose& p, Pose& out) const noexcept {
  const int n = rig_.joint_count();
  out = p;
  if (map_.rest == RigRest::tpose) return;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const glm::quat parent = j == 0 ? math::identity() : reference_[static_cast<std::size_t>(rig_.parent(j))];
    out.local_rotations[ju] = math::normalize_or_identity(glm::conjugate(parent) * p.local_rotations[ju] * reference_[ju]);
  }
}

inline void RigAdapter::to_layout(const Pose& rig_pose, Pose& layout_pose) const noexcept {
  Pose normalised_pose;
  normalise(rig_pose, normalised_pose);
  retargeter_->apply(normalised_pose, layout_pose);
}

inline void RigAdapter::to_rig(const Pose& rig_pose, const Pose& before, const Pose& after, Pose& out) const noexcept {
  const Skeleton& lay = layout();
  GlobalPose gb, ga;
  forward_kinematics(lay, before, gb);
  forward_kinematics(lay, after, ga);
  Pose src;
  normalise(rig_pose, src);
  const int n = rig_.joint_count();
  std::array<glm::quat, kMaxJoints> global_in, global_out;
  Pose result = src;
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = rig_.parent(j);
    global_in[ju] = p < 0 ? src.local_rotations[ju] : global_in[static_cast<std::size_t>(p)] * src.local_rotations[ju];
    const int o = owner_[ju];
    if (o >= 0) {
      const auto ou = static_cast<std::size_t>(o);
      global_out[ju] = math::normalize_or_identity(ga.rotations[ou] * glm::conjugate(gb.rotations[ou]) * global_in[ju]);
    } else {
      global_out[ju] = p < 0 ? src.local_rotations[ju] : global_out[static_cast<std::size_t>(p)] * src.local_rotations[ju];
    }
    result.local_rotations[ju] = math::canonical(math::normalize_or_identity(
        p < 0 ? global_out[ju] : glm::conjugate(global_out[static_cast<std::size_t>(p)]) * global_out[ju]));
  }
  result.root_translation_m = rig_pose.root_translation_m;
  denormalise(result, out);
}

inline Motion RigAdapter::to_layout(const Motion& rig_motion) const {
  if (rig_motion.skeleton.joint_count() != rig_.joint_count())
    throw Error(rig_motion.source, 0, "RigAdapter::to_layout: the motion's skeleton is not the adapter's rig");
  Motion out;
  out.skeleton = layout();
  out.frame_time_s = rig_motion.frame_time_s;
  out.source = rig_motion.source;
  out.frames.resize(rig_motion.frames.size());
  for (std::size_t f = 0; f < rig_motion.frames.size(); ++f) to_layout(rig_motion.frames[f], out.frames[f]);
  return out;
}

}  // namespace posegraft
