// posegraft/runtime/joint_confidence.hpp -- stage 1 of the method: label every joint of every
// frame confident / low / missing from the paper's four cues plus the sensor's word.
//
// Per frame, for each joint j (parents before children, one forward loop):
//   0. sensor      : state missing -> MISSING (always, whatever else holds); state
//                    inferred -> low when ConfidenceConfig::inferred_is_low; a sensor
//                    confidence below sensor_confidence_min -> low.
//   1. continuity  : angular velocity and acceleration of j's LOCAL rotation over a
//                    baseline b of at least continuity_baseline_s (the newest earlier
//                    frame that far back; the previous frame at 30 fps), divided by the
//                    real time between the frames (sensor frames get dropped):
//                        w_t = log(q_b^-1 q_t) / (t - b)                  (rad/s, vector)
//                        a_t = |w_t - w_b| / ((t - b + dt_b) / 2)         (rad/s^2)
//                        score = max(a_t / accel_max,
//                                    [a_t >= speed_accel_min] |w_t| / speed_max)  (ratio, >= 1 fires)
//                    (a high speed counts when it was reached suddenly). Score 1 also for:
//                    JITTER (two consecutive fast velocity reversals), FROZEN (a moving
//                    joint that then repeats exactly the same rotation for `frozen_s`
//                    while the body moves), a FLIP (a single step of 120 degrees or
//                    more out of a trusted rotation, held until the step back: a roll
//                    flip for as long as that takes, any other for at most
//                    jump_latch_max_s), and
//                    optionally the speed of the measured joint position (m/s). A firing
//                    continuity cue holds the joint low for `continuity_hold_s`. The step
//                    that ENDS a fault already seen (out of a frozen run, undoing a recorded
//                    flip in one step or within the baseline) is a resumption: it neither
//                    fires nor holds (resume_after_faults). A jump out of a fault the
//                    range-of-motion or interference cue held fires, but the motion after
//                    it is judged from the new value on (re-acquisition starts at once).
//                    A ROLL STEP -- a step that moves no joint centre below the joint, because
//                    its children turn back by as much (a tracker's twist flip that keeps
//                    the centres) below the flip latch fires no speed or acceleration test; the
//                    hinge below it is judged in the roll it had before such steps as well
//                    (roll_steps_keep_centres).
//   2. range of motion: score = Limits::violation_rad(j, q_t) (radians outside the limits).
//   3. interference: capsule body (body_model.hpp); score = penetration depth (m) blamed on
//                    j. Blame: limb vs trunk -> the limb's bone owner; limb vs limb -> the
//                    side whose own continuity / range-of-motion scores are higher (at least
//                    half their thresholds, the other side below), both sides otherwise; the
//                    blame then climbs `interference_blame_ancestors` joints up the limb,
//                    through joints that orient a limb bone (a position-based tracker that
//                    puts a wrist inside the chest has misplaced the elbow as well). Joints
//                    that are missing, or under a missing joint, take no part (their
//                    positions are unknown). Legs that cross in an X (both thighs across the
//                    midline, legs_crossed_rad) pass through each other's volume: both
//                    thighs are blamed.
//   4. hierarchy   : a joint under a low or missing joint becomes low (the paper's rule 4),
//                    except below the root when propagate_from_root is false (the root's
//                    rotation is the whole body's heading: a bad heading does not make the
//                    limbs' local rotations wrong) and below the other trunk (midline)
//                    joints when propagate_from_trunk is false (the default; same reason:
//                    a misread spine joint leaves its children's local rotations right),
//                    and below a joint low for its own rotation alone (a jump, flip or
//                    freeze, a range violation) when propagate_from_rotation_cues is false
//                    (the default: the children's local rotations have cues of their own).
//                    No rule goes the other way (child -> parent), except the
//                    interference blame climbing above.
//
// Hysteresis: range of motion and interference fire when their score exceeds the
// `*_enter_*` threshold and release only after the score stayed below the `*_exit_*`
// threshold for `release_s`; continuity holds for `continuity_hold_s`.
// `decided_by` names the first active cue in the order sensor, continuity,
// range_of_motion, interference, hierarchy.
//
// Joints without data (the CMU finger and eye joints, by name, or ConfidenceConfig::
// evaluate = false) get no own cues; they follow their parent through the hierarchy and
// ConfidenceLabels::evaluated is false for them, so statistics leave them out.
//
// Defaults were calibrated on the shared CMU clips resampled to 30 fps (docs/confidence.md):
// high percentiles of clean motion plus a margin, never fitted to one clip.
//
// Thread safety: a JointConfidence object holds per-sequence history; use one object per
// stream. Distinct objects may run concurrently (they share nothing). evaluate() never
// allocates, never throws and does no I/O.
#pragma once

#include "posegraft/config.hpp"
#include "posegraft/core/math.hpp"
#include "posegraft/core/pose.hpp"
#include "posegraft/core/skeleton.hpp"
#include "posegraft/runtime/body_model.hpp"
#include "posegraft/runtime/limit_table.hpp"

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <array>
#include <limits>
#include <cmath>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace posegraft {

enum class Label : std::uint8_t { confident = 0, low = 1, missing = 2 };
enum class Cue : std::uint8_t { none = 0, sensor = 1, continuity = 2, range_of_motion = 3, interference = 4, hierarchy = 5 };

/// "confident", "low", "missing".
const char* to_string(Label) noexcept;
/// "none", "sensor", "continuity", "range_of_motion", "interference", "hierarchy".
const char* to_string(Cue) noexcept;

/// Per-frame output; fixed capacity, no allocation.
struct ConfidenceLabels {
  int joint_count = 0;
  std::array<Label, kMaxJoints> label;
  /// Cue that made the joint low/missing; Cue::none when confident.
  std::array<Cue, kMaxJoints> decided_by;
  /// Continuity score: max(speed / speed_max, acceleration / accel_max) (dimensionless, >= 1 fires; 1 for frozen).
  std::array<float, kMaxJoints> continuity;
  /// Range-of-motion score: radians outside the joint's limits (0 inside).
  std::array<float, kMaxJoints> range_of_motion;
  /// Interference score: penetration depth blamed on the joint, metres.
  std::array<float, kMaxJoints> interference;
  /// Sensor score in [0, 1]: the sensor's confidence when given, else 1 tracked, 0.5 inferred, 0 missing.
  std::array<float, kMaxJoints> sensor;
  /// False for joints without data (not evaluated; leave them out of statistics).
  std::array<bool, kMaxJoints> evaluated;
  /// A joint that is not evaluated, below a low or missing one (the hierarchy rule passes it
  /// by): its label stays, and a repair replaces it with its parent's limb.
  std::array<bool, kMaxJoints> replaced_with_parent;
  /// True when the joint is low because its rotation oscillates (continuity's jitter
  /// test: fast velocity reversals) and nothing else holds it low: the measurement
  /// scatters around the motion instead of leaving it, so its low-passed value is an
  /// estimate of the pose (PipelineConfig::noisy_smoothing_s). False otherwise.
  std::array<bool, kMaxJoints> noisy;
  /// True while the joint is held low by a roll flip (continuity: a single step of
  /// jump_latch_rad or more that turned the bone about itself, not yet undone): the
  /// measurement is the true rotation with its roll turned by the flip, so measurement *
  /// unflip[j] undoes the roll, keeps the measured bone direction and the motion since.
  std::array<bool, kMaxJoints> flipped;
  /// True when the joint is low by continuity only because it moved faster or accelerated
  /// harder than the thresholds (no flip, freeze or shaking): the measurement is a pose
  /// the body can take and may well be right (the pipeline fades from it, not from the
  /// last trusted value).
  std::array<bool, kMaxJoints> abrupt;
  /// With flipped[j]: the repaired rotation is unflip_left[j] * measurement * unflip[j]:
  /// unflip = conj(the flip's twist about the bone axis) for the flipped joint itself;
  /// unflip_left = the parent's flip twist for a child whose local rotation the tracker
  /// turned the other way (its global orientation kept). Identity otherwise.
  std::array<glm::quat, kMaxJoints> unflip;
  std::array<glm::quat, kMaxJoints> unflip_left;

  ConfidenceLabels() noexcept {
    label.fill(Label::confident);
    decided_by.fill(Cue::none);
    continuity.fill(0.f);
    range_of_motion.fill(0.f);
    interference.fill(0.f);
    sensor.fill(1.f);
    evaluated.fill(true);
    replaced_with_parent.fill(false);
    noisy.fill(false);
    flipped.fill(false);
    abrupt.fill(false);
    unflip.fill(math::identity());
    unflip_left.fill(math::identity());
  }
};

/// Every threshold of JointConfidence. Units in the names; defaults documented with their
/// origin (docs/confidence.md has the calibration data).
struct ConfidenceConfig {
  // --- sensor ---------------------------------------------------------------
  /// Sensor state `inferred` makes the joint low (Kinect "Inferred" joints are guesses).
  bool inferred_is_low = true;
  /// A given sensor confidence (Frame::confidence >= 0) below this makes the joint low.
  /// 0.5: NiTE2 reports 0 / 0.5 / 1 and 0.5 means "position guessed".
  float sensor_confidence_min = 0.5f;

