// posegraft/runtime/integrator.hpp -- stage 3: the composed pose (Eq. 2) becomes the avatar's pose.
//
// The Integrator turns, per frame, the measured pose p, the replacement rotations
// from the database (q-hat, or a blend of the top-k matches) and the per-joint
// decision "replace or keep" into the pose the avatar shows:
//
//   * No popping. Every joint carries a blend weight w in [0, 1] (0 = measured,
//     1 = replaced) that moves towards its target by dt / fade_in_s per frame into a
//     replacement and by dt / crossfade_s per frame back to the measurement, so a
//     switch is a linear cross-fade over fade_in_s (default 0.5 s) or crossfade_s
//     (default 0.15 s), or faster on the way back when fade_back_speed_rad_s says how
//     fast the joint moves (the gap to the measurement then closes at least at that
//     speed: a correction no faster than the joint's own motion shows as motion, and a
//     replacement that no longer applies is not shown longer than that takes). The
//     rotation shown is slerp(source, replacement, w), where source is
//     the measured rotation while the joint is trusted (replace == false: the fade
//     back to the measurement), and otherwise the last rotation it had while it was
//     both valid and trusted, held fixed. A joint that is replaced because its
//     measurement went wrong (low, not missing) therefore fades in from its last
//     good value, never from the corrupt measurement: showing 0.15 s of a leg swap
//     or a jitter burst half-blended would defeat the repair.
//     A replacement as current as the measurement (fade_in_fast) fades in from the
//     held value carried along by the replacement's own motion since the fade began:
//     the offset between the two at the first frame, not the held value, is what fades
//     out, so the shown rotation moves with the estimate from the first frame instead
//     of lagging behind it for crossfade_s; like the fade back, that offset closes at
//     least at fade_back_speed_rad_s.
//     The fade INTO a replacement (fade_in_s, default 0.5 s) is longer than the fade
//     back (crossfade_s, 0.15 s): the held value is the better guess for a short
//     while (its error grows with the time since it was measured) and the database
//     match is the better one later (its error does not grow). The fade-in times
//     compared on injected faults: docs/pipeline.md, "Per frame".
//   * Smooth replacements. The replacement rotation of a joint is low-pass filtered
//     (first-order, time constant smoothing_s) while the joint stays replaced, so a
//     change of the best database sample does not jump. The filter starts at the
//     first replacement value (the cross-fade already hides the entry). A replacement
//     that is as current as the measurement (fade_in_fast: the joint's own estimate, a
//     flip turned back, legs exchanged back) is not filtered: it moves with the
//     measurement, and the filter's lag would be all its error.
//   * Plausible output. A joint's replacement is clamped into the LimitTable before it
//     is blended with the source, except one as current as the measurement
//     (fade_in_fast): the limits bend the database's rotation, not this person's own
//     (the held or measured source, or the joint's own estimate), as they never bend a
//     trusted measurement. When the composed pose penetrates the body model deeper
//     than the measured joints alone explain, the Integrator tries the candidates one
//     by one (in cost order) and keeps the first that does not penetrate (or the least
//     penetrating).
//   * Measured joints pass through. Where w == 0 the output rotation IS the measured
//     rotation (bit-identical): keeping what was measured is the point of the method.
//
// Template parameters: Limits needs `glm::quat clamp(int joint, const glm::quat&) const
// noexcept`; Body needs `float evaluate(const GlobalPose&, std::array<float, kMaxJoints>&)
// const noexcept` returning the deepest penetration in metres (see limit_table.hpp,
// body_model.hpp). Either may be nullptr to switch that step off.
//
// Thread safety: an Integrator keeps per-stream state (blend weights, filters); use
// one per stream. integrate() does not allocate, throw or do I/O.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace posegraft {

class LimitTable;
class CapsuleBody;

