// posegraft/core/skeleton.hpp -- joint layouts: names, parents, rest offsets, mirror pairs.
//
// A Skeleton is built once at setup and then only read. Joints are stored parent
// before child (validated on construction), so every hierarchy pass -- forward
// kinematics, propagating a parent's low confidence to its children -- is one
// forward loop over the joint indices.
//
// Rest pose: all local rotations identity. For the built-in sensor layouts and the
// CMU BVH skeleton that rest pose is a T-pose in posegraft's body frame (+Y up,
// facing +Z, left = +X; see math.hpp).
//
// Thread safety: a const Skeleton may be read from any number of threads.
// Construction and assignment are not thread-safe against concurrent readers.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/error.hpp"

#include <glm/glm.hpp>

#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace posegraft {

/// Description of one joint, used to build a Skeleton.
struct JointDesc {
  std::string name;
  int parent = -1;                 ///< index of the parent joint, -1 for the root
  glm::vec3 offset_m{0.f};         ///< rest offset from the parent joint, in the parent's frame, metres
  std::string mirror;              ///< name of the left/right twin; empty = on the midline (own mirror)
  bool has_end_site = false;       ///< a bone tip beyond this joint (BVH "End Site")
  glm::vec3 end_site_m{0.f};       ///< offset of that tip in this joint's frame, metres
  int source_index = -1;           ///< index in the sensor's own enumeration (JointType, k4abt...), -1 = none
};

class Skeleton {
 public:
  Skeleton() = default;

  /// Validates and builds. Throws posegraft::Error when: there are no joints or more
  /// than kMaxJoints; a name is empty or duplicated; a parent index is not smaller
  /// than the joint's own index (parent before child) or the first joint is not the
  /// only root; an offset is not finite; a mirror name is unknown or the mirror
  /// relation is not symmetric. `source` names the origin in error messages.
  explicit Skeleton(std::vector<JointDesc> joints, std::string name = "skeleton",
                    const std::string& source = "");

  const std::string& name() const noexcept { return name_; }
  int joint_count() const noexcept { return static_cast<int>(joints_.size()); }
  bool empty() const noexcept { return joints_.empty(); }

  const JointDesc& joint(int j) const { return joints_[static_cast<std::size_t>(j)]; }
  const std::string& joint_name(int j) const { return joints_[static_cast<std::size_t>(j)].name; }
  int parent(int j) const noexcept { return parents_[static_cast<std::size_t>(j)]; }
  const glm::vec3& offset(int j) const noexcept { return joints_[static_cast<std::size_t>(j)].offset_m; }
  /// Index of the left/right twin of j (j itself on the midline).
  int mirror(int j) const noexcept { return mirrors_[static_cast<std::size_t>(j)]; }
  /// Children of j, in index order.
  const std::vector<int>& children(int j) const { return children_[static_cast<std::size_t>(j)]; }
  /// Index of the joint called `name`, or -1.
  int find(const std::string& name) const;
  /// Like find() but throws posegraft::Error naming the joint when absent.
  int index_of(const std::string& name) const;

  const std::vector<int>& parents() const noexcept { return parents_; }
  const std::vector<JointDesc>& joints() const noexcept { return joints_; }

  /// Length of the bone from parent(j) to j at rest, metres (0 for the root).
  float bone_length(int j) const noexcept;
  /// Position of joint j in the rest pose (the sum of the offsets from the root), metres;
  /// its sign in x tells the side.
  glm::vec3 rest_position(int j) const noexcept;

 private:
  std::string name_;
  std::vector<JointDesc> joints_;
  std::vector<int> parents_;
  std::vector<int> mirrors_;
  std::vector<std::vector<int>> children_;
  std::unordered_map<std::string, int> by_name_;
};

