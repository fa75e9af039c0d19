// Test support for the confidence stage (test_limit_table, test_body_model,
// test_joint_confidence, test_fault_injector): CMU clips at 30 fps, frames, a synthetic
// motion for the sensor layouts, and the data-defect oracle used to separate defects of
// the raw CMU data from false flags (docs/confidence.md, "Clean CMU motion"), and the two
// acceptance measurements -- false flags on clean clips, recall of injected faults -- at any
// operating point (the tests use the defaults; tools/confidence_sweep.cpp others).
#pragma once

#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/joint_confidence.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>
#include <posegraft/tools/fault_injector.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <numeric>
#include <string>
#include <vector>

namespace confidence_test {

using namespace posegraft;

/// Frames skipped at the start of every CMU file (posegraft::kCmuConversionFrames: the
/// T-pose and its blend, 40-95 rad/s in every shared file).
inline constexpr int kCmuLeadingFrames = posegraft::kCmuConversionFrames;

inline std::string sample_cmu_dir() { return std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu"; }
inline std::string shared_cmu_dir() { return std::string(POSEGRAFT_SHARED_DATA_DIR) + "/mocap/cmu"; }

inline std::vector<std::string> bvh_files(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return out;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".bvh") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

inline std::string base_name(const std::string& path) { return std::filesystem::path(path).filename().string(); }

/// A CMU clip without its leading frames, at its native rate.
inline Motion load_cmu_native(const std::string& path) {
  Motion m = io::read_bvh(path).motion;
  m.frames.erase(m.frames.begin(), m.frames.begin() + std::min<std::ptrdiff_t>(kCmuLeadingFrames, m.frame_count()));
  m.source = path;
  return m;
}

inline Motion at_30fps(const Motion& native) {
  Motion m = resample(native, 30.0);
  m.source = native.source;
  return m;
}

inline std::vector<Frame> to_frames(const Motion& m) {
  std::vector<Frame> frames(static_cast<std::size_t>(m.frame_count()), Frame(m.skeleton.joint_count()));
  for (int t = 0; t < m.frame_count(); ++t) {
    frames[static_cast<std::size_t>(t)].time_s = t * m.frame_time_s;
    frames[static_cast<std::size_t>(t)].pose = m.frames[static_cast<std::size_t>(t)];
  }
  return frames;
}

/// Joint-frames of the 30 fps motion that lie in a DEFECT of the raw data, found at the
/// native rate by criteria independent of the confidence cues' thresholds:
///  (1) a local rotation step faster than 60 rad/s (3400 deg/s; about twice the fastest
///      knee extension of a soccer kick) -- joint flips and twist spins of the raw data;
///      window from 2 frames before to 0.2 s + 3 frames after;
///  (2) a hinge (elbow, knee) bent backwards by more than 30 degrees in more than 20 % of
///      the clip -- the rig artefact of CMU 01_01 / 13_18 (whole clip);
///  (3) a joint that moves elsewhere in the clip repeating exactly the same rotation for
///      at least 32 native frames while other joints move -- the capture solver holding a
///      joint over a gap (a frozen joint in the data);
///  (4) a roll moved along a limb: the joint above a hinge (shoulder, hip) rolls about its
///      own bone by more than 10 degrees in one native frame (1200 deg/s) while the limb's
///      end (hand, foot) turns less than a quarter of that in the world -- the solver
///      trading the upper arm's roll against the wrist's over a nearly straight elbow (the
///      roll is unobservable there); a body rolling the upper arm turns the hand with it.
///      Window as in (1).
/// The joint and its descendants are marked.
inline std::vector<std::vector<bool>> defect_mask(const Motion& native, const Motion& r30) {
  const Skeleton& s = native.skeleton;
  const int n = s.joint_count();
  const LimitTable ref = LimitTable::defaults_for(s);
  std::vector<std::vector<bool>> mask(static_cast<std::size_t>(r30.frame_count()), std::vector<bool>(static_cast<std::size_t>(n), false));
  auto mark = [&](int j, double t0, double t1) {
    for (int f = 0; f < r30.frame_count(); ++f) {
      const double t = f * r30.frame_time_s;
      if (t < t0 - 1e-9 || t > t1 + 1e-9) continue;
      for (int k = 0; k < n; ++k) {
        int a = k;
        while (a >= 0 && a != j) a = s.parent(a);
        if (a == j) mask[static_cast<std::size_t>(f)][static_cast<std::size_t>(k)] = true;
      }
    }
  };
  const double dt = native.frame_time_s;
  const int T = native.frame_count();
  auto step = [&](int t, int j) {
    return math::geodesic_angle(native.frames[static_cast<std::size_t>(t - 1)].local_rotations[static_cast<std::size_t>(j)],
                                native.frames[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)]);
  };
  for (int t = 1; t < T; ++t)
    for (int j = 0; j < n; ++j)
      if (step(t, j) / dt > 60.0) mark(j, (t - 1) * dt - 2.0 / 30.0, t * dt + 0.2 + 3.0 / 30.0);
  for (int j = 0; j < n; ++j) {
    const JointLimit& l = ref.limit(j);
    if (l.kind != LimitKind::hinge) continue;
    int bad = 0;
    for (int t = 0; t < T; ++t)
      if (limit_coordinates(l, native.frames[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)]).x < -0.5236f) ++bad;
    if (bad > 0.2 * T) mark(j, -1.0, 1e30);
  }
  {
    std::vector<GlobalPose> g(static_cast<std::size_t>(T));
    for (int t = 0; t < T; ++t) forward_kinematics(s, native.frames[static_cast<std::size_t>(t)], g[static_cast<std::size_t>(t)]);
    for (int j = 0; j < n; ++j)
      for (int h : s.children(j)) {
        if (ref.limit(h).kind != LimitKind::hinge) continue;
        const glm::vec3 axis = ref.limit(j).axis;
        for (int e : s.children(h))
          for (int t = 1; t < T; ++t) {
            const auto tu = static_cast<std::size_t>(t);
            const glm::quat d = glm::conjugate(native.frames[tu - 1].local_rotations[static_cast<std::size_t>(j)]) *
                                native.frames[tu].local_rotations[static_cast<std::size_t>(j)];
            const float roll = std::fabs(math::twist_angle(d, axis));
            const float end = math::geodesic_angle(g[tu - 1].rotations[static_cast<std::size_t>(e)], g[tu].rotations[static_cast<std::size_t>(e)]);
            if (roll > 0.1745f && end < 0.25f * roll) mark(j, (t - 1) * dt - 2.0 / 30.0, t * dt + 0.2 + 3.0 / 30.0);
          }
      }
  }
  std::vector<bool> others(static_cast<std::size_t>(T), false);
  std::vector<int> movers(static_cast<std::size_t>(T), 0);
  for (int t = 1; t < T; ++t)
    for (int j = 0; j < n; ++j)
      if (step(t, j) > 1e-4f) ++movers[static_cast<std::size_t>(t)];
  for (int j = 0; j < n; ++j) {
    bool moves = false;
    for (int t = 1; t < T && !moves; ++t) moves = step(t, j) > 1e-4f;
    if (!moves) continue;
    int run = 0;
    for (int t = 1; t <= T; ++t) {
      const bool still = t < T && step(t, j) < 1e-6f && movers[static_cast<std::size_t>(t)] > 0;
      if (still) {
        ++run;
      } else {
        if (run >= 32) mark(j, (t - run - 1) * dt, t * dt + 0.2 + 2.0 / 30.0);
        run = 0;
      }
    }
  }
  return mask;
}