struct IntegratorConfig {
  /// Duration of the cross-fade from a replacement back to the measurement once the
  /// joint is trusted again, seconds. 0 = switch at once.
  float crossfade_s = 0.15f;
  /// Per joint, the least angular speed (rad/s) at which the shown rotation closes on the
  /// trusted measurement during that cross-fade: the weight falls by the larger of
  /// dt / crossfade_s and speed x dt / gap, gap the angle between the measurement and
  /// the replacement being faded out (the shown rotation is slerp(measurement,
  /// replacement, w), w x gap from the measurement). 0 = over crossfade_s alone. The same
  /// speed closes the offset carried into an own estimate (IntegratorInput::fade_in_fast). The
  /// Pipeline fills it from the database's own motion (PipelineConfig::fade_back_speed_quantile).
  std::array<float, kMaxJoints> fade_back_speed_rad_s{};
  /// Duration of the fade from the joint's last trusted rotation (held) into the
  /// replacement, seconds. 0 = switch at once. See the header comment for why this
  /// is longer than crossfade_s.
  float fade_in_s = 0.5f;
  /// Time constant of the first-order filter on replacement rotations, seconds. 0 = off.
  /// Not applied to the joints of IntegratorInput::fade_in_fast (see the header comment).
  float smoothing_s = 0.06f;
  /// Clamp a joint's replacement into the LimitTable before it is blended with the held or
  /// measured rotation (not the joints of IntegratorInput::fade_in_fast: see the header comment).
  bool clamp_to_limits = true;
  /// Penetration depth (m) above which a composed pose counts as self-penetrating.
  float penetration_tolerance_m = 0.01f;
  /// Largest time step used for the fade and filter (a frame after a long gap must
  /// not teleport through a cross-fade), seconds.
  float max_dt_s = 0.1f;
};

/// One frame's inputs to the Integrator. All pointers must be valid for the call.
struct IntegratorInput {
  double dt_s = 1.0 / 30.0;
  /// p: the measured pose (root translation included).
  const Pose* measured = nullptr;
  /// Per joint: is the measured rotation meaningful (false for missing joints).
  const std::array<bool, kMaxJoints>* measured_valid = nullptr;
  /// Per joint: true = take the replacement (low or missing), false = keep measured.
  const std::array<bool, kMaxJoints>* replace = nullptr;
  /// Replacement candidates in ascending cost order, each a full pose of local
  /// rotations; candidates[0] is the preferred one (e.g. a blend of the top-k).
  const Pose* const* candidates = nullptr;
  int candidate_count = 0;
  /// Optional, per joint: the replacement is as current as the measurement (e.g. its own
  /// low-passed value): it fades in over crossfade_s instead of fade_in_s and is neither
  /// low-pass filtered (smoothing_s) nor clamped into the limits. nullptr = every joint fades
  /// in over fade_in_s, filtered and clamped.
  const std::array<bool, kMaxJoints>* fade_in_fast = nullptr;
  /// Optional, per joint: the fault was seen late (a jitter burst is recognised a few
  /// frames into it), so the last trusted measurement is already part of it; on the first
  /// untrusted frame the joint's held rotation becomes `onset_rotations`' (e.g. its
  /// low-passed measurement), where its fade starts.
  /// nullptr = every fade starts from the last trusted measurement.
  const std::array<bool, kMaxJoints>* seen_late = nullptr;
  const Pose* onset_rotations = nullptr;
  /// Optional, per joint: replaced but doubtful that it needs to be (a measurement the body
  /// can take, flagged only for moving fast): its fade starts from the live measurement,
  /// not from the last trusted value held still, so a replacement that is not needed
  /// moves it little. nullptr = none.
  const std::array<bool, kMaxJoints>* doubtful = nullptr;
  /// Optional, per joint: the limits hold for limits_left[j] * q * limits_right[j], not for
  /// q (a limb of the stream that follows another convention than the one the limits were
  /// stated in: Pipeline, PipelineConfig::follow_limb_conventions). nullptr = for q; both or neither.
  const std::array<glm::quat, kMaxJoints>* limits_left = nullptr;
  const std::array<glm::quat, kMaxJoints>* limits_right = nullptr;
};

template <class Limits = LimitTable, class Body = CapsuleBody>
class Integrator {
 public:
  Integrator() = default;
  /// `limits` and `body` are borrowed (must outlive the Integrator); either may be nullptr.
  Integrator(const Skeleton& skeleton, const Limits* limits, const Body* body, IntegratorConfig config = {});

  void reset() noexcept;

  /// Composes the output pose. Returns the index of the candidate used (-1 when
  /// no joint shows a replacement). `shown_weight[j]` receives w_j.
  int integrate(const IntegratorInput& in, Pose& out, std::array<float, kMaxJoints>& shown_weight) noexcept;

  const IntegratorConfig& config() const noexcept { return config_; }
  IntegratorConfig& config() noexcept { return config_; }

 private:
  void compose(const IntegratorInput& in, const Pose* candidate, Pose& out) const noexcept;
  /// Measured, and believed: the held value follows the measurement only then.
  static bool trusted(const IntegratorInput& in, std::size_t j) noexcept {
    return (*in.measured_valid)[j] && !(*in.replace)[j];
  }
  /// The source of a fade is the measurement when it is trusted or only doubtful.
  static bool from_measurement(const IntegratorInput& in, std::size_t j) noexcept {
    return trusted(in, j) || ((*in.measured_valid)[j] && in.doubtful && (*in.doubtful)[j]);
  }
  /// The replacement is as current as the measurement: neither filtered nor clamped.
  static bool current(const IntegratorInput& in, std::size_t j) noexcept { return in.fade_in_fast && (*in.fade_in_fast)[j]; }
  float penetration(const Pose& pose) const noexcept;