  // --- continuity -----------------------------------------------------------
  /// Speed and acceleration are measured over a baseline of at least continuity_baseline_s
  /// (the step to the newest earlier frame that far back, not the previous frame): the
  /// thresholds below were calibrated at 30 fps, and at a higher rate a one-frame difference
  /// turns the same sensor noise into 2x the speed and 4x the acceleration per doubling.
  /// 1/30 s: the calibration's frame step, so 30 fps input is judged frame to frame as before.
  double continuity_baseline_s = 1.0 / 30.0;
  /// Angular speed of a local rotation above which continuity fires (rad/s). Calibrated on
  /// the shared CMU clips at 30 fps (all joints with data, data defects aside): 99.99th
  /// percentile 35 rad/s, 99.999th 48.5 rad/s. 40 rad/s still catches a 90-degree jump
  /// in one frame at 30 fps (47 rad/s).
  float speed_max_rad_s = 40.f;
  /// Angular acceleration above which continuity fires (rad/s^2). Same data: 99.99th
  /// percentile 1273, 99.999th 2475.
  float accel_max_rad_s2 = 1800.f;
  /// The speed test applies only to frames whose acceleration is at least this (rad/s^2):
  /// a 90-degree jump out of slow motion has ~1400; the fastest clean swings of the CMU
  /// dancers (45-50 rad/s at the shoulder) build up over several frames. The first frame
  /// after a history restart (no acceleration yet) uses the speed test alone.
  float speed_accel_min_rad_s2 = 600.f;
  /// Speed of a measured joint position (Frame::position_m, when has_positions) above which
  /// continuity fires (m/s); 0 disables. 10 m/s is beyond a boxer's fist (~ 8-9 m/s).
  float position_speed_max_m_s = 0.f;
  /// Frames with a time step outside [min_dt_s, max_dt_s] are not judged for continuity
  /// (a duplicated timestamp or a gap after dropped frames); history restarts there.
  double min_dt_s = 1e-4;
  double max_dt_s = 0.25;
  /// How long a firing continuity cue keeps the joint low (s): the frames right after a
  /// jump are as suspect as the jump (0.2 s = 6 frames at 30 fps).
  float continuity_hold_s = 0.2f;
  /// A single-frame step of at least jump_latch_rad (120 degrees; the fastest clean CMU step
  /// at 30 fps outside data defects is 104) out of a trusted rotation is a flip, never
  /// motion (out of a flagged one it is as likely the fault ending): the joint is then held
  /// low until a step back of at least half that size, or until it is back within half that
  /// angle of where it was before the flip. A ROLL FLIP (the bone turned about itself) is
  /// held so for as long as that takes, since no limb rolls that fast and its undo tells
  /// when the tracker's roll is right again; any other jump for at most jump_latch_max_s.
  /// Tracker flips last longer than continuity_hold_s. 0 disables.
  float jump_latch_rad = 2.094f;
  float jump_latch_max_s = 0.5f;
  /// How long a jump that is no roll flip is remembered (s), and a roll flip once its hold
  /// ended other than by its undo: for this long, the step that undoes it is a resumption
  /// (below), also once the latch has expired. Longer than jump_latch_max_s, so that the
  /// undo of a jump that outlasted the latch is not taken for a new one and held low on the
  /// tracker's first good frames; not for ever, since a garbage step would then make some
  /// unrelated step seconds later a resumption (measured against 1 s: docs/confidence.md,
  /// "Resumption"). A held roll flip is remembered until its undo.
  float flip_memory_s = 2.0f;
  /// Jitter test (a joint shaking while the tracker loses lock): a REVERSAL is a frame whose
  /// angular velocity and the one a baseline earlier both exceed jitter_speed_min_rad_s and
  /// point more than 90 degrees apart; `jitter_reversals` consecutive reversals fire (score 1).
  /// Smooth motion reverses only through low speed, and a single fast reversal (a jab, a
  /// kick returning) is one reversal, not two. 0 disables.
  int jitter_reversals = 2;
  float jitter_speed_min_rad_s = 8.f;
  /// A joint that was moving and then repeats exactly the same rotation (geodesic step
  /// below frozen_epsilon_rad) in frames spanning this long (s; each frame counted with its
  /// time step), while some other joint of the frame moves, is frozen; 0 disables. 0.2 s
  /// (6 frames at 30 fps). Motion capture can hold a joint exactly where its solver filled
  /// a gap; such holds are flagged too (docs/confidence.md, the defaults table). Repeats
  /// after a step slower than 0.1 mrad per 1/30 s are a joint that came to rest (a solver
  /// holding a standing knee exactly), not a stale value, and are not flagged.
  float frozen_s = 0.2f;
  float frozen_epsilon_rad = 1e-6f;
  /// Resumption (on by default): the step that ends a fault the cue has seen -- the step
  /// out of a frozen run, the step that undoes a recorded flip (also after the latch
  /// expired, for up to flip_memory_s after the flip; in one frame, or from the baseline
  /// frame after the flip, continuity_baseline_s back) -- neither fires nor holds,
  /// and ends a running hold. Off, such a step fired
  /// and held the joint low for continuity_hold_s on the tracker's first good frames
  /// again (and the undo of a flip longer than jump_latch_max_s latched as a new flip):
  /// on the faults injected into the shared CMU clips, most of the continuity cue's flags
  /// outside the faults (docs/confidence.md, "Continuity at 30 fps").
  bool resume_after_faults = true;
  /// Roll steps (on by default): a single-frame step of at least half jump_latch_rad, or
  /// one the speed / acceleration tests fire on, after which the joint centres below the
  /// joint lie where they were (their summed move, relative to the joint in the root's
  /// frame, under a quarter of what the step alone would have moved them: the children
  /// turned back by as much) changes how the bone is rolled, not where anything is -- a
  /// twist flip that keeps every centre, a capture solver trading the roll between joints.
  /// Below the flip latch (jump_latch_rad) it does not fire the speed and acceleration tests
  /// and is remembered as a flip is, so that its undo is a resumption (a larger one is a
  /// flip, repaired in place as before; jitter and freezes are judged as before), and the
  /// range-of-motion cue judges the hinge child of such a joint both as
  /// measured and with the roll of those steps undone, flagging it only if both readings
  /// are out of range (the same joint centres, two rolls). Off: judged as any other step.
  /// Measured in docs/confidence.md, "Roll steps".
  bool roll_steps_keep_centres = true;
  /// Per-joint multiplier of speed_max / accel_max (default 1).
  std::array<float, kMaxJoints> continuity_scale;
  /// Turns the continuity cue off (score 0, never fires; for ablations, docs/evaluation.md).
  bool continuity_enabled = true;

  // --- range of motion --------------------------------------------------------
  /// Violation (rad) above which range of motion fires, and below which it may release.
  float range_enter_rad = 0.0873f;  // 5 degrees: goniometry is repeatable to about 5 (AAOS)
  float range_exit_rad = 0.0436f;   // 2.5 degrees
  /// Turns the range-of-motion cue off (score 0, never fires; for ablations, docs/evaluation.md).
  bool range_of_motion_enabled = true;
  /// Judge only the bend of hinge joints (elbow, knee) against their flexion range
  /// (Limits::hinge_bend_violation_rad): a joint bent backwards fires, a ball joint's
  /// extreme or a forearm's roll does not. A Limits type without hinge_bend_violation_rad
  /// uses violation_rad. Measured in the pipeline (docs/confidence.md, "Hinge bend only"):
  /// it repairs hyperextensions far better but fires on every frame of the two CMU clips
  /// whose upper arm is rolled by half a turn (01_01, 13_18), so it is not a default.
  bool range_of_motion_hinge_bend_only = false;
  /// With range_of_motion_hinge_bend_only, per joint (default: none): judge the backward
  /// side alone (Limits::hinge_hyperextension_rad), so a hinge folded past its flexion
  /// limit does not fire. PipelineConfig::elbow_bend_test sets it for the elbows: clean
  /// CMU motion folds elbows past the 150 degree limit, never knees (docs/pipeline.md).
  std::array<bool, kMaxJoints> range_of_motion_hyperextension_only;
  /// The joints the range-of-motion cue judges (default: all); the others score 0 on it.
  /// PipelineConfig::knee_bend_test uses it to judge the knees alone.
  std::array<bool, kMaxJoints> range_of_motion_joints;
  /// Joints judged by range of motion only behind a per-stream convention gate (default:
  /// none; PipelineConfig::elbow_bend_test sets the elbows). Such a joint is not judged
  /// during the first range_convention_wait_s seconds it is evaluated. If by then it has
  /// read beyond its range (score > range_enter_rad) in at least range_convention_share of
  /// its frames, it is the recording's convention (a rig whose upper arm is rolled by half
  /// a turn reads every elbow bent backwards) and is never judged again until reset().
  /// Later it becomes a convention only once it has also read beyond its range for
  /// range_convention_late_s in all: a tracking fault after the wait, which is brief,
  /// never turns the test off. The count runs from the stream's first frame.
  std::array<bool, kMaxJoints> range_of_motion_convention_gated;
  /// 2 s and 20 %: measured (docs/pipeline.md, "Elbows bent backwards"), not literature.
  float range_convention_wait_s = 2.0f;
  float range_convention_share = 0.2f;
  /// Seconds (each frame counted with its time step): longer than the longest tracking
  /// fault the goals cover (5 s, faults of 0.1-5 s in posegraft-eval's long-fault axis).
  float range_convention_late_s = 5.0f;

  // --- interference -------------------------------------------------------------
  /// Penetration depth (m) above which interference fires, and below which it may release.
  /// 6 cm: the 99.9th percentile of every tested pair on clean CMU motion is at most 5.0 cm
  /// (capsules at core_fraction 0.75), plus a margin. A contact that began while another cue
  /// held the joint low releases below the entry depth once the joint is otherwise confident.
  float interference_enter_m = 0.06f;
  float interference_exit_m = 0.04f;
  /// Legs crossed (CapsuleBody::legs_crossed_rad) beyond this (radians) interfere: both
  /// thighs are blamed, with the interference score interference_enter_m * angle / this
  /// (the crossing on the depth scale: equal to the entry depth at this angle). 16 degrees:
  /// above the largest value of the shared CMU clips (15.2). 0 disables.
  float legs_crossed_rad = 0.2793f;
  /// How far the blame climbs up the limb from the penetrating bone's owner (joints).
  int interference_blame_ancestors = 1;
  /// Capsule model options (radii).
  CapsuleBodyOptions body;
  /// Turns the interference cue off (e.g. for skeletons without a trunk).
  bool interference_enabled = true;

  // --- hysteresis, hierarchy, joints -------------------------------------------
  /// How long (s; each frame counted with its time step) a cue's score must stay below its
  /// exit threshold before the joint is released, and the shortest continuity flag: no
  /// flicker. 0.1 s (3 frames at 30 fps).
  float release_s = 0.1f;
  /// Children of a low or missing joint become low (the paper's rule 4); joints that are not
  /// evaluated (no data) keep their label, and the rule reaches the evaluated joints below them.
  bool propagate_to_children = true;
  /// Also propagate from the root joint (off: the root rotation is the body's heading).
  bool propagate_from_root = false;
  /// Also propagate from the other midline (trunk) joints -- spine, neck -- to their
  /// children. Off: local rotations are relative to the parent, so a misread spine
  /// joint moves its children's positions but does not make their local rotations
  /// wrong, and Eq. 2 keeps them as measured once the spine joint is replaced. On, a
  /// single flagged abdomen would hand the whole upper body to the database (measured
  /// on the sample CMU clips: most of the false replacements on clean motion).
  bool propagate_from_trunk = false;
  /// Also propagate from a joint low for its own rotation alone: continuity without shaking
  /// (a jump, a flip, a freeze) or range of motion. Off: those cues judge one local rotation,
  /// and each child has the same cues for its own; on local-rotation input a child under such
  /// a joint is most often right (docs/confidence.md, "Hierarchy"). Still propagated: below a
  /// sensor report (a position tracker's bone ends there), interference (positions of the
  /// whole chain: a swapped or folded limb), a shaking joint (tracker noise shakes its limb).
  bool propagate_from_rotation_cues = false;
  /// Leave out joints whose names say they carry no data (CMU-style finger and eye joints:
  /// l/rThumb1.., Index, Mid, Ring, Pinky, leftEye, rightEye).
  bool exclude_dataless_by_name = true;
  /// Leave out leaves without an end site (Kinect's HandTip, Thumb, Foot and Head, NiTE's hands
  /// and feet): their rotation moves no joint, so nothing measured can confirm or contradict it.
  /// Like a joint without data, the hierarchy rule passes them by (replaced with their parent).
  bool exclude_unobservable_leaves = true;
  /// Per joint: evaluate its cues (false = no data; see exclude_dataless_by_name).
  std::array<bool, kMaxJoints> evaluate;

