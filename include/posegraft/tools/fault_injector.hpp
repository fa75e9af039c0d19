// posegraft/tools/fault_injector.hpp -- sensor-like faults on clean motion, with ground truth.
//
// inject_faults() turns a clean Motion (motion capture) into the Frames a depth-sensor
// tracker might have produced, plus a per joint-frame mask of what is corrupted. It
// works on any skeleton with left/right mirror pairs: limbs are found from the
// skeleton's structure (chains of non-midline joints hanging off the midline) and the
// roles of their joints (shoulder/elbow/wrist, hip/knee/ankle) from the limit table's
// defaults (LimitTable::defaults_for): the CMU BVH skeleton and the built-in layouts.
//
// Fault models, and what real trackers do that each imitates:
//   dropout         a limb or its distal part is not reported (Kinect NotTracked, NiTE
//                   confidence 0) when it is occluded or leaves the view. State missing,
//                   rotation identity (a meaningless value).
//   inferred_wrong  the tracker guesses an occluded limb and says so (Kinect "Inferred"):
//                   state inferred, pose = the limb's true pose from 0.3-1 s earlier (a
//                   stale guess, plausible but wrong).
//   fold_into_body  an arm in front of the chest is merged into the trunk by the depth
//                   segmentation: the wrist is pulled to a point inside the torso (two-bone
//                   IK keeps the bone lengths and the elbow's swivel).
//   hyperextension  the wrist / ankle is placed behind the line of the limb and the elbow
//                   or knee is solved bent backwards: the hinge is set 20-50 degrees past
//                   straight (keeping its twist).
//   left_right_swap the tracker swaps the labels of the two legs (user turned sideways):
//                   each leg's knee, ankle and toe positions are exchanged with the other
//                   leg's, and the bones re-oriented to them (the legs cross).
//   jitter_burst    a limb shakes while the tracker loses and regains lock (hand near the
//                   body, partial occlusion): every frame a random rotation of 0.5-1 x
//                   jitter_amplitude_rad is applied to each joint of the limb.
//   twist_flip      a bone's roll, which position-based trackers cannot observe, flips:
//                   150-180 degrees of twist about the bone axis of one limb joint. With
//                   config.twist_flip_keeps_children its children turn back by the same
//                   twist, so every joint centre stays where it was (the bone's global
//                   orientation alone flips, as a tracker that solves rotations from
//                   positions gets it).
//   frozen          the tracker keeps re-sending a stale value for a limb it lost, still
//                   marked tracked: the limb's local rotations hold their onset value.
// Events are placed by a Poisson process (config.events_per_second), never overlap, and
// last config.min_duration_s .. max_duration_s. Optionally frames are dropped (sensor
// frame drops: the time steps in the output then vary), and folds, hyperextensions, jitter
// and inferred guesses grow in and fade out over config.onset_s instead of snapping.
//
// Ground truth: corrupted[t][j] is true when joint j of output frame t is missing, or its
// local rotation differs from the truth by more than corrupt_threshold_rad (the value a
// confidence stage should not trust); joints without data (CMU fingers and eyes) are
// never corrupted. fault_of[t][j] is the FaultType of the event that touched the joint
// (-1 none), for per-type statistics.
//
// Determinism: the same (truth, config, seed) gives the same result on every platform
// (std::mt19937_64 with posegraft's own uniform mapping; no std:: distributions).
//
// Thread safety: a pure function of its arguments; safe to call concurrently. Setup /
// evaluation code: allocates, throws posegraft::Error on unusable input.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/motion.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"
#include "posegraft/runtime/joint_confidence.hpp"
#include "posegraft/runtime/limbs.hpp"
#include "posegraft/runtime/limit_table.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace posegraft::eval {

enum class FaultType : std::uint8_t { dropout, inferred_wrong, fold_into_body, hyperextension, left_right_swap, jitter_burst, twist_flip, frozen };
inline constexpr int kFaultTypeCount = 8;

