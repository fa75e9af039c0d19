// The per-frame path under abuse (docs/reliability.md): long random sequences of bad
// frames mixed with good ones, fed to Pipeline<>::process().
//
// Good frames: CMU sample clips (not in the database) resampled to 30 fps, frame 0
// (the synthetic T-pose) dropped. Database: five other sample clips, as in
// test_pipeline.cpp. Bad frames are corrupted copies of the good frame of the same
// time slot, in bursts of 1..12 frames; each frame of a burst mixes 1..3 of the
// kinds below.
//
// Promises checked on every frame:
//   * process() never crashes, never allocates (allocation_counter.hpp);
//   * every output rotation is finite and unit (|1 - |q|| <= 1e-4), the root
//     translation is finite;
//   * every joint whose value cannot be used (NaN / infinite / zero / overflowing
//     quaternion, state missing, a frame of another joint count) is labelled
//     missing;
//   * recovery: after a burst, the output equals that of an undisturbed pipeline fed
//     only the good frames -- same labels, rotations within 1e-3 rad, same root
//     translation -- within kRecoveryFrames good frames, and stays equal until the
//     next burst.
#include <posegraft/core/motion.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/setup/io/bvh.hpp>

#include "allocation_counter.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

/// Good frames after which the output is back to normal: 1 s at 30 fps. The longest
/// memories of a bad frame are the flip latch (at most 0.5 s = 15 frames) or the
/// continuity hold (0.33 s), then the 3-frame hysteresis release and the 0.15 s
/// cross-fade (5 frames) back to the measured rotation. Measured worst case over 90
/// random sequences (~5600 bursts): 27 frames (docs/reliability.md).
constexpr int kRecoveryFrames = 30;

enum Kind : int {
  k_nan_component,
  k_inf_component,
  k_non_unit,
  k_zero_quat,
  k_huge_components,  // finite, but |q|^2 overflows float
  k_tiny_components,  // denormal: |q|^2 underflows to 0
  k_all_missing,
  k_wrong_joint_count,
  k_dt_zero,          // the previous frame's timestamp again
  k_dt_negative,
  k_dt_huge,
  k_time_not_finite,
  k_duplicate,        // the previous frame again, same timestamp
  k_root_wild,        // root translation 1e3..1e30 m, or not finite
  k_sensor_garbage,   // NaN / out-of-range confidences, NaN positions
  k_rotation_jump,    // valid unit rotations, but random: a tracker that flipped a limb
  k_clock_jump,       // the whole burst 10 s .. 1e8 s early or late, ticking normally
  k_kind_count
};

const char* kind_name(int k) {
  static const char* names[k_kind_count] = {"nan_component", "inf_component", "non_unit",     "zero_quat",
                                            "huge_components", "tiny_components", "all_missing", "wrong_joint_count",
                                            "dt_zero",       "dt_negative",   "dt_huge",      "time_not_finite",
                                            "duplicate",     "root_wild",     "sensor_garbage", "rotation_jump", "clock_jump"};
  return names[k];
}

Motion load_30fps(const std::string& clip) {
  Motion m = io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/" + clip + ".bvh").motion;
  m.frames.erase(m.frames.begin());
  return resample(m, 30.0);
}