  ConfidenceConfig() noexcept {
    continuity_scale.fill(1.f);
    range_of_motion_joints.fill(true);
    range_of_motion_convention_gated.fill(false);
    range_of_motion_hyperextension_only.fill(false);
    evaluate.fill(true);
  }
};

namespace detail_confidence {
/// The recent frames' rotations and velocities per joint, newest last: the continuity
/// cue's baseline (ConfidenceConfig::continuity_baseline_s). Allocated once at setup.
struct MotionRing {
  /// 40 frames: a 1/30 s baseline up to 1.2 kHz; beyond, the oldest frame serves.
  static constexpr int kFrames = 40;
  struct Joint {
    glm::quat rotation{1.f, 0.f, 0.f, 0.f};
    glm::vec3 velocity{0.f};  ///< rad/s over the baseline that ended at this frame
    float dt_s = 0.f;         ///< that baseline's length
    int reversals = 0;        ///< consecutive velocity reversals (the jitter test)
    double path_rad = 0.0;    ///< the single-frame steps summed since the chain started
    bool has_velocity = false;
    bool trusted = false;     ///< the joint was confident and judged at this frame (set after its labels)
  };
  std::vector<Joint> joints;  // kFrames x kMaxJoints
  std::array<double, kFrames> time_s{};
  std::array<long long, kFrames> seq{};
  int count = 0, head = 0;
  long long next_seq = 0;

  void setup() { joints.assign(static_cast<std::size_t>(kFrames) * kMaxJoints, Joint{}); }
  /// The slot of the k-th newest frame (0: the newest).
  int back(int k) const noexcept { return (head - 1 - k + kFrames) % kFrames; }
  void clear() noexcept { count = 0, head = 0, next_seq = 0; }
  Joint& at(int slot, int joint) noexcept { return joints[static_cast<std::size_t>(slot) * kMaxJoints + static_cast<std::size_t>(joint)]; }
  /// The slot of the newest frame at least `baseline_s` before `now` (the oldest held frame
  /// when the ring is full and none is that old); -1 when there is none yet.
  int base(double now, double baseline_s) const noexcept {
    for (int k = 0; k < count; ++k) {
      const int slot = back(k);
      const double d = now - time_s[static_cast<std::size_t>(slot)];
      if (d < 0.0) return -1;  // the clock went back
      if (d >= baseline_s * (1.0 - 1e-3) || (k == kFrames - 1)) return slot;
    }
    return -1;
  }
  /// Adds a frame: its time and the entries of its first n joints.
  void push(double now, const std::array<Joint, kMaxJoints>& entries, int n) noexcept {
    time_s[static_cast<std::size_t>(head)] = now;
    seq[static_cast<std::size_t>(head)] = next_seq++;
    for (int j = 0; j < n; ++j) at(head, j) = entries[static_cast<std::size_t>(j)];
    head = (head + 1) % kFrames;
    count = std::min(count + 1, kFrames);
  }
};
}  // namespace detail_confidence

template <class Limits = LimitTable>
class JointConfidence {
 public:
  /// Setup: may allocate (the capsule body); throws posegraft::Error when the limits'
  /// joint count differs from the skeleton's.
  JointConfidence(const Skeleton& skeleton, Limits limits, ConfidenceConfig config = {});
  JointConfidence(const Skeleton& skeleton, Limits limits, CapsuleBody body, ConfidenceConfig config);

  /// Forget all history (start of a new sequence).
  void reset() noexcept;
  /// Labels of `frame` given the history of earlier frames. No allocation, no exceptions.
  void evaluate(const Frame& frame, ConfidenceLabels& out) noexcept;

  const ConfidenceConfig& config() const noexcept { return config_; }
  const Limits& limits() const noexcept { return limits_; }
  const CapsuleBody& body() const noexcept { return body_; }
  const Skeleton& skeleton() const noexcept { return skeleton_; }
  bool evaluated(int joint) const noexcept { return evaluated_[static_cast<std::size_t>(joint)]; }

 private:
  /// Rounding allowance of summed time steps (s): 3 steps of 1/30 s reach 0.1 s.
  static constexpr float kTimeSlack = 1e-4f;
  /// The frozen test's floor of motion: a step larger than this moves the joint (any_moving,
  /// ever_moved_).
  static constexpr float kMovingStep_rad = 1e-4f;
  /// The same floor per 1/30 s as a speed, so every rate has it: repeats that follow a slower
  /// step are a joint at rest (a capture solver holding a standing knee), not a stale value.
  static constexpr double kMovingSpeed_rad_s = static_cast<double>(kMovingStep_rad) * 30.0;
  void setup();
  using RingEntry = detail_confidence::MotionRing::Joint;
  /// This frame's time, as the cues see it (frame_time).
  struct FrameTime {
    double now = 0.0;         ///< the frame's time (s)
    double dt = 0.0;          ///< the step from the previous frame (0 for the first)
    double frame_dt = 0.0;    ///< the step for the time counters: at most max_dt_s, 0 when the clock went back
    bool judge_time = false;  ///< the step lies in [min_dt_s, max_dt_s]: motion is judged
    int base = -1;            ///< the ring slot of continuity's baseline (-1: none yet)
  };

  // evaluate()'s steps, in order.
  /// The time step (and, when the clock went back, holds and latches cut to the new clock).
  FrameTime frame_time(const Frame& frame) noexcept;
  /// Pass 1 for joint j: its outputs cleared, then the sensor, continuity and range-of-motion
  /// cues (a missing joint: labelled missing, its history forgotten).
  void joint_cues(int j, const Frame& frame, const FrameTime& t, ConfidenceLabels& out, bool& any_moving) noexcept;
  void clear_labels(std::size_t ju, ConfidenceLabels& out) const noexcept;
  /// A missing joint: every per-joint history restarts.
  void forget(std::size_t ju) noexcept;
  /// The sensor cue: low when the sensor only inferred the joint or is unsure of it.
  bool sensor_cue(JointState state, float given) const noexcept {
    return (state == JointState::inferred && config_.inferred_is_low) || (given >= 0.f && given < config_.sensor_confidence_min);
  }
  /// The continuity score of joint j (rotations, then root positions) and its history updated.
  float continuity_cue(int j, const glm::quat& q, const Frame& frame, const FrameTime& t, bool sensor_back, bool& any_moving) noexcept;
  /// The range-of-motion score of joint j (0 where it is not judged or its convention gate holds).
  float range_of_motion_cue(int j, const glm::quat& q, const FrameTime& t) noexcept;
  /// range_of_motion_convention_gated: true while the joint is not judged (waiting, or found
  /// to follow another convention).
  bool convention_gate(std::size_t ju, float rom, double now, double frame_dt) noexcept;
  /// Once the whole frame is known: the frozen rule, the continuity hold and joint j's label.
  void decide_joint(int j, const FrameTime& t, bool any_moving, ConfidenceLabels& out) noexcept;
  void frozen_cue(std::size_t ju, double frame_dt, bool any_moving, float& cont) noexcept;
  /// The continuity hold with re-acquisition and the minimum run; true when the cue fires.
  bool continuity_hold(std::size_t ju, float cont, const FrameTime& t) noexcept;
  /// A held roll flip: the rotation that turns the joint back (ConfidenceLabels::unflip).
  void flip_repair(int j, ConfidenceLabels& out) const noexcept;
  /// Pass 2: the interference cue (capsule contacts and crossed legs) and its hysteresis.
  void interference_cue(double frame_dt, ConfidenceLabels& out) noexcept;
  /// blamed_ of `joint` and the limb joints above it raised to `depth`.
  void blame(int joint, float depth) noexcept;
  void blame_crossed_legs() noexcept;
  void blame_contacts(int count, const ConfidenceLabels& out) noexcept;
  /// Pass 3: a low parent makes its confident children low.
  void hierarchy_cue(ConfidenceLabels& out, double frame_dt) noexcept;
  /// Joint j is low only for its own rotation: continuity without shaking, or range of motion,
  /// and no interference active under it (whichever cue comes first in the order).
  bool own_rotation_only(const ConfidenceLabels& out, std::size_t ju) const noexcept {
    return out.label[ju] == Label::low && !interference_active_[ju] &&
           ((out.decided_by[ju] == Cue::continuity && !out.noisy[ju]) || out.decided_by[ju] == Cue::range_of_motion);
  }
  /// was_confident_ for the next frame's flip tests.
  void remember_trusted(const ConfidenceLabels& out) noexcept;

  /// The continuity cue of joint j with rotation q (pass 1): its score, the ring entry of
  /// this frame, and the frozen / moving bookkeeping. `base` is the baseline's ring slot
  /// (-1 none), `frame_dt` this frame's time step, judged when `judge_time`; `sensor_back`:
  /// the sensor vouches for the joint again after not doing so in the previous frame.
  float continuity(int j, const glm::quat& q, double now, double frame_dt, bool judge_time, int base, bool sensor_back,
                   RingEntry& entry, bool& any_moving) noexcept;
  // continuity()'s parts: d is this frame's single-frame step, `step` its angle.
  /// A step that ends a fault already seen (true: the chain restarts, nothing fires).
  bool resumption(std::size_t ju, const glm::quat& q, const glm::quat& d, float step, double now, int base, bool sensor_back) noexcept;
  /// Speed, acceleration, jitter and excess path over the baseline; fills entry's velocity.
  float over_baseline(int j, const glm::quat& q, double now, int base, RingEntry& entry) noexcept;
  void acceleration(std::size_t ju, const glm::vec3& w, float speed, double span, const RingEntry& b, float& cont) noexcept;
  void jitter(std::size_t ju, const glm::vec3& w, float speed, const RingEntry& b, RingEntry& entry, float& cont) noexcept;
  void excess_path(std::size_t ju, float speed, double span, const RingEntry& b, const RingEntry& entry, float& cont) noexcept;
  /// The flip latch: released by the step back (or its time limit), set by a large step.
  void flip_latch(int j, const glm::quat& q, const glm::quat& d, float step, double now, int base) noexcept;
  void record_flip(int j, const glm::quat& q, const glm::quat& d, float step, double now) noexcept;
  /// The ring frame `base` (-1: none) belongs to joint ju's current chain (no restart since).
  bool in_chain(std::size_t ju, int base) const noexcept { return base >= 0 && ring_.seq[static_cast<std::size_t>(base)] >= chain_seq_[ju]; }
  /// The child's step that undoes its parent's roll flip in the same frame.
  void follows_parent_flip(int j, const glm::quat& q, float step, double now) noexcept;
  /// The frozen run's bookkeeping (still_s_, ever_moved_, any_moving).
  void frozen_run(std::size_t ju, float step, double dt, double now, bool& any_moving) noexcept;
  /// ConfidenceConfig::continuity_scale of joint j (1 where it is not positive).
  float continuity_scale(std::size_t j) const noexcept { return config_.continuity_scale[j] > 0.f ? config_.continuity_scale[j] : 1.f; }
  /// One frame of a cue's hysteresis: active above `enter`, released once the score stayed
  /// below `exit` for release_s (`calm_s` counts that time, each frame with its step).
  void hysteresis(float score, float enter, float exit, double frame_dt, bool& active, float& calm_s) const noexcept {
    if (score > enter) {
      active = true;
      calm_s = 0.f;
    } else if (active) {
      if (score < exit) {
        calm_s += static_cast<float>(frame_dt);
        if (calm_s >= config_.release_s - kTimeSlack) active = false;
      } else {
        calm_s = 0.f;
      }
    }
  }

