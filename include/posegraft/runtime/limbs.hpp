// posegraft/runtime/limbs.hpp -- the limbs of a skeleton, re-aiming bones at positions, and the
// legs' labels exchanged.
//
// find_limbs() finds the limbs of any skeleton with left/right mirror pairs from its
// structure: a limb root is a non-midline joint whose parent is on the midline; the chain
// follows the child with the longest bone; the joints with a range-of-motion role
// (LimitTable::defaults_for: shoulder/elbow/wrist, hip/knee/ankle) make up the chain; a
// limb whose tip lies below its root is a leg. Used by the fault injector (which limbs a
// fault acts on) and by the Pipeline (which joints make up the legs).
//
// exchange_legs() gives each leg's joints the global positions of the other leg's
// (the hip joints stay where they are, in the pelvis) and re-aims the bones there by the
// shortest rotation, so each bone keeps its twist. It is what a tracker does that swaps
// the labels of the two legs (a user turned sideways: the legs overlap in depth and look
// alike), and, applied to such a frame, its undo; Pipeline uses it for
// PipelineConfig::undo_leg_swap, the fault injector for its left_right_swap fault.
//
// Thread safety: free functions of their arguments. find_limbs / find_legs allocate (setup);
// point_bones_at and exchange_legs do not allocate or throw.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/runtime/limit_table.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <array>
#include <vector>

namespace posegraft {

/// One limb of a skeleton: its chain from the limb root down, and the joints the faults
/// act on (those with a range-of-motion role: shoulder, elbow, wrist / hip, knee, ankle).
struct Limb {
  bool leg = false;
  bool left = false;
  std::vector<int> chain;    ///< joints with a role, proximal first (e.g. shoulder, elbow, wrist)
  int hinge = -1;            ///< elbow / knee (a hinge in the default limits), -1 if none
  int mirror_limb = -1;      ///< index of the other side's limb
};

/// Limbs found from the structure (see the header comment).
std::vector<Limb> find_limbs(const Skeleton& skeleton);

/// Re-orients the bones of `pose` so that the joints listed get the given global
/// positions (processed parent before child; each bone turned by the shortest rotation
/// onto its target, so its twist is kept). targets[j] is used where has_target[j].
/// `end_targets` likewise for end sites. Lengths cannot change: a bone points at its target.
void point_bones_at(const Skeleton& skeleton, Pose& pose, const std::array<glm::vec3, kMaxJoints>& targets,
                    const std::array<bool, kMaxJoints>& has_target, const std::array<glm::vec3, kMaxJoints>& end_targets,
                    const std::array<bool, kMaxJoints>& has_end_target) noexcept;

/// `root` and every joint below it, in index order (root first: parents come first).
std::vector<int> subtree(const Skeleton& skeleton, int root);

/// The joints of the two legs (each leg's subtree from its hip joint, hip first), for
/// exchange_legs. Empty when the skeleton has no mirrored pair of legs.
struct LegPair {
  std::vector<int> a, b;
  bool empty() const noexcept { return a.empty() || b.empty(); }
};

/// The legs of find_limbs(skeleton) (the first leg with a mirror image and that image).
LegPair find_legs(const Skeleton& skeleton);

/// `pose` with the two legs' labels exchanged (see the header comment). Joints without
/// data (CMU toes) are not targets. Allocation-free; does nothing for an empty pair.
void exchange_legs(const Skeleton& skeleton, const LegPair& legs, Pose& pose) noexcept;

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline std::vector<Limb> find_limbs(const Skeleton& s) {
  const LimitTable roles = LimitTable::defaults_for(s);
  std::vector<Limb> limbs;
  std::vector<int> limb_of_root;
  for (int j = 1; j < s.joint_count(); ++j) {
    // a limb root: a non-midline joint whose parent is on the midline
    if (s.mirror(j) == j || s.mirror(s.parent(j)) != s.parent(j)) continue;
    Limb limb;
    limb.left = s.rest_position(j).x > 0.f;
    // walk down the chain: at each joint take the child with the longest subtree
    int k = j;
    while (k >= 0) {
      if (roles.limit(k).kind != LimitKind::free) limb.chain.push_back(k);
      if (roles.limit(k).kind == LimitKind::hinge && limb.hinge < 0) limb.hinge = k;
      int next = -1;
      float best = -1.f;
      for (int c : s.children(k)) {
        if (is_dataless_joint_name(s.joint_name(c))) continue;
        const float len = s.bone_length(c);
        if (len > best) {
          best = len;
          next = c;
        }
      }
      k = next;
    }
    if (limb.chain.empty()) continue;
    const glm::vec3 a = s.rest_position(limb.chain.front());
    const int last = limb.chain.back();
    const glm::vec3 b = s.rest_position(last) + (s.children(last).empty() ? s.joint(last).end_site_m : glm::vec3(0.f));
    limb.leg = (b.y - a.y) < -0.5f * glm::length(b - a) || (a.y < 0.6f * s.rest_position(0).y + 1e-3f && b.y < a.y);
    limbs.push_back(limb);
    limb_of_root.push_back(j);
  }
  for (std::size_t i = 0; i < limbs.size(); ++i)
    for (std::size_t k = 0; k < limbs.size(); ++k)
      if (i != k && s.mirror(limbs[i].chain.front()) == limbs[k].chain.front()) limbs[i].mirror_limb = static_cast<int>(k);
  return limbs;
}

inline void point_bones_at(const Skeleton& s, Pose& pose, const std::array<glm::vec3, kMaxJoints>& targets,
                           const std::array<bool, kMaxJoints>& has_target, const std::array<glm::vec3, kMaxJoints>& end_targets,
                           const std::array<bool, kMaxJoints>& has_end_target) noexcept {
  GlobalPose g;
  forward_kinematics(s, pose, g);
  const int n = s.joint_count();
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    // the bone j orients: to its child with a target (the longest such), or its end site
    int child = -1;
    for (int c : s.children(j))
      if (has_target[static_cast<std::size_t>(c)] && (child < 0 || s.bone_length(c) > s.bone_length(child))) child = c;
    glm::vec3 from_dir, to_dir;
    bool act = false;
    if (child >= 0) {
      from_dir = g.positions_m[static_cast<std::size_t>(child)] - g.positions_m[ju];
      to_dir = targets[static_cast<std::size_t>(child)] - g.positions_m[ju];
      act = true;
    } else if (has_end_target[ju] && s.joint(j).has_end_site) {
      from_dir = g.end_positions_m[ju] - g.positions_m[ju];
      to_dir = end_targets[ju] - g.positions_m[ju];
      act = true;
    }
    if (act && glm::length(from_dir) > 1e-6f && glm::length(to_dir) > 1e-6f) {
      const glm::quat turn = math::rotation_between(glm::normalize(from_dir), glm::normalize(to_dir));
      const glm::quat global_new = math::normalize_or_identity(turn * g.rotations[ju]);
      const int p = s.parent(j);
      const glm::quat parent_global = p >= 0 ? g.rotations[static_cast<std::size_t>(p)] : math::identity();
      pose.local_rotations[ju] = math::normalize_or_identity(glm::conjugate(parent_global) * global_new);
      forward_kinematics(s, pose, g);  // setup-time code: clarity over speed
    }
  }
}