/// "dropout", "inferred_wrong", "fold_into_body", "hyperextension", "left_right_swap",
/// "jitter_burst", "twist_flip", "frozen".
const char* to_string(FaultType) noexcept;

struct FaultEvent {
  FaultType type;
  int first_frame;            ///< index into FaultedSequence::frames
  int frame_count;
  std::vector<int> joints;    ///< joints whose values the event changed
};

struct FaultConfig {
  /// Mean number of fault onsets per second of motion (Poisson).
  double events_per_second = 0.5;
  /// Which fault types may occur, and their relative frequencies (all 1, the leg swap 0.5).
  std::array<bool, kFaultTypeCount> enabled;
  std::array<float, kFaultTypeCount> weight;
  /// Event duration range, seconds.
  double min_duration_s = 0.3;
  double max_duration_s = 1.5;
  /// Quiet time after every event before the next may start, seconds.
  double gap_s = 0.5;
  /// No event starts in the first `lead_in_s` seconds (the confidence stage needs history).
  double lead_in_s = 0.5;
  /// Jitter: maximal random rotation per frame (radians; 0.5-1 x this is drawn).
  float jitter_amplitude_rad = 0.6109f;   // 35 degrees
  /// Hyperextension: degrees past straight, drawn in [min, max] (radians).
  float hyperextension_min_rad = 0.3491f;  // 20 degrees
  float hyperextension_max_rad = 0.8727f;  // 50 degrees
  /// Twist flip angle, drawn in [min, max] (radians), random sign.
  float twist_flip_min_rad = 2.618f;       // 150 degrees
  float twist_flip_max_rad = math::kPi;
  /// Twist flip: the flipped joint's children get the inverse twist in their local
  /// rotations (their global orientations, and every joint centre, unchanged; they count
  /// as corrupted). false: the flip is local and the limb below turns with it.
  bool twist_flip_keeps_children = false;
  /// Ground truth: a joint-frame deviating from the truth by more than this is corrupted.
  float corrupt_threshold_rad = 0.1745f;   // 10 degrees
  /// Probability that a sensor frame is dropped (never in an event's first frame).
  double drop_frame_probability = 0.0;
  /// Gradual faults, seconds: a fold, a hyperextension, a jitter burst and an inferred guess
  /// grow out of the truth over their first onset_s (slerp, linear in time) and fade back
  /// over their last, as a tracker that drifts off and back rather than snapping (an arm
  /// merging into the trunk as it nears it). 0: they start and end in one frame. Dropouts,
  /// freezes, swaps and flips are events between two frames either way.
  double onset_s = 0.0;

  FaultConfig() noexcept {
    enabled.fill(true);
    weight.fill(1.f);
    // a swap corrupts two limbs at once: half the rate gives every fault type about the
    // same number of corrupted limb-frames
    weight[static_cast<std::size_t>(FaultType::left_right_swap)] = 0.5f;
  }
};

struct FaultedSequence {
  /// Sensor-like input: time_s from the truth's frame times (minus dropped frames), poses
  /// with the faults applied, states set (dropout -> missing, inferred_wrong -> inferred).
  std::vector<Frame> frames;
  /// Index of each output frame in the truth motion.
  std::vector<int> truth_frame;
  /// Ground truth: joint-frame corrupted?
  std::vector<std::array<bool, kMaxJoints>> corrupted;
  /// FaultType (as int) of the event that touched each joint-frame, -1 none.
  std::vector<std::array<std::int8_t, kMaxJoints>> fault_of;
  std::vector<FaultEvent> events;
};

/// Faults injected into `truth` (deterministic per seed). Throws posegraft::Error when the
/// skeleton has no limbs (no mirror pairs) or the motion is empty.
FaultedSequence inject_faults(const Motion& truth, const FaultConfig& config, std::uint64_t seed);