  Skeleton skeleton_;
  Limits limits_;
  CapsuleBody body_;
  ConfidenceConfig config_;
  std::array<bool, kMaxJoints> evaluated_{};
  std::array<bool, kMaxJoints> orients_limb_{};  ///< owns a limb capsule (setup)

  // history
  bool have_time_ = false;
  double prev_time_s_ = 0.0;
  std::array<bool, kMaxJoints> have_prev_{};
  std::array<glm::quat, kMaxJoints> prev_rotation_{};
  detail_confidence::MotionRing ring_;  ///< the recent frames: continuity's baseline
  std::array<detail_confidence::MotionRing::Joint, kMaxJoints> entries_{};  ///< this frame's, pushed after pass 1
  /// Per joint the ring sequence number where its derivative chain starts (a restart:
  /// the first frame, after missing, a gap or a resumption); older entries are not its.
  std::array<long long, kMaxJoints> chain_seq_{};
  std::array<float, kMaxJoints> latch_step_rad_{};  ///< size of the flip being held (0 = none)
  std::array<double, kMaxJoints> latch_until_s_{};
  std::array<glm::quat, kMaxJoints> latch_from_{};  ///< rotation before the flip
  std::array<glm::quat, kMaxJoints> flip_step_{};   ///< the last flip's step, conj(q_before) q_after
  std::array<float, kMaxJoints> flip_rad_{};        ///< its angle (0 = no flip recorded)
  std::array<bool, kMaxJoints> roll_flip_{};        ///< the step turned the bone about itself
  std::array<glm::quat, kMaxJoints> flip_twist_{};  ///< the step's twist about the bone axis
  std::array<glm::vec3, kMaxJoints> bone_axis_{};   ///< the bone axis in the joint's frame (setup)
  std::array<double, kMaxJoints> flip_at_s_{};      ///< when the last flip was recorded
  std::array<bool, kMaxJoints> follows_parent_{};   ///< the flip's step undid the parent's flip (global orientation kept)
  std::array<bool, kMaxJoints> was_confident_{};    ///< confident and judged in the previous frame
  std::array<double, kMaxJoints> flip_until_s_{};   ///< the record is forgotten then
  std::array<bool, kMaxJoints> frozen_active_{};    ///< the frozen rule fired in the previous frame
  std::array<bool, kMaxJoints> oscillating_{};      ///< the jitter test fired during this continuity run
  std::array<float, kMaxJoints> continuity_run_s_{};  ///< how long (s) the joint has been low by continuity
  std::array<float, kMaxJoints> shaken_run_s_{};      ///< how long (s) the joint has been low under a shaking parent
  std::array<bool, kMaxJoints> resumed_{};          ///< this frame's step was a resumption
  std::array<float, kMaxJoints> calm_s_{};          ///< how long (s) the joint has moved consistently (re-acquisition)
  std::array<float, kMaxJoints> speed_{};           ///< this frame's baseline speed (rad/s; 0 when not judged)
  std::array<bool, kMaxJoints> sudden_{};           ///< this frame's speed / acceleration tests fired
  std::array<bool, kMaxJoints> abrupt_{};           ///< the continuity run was started by them alone
  std::array<bool, kMaxJoints> have_prev_position_{};
  std::array<glm::vec3, kMaxJoints> prev_position_{};
  std::array<bool, kMaxJoints> ever_moved_{};
  std::array<bool, kMaxJoints> cut_moving_{};  ///< the step before the current run of repeats was motion
  std::array<float, kMaxJoints> still_s_{};  ///< how long (s) the joint has repeated its rotation exactly
  std::array<double, kMaxJoints> continuity_until_s_{};
  std::array<bool, kMaxJoints> range_active_{};
  // The convention gate (range_of_motion_convention_gated): first evaluated time, frames
  // evaluated, frames beyond the range, and whether the joint was found a convention.
  std::array<double, kMaxJoints> convention_since_s_{};
  std::array<int, kMaxJoints> convention_frames_{};
  std::array<int, kMaxJoints> convention_out_{};
  std::array<double, kMaxJoints> convention_out_s_{};  // time read beyond the range
  std::array<bool, kMaxJoints> convention_decided_{};  // the decision at the end of the wait made
  std::array<bool, kMaxJoints> convention_found_{};
  std::array<float, kMaxJoints> range_calm_s_{};
  std::array<bool, kMaxJoints> interference_active_{};
  std::array<float, kMaxJoints> interference_calm_s_{};
  std::array<bool, kMaxJoints> interference_under_fault_{};  ///< the active contact began while another cue held the joint low
  // scratch
  GlobalPose global_;       ///< this frame's forward kinematics (roll steps, interference)
  GlobalPose global_prev_;  ///< the previous frame's
  bool have_global_prev_ = false;
  std::array<bool, kMaxJoints> prev_missing_{};     ///< the previous frame's sensor state was missing
  std::array<glm::quat, kMaxJoints> roll_offset_{};  ///< the roll steps of the joint since its data began, composed
  std::array<bool, kMaxJoints> roll_step_{};          ///< this frame's step of the joint keeps every centre below it
  std::array<double, kMaxJoints> roll_step_at_s_{};   ///< when the joint's last roll step was
  /// The step prev -> q of joint j keeps every joint centre below j (ConfidenceConfig::roll_steps_keep_centres).
  bool keeps_centres(int j, const glm::quat& prev, const glm::quat& q, const Frame& frame) const noexcept;
  std::array<Contact, kMaxContacts> contacts_{};
  std::array<bool, kMaxJoints> unknown_{};
  std::array<float, kMaxJoints> blamed_{};
  std::array<bool, kMaxJoints> sensor_low_{};
};

// ---------------------------------------------------------------------------
// Implementation
// ---------------------------------------------------------------------------

inline const char* to_string(Label l) noexcept {
  switch (l) {
    case Label::confident: return "confident";
    case Label::low: return "low";
    case Label::missing: return "missing";
  }
  return "confident";
}

inline const char* to_string(Cue c) noexcept {
  switch (c) {
    case Cue::none: return "none";
    case Cue::sensor: return "sensor";
    case Cue::continuity: return "continuity";
    case Cue::range_of_motion: return "range_of_motion";
    case Cue::interference: return "interference";
    case Cue::hierarchy: return "hierarchy";
  }
  return "none";
}

namespace detail_confidence {
using math::rotation_vector;
template <class L, class = void>
struct has_hinge_bend : std::false_type {};
template <class L>
struct has_hinge_bend<L, std::void_t<decltype(std::declval<const L&>().hinge_bend_violation_rad(0, glm::quat()))>> : std::true_type {};
template <class L, class = void>
struct has_hinge_hyperextension : std::false_type {};
template <class L>
struct has_hinge_hyperextension<L, std::void_t<decltype(std::declval<const L&>().hinge_hyperextension_rad(0, glm::quat()))>>
    : std::true_type {};
template <class L>
float hinge_bend_violation(const L& limits, int j, const glm::quat& q) noexcept {
  if constexpr (has_hinge_bend<L>::value) {
    return limits.hinge_bend_violation_rad(j, q);
  } else {
    return limits.violation_rad(j, q);
  }
}
/// Limits::hinge_hyperextension_rad; a Limits type without it: hinge_bend_violation.
template <class L>
float hinge_hyperextension(const L& limits, int j, const glm::quat& q) noexcept {
  if constexpr (has_hinge_hyperextension<L>::value) {
    return limits.hinge_hyperextension_rad(j, q);
  } else {
    return hinge_bend_violation(limits, j, q);
  }
}
}  // namespace detail_confidence

template <class Limits>
JointConfidence<Limits>::JointConfidence(const Skeleton& skeleton, Limits limits, ConfidenceConfig config)
    : skeleton_(skeleton), limits_(std::move(limits)), body_(skeleton, config.body), config_(config) {
  setup();
}

template <class Limits>
JointConfidence<Limits>::JointConfidence(const Skeleton& skeleton, Limits limits, CapsuleBody body, ConfidenceConfig config)
    : skeleton_(skeleton), limits_(std::move(limits)), body_(std::move(body)), config_(config) {
  setup();
}

template <class Limits>
void JointConfidence<Limits>::setup() {
  const int n = skeleton_.joint_count();
  if constexpr (std::is_same<Limits, LimitTable>::value) {
    if (limits_.joint_count() != n)
      throw Error(skeleton_.name(), 0,
                  "JointConfidence: limit table has " + std::to_string(limits_.joint_count()) + " joints, skeleton " +
                      std::to_string(n));
  }
  for (int j = 0; j < n; ++j) {
    bool e = config_.evaluate[static_cast<std::size_t>(j)];
    if (config_.exclude_dataless_by_name && is_dataless_joint_name(skeleton_.joint_name(j))) e = false;
    if (config_.exclude_unobservable_leaves && skeleton_.children(j).empty() && !skeleton_.joint(j).has_end_site) e = false;
    evaluated_[static_cast<std::size_t>(j)] = e;
  }
  orients_limb_.fill(false);
  for (int j = 0; j < n; ++j) bone_axis_[static_cast<std::size_t>(j)] = bone_axis(skeleton_, j);
  for (int i = 0; i < body_.capsule_count(); ++i)
    if (!body_.is_trunk(i)) orients_limb_[static_cast<std::size_t>(body_.capsule(i).owner)] = true;
  ring_.setup();
  reset();
}

