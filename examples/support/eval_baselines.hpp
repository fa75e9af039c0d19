// examples/support/eval_baselines.hpp -- the baselines posegraft-eval compares the
// pipeline against (docs/evaluation.md#baselines). Not part of the library: examples only.
//
// Each baseline sees exactly what the pipeline sees: one sensor Frame at a time (local
// rotations, root translation, per-joint sensor states), in order, with no look-ahead.
//
//   HoldLastTracked     what an application does with the sensor's own states: a joint
//                       reported missing or inferred keeps the last rotation it had while
//                       tracked.
//   HoltFilter          the Kinect SDK's joint filter (Holt double exponential smoothing
//                       with a jitter pre-filter and a max-deviation clamp), on positions.
//   OneEuroFilter       Casiez, Roussel & Vogel (CHI 2012), on positions.
//   PositionFilter<F>   runs one filter per joint position and per end site; positions
//                       the sensor did not report hold the last filtered value and the
//                       filter restarts when they come back (the SDK resets its filter on
//                       a joint that is not tracked).
//   NearestPose         the whole pose replaced by the database's nearest sample under the
//                       tracked joints (Lee et al. 2002, "Interactive control of avatars
//                       animated with human motion data": the avatar only ever shows
//                       database poses). Eq. 1 with beta = 0, solved exactly by the
//                       library's ReplacementSolver, then every joint from the sample.
//   interpolate_untracked  OFFLINE (sees the whole recording): every run of frames in which
//                       a joint is not tracked is filled from the tracked frames on both
//                       sides, by slerp (the in-betweening baseline of Harvey et al. 2020,
//                       LaFAN1) or by a cubic Hermite curve in the tangent space at the gap's
//                       start, with end slopes from the tracked neighbours (as a cubic marker
//                       gap fill does). A gap at the clip's start or end holds its one side.
//
// Position baselines work on root-relative positions: FK with the root translation set
// to zero, because the evaluation's error metric leaves the root translation out (it is
// the sensor's, not ours; tests/test_pipeline.cpp).
//
// Thread safety: every object keeps per-stream state; use one per stream.
#pragma once

#include <posegraft/core/math.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/core/pose.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/runtime/replacement_solver.hpp>
#include <posegraft/core/skeleton.hpp>

#include <glm/glm.hpp>

#include <array>
#include <cmath>
#include <vector>

namespace posegraft_examples::eval {

/// Kinect for Windows SDK 1.x TransformSmoothParameters / NUI_TRANSFORM_SMOOTH_PARAMETERS.
/// Defaults: the SDK documentation's "defaults" row {0.5, 0.5, 0.5, 0.05, 0.04}
/// ("Some smoothing with little latency (defaults). Only filters out small jitters.";
/// NUI_TRANSFORM_SMOOTH_PARAMETERS Structure, Kinect for Windows 1.5-1.8, MSDN hh855623).
struct HoltParameters {
  float smoothing = 0.5f;               ///< 0 = raw data, towards 1 = smoother and later
  float correction = 0.5f;              ///< how fast the trend follows the data
  float prediction = 0.5f;              ///< frames predicted ahead
  float jitter_radius_m = 0.05f;        ///< moves below this are damped in proportion to their size
  float max_deviation_radius_m = 0.04f; ///< the output never strays further than this from the raw point
};

/// One 3D point through the SDK's filter, as the Skeletal Joint Smoothing White Paper
/// (M. Azimi, Microsoft, 2012, MSDN jj131429, section 4) describes it: a jitter
/// pre-filter (a move of d <= r from the last filtered value is taken only by d / r),
/// Holt's double exponential smoothing of the level and the trend, a prediction of
/// `prediction` frames along the trend, and a clamp of the result to
/// max_deviation_radius of the raw point. The first frame passes through; the second
/// starts the trend from the mean of the first two raw points.
class HoltFilter {
 public:
  explicit HoltFilter(const HoltParameters& p = {}) : p_(p) {}
  void reset() noexcept { count_ = 0; }
  glm::vec3 update(const glm::vec3& raw, double /*dt_s*/) noexcept {
    glm::vec3 level;
    if (count_ == 0) {
      level = raw;
      trend_ = glm::vec3(0.f);
    } else if (count_ == 1) {
      level = 0.5f * (raw + previous_raw_);
      trend_ = p_.correction * (level - level_) + (1.f - p_.correction) * trend_;
    } else {
      glm::vec3 x = raw;
      const float d = glm::length(raw - level_);
      if (p_.jitter_radius_m > 0.f && d <= p_.jitter_radius_m) {
        const float a = d / p_.jitter_radius_m;
        x = a * raw + (1.f - a) * level_;
      }
      level = (1.f - p_.smoothing) * x + p_.smoothing * (level_ + trend_);
      trend_ = p_.correction * (level - level_) + (1.f - p_.correction) * trend_;
    }
    level_ = level;
    previous_raw_ = raw;
    ++count_;
    glm::vec3 out = level + p_.prediction * trend_;
    const float dev = glm::length(out - raw);
    if (dev > p_.max_deviation_radius_m && dev > 0.f) out = raw + (out - raw) * (p_.max_deviation_radius_m / dev);
    return out;
  }