/// A smooth, anatomically ordinary motion for any skeleton with the default limits' roles:
/// arms lowered 50-70 degrees from the T-pose and swinging, elbows and knees flexing,
/// hips swinging, the root turning slowly. Used where no motion capture exists (the
/// sensor layouts).
inline Motion synthetic_motion(const Skeleton& s, int frames, double fps = 30.0, double phase = 0.0) {
  const LimitTable lim = LimitTable::defaults_for(s);
  Motion m;
  m.skeleton = s;
  m.frame_time_s = 1.0 / fps;
  m.source = "synthetic " + s.name();
  const std::vector<eval::Limb> limbs = eval::find_limbs(s);
  for (int f = 0; f < frames; ++f) {
    const double t = f / fps + phase;
    Pose p(s.joint_count());
    p.local_rotations[0] = math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), static_cast<float>(0.3 * std::sin(0.4 * t)));
    for (const eval::Limb& limb : limbs) {
      const float w = static_cast<float>(std::sin(2.0 * t + (limb.left ? 0.0 : 3.14159)));
      for (std::size_t k = 0; k < limb.chain.size(); ++k) {
        const int j = limb.chain[k];
        const JointLimit& l = lim.limit(j);
        const glm::vec3 v = glm::cross(l.axis, l.reference);
        float x = 0.f, y = 0.f;
        if (l.kind == LimitKind::hinge) {
          x = limb.leg ? 0.35f + 0.25f * w : 0.6f + 0.3f * w;  // flexion, radians
        } else if (k == 0 && !limb.leg) {
          x = -1.05f - 0.15f * w;  // arm lowered from the T-pose (about the cone's u axis)
          y = 0.2f * w;
        } else if (k == 0 && limb.leg) {
          y = 0.3f * w * (limb.left ? 1.f : -1.f);  // hip flexion / extension
        } else {
          x = 0.15f * w;
        }
        p.local_rotations[static_cast<std::size_t>(j)] =
            math::normalize_or_identity(math::from_axis_angle(glm::normalize(x * l.reference + y * v + glm::vec3(1e-9f)), std::sqrt(x * x + y * y)));
      }
    }
    m.frames.push_back(p);
  }
  return m;
}

