// posegraft/core/motion.hpp -- a recorded sequence of poses of one skeleton (setup time).
//
// Motion is what file readers return and what databases are built from. It owns
// heap memory and is not used on the per-frame path.
//
// Thread safety: a const Motion may be read concurrently.
#pragma once

#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/error.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace posegraft {

/// The frame rates posegraft accepts from a recording, 1 to 1000 Hz: what depth sensors
/// (Kinect v2 30 Hz, Azure Kinect 5-30 Hz) and motion-capture systems (CMU 120 Hz, up to
/// some hundred Hz) produce. A rate outside is a damaged or wrong file, and it would
/// drive the database's resampling to the input's rate to an absurd size (`Frame Time:
/// 1e-9` asked for a 3.7 TB database). The BVH and Kinect v2 readers refuse such rates
/// with the file and line, and resample() refuses them too.
inline constexpr double kMinFrameRateHz = 1.0;
inline constexpr double kMaxFrameRateHz = 1000.0;

/// True when 1 / frame_time_s is within [kMinFrameRateHz, kMaxFrameRateHz].
inline bool plausible_frame_time(double frame_time_s) noexcept {
  return frame_time_s >= 1.0 / kMaxFrameRateHz && frame_time_s <= 1.0 / kMinFrameRateHz;  // NaN fails
}

struct Motion {
  Skeleton skeleton;
  /// Time between consecutive frames, seconds.
  double frame_time_s = 1.0 / 30.0;
  /// One pose per frame; every pose has skeleton.joint_count() joints.
  std::vector<Pose> frames;
  /// Where the motion came from (a file path), for messages and provenance.
  std::string source;

  int frame_count() const noexcept { return static_cast<int>(frames.size()); }
  double duration_s() const noexcept { return frames.empty() ? 0.0 : (frames.size() - 1) * frame_time_s; }
  double frame_rate_hz() const noexcept { return frame_time_s > 0.0 ? 1.0 / frame_time_s : 0.0; }
};

/// Pose at time t (seconds from the first frame): slerp of local rotations and lerp
/// of the root translation between the two neighbouring frames; clamped at the ends.
inline Pose sample_motion(const Motion& motion, double t_s) {
  POSEGRAFT_ASSERT(!motion.frames.empty(), "sample_motion on an empty motion");
  const double u = motion.frame_time_s > 0.0 ? t_s / motion.frame_time_s : 0.0;
  const int last = motion.frame_count() - 1;
  if (!(u > 0.0)) return motion.frames.front();
  if (u >= last) return motion.frames.back();
  const int i = static_cast<int>(std::floor(u));
  const float a = static_cast<float>(u - i);
  const Pose& p0 = motion.frames[static_cast<std::size_t>(i)];
  const Pose& p1 = motion.frames[static_cast<std::size_t>(i + 1)];
  Pose out(p0.joint_count);
  out.root_translation_m = p0.root_translation_m * (1.f - a) + p1.root_translation_m * a;
  for (int j = 0; j < p0.joint_count; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    out.local_rotations[ju] = math::slerp(p0.local_rotations[ju], p1.local_rotations[ju], a);
  }
  return out;
}