/// Limb, find_limbs and point_bones_at live in posegraft/runtime/limbs.hpp (the pipeline uses
/// them too); these names keep the injector's spelling.
using posegraft::Limb;
using posegraft::find_limbs;
using posegraft::point_bones_at;
using posegraft::subtree;

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(FaultType t) noexcept {
  switch (t) {
    case FaultType::dropout: return "dropout";
    case FaultType::inferred_wrong: return "inferred_wrong";
    case FaultType::fold_into_body: return "fold_into_body";
    case FaultType::hyperextension: return "hyperextension";
    case FaultType::left_right_swap: return "left_right_swap";
    case FaultType::jitter_burst: return "jitter_burst";
    case FaultType::twist_flip: return "twist_flip";
    case FaultType::frozen: return "frozen";
  }
  return "dropout";
}

namespace detail_faults {

struct Rng {
  std::mt19937_64 engine;
  explicit Rng(std::uint64_t seed) : engine(seed) {}
  /// Uniform in [0, 1), 53 bits, identical on every standard library.
  double uniform() { return static_cast<double>(engine() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int index(int n) { return std::min(n - 1, static_cast<int>(uniform() * n)); }
  glm::vec3 unit_vector() {
    // uniform on the sphere: z uniform in [-1, 1], angle uniform
    const double z = uniform(-1.0, 1.0), phi = uniform(0.0, 2.0 * math::kPiD), r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return glm::vec3(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)), static_cast<float>(z));
  }
};

}  // namespace detail_faults