/// True for CMU-style joints that carry no captured data (fingers, thumbs, eyes).
bool is_dataless_joint_name(const std::string& name) noexcept;

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline Skeleton::Skeleton(std::vector<JointDesc> joints, std::string name, const std::string& source)
    : name_(std::move(name)), joints_(std::move(joints)) {
  const std::string where = source.empty() ? name_ : source;
  const int n = static_cast<int>(joints_.size());
  if (n == 0) throw Error(where, 0, "skeleton has no joints");
  if (n > kMaxJoints)
    throw Error(where, 0,
                "skeleton has " + std::to_string(n) + " joints; posegraft is configured for at most " +
                    std::to_string(kMaxJoints) + " (define POSEGRAFT_MAX_JOINTS to raise it)");
  parents_.resize(static_cast<std::size_t>(n));
  children_.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const JointDesc& d = joints_[static_cast<std::size_t>(j)];
    if (d.name.empty()) throw Error(where, 0, "joint " + std::to_string(j) + " has an empty name");
    if (!by_name_.emplace(d.name, j).second) throw Error(where, 0, "duplicate joint name '" + d.name + "'");
    if (j == 0 && d.parent != -1) throw Error(where, 0, "first joint '" + d.name + "' must be the root (parent -1)");
    if (j > 0 && (d.parent < 0 || d.parent >= j))
      throw Error(where, 0,
                  "joint '" + d.name + "' has parent index " + std::to_string(d.parent) +
                      "; parents must come before their children and only joint 0 is a root");
    const auto finite3 = [](const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); };
    if (!finite3(d.offset_m) || !finite3(d.end_site_m))
      throw Error(where, 0, "joint '" + d.name + "' has a non-finite offset");
    parents_[static_cast<std::size_t>(j)] = d.parent;
    if (d.parent >= 0) children_[static_cast<std::size_t>(d.parent)].push_back(j);
  }
  mirrors_.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const JointDesc& d = joints_[static_cast<std::size_t>(j)];
    if (d.mirror.empty()) {
      mirrors_[static_cast<std::size_t>(j)] = j;
      continue;
    }
    const auto it = by_name_.find(d.mirror);
    if (it == by_name_.end())
      throw Error(where, 0, "joint '" + d.name + "' names unknown mirror joint '" + d.mirror + "'");
    mirrors_[static_cast<std::size_t>(j)] = it->second;
  }
  for (int j = 0; j < n; ++j) {
    if (mirrors_[static_cast<std::size_t>(mirrors_[static_cast<std::size_t>(j)])] != j)
      throw Error(where, 0, "mirror relation of joint '" + joints_[static_cast<std::size_t>(j)].name + "' is not symmetric");
  }
}

inline int Skeleton::find(const std::string& name) const {
  const auto it = by_name_.find(name);
  return it == by_name_.end() ? -1 : it->second;
}

inline int Skeleton::index_of(const std::string& name) const {
  const int j = find(name);
  if (j < 0) throw Error(name_, 0, "no joint named '" + name + "'");
  return j;
}

inline float Skeleton::bone_length(int j) const noexcept {
  return j <= 0 ? 0.f : glm::length(joints_[static_cast<std::size_t>(j)].offset_m);
}

inline glm::vec3 Skeleton::rest_position(int j) const noexcept {
  glm::vec3 p(0.f);
  for (int k = j; k >= 0; k = parent(k)) p += offset(k);
  return p;
}

inline bool is_dataless_joint_name(const std::string& n) noexcept {
  if (n == "leftEye" || n == "rightEye") return true;
  if (n.size() < 3 || (n[0] != 'l' && n[0] != 'r')) return false;
  static const char* const kFingers[] = {"Thumb", "Index", "Mid", "Ring", "Pinky"};
  for (const char* f : kFingers) {
    const std::size_t len = std::strlen(f);
    if (n.compare(1, len, f) == 0) {
      if (n.size() == 1 + len) return true;
      bool digits = true;
      for (std::size_t i = 1 + len; i < n.size(); ++i) digits = digits && n[i] >= '0' && n[i] <= '9';
      if (digits) return true;
    }
  }
  return false;
}

}  // namespace posegraft