template <class Limits>
void JointConfidence<Limits>::reset() noexcept {
  have_global_prev_ = false;
  roll_step_.fill(false);
  roll_step_at_s_.fill(-std::numeric_limits<double>::infinity());
  prev_missing_.fill(false);
  roll_offset_.fill(math::identity());
  have_time_ = false;
  prev_time_s_ = 0.0;
  have_prev_.fill(false);
  ring_.clear();
  chain_seq_.fill(0);
  have_prev_position_.fill(false);
  latch_step_rad_.fill(0.f);
  latch_until_s_.fill(-1e300);
  flip_rad_.fill(0.f);
  roll_flip_.fill(false);
  was_confident_.fill(false);
  follows_parent_.fill(false);
  flip_at_s_.fill(-1e300);
  frozen_active_.fill(false);
  oscillating_.fill(false);
  abrupt_.fill(false);
  sudden_.fill(false);
  continuity_run_s_.fill(0.f);
  shaken_run_s_.fill(0.f);
  resumed_.fill(false);
  calm_s_.fill(0.f);
  ever_moved_.fill(false);
  cut_moving_.fill(false);
  still_s_.fill(0.f);
  continuity_until_s_.fill(-1e300);
  range_active_.fill(false);
  convention_since_s_.fill(0.0);
  convention_frames_.fill(0);
  convention_out_.fill(0);
  convention_out_s_.fill(0.0);
  convention_decided_.fill(false);
  convention_found_.fill(false);
  range_calm_s_.fill(0.f);
  interference_active_.fill(false);
  interference_calm_s_.fill(0.f);
  interference_under_fault_.fill(false);
}

template <class Limits>
float JointConfidence<Limits>::continuity(int j, const glm::quat& q, double now, double dt, bool judge_time, int base,
                                          bool sensor_back, RingEntry& entry, bool& any_moving) noexcept {
  const auto ju = static_cast<std::size_t>(j);
  entry = RingEntry{};
  entry.rotation = q;
  speed_[ju] = 0.f;
  sudden_[ju] = false;
  if (!have_prev_[ju] || !judge_time) {  // the first frame, after missing, or a gap: restart the chain
    chain_seq_[ju] = ring_.next_seq;
    // a roll flip cannot be followed across a gap or a clock glitch: judged afresh after it
    if (have_prev_[ju] && roll_flip_[ju]) latch_step_rad_[ju] = flip_rad_[ju] = 0.f;
    return 0.f;
  }
  const RingEntry& prev = ring_.at(ring_.back(0), j);
  // The single-frame step: flips, resumptions and frozen runs are events between two frames.
  const glm::quat d = glm::conjugate(prev_rotation_[ju]) * q;  // this frame's step, in the bone's frame
  const float step = glm::length(detail_confidence::rotation_vector(d));
  float cont = 0.f;
  if (resumption(ju, q, d, step, now, base, sensor_back)) {
    latch_step_rad_[ju] = 0.f;
    chain_seq_[ju] = ring_.next_seq;
  } else {
    entry.path_rad = prev.path_rad + static_cast<double>(step);
    cont = over_baseline(j, q, now, base, entry);
    flip_latch(j, q, d, step, now, base);
    if (latch_step_rad_[ju] > 0.f) cont = std::max(cont, 1.f);
    // A jump out of a fault the body saw (the range-of-motion or interference cue held the
    // joint in the previous frame) is as likely the tracker coming back: it fires and holds as
    // any jump, but the motion after it is judged from the new value on (the chain restarts),
    // so re-acquisition's calm starts at the next frame, not after the baselines spanning the
    // jump (eight frames at 120 fps). Not for a shaking joint or a latched flip.
    if (cont >= 1.f && sudden_[ju] && !oscillating_[ju] && latch_step_rad_[ju] <= 0.f && !was_confident_[ju] &&
        (range_active_[ju] || interference_active_[ju])) {
      chain_seq_[ju] = ring_.next_seq;
      entry.has_velocity = false;
      entry.reversals = 0;
    }
  }
  frozen_run(ju, step, dt, now, any_moving);
  return cont;
}

template <class Limits>
bool JointConfidence<Limits>::resumption(std::size_t ju, const glm::quat& q, const glm::quat& d, float step, double now, int base,
                                         bool sensor_back) noexcept {
  // RESUMPTION: the step that ends a fault already seen is the tracker coming back, not a
  // new jump -- (a) the step out of a frozen run (the stale value is replaced by the
  // current one), (b) the step that undoes a recorded flip (its composition with the
  // flip's step is within half the flip of no rotation; checked also after the latch
  // expired, so the undo of a long flip is not a new flip), (c) the first step the sensor
  // vouches for again after its own guess (the previous frame inferred or below
  // sensor_confidence_min, this one not): the measurement coming back. Such a step does not fire, ends any
  // hold, and restarts the derivative chain (the velocity across the step is the fault's,
  // not the motion's).
  const ConfidenceConfig& c = config_;
  bool& resumed = resumed_[ju];
  resumed = c.resume_after_faults && ((step >= c.frozen_epsilon_rad && frozen_active_[ju]) || sensor_back);
  if (flip_rad_[ju] > 0.f && now >= flip_until_s_[ju]) flip_rad_[ju] = 0.f;
  if (c.resume_after_faults && flip_rad_[ju] > 0.f) {
    // the undo in one step, or for a held roll flip (held until its undo) over the continuity
    // baseline too: a tracker turning the roll back over a few frames at a high rate (at 30 fps
    // the baseline is the single step)
    const auto undoes = [&](const glm::quat& u) { return math::angle(u) >= 0.5f * flip_rad_[ju] && math::angle(u * flip_step_[ju]) < 0.5f * flip_rad_[ju]; };
    const bool after_flip = latch_step_rad_[ju] > 0.f && roll_flip_[ju] && in_chain(ju, base) &&
                            ring_.time_s[static_cast<std::size_t>(base)] >= flip_at_s_[ju];  // a baseline after the flip
    const auto rolls_back = [&](const glm::quat& u) {  // an undo about the flip's own axis, as the flip was
      const glm::vec3 axis = detail_confidence::rotation_vector(flip_step_[ju]);
      const float len = glm::length(axis);
      return undoes(u) && len > 0.f && math::angle(math::swing_twist(u, axis / len).swing) < 0.25f * math::angle(u);
    };
    if (undoes(d) || (after_flip && rolls_back(glm::conjugate(ring_.at(base, static_cast<int>(ju)).rotation) * q))) {
      resumed = true;
      flip_rad_[ju] = 0.f;
    }
  }
  return resumed;
}

template <class Limits>
float JointConfidence<Limits>::over_baseline(int j, const glm::quat& q, double now, int base, RingEntry& entry) noexcept {
  // Speed and acceleration over the baseline (the frame continuity_baseline_s back, if
  // it belongs to this joint's chain).
  const ConfidenceConfig& c = config_;
  const auto ju = static_cast<std::size_t>(j);
  const RingEntry* b = in_chain(ju, base) ? &ring_.at(base, j) : nullptr;
  const double span = b ? now - ring_.time_s[static_cast<std::size_t>(base)] : 0.0;
  if (!(b && span >= c.min_dt_s && span <= c.max_dt_s)) return 0.f;
  const glm::vec3 w = detail_confidence::rotation_vector(glm::conjugate(b->rotation) * q) / static_cast<float>(span);
  const float speed = glm::length(w);
  const float scale = continuity_scale(ju);
  speed_[ju] = speed;
  float cont = b->has_velocity ? 0.f : speed / (c.speed_max_rad_s * scale);
  if (b->has_velocity) {
    acceleration(ju, w, speed, span, *b, cont);
    jitter(ju, w, speed, *b, entry, cont);
  }
  excess_path(ju, speed, span, *b, entry, cont);
  entry.velocity = w;
  entry.dt_s = static_cast<float>(span);
  entry.has_velocity = true;
  return cont;
}

template <class Limits>
void JointConfidence<Limits>::acceleration(std::size_t ju, const glm::vec3& w, float speed, double span, const RingEntry& b,
                                           float& cont) noexcept {
  const ConfidenceConfig& c = config_;
  const float scale = continuity_scale(ju);
  const double mean_dt = 0.5 * (span + static_cast<double>(b.dt_s));
  const float accel = glm::length(w - b.velocity) / static_cast<float>(mean_dt);
  cont = std::max(cont, accel / (c.accel_max_rad_s2 * scale));
  // a high speed counts when it was reached suddenly (a jump), not when a fast
  // swing got there smoothly (dance, kicks)
  if (accel >= c.speed_accel_min_rad_s2 * scale) cont = std::max(cont, speed / (c.speed_max_rad_s * scale));
  sudden_[ju] = cont >= 1.f;  // before the tests of motion patterns (jitter, excess path)
}

template <class Limits>
void JointConfidence<Limits>::jitter(std::size_t ju, const glm::vec3& w, float speed, const RingEntry& b, RingEntry& entry,
                                     float& cont) noexcept {
  // consecutive reversals of the baseline velocity, each above the jitter speed
  const ConfidenceConfig& c = config_;
  const float vmin = c.jitter_speed_min_rad_s * continuity_scale(ju);
  const glm::vec3& w0 = b.velocity;
  const bool reversal = speed > vmin && glm::length(w0) > vmin && glm::dot(w, w0) < 0.f;
  entry.reversals = reversal ? b.reversals + 1 : 0;
  if (c.jitter_reversals > 0 && entry.reversals >= c.jitter_reversals) {
    cont = std::max(cont, 1.f);
    oscillating_[ju] = true;
  }
}

template <class Limits>
void JointConfidence<Limits>::excess_path(std::size_t ju, float speed, double span, const RingEntry& b, const RingEntry& entry,
                                          float& cont) noexcept {
  // back and forth within the baseline (several frames of it at high rates): the path
  // of the single-frame steps beyond the net rotation, as a speed. Smooth motion goes
  // one way within 1/30 s (excess ~ 0; at 30 fps the baseline is one step, exactly 0),
  // a tracker shaking at the frame rate goes back and forth.
  const double excess = (entry.path_rad - b.path_rad - static_cast<double>(speed) * span) / span;
  if (excess >= static_cast<double>(config_.speed_max_rad_s * continuity_scale(ju))) {
    cont = std::max(cont, 1.f);
    oscillating_[ju] = true;
  }
}