const PoseDatabase& database() {
  static const PoseDatabase db = [] {
    std::vector<Motion> motions;
    for (const char* clip : {"03_01", "06_15", "07_01", "09_01", "10_04"})
      motions.push_back(io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/" + clip + ".bvh").motion);
    DatabaseOptions options;
    options.frame_rate_hz = 30.0;
    return PoseDatabase::build(motions.front().skeleton, motions, options);
  }();
  return db;
}

struct Sequence {
  std::vector<Frame> good;                  // slot k: the clean frame
  std::vector<Frame> input;                 // slot k: what the abused pipeline gets
  std::vector<int> burst;                   // slot k: burst id, -1 for a good frame
  std::vector<std::array<bool, kMaxJoints>> unusable;  // joints that must be labelled missing
  std::vector<unsigned> kinds;              // bit mask of the kinds applied
};

Sequence make_sequence(const Motion& clip, int slots, std::uint32_t seed) {
  const Skeleton& s = clip.skeleton;
  const int n = s.joint_count();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  Sequence q;
  q.good.reserve(static_cast<std::size_t>(slots));
  for (int k = 0; k < slots; ++k) {
    Frame f(n);
    f.time_s = 100.0 + k / 30.0;
    // Play the clip forwards and backwards so that long sequences stay continuous.
    const int period = 2 * (clip.frame_count() - 1);
    int src = k % period;
    if (src >= clip.frame_count()) src = period - src;
    f.pose = clip.frames[static_cast<std::size_t>(src)];
    // Sensor noise of 1e-4 rad (0.006 degrees) on every joint: a real tracker never
    // repeats a rotation exactly, and an exact repeat after a movement is what the
    // frozen cue (joint_confidence.hpp) rightly reads as a stalled tracker. CMU joints
    // without motion (the collars) are constant to 1e-15, so without noise a glitch
    // that moved one would leave it "frozen" for good (docs/reliability.md).
    for (int j = 0; j < n; ++j) {
      const glm::vec3 axis(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f);
      if (glm::length(axis) > 1e-3f)
        f.pose.local_rotations[static_cast<std::size_t>(j)] =
            math::normalize_or_identity(f.pose.local_rotations[static_cast<std::size_t>(j)] * math::from_axis_angle(glm::normalize(axis), 1e-4f));
    }
    q.good.push_back(f);
  }
  q.input = q.good;
  q.burst.assign(static_cast<std::size_t>(slots), -1);
  std::array<bool, kMaxJoints> none{};
  q.unusable.assign(static_cast<std::size_t>(slots), none);
  q.kinds.assign(static_cast<std::size_t>(slots), 0u);

  int k = 40;  // a clean start
  int burst_id = 0;
  while (k < slots - kRecoveryFrames - 10) {
    const int length = 1 + static_cast<int>(u(rng) * 12.f);
    const bool clock_jump = u(rng) < 0.15f;
    const double clock_offset = (u(rng) < 0.5f ? -1.0 : 1.0) * std::pow(10.0, 1.0 + 7.0 * u(rng));
    for (int b = 0; b < length && k < slots; ++b, ++k) {
      const auto ku = static_cast<std::size_t>(k);
      Frame& f = q.input[ku];
      q.burst[ku] = burst_id;
      if (clock_jump) {
        f.time_s += clock_offset;
        q.kinds[ku] |= 1u << k_clock_jump;
      }
      const int kinds = 1 + static_cast<int>(u(rng) * 3.f);
      for (int c = 0; c < kinds; ++c) {
        const int kind = static_cast<int>(u(rng) * k_clock_jump) % k_clock_jump;
        q.kinds[ku] |= 1u << kind;
        // Joints hit by a per-joint kind: a random subset (sometimes all).
        std::array<bool, kMaxJoints> hit{};
        const float share = u(rng) < 0.2f ? 1.f : 0.3f * u(rng);
        for (int j = 0; j < n; ++j) hit[static_cast<std::size_t>(j)] = u(rng) < share;
        const auto for_hit = [&](auto&& fn) {
          for (int j = 0; j < n; ++j)
            if (hit[static_cast<std::size_t>(j)]) fn(f.pose.local_rotations[static_cast<std::size_t>(j)], j);
        };
        switch (kind) {
          case k_nan_component:
            for_hit([&](glm::quat& r, int) { r[static_cast<int>(u(rng) * 4.f) % 4] = nan; });
            break;
          case k_inf_component:
            for_hit([&](glm::quat& r, int) { r[static_cast<int>(u(rng) * 4.f) % 4] = u(rng) < 0.5f ? inf : -inf; });
            break;
          case k_non_unit:
            for_hit([&](glm::quat& r, int) {
              const float scale = std::pow(10.f, -3.f + 6.f * u(rng));
              r = math::quat_wxyz(r.w * scale, r.x * scale, r.y * scale, r.z * scale);
            });
            break;
          case k_zero_quat:
            for_hit([&](glm::quat& r, int) { r = math::quat_wxyz(0.f, 0.f, 0.f, 0.f); });
            break;
          case k_huge_components:
            for_hit([&](glm::quat& r, int) { r = math::quat_wxyz(3e37f * r.w + 1e30f, 3e37f * r.x, -3e37f * r.y, 3e37f * r.z); });
            break;
          case k_tiny_components:
            for_hit([&](glm::quat& r, int) { r = math::quat_wxyz(1e-39f * r.w + 1e-40f, 1e-39f * r.x, 1e-39f * r.y, 1e-39f * r.z); });
            break;
          case k_all_missing:
            for (int j = 0; j < n; ++j) {
              f.state[static_cast<std::size_t>(j)] = JointState::missing;
              if (u(rng) < 0.3f) f.pose.local_rotations[static_cast<std::size_t>(j)] = math::quat_wxyz(nan, 5.f, 0.f, 0.f);
            }
            break;
          case k_wrong_joint_count: {
            static const int counts[] = {0, 3, 15, 25, 42, 44, kMaxJoints, -1, 100000};
            f.pose.joint_count = counts[static_cast<int>(u(rng) * 9.f) % 9];
            break;
          }
          case k_dt_zero:
            f.time_s = q.input[ku - 1].time_s;
            break;
          case k_dt_negative:
            f.time_s = q.input[ku - 1].time_s - std::pow(10.0, -3.0 + 6.0 * u(rng));
            break;
          case k_dt_huge:
            f.time_s = q.input[ku - 1].time_s + std::pow(10.0, 1.0 + 8.0 * u(rng));
            break;
          case k_time_not_finite: {
            const double values[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                                     -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::max()};
            f.time_s = values[static_cast<int>(u(rng) * 4.f) % 4];
            break;
          }
          case k_duplicate:
            f = q.input[ku - 1];
            break;
          case k_root_wild: {
            const float m = std::pow(10.f, 3.f + 27.f * u(rng));
            const float pick = u(rng);
            f.pose.root_translation_m = pick < 0.2f ? glm::vec3(nan, 0.f, 0.f)
                                      : pick < 0.3f ? glm::vec3(0.f, -inf, 0.f)
                                                    : glm::vec3(m * (u(rng) - 0.5f), m * u(rng), -m);
            break;
          }
          case k_sensor_garbage:
            f.has_positions = true;
            for (int j = 0; j < n; ++j) {
              const auto ju = static_cast<std::size_t>(j);
              f.confidence[ju] = u(rng) < 0.3f ? nan : (u(rng) < 0.5f ? -5.f : 7.f);
              f.position_m[ju] = u(rng) < 0.5f ? glm::vec3(nan) : glm::vec3(1e30f, 0.f, -inf);
            }
            break;
          case k_rotation_jump:
            for_hit([&](glm::quat& r, int) {
              const glm::vec3 axis(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f);
              r = glm::length(axis) > 1e-3f ? math::from_axis_angle(glm::normalize(axis), math::kPi * u(rng)) : math::identity();
            });
            break;
          default:
            break;
        }
      }
      // Unusable joints, from what the frame finally holds (later kinds may overwrite
      // earlier ones): the rule docs/reliability.md states for process().
      const bool layout_ok = f.pose.joint_count == n;
      for (int j = 0; j < n; ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const glm::quat& r = f.pose.local_rotations[ju];
        const float n2 = math::dot(r, r);
        q.unusable[ku][ju] = !layout_ok || f.state[ju] == JointState::missing || !math::is_finite(r) || !(n2 > 1e-6f) ||
                             !std::isfinite(n2);
      }
    }
    ++burst_id;
    // A stretch of good frames: short ones test overlapping recoveries, long ones the
    // recovery bound.
    k += u(rng) < 0.3f ? 1 + static_cast<int>(u(rng) * 10.f) : kRecoveryFrames + 5 + static_cast<int>(u(rng) * 40.f);
  }
  return q;
}

/// Everything checked per frame, recorded without allocating.
struct FrameRecord {
  bool rotations_ok = true;
  bool root_ok = true;
  bool labels_ok = true;       // unusable joints labelled missing
  int first_bad_joint = -1;
  std::array<Label, kMaxJoints> label{};
  std::array<Cue, kMaxJoints> decided_by{};
  std::array<float, kMaxJoints> continuity{};
  std::array<glm::quat, kMaxJoints> rotation{};
  std::array<float, kMaxJoints> replacement_weight{};
  glm::vec3 root{0.f};
};

void record(const PipelineOutput& out, int n, const std::array<bool, kMaxJoints>& unusable, FrameRecord& r) {
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const glm::quat& q = out.pose.local_rotations[ju];
    const bool unit = std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z) &&
                      std::fabs(std::sqrt(math::dot(q, q)) - 1.f) <= 1e-4f;
    if (!unit && r.rotations_ok) {
      r.rotations_ok = false;
      r.first_bad_joint = j;
    }
    if (unusable[ju] && out.labels.label[ju] != Label::missing && r.labels_ok) {
      r.labels_ok = false;
      r.first_bad_joint = j;
    }
    r.label[ju] = out.labels.label[ju];
    r.decided_by[ju] = out.labels.decided_by[ju];
    r.continuity[ju] = out.labels.continuity[ju];
    r.rotation[ju] = q;
    r.replacement_weight[ju] = out.replacement_weight[ju];
  }
  r.root = out.pose.root_translation_m;
  r.root_ok = math::is_finite(r.root);
}