inline FaultedSequence inject_faults(const Motion& truth, const FaultConfig& cfg, std::uint64_t seed) {
  using detail_faults::Rng;
  const Skeleton& s = truth.skeleton;
  const int n = s.joint_count();
  const int T = truth.frame_count();
  if (T == 0) throw Error(truth.source, 0, "inject_faults: motion has no frames");
  const std::vector<Limb> limbs = find_limbs(s);
  if (limbs.empty()) throw Error(truth.source, 0, "inject_faults: skeleton '" + s.name() + "' has no limbs (no left/right mirror pairs)");
  const LimitTable limits = LimitTable::defaults_for(s);
  Rng rng(seed);

  std::vector<Pose> poses(truth.frames);
  std::vector<std::array<JointState, kMaxJoints>> states(static_cast<std::size_t>(T));
  for (auto& st : states) st.fill(JointState::tracked);
  std::vector<std::array<std::int8_t, kMaxJoints>> touched(static_cast<std::size_t>(T));
  for (auto& f : touched) f.fill(-1);
  FaultedSequence out;

  std::vector<int> arms, legs;
  for (std::size_t i = 0; i < limbs.size(); ++i) (limbs[i].leg ? legs : arms).push_back(static_cast<int>(i));
  std::vector<int> all_limbs(limbs.size());
  for (std::size_t i = 0; i < limbs.size(); ++i) all_limbs[i] = static_cast<int>(i);

  const double dt = truth.frame_time_s > 0.0 ? truth.frame_time_s : 1.0 / 30.0;

  double t = cfg.lead_in_s;
  const double duration = (T - 1) * dt;
  float weight_sum = 0.f;
  for (int k = 0; k < kFaultTypeCount; ++k) weight_sum += cfg.enabled[static_cast<std::size_t>(k)] ? cfg.weight[static_cast<std::size_t>(k)] : 0.f;
  while (weight_sum > 0.f && cfg.events_per_second > 0.0) {
    t += -std::log(1.0 - rng.uniform()) / cfg.events_per_second;  // exponential inter-arrival
    const double len_s = rng.uniform(cfg.min_duration_s, cfg.max_duration_s);
    if (t + len_s > duration) break;
    const int first = static_cast<int>(std::lround(t / dt));
    const int count = std::max(1, static_cast<int>(std::lround(len_s / dt)));
    // type
    double pick = rng.uniform() * weight_sum;
    int type_index = 0;
    for (int k = 0; k < kFaultTypeCount; ++k) {
      const float w = cfg.enabled[static_cast<std::size_t>(k)] ? cfg.weight[static_cast<std::size_t>(k)] : 0.f;
      if (pick < w) {
        type_index = k;
        break;
      }
      pick -= w;
      type_index = k;
    }
    const FaultType type = static_cast<FaultType>(type_index);
    FaultEvent ev{type, first, count, {}};
    auto touch = [&](int f, int j) {
      touched[static_cast<std::size_t>(f)][static_cast<std::size_t>(j)] = static_cast<std::int8_t>(type_index);
    };
    auto pick_limb = [&](const std::vector<int>& from) { return from.empty() ? -1 : from[static_cast<std::size_t>(rng.index(static_cast<int>(from.size())))]; };
    bool applied = true;
    switch (type) {
      case FaultType::dropout:
      case FaultType::frozen:
      case FaultType::inferred_wrong: {
        const int li = pick_limb(all_limbs);
        const Limb& limb = limbs[static_cast<std::size_t>(li)];
        const int start = limb.chain[static_cast<std::size_t>(rng.index(static_cast<int>(limb.chain.size())))];
        ev.joints = subtree(s, start);
        const int lag = std::max(1, static_cast<int>(std::lround(rng.uniform(0.3, 1.0) / dt)));
        for (int f = first; f < first + count; ++f)
          for (int j : ev.joints) {
            const auto fu = static_cast<std::size_t>(f), ju = static_cast<std::size_t>(j);
            if (type == FaultType::dropout) {
              states[fu][ju] = JointState::missing;
              poses[fu].local_rotations[ju] = math::identity();
            } else if (type == FaultType::frozen) {
              poses[fu].local_rotations[ju] = poses[static_cast<std::size_t>(first)].local_rotations[ju];
            } else {
              states[fu][ju] = JointState::inferred;
              poses[fu].local_rotations[ju] = truth.frames[static_cast<std::size_t>(std::max(0, f - lag))].local_rotations[ju];
            }
            touch(f, j);
          }
        break;
      }
      case FaultType::fold_into_body: {
        const int li = pick_limb(arms);
        if (li < 0) { applied = false; break; }
        const Limb& limb = limbs[static_cast<std::size_t>(li)];
        if (limb.chain.size() < 2) { applied = false; break; }
        const int sh = limb.chain[0], el = limb.chain[1];
        int wr = -1;  // the joint (or end site) the forearm points at
        for (int c : s.children(el))
          if (wr < 0 || s.bone_length(c) > s.bone_length(wr)) wr = c;
        if (wr < 0) { applied = false; break; }
        // target: a point on the trunk's centre line between the root and the shoulders' height
        const double height = rng.uniform(0.35, 0.8);
        const double depth = rng.uniform(-0.03, 0.05);  // metres in front of the centre line
        for (int f = first; f < first + count; ++f) {
          const auto fu = static_cast<std::size_t>(f);
          GlobalPose g;
          forward_kinematics(s, poses[fu], g);
          const glm::vec3 root = g.positions_m[0];
          int top = s.parent(sh);
          while (top > 0 && s.mirror(top) != top) top = s.parent(top);
          const glm::vec3 chest = g.positions_m[static_cast<std::size_t>(top)];
          const glm::vec3 forward = g.rotations[0] * glm::vec3(0.f, 0.f, 1.f);
          const glm::vec3 target = root + static_cast<float>(height) * (chest - root) + static_cast<float>(depth) * forward;
          // two-bone IK: elbow on the circle of solutions nearest to its true position
          const glm::vec3 S = g.positions_m[static_cast<std::size_t>(sh)];
          const float L1 = s.bone_length(el), L2 = s.bone_length(wr);
          glm::vec3 d = target - S;
          float D = glm::length(d);
          D = std::clamp(D, std::fabs(L1 - L2) + 1e-3f, L1 + L2 - 1e-3f);
          const glm::vec3 u = glm::normalize(d);
          const float a = (L1 * L1 - L2 * L2 + D * D) / (2.f * D);
          const float h = std::sqrt(std::max(0.f, L1 * L1 - a * a));
          glm::vec3 pole = g.positions_m[static_cast<std::size_t>(el)] - S;
          pole -= glm::dot(pole, u) * u;
          if (glm::length(pole) < 1e-4f) pole = glm::cross(u, glm::vec3(0.f, 1.f, 0.f));
          if (glm::length(pole) < 1e-4f) pole = glm::vec3(1.f, 0.f, 0.f);
          pole = glm::normalize(pole);
          const glm::vec3 E = S + a * u + h * pole;
          const glm::vec3 W = S + D * u;
          std::array<glm::vec3, kMaxJoints> tg{};
          std::array<bool, kMaxJoints> has{};
          std::array<glm::vec3, kMaxJoints> et{};
          std::array<bool, kMaxJoints> hase{};
          tg[static_cast<std::size_t>(el)] = E;
          has[static_cast<std::size_t>(el)] = true;
          tg[static_cast<std::size_t>(wr)] = W;
          has[static_cast<std::size_t>(wr)] = true;
          point_bones_at(s, poses[fu], tg, has, et, hase);
          for (int j : {sh, el}) touch(f, j);
        }
        ev.joints = {sh, el};
        break;
      }
      case FaultType::hyperextension: {
        std::vector<int> with_hinge;
        for (int li : all_limbs)
          if (limbs[static_cast<std::size_t>(li)].hinge >= 0) with_hinge.push_back(li);
        const int li = pick_limb(with_hinge);
        if (li < 0) { applied = false; break; }
        const int hj = limbs[static_cast<std::size_t>(li)].hinge;
        const JointLimit& l = limits.limit(hj);
        const float past = static_cast<float>(rng.uniform(cfg.hyperextension_min_rad, cfg.hyperextension_max_rad));
        for (int f = first; f < first + count; ++f) {
          const auto fu = static_cast<std::size_t>(f), ju = static_cast<std::size_t>(hj);
          const LimitCoordinates c = limit_coordinates(l, poses[fu].local_rotations[ju]);
          const glm::quat twist = math::from_axis_angle(l.axis, c.twist);
          const glm::quat bend = math::from_axis_angle(l.reference, -past);
          poses[fu].local_rotations[ju] = math::normalize_or_identity(twist * bend);
          touch(f, hj);
        }
        ev.joints = {hj};
        break;
      }
      case FaultType::left_right_swap: {
        if (legs.size() < 2) { applied = false; break; }
        const Limb& A = limbs[static_cast<std::size_t>(legs[0])];
        if (A.mirror_limb < 0) { applied = false; break; }
        const Limb& B = limbs[static_cast<std::size_t>(A.mirror_limb)];
        const std::vector<int> ta = subtree(s, A.chain.front()), tb = subtree(s, B.chain.front());
        const LegPair pair{ta, tb};
        for (int f = first; f < first + count; ++f) {
          exchange_legs(s, pair, poses[static_cast<std::size_t>(f)]);
          for (int j : ta) touch(f, j);
          for (int j : tb) touch(f, j);
        }
        ev.joints = ta;
        ev.joints.insert(ev.joints.end(), tb.begin(), tb.end());
        break;
      }
      case FaultType::jitter_burst: {
        const int li = pick_limb(all_limbs);
        const Limb& limb = limbs[static_cast<std::size_t>(li)];
        ev.joints = limb.chain;
        for (int f = first; f < first + count; ++f)
          for (int j : limb.chain) {
            const auto fu = static_cast<std::size_t>(f), ju = static_cast<std::size_t>(j);
            const float angle = cfg.jitter_amplitude_rad * static_cast<float>(rng.uniform(0.5, 1.0));
            poses[fu].local_rotations[ju] =
                math::normalize_or_identity(poses[fu].local_rotations[ju] * math::from_axis_angle(rng.unit_vector(), angle));
            touch(f, j);
          }
        break;
      }
      case FaultType::twist_flip: {
        const int li = pick_limb(all_limbs);
        const Limb& limb = limbs[static_cast<std::size_t>(li)];
        const int j = limb.chain[static_cast<std::size_t>(rng.index(static_cast<int>(limb.chain.size())))];
        const float angle = static_cast<float>(rng.uniform(cfg.twist_flip_min_rad, cfg.twist_flip_max_rad)) * (rng.uniform() < 0.5 ? -1.f : 1.f);
        const glm::vec3 axis = limits.limit(j).axis;
        const glm::quat twist = math::from_axis_angle(axis, angle);
        const std::vector<int> children = cfg.twist_flip_keeps_children ? s.children(j) : std::vector<int>{};
        for (int f = first; f < first + count; ++f) {
          const auto fu = static_cast<std::size_t>(f), ju = static_cast<std::size_t>(j);
          poses[fu].local_rotations[ju] = math::normalize_or_identity(poses[fu].local_rotations[ju] * twist);
          touch(f, j);
          for (int c : children) {
            const auto cu = static_cast<std::size_t>(c);
            poses[fu].local_rotations[cu] = math::normalize_or_identity(glm::conjugate(twist) * poses[fu].local_rotations[cu]);
            touch(f, c);
          }
        }
        ev.joints = {j};
        ev.joints.insert(ev.joints.end(), children.begin(), children.end());
        break;
      }
    }
    const bool gradual = type == FaultType::fold_into_body || type == FaultType::hyperextension ||
                         type == FaultType::jitter_burst || type == FaultType::inferred_wrong;
    if (applied && gradual && cfg.onset_s > 0.0)
      for (int f = first; f < first + count; ++f) {
        // share of the fault in frame f: rises over the first onset_s, falls over the last
        const double in = (f - first + 1) * dt, left = (first + count - f) * dt;
        const float w = static_cast<float>(std::min(1.0, std::min(in, left) / cfg.onset_s));
        if (w >= 1.f) continue;
        const auto fu = static_cast<std::size_t>(f);
        for (int j : ev.joints) {
          const auto ju = static_cast<std::size_t>(j);
          poses[fu].local_rotations[ju] = math::slerp(truth.frames[fu].local_rotations[ju], poses[fu].local_rotations[ju], w);
        }
      }
    if (applied) out.events.push_back(std::move(ev));
    t += len_s + cfg.gap_s;
  }

  // frames (optionally dropping some), states, ground truth
  std::vector<bool> event_start(static_cast<std::size_t>(T), false);
  for (const FaultEvent& e : out.events) event_start[static_cast<std::size_t>(e.first_frame)] = true;
  std::vector<int> new_index(static_cast<std::size_t>(T), -1);
  for (int f = 0; f < T; ++f) {
    const auto fu = static_cast<std::size_t>(f);
    if (cfg.drop_frame_probability > 0.0 && f > 0 && !event_start[fu] && rng.uniform() < cfg.drop_frame_probability) continue;
    Frame fr(n);
    fr.time_s = f * dt;
    fr.pose = poses[fu];
    fr.state = states[fu];
    std::array<bool, kMaxJoints> bad{};
    std::array<std::int8_t, kMaxJoints> type{};
    type.fill(-1);
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (is_dataless_joint_name(s.joint_name(j))) continue;
      const bool missing = states[fu][ju] == JointState::missing;
      const float dev = math::geodesic_angle(poses[fu].local_rotations[ju], truth.frames[fu].local_rotations[ju]);
      bad[ju] = missing || dev > cfg.corrupt_threshold_rad;
      type[ju] = touched[fu][ju];
    }
    new_index[fu] = static_cast<int>(out.frames.size());
    out.frames.push_back(fr);
    out.truth_frame.push_back(f);
    out.corrupted.push_back(bad);
    out.fault_of.push_back(type);
  }
  // event frame indices refer to output frames
  for (FaultEvent& e : out.events) {
    int first_out = -1, last_out = -1;
    for (int f = e.first_frame; f < e.first_frame + e.frame_count; ++f) {
      const int k = new_index[static_cast<std::size_t>(f)];
      if (k >= 0) {
        if (first_out < 0) first_out = k;
        last_out = k;
      }
    }
    e.first_frame = first_out;
    e.frame_count = first_out < 0 ? 0 : last_out - first_out + 1;
  }
  return out;
}

}  // namespace posegraft::eval