  const Skeleton* skeleton_ = nullptr;
  const Limits* limits_ = nullptr;
  const Body* body_ = nullptr;
  IntegratorConfig config_;
  int joint_count_ = 0;
  bool started_ = false;
  std::array<float, kMaxJoints> weight_{};         // w_j
  std::array<bool, kMaxJoints> filtering_{};       // filter of joint j holds a value
  std::array<glm::quat, kMaxJoints> filtered_{};   // smoothed replacement per joint
  std::array<glm::quat, kMaxJoints> held_{};       // last valid source rotation per joint
  std::array<bool, kMaxJoints> was_trusted_{};     // trusted(in, j) in the previous frame
  std::array<bool, kMaxJoints> carried_{};         // fading into an own estimate: source = estimate * offset_
  std::array<glm::quat, kMaxJoints> offset_{};     // conj(estimate) * held at that fade's first frame
  glm::vec3 held_root_m{0.f};
  float alpha_ = 1.f;                              // filter coefficient of this frame
  mutable GlobalPose fk_scratch_;
  mutable std::array<float, kMaxJoints> depth_scratch_{};
  Pose trial_;
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

template <class Limits, class Body>
Integrator<Limits, Body>::Integrator(const Skeleton& skeleton, const Limits* limits, const Body* body,
                                     IntegratorConfig config)
    : skeleton_(&skeleton), limits_(limits), body_(body), config_(config), joint_count_(skeleton.joint_count()) {
  reset();
}

template <class Limits, class Body>
void Integrator<Limits, Body>::reset() noexcept {
  started_ = false;
  weight_.fill(0.f);
  filtering_.fill(false);
  filtered_.fill(math::identity());
  held_.fill(math::identity());
  was_trusted_.fill(false);
  carried_.fill(false);
  offset_.fill(math::identity());
  held_root_m = glm::vec3(0.f);
}

template <class Limits, class Body>
void Integrator<Limits, Body>::compose(const IntegratorInput& in, const Pose* candidate, Pose& out) const noexcept {
  const Pose& measured = *in.measured;
  out.joint_count = joint_count_;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const float w = weight_[ju];
    // a fade into an own estimate starts from the held value carried along with it
    const glm::quat source = from_measurement(in, ju)      ? measured.local_rotations[ju]
                             : candidate && carried_[ju] ? math::normalize_or_identity(candidate->local_rotations[ju] * offset_[ju])
                                                         : held_[ju];
    if (w <= 0.f) {
      out.local_rotations[ju] = source;  // pass-through, bit-identical
      continue;
    }
    // Without a candidate (a joint fading back after the replacement ended) the
    // target is the last replacement shown, so the fade-out is as smooth as the fade-in.
    glm::quat target;
    if (candidate) {
      target = candidate->local_rotations[ju];
      if (filtering_[ju] && !current(in, ju)) target = math::slerp(filtered_[ju], target, alpha_);
    } else {
      target = filtering_[ju] ? filtered_[ju] : source;
    }
    // the limits bend the replacement, not the person's own rotation it is blended with
    const bool replacement = candidate || filtering_[ju];
    if (replacement && limits_ && config_.clamp_to_limits && !current(in, ju)) {
      if (in.limits_left && in.limits_right) {
        const glm::quat& l = (*in.limits_left)[ju];
        const glm::quat& r = (*in.limits_right)[ju];
        target = math::normalize_or_identity(glm::conjugate(l) * limits_->clamp(j, l * target * r) * glm::conjugate(r));
      } else {
        target = limits_->clamp(j, target);
      }
    }
    out.local_rotations[ju] = w >= 1.f ? target : math::slerp(source, target, w);
  }
}

template <class Limits, class Body>
float Integrator<Limits, Body>::penetration(const Pose& pose) const noexcept {
  if (!body_) return 0.f;
  forward_kinematics(*skeleton_, pose, fk_scratch_);
  return body_->evaluate(fk_scratch_, depth_scratch_);
}