/// "Normal output" of the abused pipeline `a` against the undisturbed one `b`: the same
/// labels, the same root translation, and the same rotation (within 1e-3 rad) for
/// every joint that `b` shows as measured. A joint that `b` shows (partly) replaced
/// may differ: Eq. 1 ties a replacement to the pipeline's own previous output, so
/// after a disturbance it follows its own, equally valid, database trajectory.
bool same_output(const FrameRecord& a, const FrameRecord& b, int n, int* joint) {
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    // Compared where both show the measurement. With equal labels a joint may still be
    // fading back in one of them: the fade back closes the gap to the measurement at the
    // joint's speed (IntegratorConfig::fade_back_speed_rad_s), so its length depends on how
    // far the replacement was, and the two streams' replacements differ (the abused one's
    // history misses the burst). The Integrator ends every fade back within crossfade_s
    // (tests/test_integrator.cpp).
    const bool measured = b.replacement_weight[ju] <= 0.f && a.replacement_weight[ju] <= 0.f;
    if (a.label[ju] != b.label[ju] || (measured && math::geodesic_angle(a.rotation[ju], b.rotation[ju]) > 1e-3f)) {
      *joint = j;
      return false;
    }
  }
  *joint = -1;
  return a.root == b.root;
}

void run_abuse(const std::string& clip_name, int slots, std::uint32_t seed) {
  // ABUSE_SEED_OFFSET=k runs other random sequences (for exploring; CI uses 0).
  if (const char* offset = std::getenv("ABUSE_SEED_OFFSET")) seed += static_cast<std::uint32_t>(std::atoi(offset));
  INFO("clip " << clip_name << ", seed " << seed);
  const Motion clip = load_30fps(clip_name);
  const Skeleton& s = clip.skeleton;
  const int n = s.joint_count();
  const PoseDatabase& db = database();
  const Sequence q = make_sequence(clip, slots, seed);

  std::vector<FrameRecord> abused(static_cast<std::size_t>(slots)), reference(static_cast<std::size_t>(slots));
  std::array<bool, kMaxJoints> none{};
  Pipeline<> pipeline(db, LimitTable::defaults_for(s));
  Pipeline<> undisturbed(db, LimitTable::defaults_for(s));
  long allocations = 0;
  {
    test_support::AllocationScope scope;
    for (int k = 0; k < slots; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      record(pipeline.process(q.input[ku]), n, q.unusable[ku], abused[ku]);
      record(undisturbed.process(q.good[ku]), n, none, reference[ku]);
    }
    allocations = scope.count();
  }
  CHECK(allocations == 0);

  if (const char* dbg = std::getenv("ABUSE_TRACE")) {  // ABUSE_TRACE=joint,from,to
    int jt = 0, a = 0, b = 0;
    std::sscanf(dbg, "%d,%d,%d", &jt, &a, &b);
    for (int k = a; k < b && k < slots; ++k) {
      const auto ku = static_cast<std::size_t>(k);
      const auto ju = static_cast<std::size_t>(jt);
      std::string kinds;
      for (int c = 0; c < k_kind_count; ++c)
        if ((q.kinds[ku] >> c) & 1u) kinds += std::string(kind_name(c)) + " ";
      const glm::quat& in = q.input[ku].pose.local_rotations[ju];
      std::printf("%4d t=%.4f %-9s %-16s cont=%.3g | ref %-9s cont=%.3g | in (%g %g %g %g) st=%d jc=%d %s\n", k, q.input[ku].time_s,
                  to_string(abused[ku].label[ju]), to_string(abused[ku].decided_by[ju]), abused[ku].continuity[ju],
                  to_string(reference[ku].label[ju]), reference[ku].continuity[ju], in.w, in.x, in.y, in.z,
                  static_cast<int>(q.input[ku].state[ju]), q.input[ku].pose.joint_count, kinds.c_str());
    }
  }
  int bursts = 0, worst_recovery = 0, bad_frames = 0;
  std::array<int, k_kind_count> kind_frames{};
  for (int k = 0; k < slots; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    const FrameRecord& r = abused[ku];
    if (q.burst[ku] >= 0) ++bad_frames;
    for (int c = 0; c < k_kind_count; ++c) kind_frames[static_cast<std::size_t>(c)] += (q.kinds[ku] >> c) & 1u;
    if (!r.rotations_ok || !r.root_ok || !r.labels_ok) {
      std::string kinds;
      for (int c = 0; c < k_kind_count; ++c)
        if ((q.kinds[ku] >> c) & 1u) kinds += std::string(kind_name(c)) + " ";
      INFO("slot " << k << " (kinds: " << kinds << ") joint " << r.first_bad_joint << " "
                   << (r.first_bad_joint >= 0 ? s.joint_name(r.first_bad_joint) : std::string()));
      CHECK(r.rotations_ok);
      CHECK(r.root_ok);
      CHECK(r.labels_ok);
    }
    // Recovery: from the end of a burst to the next burst (or the end).
    if (q.burst[ku] >= 0 && (k + 1 == slots || q.burst[ku + 1] < 0)) {
      int end = k + 1;
      while (end < slots && q.burst[static_cast<std::size_t>(end)] < 0) ++end;
      const int good = end - (k + 1);
      // First good slot from which abused == reference until `end`.
      int recovered = end;
      for (int g = end - 1; g > k; --g) {
        int joint = -1;
        if (!same_output(abused[static_cast<std::size_t>(g)], reference[static_cast<std::size_t>(g)], n, &joint)) break;
        recovered = g;
      }
      const int frames_to_recover = recovered - (k + 1);
      ++bursts;
      if (good >= kRecoveryFrames) {
        worst_recovery = std::max(worst_recovery, frames_to_recover);
        if (frames_to_recover > kRecoveryFrames) {
          int joint = -1;
          const auto last = static_cast<std::size_t>(recovered - 1);  // the last slot that differs
          same_output(abused[last], reference[last], n, &joint);
          const FrameRecord& x = abused[last];
          const FrameRecord& y = reference[last];
          const auto jd = static_cast<std::size_t>(joint >= 0 ? joint : 0);
          unsigned burst_kinds = 0;
          for (int b = k; b >= 0 && q.burst[static_cast<std::size_t>(b)] == q.burst[ku]; --b) burst_kinds |= q.kinds[static_cast<std::size_t>(b)];
          std::string kinds;
          for (int c = 0; c < k_kind_count; ++c)
            if ((burst_kinds >> c) & 1u) kinds += std::string(kind_name(c)) + " ";
          INFO("burst kinds: " << kinds << "; abused decided by " << to_string(x.decided_by[jd]) << " (score " << x.continuity[jd]
                                << ", reference " << y.continuity[jd] << "); still since: "
                                << [&] { int g = static_cast<int>(last); while (g > 0 && math::geodesic_angle(q.good[static_cast<std::size_t>(g)].pose.local_rotations[jd], q.good[static_cast<std::size_t>(g - 1)].pose.local_rotations[jd]) == 0.f) --g; return static_cast<int>(last) - g; }() << " frames");
          INFO("burst ending at slot " << k << ": not recovered after " << good << " good frames; last difference at slot "
                                       << recovered - 1 << ", joint "
                                       << joint << " " << (joint >= 0 ? s.joint_name(joint) : std::string("(root)")) << ": labels "
                                       << to_string(x.label[jd]) << " vs " << to_string(y.label[jd]) << ", angle "
                                       << math::geodesic_angle(x.rotation[jd], y.rotation[jd]) << ", root " << x.root.x << " "
                                       << x.root.y << " " << x.root.z << " vs " << y.root.x << " " << y.root.y << " " << y.root.z);
          CHECK(frames_to_recover <= kRecoveryFrames);
        }
      }
    }
  }
  std::string mix;
  for (int c = 0; c < k_kind_count; ++c) mix += std::string(kind_name(c)) + "=" + std::to_string(kind_frames[static_cast<std::size_t>(c)]) + " ";
  WARN(clip_name << ": " << slots << " frames, " << bad_frames << " bad in " << bursts << " bursts; worst recovery "
                 << worst_recovery << " good frames (bound " << kRecoveryFrames << "); frames per kind: " << mix);
  CHECK(bursts > 10);
}

}  // namespace

TEST_CASE("Pipeline survives long random sequences of bad frames and recovers", "[pipeline][abuse]") {
  const int slots = 3000;  // 100 s of 30 fps input per clip; 1.5 s Release, 5 s ASan+UBSan
  SECTION("walk 07_12") { run_abuse("07_12", slots, 1); }
  SECTION("13_11") { run_abuse("13_11", slots, 2); }
  SECTION("dance 05_08") { run_abuse("05_08", slots, 3); }
}
