// posegraft/core/layouts.hpp -- built-in sensor joint layouts: NiTE2 (15), Kinect v2 (25),
// Azure Kinect body tracking (32).
//
// Joint names are the sensor SDK's own enumerator names. Joints are stored parent
// before child; JointDesc::source_index holds the joint's value in the SDK's
// enumeration (nite::JointType, Kinect v2 JointType, k4abt_joint_id_t), so an
// adapter maps sensor index -> posegraft index with source_to_joint().
// Azure Kinect's k4abt order already puts parents first, so there the two agree.
//
// Rest pose (identity rotations): an adult T-pose of height 1.70 m in posegraft's
// body frame (+Y up, facing +Z, left = +X), feet on y = 0. Proportions are
// fractions of body height from Winter, "Biomechanics and Motor Control of Human
// Movement", 4th ed. (2009), Fig. 4.1 (after Drillis & Contini 1966); see
// docs/formats.md#built-in-layouts for the table and the simplifications made.
//
// Thread safety: the functions build a new Skeleton per call; safe to call concurrently.
#pragma once

#include "posegraft/core/skeleton.hpp"

#include <array>
#include <string>
#include <vector>

namespace posegraft::layouts {

/// Height of the built-in rest figures, metres.
inline constexpr float kRestHeight_m = 1.70f;

namespace detail {

/// Winter (2009) Fig. 4.1 segment landmarks, as fractions of body height H.
struct Winter {
  static constexpr float head_top = 1.000f;
  static constexpr float eye = 0.936f;
  static constexpr float chin = 0.870f;
  static constexpr float shoulder = 0.818f;   // acromion height
  static constexpr float chest = 0.720f;      // nipple line
  static constexpr float hip = 0.530f;        // greater trochanter ~ hip joint centre height
  static constexpr float knee = 0.285f;
  static constexpr float ankle = 0.039f;
  static constexpr float shoulder_width = 0.259f;
  static constexpr float hip_width = 0.191f;  // across the greater trochanters (outside the joints)
  // Distance between the hip joint CENTRES: not in Winter's figure. Bell, Pedersen &
  // Brand (1990, J. Biomech. 23(6)) place each hip joint centre 14% of the ASIS-ASIS
  // width medial of the ASIS; with an ASIS width of about 0.145 H this gives about
  // 0.105 H between the centres (0.18 m at 1.70 m, close to the CMU rig's 0.176 m).
  static constexpr float hip_joint_spacing = 0.105f;
  static constexpr float upper_arm = 0.186f;
  static constexpr float forearm = 0.146f;
  static constexpr float hand = 0.108f;
  static constexpr float foot_length = 0.152f;
};

struct RestJoint {
  const char* name;
  const char* parent;   // nullptr for the root
  glm::vec3 global_h;   // rest position as fractions of H (x left, y up, z forward)
  const char* mirror;   // nullptr on the midline
  int source_index;
};

inline Skeleton build(const std::string& skeleton_name, const std::vector<RestJoint>& rest) {
  std::vector<JointDesc> joints;
  joints.reserve(rest.size());
  auto index_of = [&](const char* name) {
    for (std::size_t i = 0; i < joints.size(); ++i)
      if (joints[i].name == name) return static_cast<int>(i);
    return -1;
  };
  for (const RestJoint& r : rest) {
    JointDesc d;
    d.name = r.name;
    d.parent = r.parent ? index_of(r.parent) : -1;
    const glm::vec3 global = r.global_h * kRestHeight_m;
    if (d.parent < 0) {
      d.offset_m = global;
    } else {
      const RestJoint* p = nullptr;
      for (const RestJoint& q : rest)
        if (std::string(q.name) == r.parent) p = &q;
      d.offset_m = global - p->global_h * kRestHeight_m;
    }
    d.mirror = r.mirror ? r.mirror : "";
    d.source_index = r.source_index;
    joints.push_back(std::move(d));
  }
  return Skeleton(std::move(joints), skeleton_name, "built-in layout " + skeleton_name);
}

}  // namespace detail

/// NiTE2 user tracker skeleton, 15 joints (nite::JointType order in source_index:
/// HEAD 0, NECK 1, LEFT_SHOULDER 2, RIGHT_SHOULDER 3, LEFT_ELBOW 4, RIGHT_ELBOW 5,
/// LEFT_HAND 6, RIGHT_HAND 7, TORSO 8, LEFT_HIP 9, RIGHT_HIP 10, LEFT_KNEE 11,
/// RIGHT_KNEE 12, LEFT_FOOT 13, RIGHT_FOOT 14). Root: TORSO.
inline Skeleton nite2() {
  using W = detail::Winter;
  const float sx = 0.5f * W::shoulder_width, hx = 0.5f * W::hip_joint_spacing;
  const float ex = sx + W::upper_arm, wx = ex + W::forearm, handx = wx + 0.5f * W::hand;
  const float torso_y = 0.5f * (W::hip + W::shoulder);
  return detail::build("nite2", {
      {"TORSO", nullptr, {0, torso_y, 0}, nullptr, 8},
      {"NECK", "TORSO", {0, W::shoulder, 0}, nullptr, 1},
      {"HEAD", "NECK", {0, W::eye, 0}, nullptr, 0},
      {"LEFT_SHOULDER", "NECK", {sx, W::shoulder, 0}, "RIGHT_SHOULDER", 2},
      {"LEFT_ELBOW", "LEFT_SHOULDER", {ex, W::shoulder, 0}, "RIGHT_ELBOW", 4},
      {"LEFT_HAND", "LEFT_ELBOW", {handx, W::shoulder, 0}, "RIGHT_HAND", 6},
      {"RIGHT_SHOULDER", "NECK", {-sx, W::shoulder, 0}, "LEFT_SHOULDER", 3},
      {"RIGHT_ELBOW", "RIGHT_SHOULDER", {-ex, W::shoulder, 0}, "LEFT_ELBOW", 5},
      {"RIGHT_HAND", "RIGHT_ELBOW", {-handx, W::shoulder, 0}, "LEFT_HAND", 7},
      {"LEFT_HIP", "TORSO", {hx, W::hip, 0}, "RIGHT_HIP", 9},
      {"LEFT_KNEE", "LEFT_HIP", {hx, W::knee, 0}, "RIGHT_KNEE", 11},
      {"LEFT_FOOT", "LEFT_KNEE", {hx, W::ankle, 0}, "RIGHT_FOOT", 13},
      {"RIGHT_HIP", "TORSO", {-hx, W::hip, 0}, "LEFT_HIP", 10},
      {"RIGHT_KNEE", "RIGHT_HIP", {-hx, W::knee, 0}, "LEFT_KNEE", 12},
      {"RIGHT_FOOT", "RIGHT_KNEE", {-hx, W::ankle, 0}, "LEFT_FOOT", 14},
  });
}

/// Kinect v2 body, 25 joints (Kinect v2 JointType order in source_index:
/// SpineBase 0 ... ThumbRight 24). Root: SpineBase.
inline Skeleton kinect_v2() {
  using W = detail::Winter;
  const float sx = 0.5f * W::shoulder_width, hx = 0.5f * W::hip_joint_spacing;
  const float ex = sx + W::upper_arm, wx = ex + W::forearm;
  const float handx = wx + 0.5f * W::hand, tipx = wx + W::hand;
  // Pelvis centre (SpineBase) a little above the hip joint centres (estimate, not from Winter).
  const float base_y = W::hip + 0.03f;
  const float mid_y = 0.5f * (base_y + W::shoulder);
  const float neck_y = 0.5f * (W::shoulder + W::chin);
  // Thumb tip of a palm-down hand in a T-pose: forward of the palm, short of the hand's length.
  const float thumbx = wx + 0.35f * W::hand, thumbz = 0.35f * W::hand;
  // Kinect's FootLeft/Right sit near the toes: ankle + 3/4 of the foot length forward, near the floor.
  const float foot_z = 0.75f * W::foot_length, foot_y = 0.25f * W::ankle;
  return detail::build("kinect_v2", {
      {"SpineBase", nullptr, {0, base_y, 0}, nullptr, 0},
      {"SpineMid", "SpineBase", {0, mid_y, 0}, nullptr, 1},
      {"SpineShoulder", "SpineMid", {0, W::shoulder, 0}, nullptr, 20},
      {"Neck", "SpineShoulder", {0, neck_y, 0}, nullptr, 2},
      {"Head", "Neck", {0, W::eye, 0}, nullptr, 3},
      {"ShoulderLeft", "SpineShoulder", {sx, W::shoulder, 0}, "ShoulderRight", 4},
      {"ElbowLeft", "ShoulderLeft", {ex, W::shoulder, 0}, "ElbowRight", 5},
      {"WristLeft", "ElbowLeft", {wx, W::shoulder, 0}, "WristRight", 6},
      {"HandLeft", "WristLeft", {handx, W::shoulder, 0}, "HandRight", 7},
      {"HandTipLeft", "HandLeft", {tipx, W::shoulder, 0}, "HandTipRight", 21},
      {"ThumbLeft", "WristLeft", {thumbx, W::shoulder, thumbz}, "ThumbRight", 22},
      {"ShoulderRight", "SpineShoulder", {-sx, W::shoulder, 0}, "ShoulderLeft", 8},
      {"ElbowRight", "ShoulderRight", {-ex, W::shoulder, 0}, "ElbowLeft", 9},
      {"WristRight", "ElbowRight", {-wx, W::shoulder, 0}, "WristLeft", 10},
      {"HandRight", "WristRight", {-handx, W::shoulder, 0}, "HandLeft", 11},
      {"HandTipRight", "HandRight", {-tipx, W::shoulder, 0}, "HandTipLeft", 23},
      {"ThumbRight", "WristRight", {-thumbx, W::shoulder, thumbz}, "ThumbLeft", 24},
      {"HipLeft", "SpineBase", {hx, W::hip, 0}, "HipRight", 12},
      {"KneeLeft", "HipLeft", {hx, W::knee, 0}, "KneeRight", 13},
      {"AnkleLeft", "KneeLeft", {hx, W::ankle, 0}, "AnkleRight", 14},
      {"FootLeft", "AnkleLeft", {hx, foot_y, foot_z}, "FootRight", 15},
      {"HipRight", "SpineBase", {-hx, W::hip, 0}, "HipLeft", 16},
      {"KneeRight", "HipRight", {-hx, W::knee, 0}, "KneeLeft", 17},
      {"AnkleRight", "KneeRight", {-hx, W::ankle, 0}, "AnkleLeft", 18},
      {"FootRight", "AnkleRight", {-hx, foot_y, foot_z}, "FootLeft", 19},
  });
}

/// Azure Kinect body tracking (k4abt), 32 joints in k4abt_joint_id_t order
/// (PELVIS 0 ... EAR_RIGHT 31; parents already come first). Root: PELVIS.
inline Skeleton azure_kinect() {
  using W = detail::Winter;
  const float sx = 0.5f * W::shoulder_width, hx = 0.5f * W::hip_joint_spacing;
  const float ex = sx + W::upper_arm, wx = ex + W::forearm;
  const float handx = wx + 0.5f * W::hand, tipx = wx + W::hand;
  const float pelvis_y = W::hip + 0.03f;
  const float naval_y = pelvis_y + 0.35f * (W::shoulder - pelvis_y);
  const float neck_y = 0.5f * (W::shoulder + W::chin);
  const float clav_x = 0.015f, clav_y = W::shoulder - 0.01f;   // sternoclavicular joint (estimate)
  const float thumbx = wx + 0.35f * W::hand, thumbz = 0.35f * W::hand;
  const float foot_z = 0.75f * W::foot_length, foot_y = 0.25f * W::ankle;
  const float head_y = 0.5f * (W::chin + W::head_top);
  return detail::build("azure_kinect", {
      {"PELVIS", nullptr, {0, pelvis_y, 0}, nullptr, 0},
      {"SPINE_NAVAL", "PELVIS", {0, naval_y, 0}, nullptr, 1},
      {"SPINE_CHEST", "SPINE_NAVAL", {0, W::chest, 0}, nullptr, 2},
      {"NECK", "SPINE_CHEST", {0, neck_y, 0}, nullptr, 3},
      {"CLAVICLE_LEFT", "SPINE_CHEST", {clav_x, clav_y, 0}, "CLAVICLE_RIGHT", 4},
      {"SHOULDER_LEFT", "CLAVICLE_LEFT", {sx, W::shoulder, 0}, "SHOULDER_RIGHT", 5},
      {"ELBOW_LEFT", "SHOULDER_LEFT", {ex, W::shoulder, 0}, "ELBOW_RIGHT", 6},
      {"WRIST_LEFT", "ELBOW_LEFT", {wx, W::shoulder, 0}, "WRIST_RIGHT", 7},
      {"HAND_LEFT", "WRIST_LEFT", {handx, W::shoulder, 0}, "HAND_RIGHT", 8},
      {"HANDTIP_LEFT", "HAND_LEFT", {tipx, W::shoulder, 0}, "HANDTIP_RIGHT", 9},
      {"THUMB_LEFT", "WRIST_LEFT", {thumbx, W::shoulder, thumbz}, "THUMB_RIGHT", 10},
      {"CLAVICLE_RIGHT", "SPINE_CHEST", {-clav_x, clav_y, 0}, "CLAVICLE_LEFT", 11},
      {"SHOULDER_RIGHT", "CLAVICLE_RIGHT", {-sx, W::shoulder, 0}, "SHOULDER_LEFT", 12},
      {"ELBOW_RIGHT", "SHOULDER_RIGHT", {-ex, W::shoulder, 0}, "ELBOW_LEFT", 13},
      {"WRIST_RIGHT", "ELBOW_RIGHT", {-wx, W::shoulder, 0}, "WRIST_LEFT", 14},
      {"HAND_RIGHT", "WRIST_RIGHT", {-handx, W::shoulder, 0}, "HAND_LEFT", 15},
      {"HANDTIP_RIGHT", "HAND_RIGHT", {-tipx, W::shoulder, 0}, "HANDTIP_LEFT", 16},
      {"THUMB_RIGHT", "WRIST_RIGHT", {-thumbx, W::shoulder, thumbz}, "THUMB_LEFT", 17},
      {"HIP_LEFT", "PELVIS", {hx, W::hip, 0}, "HIP_RIGHT", 18},
      {"KNEE_LEFT", "HIP_LEFT", {hx, W::knee, 0}, "KNEE_RIGHT", 19},
      {"ANKLE_LEFT", "KNEE_LEFT", {hx, W::ankle, 0}, "ANKLE_RIGHT", 20},
      {"FOOT_LEFT", "ANKLE_LEFT", {hx, foot_y, foot_z}, "FOOT_RIGHT", 21},
      {"HIP_RIGHT", "PELVIS", {-hx, W::hip, 0}, "HIP_LEFT", 22},
      {"KNEE_RIGHT", "HIP_RIGHT", {-hx, W::knee, 0}, "KNEE_LEFT", 23},
      {"ANKLE_RIGHT", "KNEE_RIGHT", {-hx, W::ankle, 0}, "ANKLE_LEFT", 24},
      {"FOOT_RIGHT", "ANKLE_RIGHT", {-hx, foot_y, foot_z}, "FOOT_LEFT", 25},
      {"HEAD", "NECK", {0, head_y, 0}, nullptr, 26},
      {"NOSE", "HEAD", {0, 0.5f * (W::eye + W::chin), 0.06f}, nullptr, 27},
      {"EYE_LEFT", "HEAD", {0.019f, W::eye, 0.05f}, "EYE_RIGHT", 28},
      {"EAR_LEFT", "HEAD", {0.045f, W::eye - 0.01f, 0}, "EAR_RIGHT", 29},
      {"EYE_RIGHT", "HEAD", {-0.019f, W::eye, 0.05f}, "EYE_LEFT", 30},
      {"EAR_RIGHT", "HEAD", {-0.045f, W::eye - 0.01f, 0}, "EAR_LEFT", 31},
  });
}

/// Table mapping the sensor's enumeration to posegraft joint indices:
/// result[source_index] = joint index (-1 where the layout has no such joint).
inline std::vector<int> source_to_joint(const Skeleton& skeleton) {
  int max_source = -1;
  for (const JointDesc& d : skeleton.joints()) max_source = d.source_index > max_source ? d.source_index : max_source;
  std::vector<int> table(static_cast<std::size_t>(max_source + 1), -1);
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const int s = skeleton.joint(j).source_index;
    if (s >= 0) table[static_cast<std::size_t>(s)] = j;
  }
  return table;
}

}  // namespace posegraft::layouts