 private:
  HoltParameters p_;
  int count_ = 0;
  glm::vec3 level_{0.f}, trend_{0.f}, previous_raw_{0.f};
};

/// 1-euro filter parameters (Casiez, Roussel & Vogel, "1 Euro Filter: A Simple
/// Speed-based Low-pass Filter for Noisy Input in Interactive Systems", CHI 2012).
/// min_cutoff 1 Hz and d_cutoff 1 Hz are the paper's starting values ("a reasonable
/// middle-ground value such as 1 Hz"; the derivative cutoff is fixed at 1 Hz there).
/// beta is tuned as the paper says (raise it, by factors of 10, until the lag in fast
/// motion stops improving); docs/evaluation.md#one-euro has the sweep behind the default.
struct OneEuroParameters {
  float min_cutoff_hz = 1.f;
  float beta = 10.f;  ///< s/m here: positions in metres, speeds in m/s (docs/evaluation.md#one-euro)
  float d_cutoff_hz = 1.f;
};

/// One 3D point through the 1-euro filter: a first-order low-pass whose cutoff grows
/// with the (low-passed) speed, cutoff = min_cutoff + beta |v|. The paper filters each
/// coordinate alone; here the speed is the vector's norm, so the cutoff is the same for
/// the three coordinates of a joint (no direction-dependent lag).
class OneEuroFilter {
 public:
  explicit OneEuroFilter(const OneEuroParameters& p = {}) : p_(p) {}
  void reset() noexcept { started_ = false; }
  glm::vec3 update(const glm::vec3& raw, double dt_s) noexcept {
    if (!started_ || !(dt_s > 0.0)) {
      if (!started_) {
        value_ = raw;
        speed_ = glm::vec3(0.f);
        started_ = true;
      }
      return value_;
    }
    const glm::vec3 v = (raw - value_) / static_cast<float>(dt_s);
    const float ad = smoothing_factor(p_.d_cutoff_hz, dt_s);
    speed_ = ad * v + (1.f - ad) * speed_;
    const float cutoff = p_.min_cutoff_hz + p_.beta * glm::length(speed_);
    const float a = smoothing_factor(cutoff, dt_s);
    value_ = a * raw + (1.f - a) * value_;
    return value_;
  }
  /// alpha = 1 / (1 + tau / T) with tau = 1 / (2 pi f_c) (the paper's Eq. for a
  /// first-order low-pass sampled at period T).
  static float smoothing_factor(float cutoff_hz, double dt_s) noexcept {
    const double tau = 1.0 / (2.0 * posegraft::math::kPiD * static_cast<double>(cutoff_hz));
    return static_cast<float>(1.0 / (1.0 + tau / dt_s));
  }

