// Test helpers for rig maps: a CMU clip under another rig's joint names (the Mixamo and
// UE mannequin rigs, for which the project has no data files).
#pragma once

#include <posegraft/core/motion.hpp>
#include <posegraft/core/skeleton.hpp>

#include <map>
#include <string>
#include <vector>

namespace rig_test_support {

using posegraft::JointDesc;
using posegraft::Motion;
using posegraft::Pose;
using posegraft::Skeleton;
namespace math = posegraft::math;

/// The CMU clip on another rig's joint names (`names`: CMU name -> rig name; other
/// joints keep theirs), with `prefix` before every name and one toe joint appended under
/// each foot at its end site (rigs that have a toe joint where CMU has an end site).
inline Motion renamed(const Motion& cmu, const std::map<std::string, std::string>& names, const std::string& prefix,
               const std::string& toe_left, const std::string& toe_right) {
  auto rename = [&](const std::string& n) {
    if (n.empty()) return n;
    const auto it = names.find(n);
    return prefix + (it == names.end() ? n : it->second);
  };
  std::vector<JointDesc> joints = cmu.skeleton.joints();
  for (JointDesc& d : joints) {
    d.name = rename(d.name);
    d.mirror = rename(d.mirror);
  }
  for (const bool left : {true, false}) {
    const int foot = cmu.skeleton.index_of(left ? "lFoot" : "rFoot");
    JointDesc toe;
    toe.name = prefix + (left ? toe_left : toe_right);
    toe.mirror = prefix + (left ? toe_right : toe_left);
    toe.parent = foot;
    toe.offset_m = cmu.skeleton.joint(foot).end_site_m;
    toe.has_end_site = true;
    toe.end_site_m = glm::vec3(0.f, 0.f, 0.03f);
    joints.push_back(toe);
  }
  Motion m;
  m.skeleton = Skeleton(joints, "renamed");
  m.frame_time_s = cmu.frame_time_s;
  m.source = cmu.source;
  for (const Pose& p : cmu.frames) {
    Pose q = p;
    q.joint_count = m.skeleton.joint_count();
    q.local_rotations[static_cast<std::size_t>(q.joint_count - 2)] = math::identity();
    q.local_rotations[static_cast<std::size_t>(q.joint_count - 1)] = math::identity();
    m.frames.push_back(q);
  }
  return m;
}

inline const std::map<std::string, std::string>& mixamo_names() {
  static const std::map<std::string, std::string> n = {
      {"hip", "Hips"}, {"abdomen", "Spine"}, {"chest", "Spine2"}, {"neck", "Neck"}, {"head", "Head"},
      {"leftEye", "LeftEye"}, {"rightEye", "RightEye"},
      {"lCollar", "LeftShoulder"}, {"lShldr", "LeftArm"}, {"lForeArm", "LeftForeArm"}, {"lHand", "LeftHand"},
      {"lMid1", "LeftHandMiddle1"}, {"lMid2", "LeftHandMiddle2"}, {"lThumb1", "LeftHandThumb1"}, {"lThumb2", "LeftHandThumb2"},
      {"rCollar", "RightShoulder"}, {"rShldr", "RightArm"}, {"rForeArm", "RightForeArm"}, {"rHand", "RightHand"},
      {"rMid1", "RightHandMiddle1"}, {"rMid2", "RightHandMiddle2"}, {"rThumb1", "RightHandThumb1"}, {"rThumb2", "RightHandThumb2"},
      {"lThigh", "LeftUpLeg"}, {"lShin", "LeftLeg"}, {"lFoot", "LeftFoot"},
      {"rThigh", "RightUpLeg"}, {"rShin", "RightLeg"}, {"rFoot", "RightFoot"}};
  return n;
}

inline const std::map<std::string, std::string>& ue_names() {
  static const std::map<std::string, std::string> n = {
      {"hip", "pelvis"}, {"abdomen", "spine_01"}, {"chest", "spine_03"}, {"neck", "neck_01"}, {"head", "head"},
      {"leftEye", "eye_l"}, {"rightEye", "eye_r"},
      {"lCollar", "clavicle_l"}, {"lShldr", "upperarm_l"}, {"lForeArm", "lowerarm_l"}, {"lHand", "hand_l"},
      {"lMid1", "middle_01_l"}, {"lMid2", "middle_02_l"}, {"lThumb1", "thumb_01_l"}, {"lThumb2", "thumb_02_l"},
      {"rCollar", "clavicle_r"}, {"rShldr", "upperarm_r"}, {"rForeArm", "lowerarm_r"}, {"rHand", "hand_r"},
      {"rMid1", "middle_01_r"}, {"rMid2", "middle_02_r"}, {"rThumb1", "thumb_01_r"}, {"rThumb2", "thumb_02_r"},
      {"lThigh", "thigh_l"}, {"lShin", "calf_l"}, {"lFoot", "foot_l"},
      {"rThigh", "thigh_r"}, {"rShin", "calf_r"}, {"rFoot", "foot_r"}};
  return n;
}

}  // namespace rig_test_support