template <class Limits>
void JointConfidence<Limits>::flip_latch(int j, const glm::quat& q, const glm::quat& d, float step, double now, int base) noexcept {
  // flips: held until the step back (or the latch's time limit)
  const auto ju = static_cast<std::size_t>(j);
  if (latch_step_rad_[ju] > 0.f &&
      (step >= 0.5f * latch_step_rad_[ju] || now >= latch_until_s_[ju] || math::geodesic_angle(q, latch_from_[ju]) < 0.5f * latch_step_rad_[ju])) {
    latch_step_rad_[ju] = 0.f;  // released (flipped back, or back where it was); this frame's step still counts
    // a roll flip's hold ended other than by its undo: remembered for flip_memory_s more
    if (roll_flip_[ju]) flip_until_s_[ju] = std::min(flip_until_s_[ju], now + static_cast<double>(config_.flip_memory_s));
  } else if (config_.jump_latch_rad > 0.f) {
    // only out of a trusted rotation: a large step out of a flagged one (garbage, a
    // fault) is as likely the tracker coming back; the speed test still flags it
    if (step >= config_.jump_latch_rad && was_confident_[ju]) {
      record_flip(j, q, d, step, now);
    } else if (config_.resume_after_faults && latch_step_rad_[ju] <= 0.f && in_chain(ju, base) && ring_.at(base, j).trusted &&
               !roll_step_[ju] && roll_step_at_s_[ju] < ring_.time_s[static_cast<std::size_t>(base)]) {
      // such a turn within the baseline (a flip ramped in over a few frames above 30 fps) out
      // of a trusted rotation is left to the speed test, which holds it, but remembered as a
      // flip is, so that its undo is a resumption, not a new flip of a trusted wrong roll (a
      // turn made of roll steps that keep every centre is left to that rule)
      const glm::quat db = glm::conjugate(ring_.at(base, j).rotation) * q;
      const float turn = math::angle(db);
      if (turn >= config_.jump_latch_rad) {
        flip_step_[ju] = db;
        flip_rad_[ju] = turn;
        roll_flip_[ju] = false;  // no hold to repair in place
        flip_at_s_[ju] = now;
        flip_until_s_[ju] = now + static_cast<double>(config_.flip_memory_s);
      }
    }
  }
}

template <class Limits>
void JointConfidence<Limits>::record_flip(int j, const glm::quat& q, const glm::quat& d, float step, double now) noexcept {
  const ConfidenceConfig& c = config_;
  const auto ju = static_cast<std::size_t>(j);
  latch_step_rad_[ju] = step;
  latch_from_[ju] = prev_rotation_[ju];
  flip_step_[ju] = d;
  flip_rad_[ju] = step;
  // A ROLL FLIP (the step turns the bone about itself, where it points stays: its swing
  // about the bone axis under a quarter of the step) is the tracker's classic twist
  // error: held until its undo, as long as it is remembered, and repairable in place
  // (ConfidenceLabels::flipped). Any other jump this large is held for jump_latch_max_s.
  // Recorded only out of a trusted rotation (flip_latch).
  const math::SwingTwist st = math::swing_twist(d, bone_axis_[ju]);
  roll_flip_[ju] = math::angle(st.swing) < 0.25f * step;
  flip_twist_[ju] = st.twist;
  flip_at_s_[ju] = now;
  follows_parent_flip(j, q, step, now);
  // A roll flip is no motion (no limb rolls that fast) and tells which roll the tracker
  // reports in: held, and remembered, until it is undone (resumption) or the joint is
  // lost, however long the person moves on meanwhile.
  // Another jump's record outlives its latch (an undo after it still is an undo) but not
  // for ever: state older than that must not change labels (a garbage step would otherwise
  // turn some unrelated step seconds later into a "resumption";
  // tests/test_pipeline_abuse.cpp checks recovery within 30 frames).
  constexpr double kUntilUndone = std::numeric_limits<double>::infinity();
  latch_until_s_[ju] = roll_flip_[ju] ? kUntilUndone : now + static_cast<double>(c.jump_latch_max_s);
  flip_until_s_[ju] = roll_flip_[ju] ? kUntilUndone : now + static_cast<double>(c.flip_memory_s);
}

template <class Limits>
void JointConfidence<Limits>::follows_parent_flip(int j, const glm::quat& q, float step, double now) noexcept {
  // A tracker that flips a bone's roll in its GLOBAL orientation turns the child's local
  // rotation the other way in the same frame (the child's global orientation stays):
  // such a step follows the parent's flip, and is repaired with it.
  const auto ju = static_cast<std::size_t>(j);
  const int p = skeleton_.parent(j);
  follows_parent_[ju] = false;
  if (p >= 0 && roll_flip_[static_cast<std::size_t>(p)] && flip_at_s_[static_cast<std::size_t>(p)] == now &&
      latch_step_rad_[static_cast<std::size_t>(p)] > 0.f) {
    const auto pu = static_cast<std::size_t>(p);
    const glm::quat before = latch_from_[pu] * prev_rotation_[ju], after = latch_from_[pu] * flip_step_[pu] * q;
    follows_parent_[ju] = math::geodesic_angle(before, after) < 0.25f * step;
    roll_flip_[ju] = roll_flip_[ju] || follows_parent_[ju];
  }
}

template <class Limits>
void JointConfidence<Limits>::frozen_run(std::size_t ju, float step, double dt, double now, bool& any_moving) noexcept {
  // frozen: exact repeats right after the joint moved (judged in frozen_cue, once the whole
  // frame is known: a frame where nothing moves is a still scene)
  if (step < config_.frozen_epsilon_rad) {
    still_s_[ju] += static_cast<float>(dt);
  } else {
    still_s_[ju] = 0.f;
    if (step > kMovingStep_rad) {
      ever_moved_[ju] = true;
      any_moving = true;
    }
    // a stale value cuts a moving joint; one that came to rest before it repeats is still, and
    // so is one whose last step was a fault's edge, not motion: a flip latched at this step,
    // its undo, the sensor's guess ending (the catch-up out of a frozen run is the motion the
    // stale value missed)
    const bool flip_step = latch_step_rad_[ju] > 0.f && flip_at_s_[ju] == now;
    const bool fault_edge = flip_step || (resumed_[ju] && !frozen_active_[ju]);
    cut_moving_[ju] = static_cast<double>(step) > kMovingSpeed_rad_s * dt && !fault_edge;
  }
}

template <class Limits>
void JointConfidence<Limits>::evaluate(const Frame& frame, ConfidenceLabels& out) noexcept {
  const int n = skeleton_.joint_count();
  POSEGRAFT_ASSERT(frame.joint_count() == n, "frame and skeleton joint counts differ");
  out.joint_count = n;
  const FrameTime t = frame_time(frame);  // the time step, and continuity's baseline slot
  bool any_moving = false;
  const bool need_fk = config_.roll_steps_keep_centres || (config_.interference_enabled && body_.capsule_count() > 0);
  if (need_fk) forward_kinematics(skeleton_, frame.pose, global_);
  // pass 1: the cues of each joint alone (sensor, continuity, range of motion)
  for (int j = 0; j < n; ++j) joint_cues(j, frame, t, out, any_moving);
  // frozen joints (once the whole frame is known), the continuity hold, the labels
  for (int j = 0; j < n; ++j)
    if (out.label[static_cast<std::size_t>(j)] != Label::missing && evaluated_[static_cast<std::size_t>(j)])
      decide_joint(j, t, any_moving, out);
  ring_.push(t.now, entries_, n);
  prev_time_s_ = frame.time_s;
  have_time_ = true;
  interference_cue(t.frame_dt, out);  // pass 2: the body's capsules
  hierarchy_cue(out, t.frame_dt);            // pass 3: parents before children
  remember_trusted(out);
  if (need_fk) {
    global_prev_ = global_;
    have_global_prev_ = true;
    for (int j = 0; j < n; ++j) prev_missing_[static_cast<std::size_t>(j)] = frame.state[static_cast<std::size_t>(j)] == JointState::missing;
  }
}

template <class Limits>
typename JointConfidence<Limits>::FrameTime JointConfidence<Limits>::frame_time(const Frame& frame) noexcept {
  const ConfidenceConfig& c = config_;
  FrameTime t;
  if (have_time_) {
    t.dt = frame.time_s - prev_time_s_;
    t.judge_time = t.dt >= c.min_dt_s && t.dt <= c.max_dt_s;
    // The clock went back (a sensor clock glitch): a hold or flip latch set on the old
    // clock would otherwise last as long as the jump (found by tests/test_pipeline_abuse.cpp).
    if (t.dt < 0.0)
      for (int j = 0; j < skeleton_.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        continuity_until_s_[ju] = std::min(continuity_until_s_[ju], frame.time_s + static_cast<double>(c.continuity_hold_s));
        latch_until_s_[ju] = std::min(latch_until_s_[ju], frame.time_s + static_cast<double>(c.jump_latch_max_s));
        flip_until_s_[ju] = std::min(flip_until_s_[ju], frame.time_s + static_cast<double>(c.flip_memory_s));
      }
  }
  t.now = frame.time_s;
  // This frame's duration for the cues' time counters (hysteresis, frozen runs): its step,
  // at most max_dt_s; nothing for the first frame or a clock that went back.
  t.frame_dt = t.judge_time ? t.dt : have_time_ && t.dt > c.max_dt_s ? c.max_dt_s : 0.0;
  t.base = ring_.base(t.now, c.continuity_baseline_s);
  return t;
}

template <class Limits>
void JointConfidence<Limits>::joint_cues(int j, const Frame& frame, const FrameTime& t, ConfidenceLabels& out, bool& any_moving) noexcept {
  const auto ju = static_cast<std::size_t>(j);
  const JointState state = frame.state[ju];
  const float given = frame.confidence[ju];
  clear_labels(ju, out);
  roll_step_[ju] = false;
  out.sensor[ju] = given >= 0.f ? given : (state == JointState::tracked ? 1.f : state == JointState::inferred ? 0.5f : 0.f);
  const int p = skeleton_.parent(j);
  unknown_[ju] = state == JointState::missing || (p >= 0 && unknown_[static_cast<std::size_t>(p)]);
  if (state == JointState::missing) {
    out.label[ju] = Label::missing;
    out.decided_by[ju] = Cue::sensor;
    forget(ju);  // the value is meaningless: restart the history
    return;
  }
  const bool sensor_was_low = sensor_low_[ju];  // the previous frame's
  sensor_low_[ju] = false;
  if (!evaluated_[ju]) return;
  const glm::quat q = math::normalize_or_identity(frame.pose.local_rotations[ju]);
  const bool sensor_low = sensor_cue(state, given);
  out.continuity[ju] = continuity_cue(j, q, frame, t, sensor_was_low && !sensor_low, any_moving);
  const float rom = range_of_motion_cue(j, q, t);
  out.range_of_motion[ju] = rom;
  hysteresis(rom, config_.range_enter_rad, config_.range_exit_rad, t.frame_dt, range_active_[ju], range_calm_s_[ju]);
  sensor_low_[ju] = sensor_low;
}

template <class Limits>
void JointConfidence<Limits>::clear_labels(std::size_t ju, ConfidenceLabels& out) const noexcept {
  out.continuity[ju] = 0.f;
  out.range_of_motion[ju] = 0.f;
  out.interference[ju] = 0.f;
  out.label[ju] = Label::confident;
  out.decided_by[ju] = Cue::none;
  out.evaluated[ju] = evaluated_[ju];
  out.noisy[ju] = false;
  out.flipped[ju] = false;
  out.abrupt[ju] = false;
  out.unflip[ju] = math::identity();
  out.unflip_left[ju] = math::identity();
}