template <class Limits, class Body>
int Integrator<Limits, Body>::integrate(const IntegratorInput& in, Pose& out,
                                        std::array<float, kMaxJoints>& shown_weight) noexcept {
  POSEGRAFT_ASSERT(skeleton_ != nullptr, "Integrator used before construction with a skeleton");
  POSEGRAFT_ASSERT(in.measured && in.measured_valid && in.replace, "IntegratorInput pointers missing");
  const float dt = std::clamp(std::isfinite(in.dt_s) ? static_cast<float>(in.dt_s) : 0.f, 0.f, config_.max_dt_s);
  const float step_out = config_.crossfade_s > 0.f ? dt / config_.crossfade_s : 1.f;
  const float step_in = config_.fade_in_s > 0.f ? dt / config_.fade_in_s : 1.f;
  alpha_ = config_.smoothing_s > 0.f ? 1.f - std::exp(-dt / config_.smoothing_s) : 1.f;

  // Blend weights: a fresh stream starts where it stands, without a fade-in.
  bool any_replaced = false;
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    // the first untrusted frame of a fault seen late: hold its onset value instead
    if (in.seen_late && in.onset_rotations && (*in.seen_late)[ju] && was_trusted_[ju] && !trusted(in, ju))
      held_[ju] = in.onset_rotations->local_rotations[ju];
    const float target = (*in.replace)[ju] ? 1.f : 0.f;
    float& w = weight_[ju];
    // a fade into an own estimate carries the held value along with the estimate
    if (!current(in, ju) || !(*in.replace)[ju] || in.candidate_count <= 0) {
      carried_[ju] = false;
    } else if (started_ && w <= 0.f) {
      offset_[ju] = glm::conjugate(in.candidates[0]->local_rotations[ju]) * held_[ju];
      carried_[ju] = true;
    }
    if (!started_) {
      w = target;
    } else if (w < target) {
      float step = current(in, ju) ? step_out : step_in;
      // the carried offset closes at least at the joint's own speed, as the fade back does
      const float speed = config_.fade_back_speed_rad_s[ju];
      if (carried_[ju] && speed > 0.f) {
        const float gap = math::angle(offset_[ju]);
        step = gap > 0.f ? std::max(step, speed * dt / gap) : 1.f;
      }
      w = std::min(target, w + step);
    } else if (w > target) {
      float step = step_out;
      const float speed = config_.fade_back_speed_rad_s[ju];
      if (speed > 0.f && filtering_[ju] && from_measurement(in, ju)) {
        // shown: slerp(measurement, replacement, w), w x gap from the measurement; that
        // offset shrinks by speed x dt at least
        const float gap = math::geodesic_angle(in.measured->local_rotations[ju], filtered_[ju]);
        if (gap > 0.f) step = std::max(step, speed * dt / gap);
      }
      w = std::max(target, w - step);
    }
    if (w > 0.f) any_replaced = true;
    if (w <= 0.f) filtering_[ju] = false;
  }
  started_ = true;

  int used = -1;
  if (!any_replaced) {
    // Nothing blended in anywhere (w == 0 for every joint): measured where valid, held elsewhere.
    out.joint_count = joint_count_;
    for (int j = 0; j < joint_count_; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      out.local_rotations[ju] = (*in.measured_valid)[ju] ? in.measured->local_rotations[ju] : held_[ju];
    }
  } else if (in.candidate_count <= 0) {
    compose(in, nullptr, out);  // fading out from the last replacement
  } else {
    compose(in, in.candidates[0], out);
    used = 0;
    if (body_ && in.candidate_count > 1) {
      float best = penetration(out);
      if (best > config_.penetration_tolerance_m) {
        for (int c = 1; c < in.candidate_count; ++c) {
          compose(in, in.candidates[c], trial_);
          const float depth = penetration(trial_);
          if (depth < best) {
            best = depth;
            used = c;
            out = trial_;
          }
          if (best <= config_.penetration_tolerance_m) break;
        }
      }
    }
  }

  // Root translation: measured when the root is valid, else the last valid one.
  const bool root_valid = joint_count_ > 0 && (*in.measured_valid)[0] && math::is_finite(in.measured->root_translation_m);
  out.root_translation_m = root_valid ? in.measured->root_translation_m : held_root_m;
  if (root_valid) held_root_m = in.measured->root_translation_m;

  // Update state: filters hold what was shown as replacement target; held_ the last valid source.
  for (int j = 0; j < joint_count_; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    shown_weight[ju] = weight_[ju];
    if (weight_[ju] > 0.f && used >= 0) {
      const glm::quat& target = in.candidates[used]->local_rotations[ju];
      filtered_[ju] = filtering_[ju] && !current(in, ju) ? math::slerp(filtered_[ju], target, alpha_) : target;
      filtering_[ju] = true;
    }
    // An untrusted joint fades in from its last trusted measurement, held fixed for the fade.
    if (trusted(in, ju)) held_[ju] = in.measured->local_rotations[ju];
    was_trusted_[ju] = trusted(in, ju);
  }
  return used;
}

}  // namespace posegraft