/// Frames at the start of `motion` that are no performed motion but a file converter's: a
/// rest pose in frame 0 (every joint that moves in the clip within 15 degrees of its rest
/// rotation: a T-pose) and the blend out of it, the frames of the first 0.1 s reached by a
/// step of more than 5 degrees that is more than half the largest step so far (an ease
/// from the rest pose into the motion). The CMU conversion (../shared/data/mocap/cmu)
/// starts every clip so: frame 0 a T-pose, then a short ease into the motion (what is found
/// on the shared clips: docs/pipeline.md). A joint the conversion kept at its rest
/// rotation exactly (within 1e-4 rad: no captured motion repeats so) from frame 0 for up
/// to 1 s, and the ease of such joints out of it (its fastest step, and
/// the frames after it still faster than 5 degrees and half that step), are conversion
/// frames too (03_02's arms: 0.4 s). 0 when frame 0 is no rest pose.
/// Keep such frames out of databases, limit learning and a stream's state: they read as a
/// body that flies from a T-pose into the motion.
inline int conversion_frames(const Motion& motion) {
  constexpr float kRestRad = 15.f * math::kPi / 180.f;
  constexpr float kStepRad = 5.f * math::kPi / 180.f;
  const int n = motion.skeleton.joint_count(), frames = motion.frame_count();
  if (frames < 2 || n == 0 || !(motion.frame_time_s > 0.0)) return 0;
  const auto rotation = [&](int f, int j) -> const glm::quat& {
    return motion.frames[static_cast<std::size_t>(f)].local_rotations[static_cast<std::size_t>(j)];
  };
  for (int j = 1; j < n; ++j) {
    bool moves = false;
    for (int f = 1; f < frames && !moves; ++f) moves = math::geodesic_angle(rotation(f, j), rotation(0, j)) > 1e-4f;
    if (moves && math::geodesic_angle(rotation(0, j), math::identity()) > kRestRad) return 0;
  }
  const int limit = std::min(frames, static_cast<int>(std::ceil(0.1 / motion.frame_time_s)) + 1);
  float peak = 0.f;
  int first_motion = 1;
  for (; first_motion < limit; ++first_motion) {
    float step = 0.f;  // the fastest joint's step into this frame
    for (int j = 1; j < n; ++j) step = std::max(step, math::geodesic_angle(rotation(first_motion - 1, j), rotation(first_motion, j)));
    if (step <= kStepRad || step <= 0.5f * peak) break;
    peak = std::max(peak, step);
  }
  // joints held exactly at their rest rotation of frame 0 past the ease, for at most 1 s
  constexpr double kHeldMaxS = 1.0;
  const int held_limit = std::min(frames - 1, static_cast<int>(std::floor(kHeldMaxS / motion.frame_time_s)));
  int leave = first_motion;  // the first frame in which the last such joint has left its rest rotation
  std::vector<int> held;
  for (int j = 1; j < n; ++j) {
    int f = 1;
    while (f <= held_limit && math::geodesic_angle(rotation(f, j), rotation(0, j)) <= 1e-4f) ++f;
    if (f <= first_motion || f > held_limit) continue;  // moved with the others, or held for longer (the clip's own)
    held.push_back(j);
    leave = std::max(leave, f);
  }
  if (held.empty()) return first_motion;
  const auto held_step = [&](int f) {
    float step = 0.f;
    for (int j : held) step = std::max(step, math::geodesic_angle(rotation(f - 1, j), rotation(f, j)));
    return step;
  };
  const int ease_end = std::min(frames, leave + static_cast<int>(std::ceil(0.1 / motion.frame_time_s)) + 1);
  int fastest = leave;
  float top = held_step(leave);
  for (int f = leave + 1; f < ease_end; ++f) {
    const float step = held_step(f);
    if (step > top) {
      fastest = f;
      top = step;
    }
  }
  int end = fastest + 1;
  while (end < frames && held_step(end) > std::max(kStepRad, 0.5f * top)) ++end;
  return std::min(end, frames);
}

/// `motion` without its leading conversion_frames (setup; a motion that is nothing else
/// keeps them, so it is never left empty).
inline void drop_conversion_frames(Motion& motion) {
  const int conversion = conversion_frames(motion);
  if (conversion > 0 && conversion < motion.frame_count()) motion.frames.erase(motion.frames.begin(), motion.frames.begin() + conversion);
}

/// The motion resampled to `frame_rate_hz` (e.g. 120 fps CMU capture to a 30 fps
/// sensor rate), by sample_motion() at the new frame times. Throws posegraft::Error
/// for a rate outside [kMinFrameRateHz, kMaxFrameRateHz], a motion whose own frame time
/// is not finite and positive, an empty motion, or a result of more than 2^31 - 1
/// frames -- all checked before anything is allocated.
inline Motion resample(const Motion& motion, double frame_rate_hz) {
  if (!(frame_rate_hz >= kMinFrameRateHz && frame_rate_hz <= kMaxFrameRateHz))
    throw Error(motion.source, 0, "resample: frame rate " + std::to_string(frame_rate_hz) + " Hz outside " +
                                      std::to_string(static_cast<int>(kMinFrameRateHz)) + ".." +
                                      std::to_string(static_cast<int>(kMaxFrameRateHz)) + " Hz");
  if (!(motion.frame_time_s > 0.0) || !std::isfinite(motion.frame_time_s))
    throw Error(motion.source, 0, "resample: the motion's frame time must be finite and positive");
  if (motion.frames.empty()) throw Error(motion.source, 0, "resample: motion has no frames");
  const double duration = motion.duration_s();
  const double frames = std::floor(duration * frame_rate_hz + 1e-6) + 1.0;
  if (!(frames <= 2147483647.0))
    throw Error(motion.source, 0, "resample: " + std::to_string(duration) + " s at " + std::to_string(frame_rate_hz) +
                                      " Hz would be more than 2^31 - 1 frames");
  Motion out;
  out.skeleton = motion.skeleton;
  out.source = motion.source;
  out.frame_time_s = 1.0 / frame_rate_hz;
  const auto count = static_cast<std::size_t>(frames);
  out.frames.reserve(count);
  for (std::size_t k = 0; k < count; ++k) out.frames.push_back(sample_motion(motion, static_cast<double>(k) * out.frame_time_s));
  return out;
}

}  // namespace posegraft