/// The forearm of `arm` (either side) pushed through the torso: the shoulder swings the upper arm forward and
/// across, the elbow folds the forearm back through the chest (a pose no arm can take).
inline Pose forearm_through_torso(const Skeleton& s, const eval::Limb& arm) {
  Pose p(s.joint_count());
  GlobalPose g;
  forward_kinematics(s, p, g);
  const int sh = arm.chain[0], el = arm.chain[1];
  int wr = -1;
  for (int c : s.children(el))
    if (wr < 0 || s.bone_length(c) > s.bone_length(wr)) wr = c;
  const glm::vec3 S = g.positions_m[static_cast<std::size_t>(sh)];
  int top = s.parent(sh);
  while (top > 0 && s.mirror(top) != top) top = s.parent(top);
  const glm::vec3 chest = g.positions_m[static_cast<std::size_t>(top)];
  const glm::vec3 centre = 0.5f * (chest + g.positions_m[0]);
  std::array<glm::vec3, kMaxJoints> tg{};
  std::array<bool, kMaxJoints> has{};
  std::array<glm::vec3, kMaxJoints> et{};
  std::array<bool, kMaxJoints> hase{};
  const float L1 = s.bone_length(el);
  // elbow in front of the trunk near the midline; the forearm aims at a point behind the
  // trunk's centre, so it runs through the trunk's axis
  tg[static_cast<std::size_t>(el)] = S + L1 * glm::normalize(centre + glm::vec3(0.f, 0.f, 0.12f) - S);
  has[static_cast<std::size_t>(el)] = true;
  tg[static_cast<std::size_t>(wr)] = centre + glm::vec3(0.f, 0.f, -0.12f);
  has[static_cast<std::size_t>(wr)] = true;
  eval::point_bones_at(s, p, tg, has, et, hase);
  return p;
}

/// Labels of a whole frame sequence, from a reset JointConfidence.
inline std::vector<ConfidenceLabels> run_labels(JointConfidence<>& jc, const std::vector<Frame>& frames) {
  std::vector<ConfidenceLabels> out(frames.size());
  jc.reset();
  for (std::size_t t = 0; t < frames.size(); ++t) jc.evaluate(frames[t], out[t]);
  return out;
}

/// The settings both acceptance measurements run with: the confidence stage's thresholds,
/// how limits are learned from the clips (the literature table widened by what they do),
/// and the fault seed (file k gets seed + k).
struct OperatingPoint {
  ConfidenceConfig confidence;
  LearnOptions learn;
  std::uint64_t seed = 20261213;
  OperatingPoint() { learn.widen_only = true; }
};

inline LimitTable database_limits(const Skeleton& s, const std::vector<Motion>& motions, const LearnOptions& options) {
  return LimitTable::learn(s, motions, LimitTable::defaults_for(s), options);
}

/// 100 * part / whole, 0 for an empty whole.
inline double percent_of(long part, long whole) { return whole > 0 ? 100.0 * static_cast<double>(part) / static_cast<double>(whole) : 0.0; }

struct CleanFigures {
  long evaluated = 0, flagged = 0, defect = 0, defect_flagged = 0;
  long low_runs = 0, short_runs = 0;  ///< runs of consecutive low frames per joint; those under 3 frames (flicker)
  /// False flags: flagged joint-frames outside the data defects, in % of those evaluated.
  double percent() const { return percent_of(flagged, evaluated); }
};