template <class Limits>
void JointConfidence<Limits>::forget(std::size_t ju) noexcept {
  roll_offset_[ju] = math::identity();
  have_prev_[ju] = false;
  have_prev_position_[ju] = false;
  latch_step_rad_[ju] = 0.f;
  flip_rad_[ju] = 0.f;
  frozen_active_[ju] = false;
  oscillating_[ju] = false;
  abrupt_[ju] = false;
  continuity_run_s_[ju] = 0.f;
  shaken_run_s_[ju] = 0.f;
  still_s_[ju] = 0.f;
  cut_moving_[ju] = false;  // coming back from missing is a fault's edge, not motion (frozen_run)
  sensor_low_[ju] = false;
  calm_s_[ju] = 0.f;
  range_active_[ju] = false;
  interference_active_[ju] = false;
  interference_under_fault_[ju] = false;
}

template <class Limits>
float JointConfidence<Limits>::continuity_cue(int j, const glm::quat& q, const Frame& frame, const FrameTime& t, bool sensor_back,
                                              bool& any_moving) noexcept {
  const ConfidenceConfig& c = config_;
  const auto ju = static_cast<std::size_t>(j);
  // A roll step (roll_steps_keep_centres): a step of at least half the flip latch, or one the
  // speed / acceleration tests fire on, that turns the bone about itself (its swing under a
  // quarter of the step) or undoes its parent's roll step of this frame (the child turned
  // back), and keeps every centre below. Judged before continuity(), so that flip_latch
  // sees it, and for the abrupt steps after it; composed into the joint's roll offset (its
  // hinge child is judged with it undone too).
  const bool judge_roll = c.roll_steps_keep_centres && have_global_prev_ && have_prev_[ju] && t.judge_time;
  const glm::quat d = math::normalize_or_identity(glm::conjugate(prev_rotation_[ju]) * q);
  auto roll_step = [&] {
    const int p = skeleton_.parent(j);
    return ((p >= 0 && roll_step_[static_cast<std::size_t>(p)]) ||
            math::angle(math::swing_twist(d, bone_axis_[ju]).swing) < 0.25f * math::angle(d)) &&
           keeps_centres(j, prev_rotation_[ju], q, frame);
  };
  roll_step_[ju] = judge_roll && math::angle(d) >= 0.5f * c.jump_latch_rad && roll_step();
  float cont = continuity(j, q, t.now, t.dt, t.judge_time, t.base, sensor_back, entries_[ju], any_moving);
  if (judge_roll) {
    const bool abrupt = cont >= 1.f && sudden_[ju] && !oscillating_[ju] && latch_step_rad_[ju] <= 0.f;
    if (abrupt && !roll_step_[ju]) roll_step_[ju] = roll_step();
    if (roll_step_[ju]) {
      roll_step_at_s_[ju] = t.now;
      cut_moving_[ju] = false;  // a roll step is a fault's edge, not motion (frozen_run)
      const glm::quat& roll = d;
      roll_offset_[ju] = math::normalize_or_identity(roll_offset_[ju] * roll);
      // below the flip latch, the roll so far remembered as a flip is: its undo (in one step)
      // is a resumption even where the limb no longer shows the roll then (straightened)
      if (latch_step_rad_[ju] <= 0.f && c.resume_after_faults) {
        flip_step_[ju] = roll_offset_[ju];
        flip_rad_[ju] = math::angle(roll_offset_[ju]) >= 0.5f * c.jump_latch_rad ? math::angle(roll_offset_[ju]) : 0.f;
        flip_until_s_[ju] = t.now + static_cast<double>(c.flip_memory_s);
        flip_at_s_[ju] = t.now;
      }
      // the joint's recent frames re-expressed in the new roll, so that no baseline spans the
      // step; this frame continues the motion before it
      for (int k = 0; k < ring_.count; ++k) {
        RingEntry& e = ring_.at(ring_.back(k), j);
        e.rotation = e.rotation * roll;
        e.velocity = glm::conjugate(roll) * e.velocity;
      }
      if (ring_.count > 0) {
        const RingEntry& last = ring_.at(ring_.back(0), j);
        RingEntry& entry = entries_[ju];
        entry.velocity = last.velocity;
        entry.dt_s = last.dt_s;
        entry.has_velocity = last.has_velocity;
        entry.path_rad = last.path_rad;
        entry.reversals = 0;
      }
      if (abrupt) {
        cont = std::nextafter(1.f, 0.f);
        sudden_[ju] = false;
      }
    }
  }
  if (c.position_speed_max_m_s > 0.f && frame.has_positions && have_prev_[ju] && t.judge_time && have_prev_position_[ju]) {
    const float v = glm::length(frame.position_m[ju] - prev_position_[ju]) / static_cast<float>(t.dt);
    cont = std::max(cont, v / c.position_speed_max_m_s);
  }
  if (frame.has_positions) {
    prev_position_[ju] = frame.position_m[ju];
    have_prev_position_[ju] = true;
  }
  prev_rotation_[ju] = q;
  have_prev_[ju] = true;
  return cont;
}

template <class Limits>
float JointConfidence<Limits>::range_of_motion_cue(int j, const glm::quat& q, const FrameTime& t) noexcept {
  const ConfidenceConfig& c = config_;
  const auto ju = static_cast<std::size_t>(j);
  const bool judged = c.range_of_motion_enabled && c.range_of_motion_joints[ju];
  auto score = [&](const glm::quat& r) {
    return c.range_of_motion_hinge_bend_only
               ? (c.range_of_motion_hyperextension_only[ju] ? detail_confidence::hinge_hyperextension(limits_, j, r)
                                                        : detail_confidence::hinge_bend_violation(limits_, j, r))
               : limits_.violation_rad(j, r);
  };
  float rom = judged ? score(q) : 0.f;
  // below a joint whose roll steps changed its roll, the same centres read in the roll before them too
  const int p = skeleton_.parent(j);
  if (rom > 0.f && c.range_of_motion_hinge_bend_only && p >= 0 && math::angle(roll_offset_[static_cast<std::size_t>(p)]) > 1e-3f)
    rom = std::min(rom, score(roll_offset_[static_cast<std::size_t>(p)] * q));
  if (judged && c.range_of_motion_convention_gated[ju] && convention_gate(ju, rom, t.now, t.frame_dt)) rom = 0.f;
  return rom;
}

template <class Limits>
bool JointConfidence<Limits>::convention_gate(std::size_t ju, float rom, double now, double frame_dt) noexcept {
  // true: not judged (still waiting, or the joint was found to follow another convention)
  const ConfidenceConfig& c = config_;
  if (convention_frames_[ju]++ == 0) convention_since_s_[ju] = now;
  if (rom > c.range_enter_rad) {
    ++convention_out_[ju];
    convention_out_s_[ju] += frame_dt;
  }
  const bool waited = now - convention_since_s_[ju] >= static_cast<double>(c.range_convention_wait_s) - 1e-9;
  if (waited && !convention_found_[ju]) {
    // a convention shows from the recording's start: decided at the end of the wait;
    // later only after longer out of range than a fault lasts
    const bool often = static_cast<float>(convention_out_[ju]) >= c.range_convention_share * static_cast<float>(convention_frames_[ju]);
    const bool long_out = convention_out_s_[ju] >= static_cast<double>(c.range_convention_late_s) - static_cast<double>(kTimeSlack);
    convention_found_[ju] = often && (!convention_decided_[ju] || long_out);
    convention_decided_[ju] = true;
  }
  return !waited || convention_found_[ju];
}

template <class Limits>
void JointConfidence<Limits>::decide_joint(int j, const FrameTime& t, bool any_moving, ConfidenceLabels& out) noexcept {
  const auto ju = static_cast<std::size_t>(j);
  float& cont = out.continuity[ju];
  frozen_cue(ju, t.frame_dt, any_moving, cont);
  if (!config_.continuity_enabled) cont = 0.f;
  const bool cont_fire = continuity_hold(ju, cont, t);
  if (sensor_low_[ju]) {
    out.label[ju] = Label::low;
    out.decided_by[ju] = Cue::sensor;
  } else if (cont_fire) {
    out.label[ju] = Label::low;
    out.decided_by[ju] = Cue::continuity;
    out.noisy[ju] = oscillating_[ju];
    out.abrupt[ju] = abrupt_[ju];
  } else if (range_active_[ju]) {
    out.label[ju] = Label::low;
    out.decided_by[ju] = Cue::range_of_motion;
  }
  if (cont_fire && latch_step_rad_[ju] > 0.f && flip_rad_[ju] > 0.f && roll_flip_[ju]) flip_repair(j, out);
}

template <class Limits>
void JointConfidence<Limits>::frozen_cue(std::size_t ju, double frame_dt, bool any_moving, float& cont) noexcept {
  // the repeats span their steps plus this frame's own
  const ConfidenceConfig& c = config_;
  frozen_active_[ju] = c.frozen_s > 0.f && any_moving && ever_moved_[ju] && cut_moving_[ju] && still_s_[ju] > 0.f &&
                       still_s_[ju] + static_cast<float>(frame_dt) >= c.frozen_s - kTimeSlack;
  if (frozen_active_[ju]) {
    cont = std::max(cont, 1.f);
    oscillating_[ju] = false;
  }
}

template <class Limits>
bool JointConfidence<Limits>::continuity_hold(std::size_t ju, float cont, const FrameTime& t) noexcept {
  const ConfidenceConfig& c = config_;
  if (cont >= 1.f) continuity_until_s_[ju] = t.now + static_cast<double>(c.continuity_hold_s);
  // RE-ACQUISITION: the hold ends once the joint's own motion has been consistent for
  // release_s: it guards the frames right after a jump, not a joint that moves plausibly
  // again. Consistent: a score below half the threshold, and for a shaking joint (whose
  // random steps score low on some frames) a speed no reversal counts at.
  const float vmin = c.jitter_speed_min_rad_s * continuity_scale(ju);
  const bool consistent = cont < 0.5f && (!oscillating_[ju] || speed_[ju] <= vmin);
  calm_s_[ju] = consistent ? calm_s_[ju] + static_cast<float>(t.frame_dt) : 0.f;
  if (calm_s_[ju] >= c.release_s - kTimeSlack) continuity_until_s_[ju] = -1e300;
  // a resumption ends the hold, but a low label lasts at least release_s (no flicker, as
  // for the other cues' hysteresis)
  float& run = continuity_run_s_[ju];
  if (resumed_[ju] && run >= c.release_s - kTimeSlack) continuity_until_s_[ju] = -1e300;
  resumed_[ju] = false;
  const bool cont_fire = cont >= 1.f || t.now < continuity_until_s_[ju] - 1e-9 || (run > 0.f && run < c.release_s - kTimeSlack);
  // the first flagged frame counts with at least a nominal step, so a run always ends
  run = cont_fire ? run + std::max(static_cast<float>(t.frame_dt), run > 0.f ? 0.f : kTimeSlack) : 0.f;
  if (!cont_fire || latch_step_rad_[ju] > 0.f) oscillating_[ju] = false;  // a flip leaves the motion: not noise around it
  // abrupt: low only because the speed / acceleration tests fired (no flip, freeze or
  // shaking), a move faster than expected whose measurement may well be right
  if (cont >= 1.f) abrupt_[ju] = sudden_[ju] && !oscillating_[ju] && latch_step_rad_[ju] <= 0.f && !frozen_active_[ju];
  if (!cont_fire) abrupt_[ju] = false;
  return cont_fire;
}