 private:
  OneEuroParameters p_;
  bool started_ = false;
  glm::vec3 value_{0.f}, speed_{0.f};
};

/// A point filter applied to every joint position and end site of a skeleton.
template <class Filter>
class PositionFilter {
 public:
  template <class Parameters>
  PositionFilter(const posegraft::Skeleton& skeleton, const Parameters& parameters) : skeleton_(&skeleton) {
    joints_.fill(Filter(parameters));
    ends_.fill(Filter(parameters));
  }
  void reset() noexcept {
    for (Filter& f : joints_) f.reset();
    for (Filter& f : ends_) f.reset();
    started_ = false;
    have_.fill(false);
  }
  /// Filters the root-relative positions of `frame` into `out` (positions and end
  /// positions; rotations are the input's, for completeness only).
  void process(const posegraft::Frame& frame, posegraft::GlobalPose& out) noexcept {
    using posegraft::JointState;
    const double dt = started_ ? frame.time_s - last_time_s_ : 0.0;
    started_ = true;
    last_time_s_ = frame.time_s;
    posegraft::Pose p = frame.pose;
    p.root_translation_m = glm::vec3(0.f);
    posegraft::forward_kinematics(*skeleton_, p, raw_);
    out = raw_;
    const int n = skeleton_->joint_count();
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      // A position is unknown when the sensor did not report the joint or any joint above it.
      bool known = frame.state[ju] != JointState::missing;
      for (int a = skeleton_->parent(j); known && a >= 0; a = skeleton_->parent(a))
        known = frame.state[static_cast<std::size_t>(a)] != JointState::missing;
      if (!known) {
        joints_[ju].reset();
        ends_[ju].reset();
        if (have_[ju]) {
          out.positions_m[ju] = held_[ju];
          out.end_positions_m[ju] = held_end_[ju];
        }
        continue;
      }
      out.positions_m[ju] = joints_[ju].update(raw_.positions_m[ju], dt);
      out.end_positions_m[ju] = ends_[ju].update(raw_.end_positions_m[ju], dt);
      held_[ju] = out.positions_m[ju];
      held_end_[ju] = out.end_positions_m[ju];
      have_[ju] = true;
    }
  }

 private:
  const posegraft::Skeleton* skeleton_;
  std::array<Filter, posegraft::kMaxJoints> joints_, ends_;
  std::array<glm::vec3, posegraft::kMaxJoints> held_{}, held_end_{};
  std::array<bool, posegraft::kMaxJoints> have_{};
  bool started_ = false;
  double last_time_s_ = 0.0;
  posegraft::GlobalPose raw_;
};

/// Missing and inferred joints keep the last rotation they had while tracked (the
/// input's own value until a joint has been tracked once).
class HoldLastTracked {
 public:
  void reset() noexcept { have_.fill(false); }
  void process(const posegraft::Frame& frame, posegraft::Pose& out) noexcept {
    out = frame.pose;
    for (int j = 0; j < frame.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      if (frame.state[ju] == posegraft::JointState::tracked) {
        held_[ju] = frame.pose.local_rotations[ju];
        have_[ju] = true;
      } else if (have_[ju]) {
        out.local_rotations[ju] = held_[ju];
      }
    }
  }

 private:
  std::array<glm::quat, posegraft::kMaxJoints> held_{};
  std::array<bool, posegraft::kMaxJoints> have_{};
};

/// The whole pose from the database sample nearest to the tracked joints.
class NearestPose {
 public:
  explicit NearestPose(const posegraft::PoseDatabase& database) : database_(&database), solver_(database) {
    weights_.beta = 0.f;
  }
  void reset() noexcept {
    solver_.reset();
    have_previous_ = false;
    heading_ = posegraft::math::identity();
  }
  void process(const posegraft::Frame& frame, posegraft::Pose& out) noexcept {
    using posegraft::JointState;
    namespace math = posegraft::math;
    const int n = database_->joint_count();
    query_.input = &frame.pose;
    query_.previous_output = nullptr;
    query_.weights = &weights_;
    query_.top_k = 1;
    bool any = false;
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const bool ok = frame.state[ju] == JointState::tracked && math::is_finite(frame.pose.local_rotations[ju]);
      query_.confident[ju] = ok;
      any = any || ok;
    }
    if (frame.state[0] == JointState::tracked) heading_ = posegraft::PoseDatabase::heading(math::normalize_or_identity(frame.pose.local_rotations[0]));
    if (!any || database_->sample_count() == 0) {
      out = have_previous_ ? previous_ : frame.pose;
      out.root_translation_m = frame.pose.root_translation_m;
      return;
    }
    solver_.solve(query_, result_);
    const glm::quat* q = database_->sample_rotations(result_.matches[0].sample);
    out = frame.pose;
    for (int j = 0; j < n; ++j) out.local_rotations[static_cast<std::size_t>(j)] = q[j];
    out.local_rotations[0] = math::normalize_or_identity(heading_ * q[0]);
    previous_ = out;
    have_previous_ = true;
  }
  int last_sample() const noexcept { return result_.matches[0].sample; }

 private:
  const posegraft::PoseDatabase* database_;
  posegraft::ReplacementSolver<> solver_;
  posegraft::ReplacementWeights weights_;
  posegraft::ReplacementQuery query_;
  posegraft::ReplacementResult result_;
  posegraft::Pose previous_;
  bool have_previous_ = false;
  glm::quat heading_ = posegraft::math::identity();
};