/// False flags per file on clean clips at 30 fps: joint-frames labelled low or missing
/// outside the data defects (defect_mask), fingers and eyes aside.
inline std::map<std::string, CleanFigures> clean_figures(const std::vector<std::string>& files, const OperatingPoint& op) {
  std::vector<Motion> native, motions;
  for (const std::string& f : files) {
    native.push_back(load_cmu_native(f));
    motions.push_back(at_30fps(native.back()));
  }
  const Skeleton& s = motions.front().skeleton;
  const LimitTable limits = database_limits(s, motions, op.learn);
  std::map<std::string, CleanFigures> out;
  JointConfidence<> jc(s, limits, op.confidence);
  for (std::size_t k = 0; k < motions.size(); ++k) {
    const std::vector<std::vector<bool>> defects = defect_mask(native[k], motions[k]);
    const std::vector<ConfidenceLabels> labels = run_labels(jc, to_frames(motions[k]));
    CleanFigures& fig = out[base_name(files[k])];
    for (int j = 0; j < s.joint_count(); ++j) {
      if (!jc.evaluated(j)) continue;
      int run_length = 0;
      for (std::size_t t = 0; t <= labels.size(); ++t) {
        const bool low = t < labels.size() && labels[t].label[static_cast<std::size_t>(j)] != Label::confident;
        if (low) {
          ++run_length;
        } else if (run_length > 0) {
          ++fig.low_runs;
          // a run cut by the end of the clip is not flicker
          fig.short_runs += run_length < 3 && t < labels.size();
          run_length = 0;
        }
      }
    }
    for (std::size_t t = 0; t < labels.size(); ++t)
      for (int j = 0; j < s.joint_count(); ++j) {
        if (!labels[t].evaluated[static_cast<std::size_t>(j)]) continue;
        if (defects[t][static_cast<std::size_t>(j)]) {
          ++fig.defect;
          fig.defect_flagged += labels[t].label[static_cast<std::size_t>(j)] != Label::confident;
          continue;
        }
        ++fig.evaluated;
        fig.flagged += labels[t].label[static_cast<std::size_t>(j)] != Label::confident;
      }
  }
  return out;
}

struct Recall {
  std::array<long, eval::kFaultTypeCount> corrupted{}, found{};
  std::array<std::array<long, 6>, eval::kFaultTypeCount> by_cue{};
  /// Recall of one fault type (0 when it corrupted nothing).
  double of(int type) const {
    const auto t = static_cast<std::size_t>(type);
    return corrupted[t] ? static_cast<double>(found[t]) / static_cast<double>(corrupted[t]) : 0.0;
  }
  long total_corrupted() const { return std::accumulate(corrupted.begin(), corrupted.end(), 0L); }
  long total_found() const { return std::accumulate(found.begin(), found.end(), 0L); }
  double overall() const { return static_cast<double>(total_found()) / static_cast<double>(std::max(1L, total_corrupted())); }
};

/// Recall of the corrupted joint-frames of eval::inject_faults (default FaultConfig),
/// per fault type and deciding cue.
inline Recall fault_recall(const std::vector<std::string>& files, const OperatingPoint& op) {
  std::vector<Motion> motions;
  for (const std::string& f : files) motions.push_back(at_30fps(load_cmu_native(f)));
  const Skeleton& s = motions.front().skeleton;
  const LimitTable limits = database_limits(s, motions, op.learn);
  JointConfidence<> jc(s, limits, op.confidence);
  Recall r;
  for (std::size_t k = 0; k < motions.size(); ++k) {
    const eval::FaultedSequence fs = eval::inject_faults(motions[k], eval::FaultConfig(), op.seed + k);
    const std::vector<ConfidenceLabels> labels = run_labels(jc, fs.frames);
    for (std::size_t t = 0; t < labels.size(); ++t)
      for (int j = 0; j < s.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        if (!fs.corrupted[t][ju]) continue;
        const int type = std::max<int>(0, fs.fault_of[t][ju]);
        ++r.corrupted[static_cast<std::size_t>(type)];
        if (labels[t].label[ju] != Label::confident) {
          ++r.found[static_cast<std::size_t>(type)];
          ++r.by_cue[static_cast<std::size_t>(type)][static_cast<std::size_t>(labels[t].decided_by[ju])];
        }
      }
  }
  return r;
}

}  // namespace confidence_test