template <class Limits>
bool JointConfidence<Limits>::keeps_centres(int j, const glm::quat& prev, const glm::quat& q, const Frame& frame) const noexcept {
  // The joint centres (and end sites) below j relative to j, in the root's frame, now and
  // before; and before, moved by j's step alone. A roll step moves them by less than a
  // quarter of that (the children turned back by as much); motion moves them with it.
  constexpr double kShare = 0.25;
  constexpr double kSeen = 0.1;  // the roll must show: see below
  const int p = skeleton_.parent(j);
  if (p < 0) return false;
  const auto ju = static_cast<std::size_t>(j);
  const glm::quat root_now = glm::conjugate(global_.rotations[0]), root_prev = glm::conjugate(global_prev_.rotations[0]);
  const glm::quat parent = root_prev * global_prev_.rotations[static_cast<std::size_t>(p)];
  const glm::quat step = parent * q * glm::conjugate(prev) * glm::conjugate(parent);  // j's step, root frame
  double moved = 0.0, alone = 0.0, reach = 0.0;
  for (int k = j + 1; k < skeleton_.joint_count(); ++k) {
    int a = skeleton_.parent(k);
    while (a > j) a = skeleton_.parent(a);
    if (a != j) continue;
    const auto ku = static_cast<std::size_t>(k);
    if (frame.state[ku] == JointState::missing || prev_missing_[ku]) return false;  // its place is unknown
    for (int end = 0; end < 2; ++end) {
      const glm::vec3& now = end ? global_.end_positions_m[ku] : global_.positions_m[ku];
      const glm::vec3& before = end ? global_prev_.end_positions_m[ku] : global_prev_.positions_m[ku];
      const glm::vec3 r_now = root_now * (now - global_.positions_m[ju]);
      const glm::vec3 r_before = root_prev * (before - global_prev_.positions_m[ju]);
      moved += static_cast<double>(glm::length(r_now - r_before));
      alone += static_cast<double>(glm::length(step * r_before - r_before));
      reach += static_cast<double>(glm::length(r_before));
    }
  }
  // The step alone must move the subtree by at least a tenth of what a turn of that angle
  // about an axis across it would (its chord times the reach): a subtree that lies along the
  // step's axis (a foot below an ankle rolled about it, a nearly straight limb) shows
  // nothing either way and is judged as any step. NaN: never a roll step.
  const double chord = 2.0 * std::sin(0.5 * static_cast<double>(math::angle(step)));
  return alone >= kSeen * chord * reach && alone > 0.0 && moved < kShare * alone;
}

template <class Limits>
void JointConfidence<Limits>::flip_repair(int j, ConfidenceLabels& out) const noexcept {
  // its own roll turned back (right), or its parent's flip undone (left: the true local
  // rotation is the parent's flip times the measured one)
  const auto ju = static_cast<std::size_t>(j);
  out.flipped[ju] = true;
  const int p = skeleton_.parent(j);
  if (follows_parent_[ju] && p >= 0 && out.flipped[static_cast<std::size_t>(p)]) {
    out.unflip_left[ju] = flip_twist_[static_cast<std::size_t>(p)];
  } else {
    out.unflip[ju] = glm::conjugate(flip_twist_[ju]);
  }
}

template <class Limits>
void JointConfidence<Limits>::interference_cue(double frame_dt, ConfidenceLabels& out) noexcept {
  const ConfidenceConfig& c = config_;
  blamed_.fill(0.f);
  if (c.interference_enabled && body_.capsule_count() > 0) {  // global_: this frame's (evaluate)
    const int count = body_.contacts(global_, contacts_.data(), kMaxContacts);
    blame_crossed_legs();
    blame_contacts(count, out);
  }
  for (int j = 0; j < skeleton_.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    if (out.label[ju] == Label::missing || !evaluated_[ju]) continue;
    const float depth = blamed_[ju];
    out.interference[ju] = depth;
    // A contact that began while another cue held the joint low is that fault's as much as the
    // body's: once the joint is confident otherwise, it holds only while deeper than the entry
    // depth (a clean pose in the hysteresis band after a fault is not kept low for as long as
    // it stays there).
    const bool was_active = interference_active_[ju];
    const bool otherwise_confident = out.label[ju] == Label::confident;
    const float exit = interference_under_fault_[ju] && otherwise_confident ? c.interference_enter_m : c.interference_exit_m;
    hysteresis(depth, c.interference_enter_m, exit, frame_dt, interference_active_[ju], interference_calm_s_[ju]);
    if (interference_active_[ju] && !was_active) interference_under_fault_[ju] = !otherwise_confident;
    if (!interference_active_[ju]) interference_under_fault_[ju] = false;
    if (interference_active_[ju] && out.label[ju] == Label::confident) {
      out.label[ju] = Label::low;
      out.decided_by[ju] = Cue::interference;
    }
  }
}

template <class Limits>
void JointConfidence<Limits>::blame(int joint, float depth) noexcept {
  int k = joint;
  for (int step = 0; k >= 0 && step <= config_.interference_blame_ancestors; ++step) {
    // the trunk is never blamed, and the blame climbs only through joints that orient
    // a limb bone (not a pelvis or clavicle offset such as CMU's lButtock / lCollar)
    if (skeleton_.mirror(k) == k || (step > 0 && !orients_limb_[static_cast<std::size_t>(k)])) break;
    float& v = blamed_[static_cast<std::size_t>(k)];
    v = std::max(v, depth);
    k = skeleton_.parent(k);
  }
}

template <class Limits>
void JointConfidence<Limits>::blame_crossed_legs() noexcept {
  const ConfidenceConfig& c = config_;
  if (!(c.legs_crossed_rad > 0.f && body_.thigh_capsule(true) >= 0 && body_.thigh_capsule(false) >= 0)) return;
  const int tl = body_.capsule(body_.thigh_capsule(true)).owner, tr = body_.capsule(body_.thigh_capsule(false)).owner;
  if (unknown_[static_cast<std::size_t>(tl)] || unknown_[static_cast<std::size_t>(tr)]) return;
  const float crossed = body_.legs_crossed_rad(global_);
  if (crossed > 0.f) {
    const float score = c.interference_enter_m * crossed / c.legs_crossed_rad;
    blame(tl, score);
    blame(tr, score);
  }
}

template <class Limits>
void JointConfidence<Limits>::blame_contacts(int count, const ConfidenceLabels& out) noexcept {
  // a limb inside the trunk is blamed; of two limbs, the one another cue already doubts
  // (both when neither or both are)
  const ConfidenceConfig& c = config_;
  const auto evidence = [&](int joint) {
    const auto u = static_cast<std::size_t>(joint);
    return out.continuity[u] >= 0.5f || out.range_of_motion[u] >= 0.5f * c.range_enter_rad || out.label[u] != Label::confident;
  };
  for (int i = 0; i < count; ++i) {
    const Contact& ct = contacts_[static_cast<std::size_t>(i)];
    const Capsule& a = body_.capsule(ct.a);
    const Capsule& b = body_.capsule(ct.b);
    if (unknown_[static_cast<std::size_t>(a.owner)] || unknown_[static_cast<std::size_t>(b.owner)]) continue;
    const bool ta = body_.is_trunk(ct.a), tb = body_.is_trunk(ct.b);
    if (ta && tb) continue;
    if (ta || tb) {
      blame(ta ? b.owner : a.owner, ct.depth_m);
      continue;
    }
    const bool ea = evidence(a.owner), eb = evidence(b.owner);
    if (ea && !eb) blame(a.owner, ct.depth_m);
    else if (eb && !ea) blame(b.owner, ct.depth_m);
    else {
      blame(a.owner, ct.depth_m);
      blame(b.owner, ct.depth_m);
    }
  }
}

template <class Limits>
void JointConfidence<Limits>::hierarchy_cue(ConfidenceLabels& out, double frame_dt) noexcept {
  // one forward loop: parents come first. A joint that is not evaluated (no data: a CMU
  // finger, an eye) is not labelled by it: nothing of it is measured to doubt, and it keeps
  // its rotation either way; the rule passes through it to evaluated joints below.
  const ConfidenceConfig& c = config_;
  std::array<bool, kMaxJoints>& under = out.replaced_with_parent;  // not evaluated, below an untrusted joint
  under.fill(false);
  if (!c.propagate_to_children) return;
  for (int j = 1; j < skeleton_.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int p = skeleton_.parent(j);
    const auto pu = static_cast<std::size_t>(p);
    if (p == 0 && !c.propagate_from_root) continue;
    if (p != 0 && skeleton_.mirror(p) == p && !c.propagate_from_trunk) continue;
    // a parent turns noisy only after a few shaking frames, and may stop shaking before its
    // flag ends: a label taken from a shaking parent lasts release_s, as every cue's (no
    // flicker). The run counts every frame the joint is low from then on, by any cue: a joint
    // that has been low for release_s already is not held longer.
    float& shaken = shaken_run_s_[ju];
    const bool shaking = out.label[pu] == Label::low && out.decided_by[pu] == Cue::continuity && out.noisy[pu];
    const bool held = shaken > 0.f && shaken < c.release_s - kTimeSlack;
    const bool low_itself = out.label[ju] != Label::confident;
    shaken = shaking || held || (low_itself && shaken > 0.f) ? shaken + std::max(static_cast<float>(frame_dt), shaken > 0.f ? 0.f : kTimeSlack) : 0.f;
    const bool below = (out.label[pu] != Label::confident || under[pu]) &&
                       (c.propagate_from_rotation_cues || !own_rotation_only(out, pu));
    if (!below && !held) continue;
    if (!evaluated_[ju]) {
      under[ju] = true;
    } else if (out.label[ju] == Label::confident) {
      out.label[ju] = Label::low;
      out.decided_by[ju] = Cue::hierarchy;
    }
  }
}

template <class Limits>
void JointConfidence<Limits>::remember_trusted(const ConfidenceLabels& out) noexcept {
  // trusted: confident, and judged (its chain did not restart here: not the frame after a
  // gap, a clock glitch or missing data, which no cue could check)
  for (int j = 0; j < skeleton_.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    was_confident_[ju] = out.label[ju] == Label::confident && chain_seq_[ju] < ring_.next_seq - 1;
    if (ring_.count > 0) ring_.at(ring_.back(0), j).trusted = was_confident_[ju];
  }
}

}  // namespace posegraft