enum class Interpolation { slerp, cubic };

/// The whole input with every untracked joint-frame filled from both sides (see above).
inline std::vector<posegraft::Pose> interpolate_untracked(const std::vector<posegraft::Frame>& frames,
                                                          Interpolation kind = Interpolation::slerp) {
  using posegraft::JointState;
  std::vector<posegraft::Pose> out;
  out.reserve(frames.size());
  for (const posegraft::Frame& f : frames) out.push_back(f.pose);
  const long long T = static_cast<long long>(frames.size());
  if (T == 0) return out;
  const int n = frames.front().joint_count();
  auto tracked = [&](long long t, int j) {
    return t >= 0 && t < T && frames[static_cast<std::size_t>(t)].state[static_cast<std::size_t>(j)] == JointState::tracked;
  };
  auto rot = [&](long long t, int j) -> const glm::quat& { return frames[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(j)]; };
  auto time = [&](long long t) { return frames[static_cast<std::size_t>(t)].time_s; };
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    long long t = 0;
    while (t < T) {
      if (tracked(t, j)) { ++t; continue; }
      const long long a = t - 1;  // last tracked before the gap (-1: none)
      long long b = t;
      while (b < T && !tracked(b, j)) ++b;  // first tracked after (T: none)
      for (long long g = t; g < b; ++g) {
        glm::quat& q = out[static_cast<std::size_t>(g)].local_rotations[ju];
        if (a < 0 && b >= T) break;  // never tracked: the input as it is
        if (a < 0) { q = rot(b, j); continue; }
        if (b >= T) { q = rot(a, j); continue; }
        const double span = time(b) - time(a);
        const float u = span > 0 ? static_cast<float>((time(g) - time(a)) / span) : 0.f;
        if (kind == Interpolation::slerp) {
          q = posegraft::math::slerp(rot(a, j), rot(b, j), u);
          continue;
        }
        // cubic Hermite of the rotation vector relative to q_a; slopes (per unit u) from the
        // tracked neighbours a-1 and b+1, zero where a side has none
        const glm::quat qa = rot(a, j);
        const glm::quat inv = glm::inverse(qa);
        const glm::vec3 p1 = posegraft::detail_limits::rotation_vector(inv * rot(b, j));
        glm::vec3 m0(0.f), m1(0.f);
        if (tracked(a - 1, j) && time(a) > time(a - 1))
          m0 = -posegraft::detail_limits::rotation_vector(inv * rot(a - 1, j)) * static_cast<float>(span / (time(a) - time(a - 1)));
        if (tracked(b + 1, j) && time(b + 1) > time(b))
          m1 = (posegraft::detail_limits::rotation_vector(inv * rot(b + 1, j)) - p1) * static_cast<float>(span / (time(b + 1) - time(b)));
        const float u2 = u * u, u3 = u2 * u;
        const glm::vec3 v = (-2.f * u3 + 3.f * u2) * p1 + (u3 - 2.f * u2 + u) * m0 + (u3 - u2) * m1;
        q = posegraft::math::normalize_or_identity(qa * posegraft::detail_limits::from_rotation_vector(v));
      }
      t = b;
    }
  }
  return out;
}

}  // namespace posegraft_examples::eval
