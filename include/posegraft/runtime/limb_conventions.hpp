// posegraft/runtime/limb_conventions.hpp -- the other convention of a limb's rolls.
//
// A limb with a hinge (elbow, knee) can be written two ways that put every joint centre in
// the same place: the upper bone as usual and the hinge bent forwards, or the upper bone
// turned by half a turn about itself and the hinge bent backwards (CMU 13_18's arms, 01_01's
// left arm). In the other convention the upper bone's rotation is q * T_u, the hinge's
// T_u^-1 * q * T_h and the hinge's child's T_h^-1 * q, with T_u and T_h the half turns
// about the upper bone and the hinge's bone (their rest offsets). Applied twice, it gives
// the rotations back. The limits (LimitTable) are written in the usual convention: there a
// hinge bends forwards, so a limb whose hinge reads bent backwards far more often than
// forwards follows the other one.
//
// find_limb_turns() lists the limbs where this holds exactly: a hinge whose upper bone has no
// other child and which has one child itself. Used by Pipeline
// (PipelineConfig::follow_limb_conventions: a stream's limb that follows the other one).
//
// Thread safety: free functions of their arguments. find_limb_turns allocates (setup); the
// others neither allocate nor throw.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/runtime/limbs.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <cstddef>
#include <vector>

namespace posegraft {

/// One limb's other convention: its upper bone, hinge and the hinge's child, and the half
/// turns about the upper bone (T_u) and the hinge's bone (T_h).
struct LimbTurn {
  int upper = -1, hinge = -1, child = -1;
  glm::quat upper_turn = math::identity(), hinge_turn = math::identity();
};

/// The limbs of find_limbs(skeleton) with a hinge whose upper bone carries it alone and
/// which has one child, both bones of non-zero length.
inline std::vector<LimbTurn> find_limb_turns(const Skeleton& s) {
  std::vector<LimbTurn> turns;
  for (const Limb& limb : find_limbs(s)) {
    LimbTurn t;
    t.hinge = limb.hinge;
    t.upper = t.hinge > 0 ? s.parent(t.hinge) : -1;
    if (t.upper <= 0 || s.children(t.upper).size() != 1 || s.children(t.hinge).size() != 1) continue;
    t.child = s.children(t.hinge).front();
    const glm::vec3 upper_bone = s.offset(t.hinge), hinge_bone = s.offset(t.child);
    if (!(glm::length(upper_bone) > 1e-6f) || !(glm::length(hinge_bone) > 1e-6f)) continue;
    t.upper_turn = math::from_axis_angle(glm::normalize(upper_bone), math::kPi);
    t.hinge_turn = math::from_axis_angle(glm::normalize(hinge_bone), math::kPi);
    turns.push_back(t);
  }
  return turns;
}

/// The hinge's rotation in the other convention (T_u^-1 * q * T_h).
inline glm::quat turned_hinge(const LimbTurn& t, const glm::quat& q) noexcept {
  return math::normalize_or_identity(glm::conjugate(t.upper_turn) * q * t.hinge_turn);
}

/// The change of convention of joint j as a pair: the other convention's rotation is
/// left * q * right (identity for a joint outside the limb).
inline void limb_turn_of(const LimbTurn& t, int j, glm::quat& left, glm::quat& right) noexcept {
  left = right = math::identity();
  if (j == t.upper) right = t.upper_turn;
  if (j == t.hinge) {
    left = glm::conjugate(t.upper_turn);
    right = t.hinge_turn;
  }
  if (j == t.child) left = glm::conjugate(t.hinge_turn);
}

/// `pose` with the limb written in the other convention (every joint centre unchanged).
inline void turn_limb(const LimbTurn& t, Pose& pose) noexcept {
  for (const int j : {t.upper, t.hinge, t.child}) {
    glm::quat left, right;
    limb_turn_of(t, j, left, right);
    glm::quat& q = pose.local_rotations[static_cast<std::size_t>(j)];
    q = math::normalize_or_identity(left * q * right);
  }
}

}  // namespace posegraft