inline std::vector<int> subtree(const Skeleton& s, int root) {
  std::vector<int> joints;
  for (int j = root; j < s.joint_count(); ++j)
    for (int k = j; k >= 0; k = s.parent(k))
      if (k == root) {
        joints.push_back(j);
        break;
      }
  return joints;
}

inline LegPair find_legs(const Skeleton& s) {
  const std::vector<Limb> limbs = find_limbs(s);
  for (const Limb& l : limbs)
    if (l.leg && l.mirror_limb >= 0) return {subtree(s, l.chain.front()), subtree(s, limbs[static_cast<std::size_t>(l.mirror_limb)].chain.front())};
  return {};
}

inline void exchange_legs(const Skeleton& s, const LegPair& legs, Pose& pose) noexcept {
  if (legs.empty()) return;
  GlobalPose g;
  forward_kinematics(s, pose, g);
  std::array<glm::vec3, kMaxJoints> targets{}, end_targets{};
  std::array<bool, kMaxJoints> has{}, has_end{};
  for (const std::vector<int>* side : {&legs.a, &legs.b}) {
    for (int j : *side) {
      if (j == side->front() || is_dataless_joint_name(s.joint_name(j))) continue;  // the hip joint stays in the pelvis
      targets[static_cast<std::size_t>(j)] = g.positions_m[static_cast<std::size_t>(s.mirror(j))];
      has[static_cast<std::size_t>(j)] = true;
    }
    for (int j : *side)
      if (s.joint(j).has_end_site && s.joint(s.mirror(j)).has_end_site) {
        end_targets[static_cast<std::size_t>(j)] = g.end_positions_m[static_cast<std::size_t>(s.mirror(j))];
        has_end[static_cast<std::size_t>(j)] = true;
      }
  }
  point_bones_at(s, pose, targets, has, end_targets, has_end);
}

}  // namespace posegraft
