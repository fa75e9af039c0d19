// JointConfidence: each cue on constructed cases with their mirror images, hysteresis,
// sensor states, time steps, excluded joints, no allocation per frame; clean CMU motion
// (false flags per file) and injected faults (recall per fault type and per cue).
// The replaced operator new/delete below pair malloc with free on purpose; GCC cannot
// see that through inlining and warns about every delete expression.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

#include "confidence_data.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <map>
#include <new>

#include "allocation_counter.hpp"

namespace {
using test_support::g_allocations;
using test_support::g_counting;
}  // namespace

using namespace posegraft;
using namespace confidence_test;

namespace {

constexpr float kDeg = math::kPi / 180.f;

Skeleton cmu_skeleton() { return io::read_bvh(sample_cmu_dir() + "/07_01.bvh").motion.skeleton; }
std::vector<Skeleton> all_skeletons() { return {cmu_skeleton(), layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}; }

const eval::Limb* limb_of(const std::vector<eval::Limb>& limbs, bool leg, bool left) {
  for (const eval::Limb& l : limbs)
    if (l.leg == leg && l.left == left) return &l;
  return nullptr;
}

std::vector<Frame> mirrored(const Skeleton& s, std::vector<Frame> frames) {
  for (Frame& f : frames) {
    const Pose p = mirror_pose(s, f.pose);
    std::array<JointState, kMaxJoints> st = f.state;
    std::array<float, kMaxJoints> conf = f.confidence;
    f.pose = p;
    for (int j = 0; j < s.joint_count(); ++j) {
      f.state[static_cast<std::size_t>(s.mirror(j))] = st[static_cast<std::size_t>(j)];
      f.confidence[static_cast<std::size_t>(s.mirror(j))] = conf[static_cast<std::size_t>(j)];
    }
  }
  return frames;
}

std::vector<ConfidenceLabels> run(JointConfidence<>& jc, const std::vector<Frame>& frames) { return run_labels(jc, frames); }

bool is_descendant(const Skeleton& s, int j, int a) {
  for (int k = s.parent(j); k >= 0; k = s.parent(k))
    if (k == a) return true;
  return false;
}

/// Checks that `joint` is low, decided by `cue`, at frame `t`, and its descendants (here all
/// moving cleanly): low (by hierarchy, or their own cue: an elbow in the chest) below a sensor report, interference or a shaking joint;
/// below a joint low for its own rotation alone (a jump, flip or freeze, a range violation)
/// confident, unless `rotation_cues_propagate` (ConfidenceConfig::propagate_from_rotation_cues).
void check_flagged(const Skeleton& s, const ConfidenceLabels& l, int joint, Cue cue, bool rotation_cues_propagate = false) {
  const auto ju = static_cast<std::size_t>(joint);
  INFO(s.name() << " " << s.joint_name(joint) << ": " << to_string(l.label[ju]) << " by " << to_string(l.decided_by[ju]));
  CHECK(l.label[ju] == Label::low);
  CHECK(l.decided_by[ju] == cue);
  const bool own_rotation = (cue == Cue::continuity && !l.noisy[ju]) || cue == Cue::range_of_motion;
  const bool follow = !own_rotation || rotation_cues_propagate;
  for (int k = 0; k < s.joint_count(); ++k)
    if (is_descendant(s, k, joint)) {
      const auto ku = static_cast<std::size_t>(k);
      INFO("child " << s.joint_name(k));
      // a joint without data (a CMU finger) is not judged: the hierarchy leaves its label
      const bool flagged = follow && l.evaluated[ku];
      CHECK(l.label[ku] == (flagged ? Label::low : Label::confident));
      CHECK((l.decided_by[ku] != Cue::none) == flagged);  // by hierarchy, or by a cue of its own
      // replaced with the parent: only a joint without data, under a parent the rule follows
      CHECK(l.replaced_with_parent[ku] == (follow && !l.evaluated[ku]));
    }
}

int count_flagged(const ConfidenceLabels& l) {
  int n = 0;
  for (int j = 0; j < l.joint_count; ++j) n += l.evaluated[static_cast<std::size_t>(j)] && l.label[static_cast<std::size_t>(j)] != Label::confident;
  return n;
}


}  // namespace

TEST_CASE("Label and Cue names", "[confidence]") {
  CHECK(std::string(to_string(Label::confident)) == "confident");
  CHECK(std::string(to_string(Label::low)) == "low");
  CHECK(std::string(to_string(Label::missing)) == "missing");
  CHECK(std::string(to_string(Cue::none)) == "none");
  CHECK(std::string(to_string(Cue::sensor)) == "sensor");
  CHECK(std::string(to_string(Cue::continuity)) == "continuity");
  CHECK(std::string(to_string(Cue::range_of_motion)) == "range_of_motion");
  CHECK(std::string(to_string(Cue::interference)) == "interference");
  CHECK(std::string(to_string(Cue::hierarchy)) == "hierarchy");
}

TEST_CASE("A long clean run on every skeleton: nothing flagged, no flicker", "[confidence]") {
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    const std::vector<Frame> frames = to_frames(synthetic_motion(s, 1800));  // one minute at 30 fps
    ConfidenceLabels l;
    int flagged = 0;
    int noisy = 0;
    for (const Frame& f : frames) {
      jc.evaluate(f, l);
      flagged += count_flagged(l);
      for (int j = 0; j < l.joint_count; ++j) noisy += l.noisy[static_cast<std::size_t>(j)];
    }
    CHECK(flagged == 0);
    CHECK(noisy == 0);
  }
}

TEST_CASE("Continuity: a joint that jumps 90 degrees in one frame, and its mirror image", "[confidence][continuity]") {
  for (const Skeleton& s : all_skeletons()) {
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    for (bool leg : {false, true}) {
      const eval::Limb* limb = limb_of(limbs, leg, true);
      REQUIRE(limb != nullptr);
      for (int joint : {limb->chain[0], limb->hinge}) {
        std::vector<Frame> frames = to_frames(synthetic_motion(s, 60));
        const glm::vec3 axis = LimitTable::defaults_for(s).limit(joint).reference;
        for (std::size_t t = 30; t < frames.size(); ++t)
          frames[t].pose.local_rotations[static_cast<std::size_t>(joint)] =
              math::normalize_or_identity(frames[t].pose.local_rotations[static_cast<std::size_t>(joint)] * math::from_axis_angle(axis, 90.f * kDeg));
        const std::vector<ConfidenceLabels> out = run(jc, frames);
        CHECK(count_flagged(out[29]) == 0);
        check_flagged(s, out[30], joint, Cue::continuity);
        CHECK(out[30].continuity[static_cast<std::size_t>(joint)] >= 1.f);
        // the paper's rule 4 in full: the jump hands the limb below to the hierarchy
        ConfidenceConfig paper;
        paper.propagate_from_rotation_cues = true;
        JointConfidence<> full(s, LimitTable::defaults_for(s), paper);
        check_flagged(s, run(full, frames)[30], joint, Cue::continuity, true);
        const std::vector<ConfidenceLabels> mir = run(jc, mirrored(s, frames));
        CHECK(count_flagged(mir[29]) == 0);
        check_flagged(s, mir[30], s.mirror(joint), Cue::continuity);
        CHECK(mir[30].continuity[static_cast<std::size_t>(s.mirror(joint))] == Approx(out[30].continuity[static_cast<std::size_t>(joint)]).epsilon(0.02));
      }
    }
  }
}

TEST_CASE("Range of motion: elbow and knee bent 40 degrees backwards, and mirror images", "[confidence][range]") {
  for (const Skeleton& s : all_skeletons()) {
    const LimitTable limits = LimitTable::defaults_for(s);
    JointConfidence<> jc(s, limits);
    for (bool leg : {false, true}) {
      const int hinge = limb_of(eval::find_limbs(s), leg, true)->hinge;
      REQUIRE(hinge >= 0);
      std::vector<Frame> frames = to_frames(synthetic_motion(s, 40));
      for (Frame& f : frames)
        f.pose.local_rotations[static_cast<std::size_t>(hinge)] = math::from_axis_angle(limits.limit(hinge).reference, -40.f * kDeg);
      const std::vector<ConfidenceLabels> out = run(jc, frames);
      const std::vector<ConfidenceLabels> mir = run(jc, mirrored(s, frames));
      for (std::size_t t = 0; t < frames.size(); ++t) {
        check_flagged(s, out[t], hinge, Cue::range_of_motion);
        check_flagged(s, mir[t], s.mirror(hinge), Cue::range_of_motion);
        CHECK(out[t].range_of_motion[static_cast<std::size_t>(hinge)] == Approx(30.f * kDeg).margin(1e-3));
        CHECK(mir[t].range_of_motion[static_cast<std::size_t>(s.mirror(hinge))] == Approx(30.f * kDeg).margin(1e-3));
        // nothing else: the other side and the trunk stay confident
        CHECK(out[t].label[static_cast<std::size_t>(s.mirror(hinge))] == Label::confident);
        CHECK(out[t].label[0] == Label::confident);
      }
    }
  }
}

TEST_CASE("Range of motion judges only the joints of range_of_motion_joints", "[confidence][range]") {
  // Both elbows and both knees bent 40 degrees backwards; the mask keeps only the left knee.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable limits = LimitTable::defaults_for(s);
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const int knee = limb_of(limbs, true, true)->hinge, elbow = limb_of(limbs, false, true)->hinge;
    REQUIRE(knee >= 0);
    REQUIRE(elbow >= 0);
    for (bool bend_only : {false, true}) {
      ConfidenceConfig c;
      c.range_of_motion_hinge_bend_only = bend_only;
      c.range_of_motion_joints.fill(false);
      c.range_of_motion_joints[static_cast<std::size_t>(knee)] = true;
      JointConfidence<> jc(s, limits, c);
      std::vector<Frame> frames = to_frames(synthetic_motion(s, 20));
      for (Frame& f : frames)
        for (int j : {knee, s.mirror(knee), elbow, s.mirror(elbow)})
          f.pose.local_rotations[static_cast<std::size_t>(j)] = math::from_axis_angle(limits.limit(j).reference, -40.f * kDeg);
      for (const ConfidenceLabels& l : run(jc, frames)) {
        check_flagged(s, l, knee, Cue::range_of_motion);
        for (int j : {s.mirror(knee), elbow, s.mirror(elbow)}) {
          INFO(s.joint_name(j));
          CHECK(l.range_of_motion[static_cast<std::size_t>(j)] == 0.f);
          CHECK(l.decided_by[static_cast<std::size_t>(j)] != Cue::range_of_motion);
        }
      }
    }
  }
}

TEST_CASE("Range of motion, hyperextension only: a hinge folded past its flexion limit does not fire", "[confidence][range]") {
  // Bend only: the left knee and elbow folded 20 degrees past their flexion limit fire;
  // with range_of_motion_hyperextension_only they do not, and bent backwards they still do.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable limits = LimitTable::defaults_for(s);
    for (bool leg : {false, true}) {
      const int hinge = limb_of(eval::find_limbs(s), leg, true)->hinge;
      REQUIRE(hinge >= 0);
      const auto hu = static_cast<std::size_t>(hinge);
      INFO(s.joint_name(hinge));
      const JointLimit& l = limits.limit(hinge);
      for (bool backwards : {false, true}) {
        std::vector<Frame> frames = to_frames(synthetic_motion(s, 20));
        const float angle = backwards ? -40.f * kDeg : l.swing_u_pos + 20.f * kDeg;
        for (Frame& f : frames) f.pose.local_rotations[hu] = math::from_axis_angle(l.reference, angle);
        for (bool hyper_only : {false, true}) {
          ConfidenceConfig c;
          c.range_of_motion_hinge_bend_only = true;
          c.range_of_motion_hyperextension_only[hu] = hyper_only;
          JointConfidence<> jc(s, limits, c);
          const bool fires = backwards || !hyper_only;
          for (const ConfidenceLabels& out : run(jc, frames)) {
            INFO("backwards " << backwards << ", hyperextension only " << hyper_only);
            CHECK((out.range_of_motion[hu] > 0.f) == fires);
            CHECK((out.decided_by[hu] == Cue::range_of_motion) == fires);
          }
        }
      }
    }
  }
}

TEST_CASE("Range of motion behind the convention gate: faults fire, a stream's convention does not", "[confidence][range]") {
  // The left elbow gated (range_of_motion_convention_gated), bend only, 30 fps. Three
  // streams of 150 frames (5 s): bent 40 degrees backwards (a) in frames 90-104 only,
  // (b) in frames 10-24 only (inside the first range_convention_wait_s = 2 s), (c) in
  // every frame (a rig convention). (a) fires in its window; (b) and (c) never do.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable limits = LimitTable::defaults_for(s);
    const int elbow = limb_of(eval::find_limbs(s), false, true)->hinge;
    REQUIRE(elbow >= 0);
    const auto eu = static_cast<std::size_t>(elbow);
    ConfidenceConfig c;
    c.range_of_motion_hinge_bend_only = true;
    c.range_of_motion_joints.fill(false);
    c.range_of_motion_joints[eu] = true;
    c.range_of_motion_convention_gated[eu] = true;
    REQUIRE(c.range_convention_wait_s == Approx(2.f));
    REQUIRE(c.range_convention_share == Approx(0.2f));
    JointConfidence<> jc(s, limits, c);
    const glm::quat backwards = math::from_axis_angle(limits.limit(elbow).reference, -40.f * kDeg);
    const auto stream = [&](int first, int last) {
      std::vector<Frame> frames = to_frames(synthetic_motion(s, 150));
      for (int t = first; t <= last; ++t) frames[static_cast<std::size_t>(t)].pose.local_rotations[eu] = backwards;
      return run(jc, frames);
    };
    const std::vector<ConfidenceLabels> a = stream(90, 104), b = stream(10, 24), all = stream(0, 149);
    for (std::size_t t = 0; t < a.size(); ++t) {
      INFO("frame " << t);
      if (t >= 90 && t <= 104) {  // low; at the onset the jump may be what decides
        CHECK(a[t].range_of_motion[eu] == Approx(30.f * kDeg).margin(1e-3));
        CHECK(a[t].label[eu] == Label::low);
      } else {
        CHECK(a[t].range_of_motion[eu] == 0.f);
      }
      CHECK(b[t].range_of_motion[eu] == 0.f);
      CHECK(b[t].decided_by[eu] != Cue::range_of_motion);
      CHECK(all[t].range_of_motion[eu] == 0.f);
      CHECK(all[t].decided_by[eu] != Cue::range_of_motion);
    }
    // After the wait a fault never turns the test off, however long it is up to
    // range_convention_late_s: (d) bent backwards in frames 90-149 (2 s, 40 % of the frames
    // so far) and again in 170-185, 200 frames; both fire. (e) a convention that first shows
    // after the wait (frames 90-399 of 400): judged until it has read out of range for
    // range_convention_late_s (5 s = 150 frames, frames 90-239), then taken as the convention.
    REQUIRE(c.range_convention_late_s == Approx(5.f));
    const auto longer = [&](int frame_count, std::vector<std::pair<int, int>> windows) {
      std::vector<Frame> frames = to_frames(synthetic_motion(s, frame_count));
      for (const auto& [first, last] : windows)
        for (int t = first; t <= last; ++t) frames[static_cast<std::size_t>(t)].pose.local_rotations[eu] = backwards;
      return run(jc, frames);
    };
    const std::vector<ConfidenceLabels> d = longer(200, {{90, 149}, {170, 185}});
    for (std::size_t t = 0; t < d.size(); ++t) {
      INFO("frame " << t);
      const bool bent = (t >= 90 && t <= 149) || (t >= 170 && t <= 185);
      CHECK((d[t].range_of_motion[eu] > 0.f) == bent);
      if (bent) CHECK(d[t].label[eu] == Label::low);
    }
    const std::vector<ConfidenceLabels> e = longer(400, {{90, 399}});
    for (std::size_t t = 90; t < e.size(); ++t) {
      INFO("frame " << t);
      if (t <= 238) CHECK(e[t].range_of_motion[eu] > 0.f);
      if (t >= 241) CHECK(e[t].range_of_motion[eu] == 0.f);
    }
    // Without the gate the same convention stream fires on every frame; reset() re-arms the gate.
    c.range_of_motion_convention_gated[eu] = false;
    JointConfidence<> ungated(s, limits, c);
    std::vector<Frame> frames = to_frames(synthetic_motion(s, 150));
    for (Frame& f : frames) f.pose.local_rotations[eu] = backwards;
    for (const ConfidenceLabels& l : run(ungated, frames)) CHECK(l.decided_by[eu] == Cue::range_of_motion);
    const std::vector<ConfidenceLabels> again = stream(90, 104);
    CHECK(again[95].range_of_motion[eu] > 0.f);
    CHECK(again[95].label[eu] == Label::low);
  }
}

TEST_CASE("Interference: a forearm pushed through the torso, and its mirror image", "[confidence][interference]") {
  for (const Skeleton& s : all_skeletons()) {
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const eval::Limb* arm = limb_of(limbs, false, true);
    REQUIRE(arm != nullptr);
    const int el = arm->chain[1], sh = arm->chain[0];
    std::vector<Frame> frames(10, Frame(s.joint_count()));
    const Pose p = forearm_through_torso(s, *arm);
    for (std::size_t t = 0; t < frames.size(); ++t) {
      frames[t].time_s = static_cast<double>(t) / 30.0;
      frames[t].pose = p;
    }
    // with the range-of-motion cue silenced (free limits) interference decides
    JointConfidence<> only(s, LimitTable(s));
    const std::vector<ConfidenceLabels> out = run(only, frames);
    const std::vector<ConfidenceLabels> mir = run(only, mirrored(s, frames));
    check_flagged(s, out.back(), el, Cue::interference);
    check_flagged(s, out.back(), sh, Cue::interference);  // the blame climbs one joint up the arm
    check_flagged(s, mir.back(), s.mirror(el), Cue::interference);
    CHECK(out.back().interference[static_cast<std::size_t>(el)] > ConfidenceConfig().interference_enter_m);
    CHECK(mir.back().interference[static_cast<std::size_t>(s.mirror(el))] ==
          Approx(out.back().interference[static_cast<std::size_t>(el)]).margin(0.01));
    for (int j = 0; j < s.joint_count(); ++j)
      if (s.mirror(j) == j) CHECK(out.back().label[static_cast<std::size_t>(j)] == Label::confident);  // the trunk is not blamed
    // with the full default limits the arm is low as well, and the penetration is reported
    JointConfidence<> full(s, LimitTable::defaults_for(s));
    const std::vector<ConfidenceLabels> all = run(full, frames);
    CHECK(all.back().label[static_cast<std::size_t>(el)] == Label::low);
    CHECK(all.back().interference[static_cast<std::size_t>(el)] > ConfidenceConfig().interference_enter_m);
  }
}

TEST_CASE("Interference after a fault: a clean pose in the hysteresis band is not held low", "[confidence][interference]") {
  // A contact that began while another cue held the arm low (here the sensor: the arm
  // inferred) holds, once that cue lets go, only while deeper than the entry depth; one that
  // began while the arm was confident keeps its hysteresis (down to the exit depth).
  const ConfidenceConfig cfg;
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const eval::Limb* arm = limb_of(limbs, false, true);
    REQUIRE(arm != nullptr);
    const int sh = arm->chain[0], el = arm->chain[1];
    const Pose rest(s.joint_count()), deep = forearm_through_torso(s, *arm);
    const auto blend = [&](float f) {
      Pose p = rest;
      for (int j = 0; j < s.joint_count(); ++j)
        p.local_rotations[static_cast<std::size_t>(j)] = math::slerp(rest.local_rotations[static_cast<std::size_t>(j)], deep.local_rotations[static_cast<std::size_t>(j)], f);
      return p;
    };
    // the arm's pose part-way into the trunk whose blamed depth lies in the band [exit, enter]
    const float band_depth = 0.5f * (cfg.interference_enter_m + cfg.interference_exit_m);
    float f_band = -1.f;
    for (float f = 0.f; f <= 1.f && f_band < 0.f; f += 0.005f) {
      JointConfidence<> probe(s, LimitTable(s), cfg);
      Frame fr(s.joint_count());
      fr.pose = blend(f);
      ConfidenceLabels l;
      probe.evaluate(fr, l);
      if (l.interference[static_cast<std::size_t>(el)] >= band_depth) f_band = f;
    }
    REQUIRE(f_band > 0.f);
    const Pose band = blend(f_band);
    for (const bool inferred : {true, false}) {
      INFO((inferred ? "contact begun while inferred" : "contact begun while confident"));
      std::vector<Frame> frames(50, Frame(s.joint_count()));
      for (std::size_t t = 0; t < frames.size(); ++t) {
        frames[t].time_s = static_cast<double>(t) / 30.0;
        frames[t].pose = t < 10 ? rest : t < 20 ? deep : band;
        if (inferred && t >= 10 && t < 20)
          for (int j : {sh, el}) frames[t].state[static_cast<std::size_t>(j)] = JointState::inferred;
      }
      ConfidenceConfig c = cfg;
      c.continuity_enabled = false;  // the steps into and out of the trunk are themselves fast
      JointConfidence<> jc(s, LimitTable(s), c);
      const std::vector<ConfidenceLabels> out = run(jc, frames);
      CHECK(out[15].label[static_cast<std::size_t>(el)] == Label::low);
      CHECK(out[30].interference[static_cast<std::size_t>(el)] < cfg.interference_enter_m);
      CHECK(out[30].interference[static_cast<std::size_t>(el)] > cfg.interference_exit_m);
      const auto release_frames = static_cast<std::size_t>(std::lround(cfg.release_s * 30.f));
      for (std::size_t t = 21 + release_frames; t < frames.size(); ++t) {
        INFO("frame " << t);
        for (int j : {sh, el}) CHECK(out[t].label[static_cast<std::size_t>(j)] == (inferred ? Label::confident : Label::low));
      }
    }
  }
}

TEST_CASE("Hierarchy and the sensor: missing stays missing, its children are low, no jump on return", "[confidence][sensor][hierarchy]") {
  for (const Skeleton& s : all_skeletons()) {
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const eval::Limb* arm = limb_of(limbs, false, true);
    const int sh = arm->chain[0];
    std::vector<Frame> frames = to_frames(synthetic_motion(s, 60));
    for (std::size_t t = 20; t < 40; ++t) {
      frames[t].state[static_cast<std::size_t>(sh)] = JointState::missing;
      frames[t].pose.local_rotations[static_cast<std::size_t>(sh)] = math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), 2.5f);  // garbage
    }
    for (const std::vector<Frame>& seq : {frames, mirrored(s, frames)}) {
      const std::vector<ConfidenceLabels> out = run(jc, seq);
      const int joint = seq[25].state[static_cast<std::size_t>(sh)] == JointState::missing ? sh : s.mirror(sh);
      for (std::size_t t = 20; t < 40; ++t) {
        INFO(s.name() << " frame " << t);
        CHECK(out[t].label[static_cast<std::size_t>(joint)] == Label::missing);
        CHECK(out[t].decided_by[static_cast<std::size_t>(joint)] == Cue::sensor);
        for (int k = 0; k < s.joint_count(); ++k)
          if (is_descendant(s, k, joint)) {
            INFO(s.joint_name(k));
            const bool judged = jc.evaluated(k);
            CHECK(out[t].label[static_cast<std::size_t>(k)] == (judged ? Label::low : Label::confident));
            CHECK(out[t].decided_by[static_cast<std::size_t>(k)] == (judged ? Cue::hierarchy : Cue::none));
          }
      }
      // the CMU rig's fingers have no data: the rule passes them by (before, every finger of
      // an arm was labelled low with it, 10 flags on joints nothing measured)
      int unjudged = 0;
      for (int k = 0; k < s.joint_count(); ++k) unjudged += is_descendant(s, k, joint) && !jc.evaluated(k);
      if (s.joint_count() == cmu_skeleton().joint_count()) CHECK(unjudged == 10);
      // back after the gap: its history restarted, so the return is not a jump
      for (std::size_t t = 40; t < 60; ++t) CHECK(count_flagged(out[t]) == 0);
    }
  }
  // the root: its children are not low unless propagate_from_root
  const Skeleton s = layouts::kinect_v2();
  std::vector<Frame> frames = to_frames(synthetic_motion(s, 10));
  frames[5].state[0] = JointState::missing;
  ConfidenceConfig cfg;
  JointConfidence<> a(s, LimitTable::defaults_for(s), cfg);
  CHECK(count_flagged(run(a, frames)[5]) == 1);
  cfg.propagate_from_root = true;
  JointConfidence<> b(s, LimitTable::defaults_for(s), cfg);
  const ConfidenceLabels from_root = run(b, frames)[5];
  for (int child : s.children(0)) {
    CHECK(from_root.label[static_cast<std::size_t>(child)] == Label::low);
    CHECK(from_root.decided_by[static_cast<std::size_t>(child)] == Cue::hierarchy);
  }
  cfg.propagate_to_children = false;
  JointConfidence<> c(s, LimitTable::defaults_for(s), cfg);
  CHECK(count_flagged(run(c, frames)[5]) == 1);
}

TEST_CASE("Leaves without an end site are not evaluated: their rotation moves no joint", "[confidence]") {
  // Kinect's HandTip, Thumb, Foot and Head, NiTE's hands and feet: a 90-degree jump of such a leaf
  // flags nothing (nothing measured can confirm or contradict it); with
  // exclude_unobservable_leaves off it is judged like any joint. The CMU rig ends every chain
  // in an end site: its evaluated joints are those with data, as before.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable limits = LimitTable::defaults_for(s);
    int leaves = 0;
    for (int j = 0; j < s.joint_count(); ++j) {
      const bool unobservable = s.children(j).empty() && !s.joint(j).has_end_site;
      JointConfidence<> jc(s, limits);
      INFO(s.joint_name(j));
      CHECK(jc.evaluated(j) == (!unobservable && !is_dataless_joint_name(s.joint_name(j))));
      if (!unobservable) continue;
      ++leaves;
      std::vector<Frame> frames = to_frames(synthetic_motion(s, 60));
      for (std::size_t t = 30; t < frames.size(); ++t)
        frames[t].pose.local_rotations[static_cast<std::size_t>(j)] =
            math::normalize_or_identity(frames[t].pose.local_rotations[static_cast<std::size_t>(j)] * math::from_axis_angle(glm::vec3(1, 0, 0), 90.f * kDeg));
      for (const ConfidenceLabels& l : run(jc, frames)) CHECK(count_flagged(l) == 0);
      ConfidenceConfig judged;
      judged.exclude_unobservable_leaves = false;
      JointConfidence<> all(s, limits, judged);
      CHECK(all.evaluated(j));
      CHECK(run(all, frames)[30].label[static_cast<std::size_t>(j)] == Label::low);
    }
    CHECK((s.name() == "bvh") == (leaves == 0));
  }
}

TEST_CASE("Sensor: inferred lowers confidence (configurable); a sensor confidence is used", "[confidence][sensor]") {
  const Skeleton s = layouts::nite2();
  std::vector<Frame> frames = to_frames(synthetic_motion(s, 10));
  const int el = s.index_of("LEFT_ELBOW"), hand = s.index_of("LEFT_HAND");
  frames[3].state[static_cast<std::size_t>(el)] = JointState::inferred;
  frames[6].confidence[static_cast<std::size_t>(el)] = 0.f;   // NiTE: no confidence
  frames[7].confidence[static_cast<std::size_t>(el)] = 0.5f;  // NiTE: guessed (not below the minimum)
  frames[8].confidence[static_cast<std::size_t>(el)] = 1.f;
  ConfidenceConfig cfg;
  JointConfidence<> jc(s, LimitTable::defaults_for(s), cfg);
  const std::vector<ConfidenceLabels> out = run(jc, frames);
  CHECK(out[3].label[static_cast<std::size_t>(el)] == Label::low);
  CHECK(out[3].decided_by[static_cast<std::size_t>(el)] == Cue::sensor);
  CHECK(out[3].sensor[static_cast<std::size_t>(el)] == 0.5f);
  // NiTE's hand is a leaf without an end site: not evaluated, passed by (replaced with the elbow's limb)
  CHECK_FALSE(out[3].evaluated[static_cast<std::size_t>(hand)]);
  CHECK(out[3].replaced_with_parent[static_cast<std::size_t>(hand)]);
  CHECK(out[6].label[static_cast<std::size_t>(el)] == Label::low);
  CHECK(out[6].sensor[static_cast<std::size_t>(el)] == 0.f);
  CHECK(out[7].label[static_cast<std::size_t>(el)] == Label::confident);
  CHECK(out[8].label[static_cast<std::size_t>(el)] == Label::confident);
  CHECK(out[8].sensor[static_cast<std::size_t>(el)] == 1.f);
  cfg.inferred_is_low = false;
  JointConfidence<> lenient(s, LimitTable::defaults_for(s), cfg);
  CHECK(run(lenient, frames)[3].label[static_cast<std::size_t>(el)] == Label::confident);
}

TEST_CASE("Continuity is divided by the real time over its baseline; gaps are not judged", "[confidence][continuity]") {
  const Skeleton s = layouts::kinect_v2();
  const int el = s.index_of("ElbowLeft");
  const glm::vec3 h = LimitTable::defaults_for(s).limit(el).reference;
  const ConfidenceConfig cfg;
  JointConfidence<> jc(s, LimitTable::defaults_for(s), cfg);
  auto sequence = [&](double dt_last, float step) {
    // still at 30 fps, then one step taking dt_last seconds
    std::vector<Frame> frames(6, Frame(s.joint_count()));
    for (std::size_t t = 0; t < frames.size(); ++t) {
      frames[t].time_s = t < 5 ? static_cast<double>(t) / 30.0 : 4.0 / 30.0 + dt_last;
      frames[t].pose.local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(h, (t < 5 ? 40.f * kDeg : 40.f * kDeg + step));
    }
    return run(jc, frames).back();
  };
  // the score from the documented formula: the baseline is the newest frame at least
  // continuity_baseline_s (1/30 s) back, so a step shorter than that is measured from the
  // frame before it; speed w = step / span, acceleration from rest a = w / ((span + 1/30) / 2);
  // the speed term counts when a >= speed_accel_min_rad_s2
  auto expected = [&](double dt, float step) {
    const double span = dt >= cfg.continuity_baseline_s * (1.0 - 1e-3) ? dt : dt + 1.0 / 30.0;
    const double w = step / span, a = w / (0.5 * (span + 1.0 / 30.0));
    double score = a / cfg.accel_max_rad_s2;
    if (a >= cfg.speed_accel_min_rad_s2) score = std::max(score, w / cfg.speed_max_rad_s);
    return static_cast<float>(score);
  };
  for (float step : {30.f * kDeg, 90.f * kDeg})
    for (double dt : {1.0 / 30.0, 1.0 / 120.0, 3.0 / 30.0, 1.0 / 60.0}) {
      const ConfidenceLabels l = sequence(dt, step);
      INFO("dt " << dt << ", step " << step / kDeg << " degrees");
      CHECK(l.continuity[static_cast<std::size_t>(el)] == Approx(expected(dt, step)).epsilon(0.01));
      CHECK((l.label[static_cast<std::size_t>(el)] == Label::low) == (expected(dt, step) >= 1.f));
    }
  CHECK(sequence(1.0 / 30.0, 90.f * kDeg).decided_by[static_cast<std::size_t>(el)] == Cue::continuity);  // 47 rad/s
  CHECK(sequence(1.0 / 30.0, 30.f * kDeg).label[static_cast<std::size_t>(el)] == Label::confident);       // 15.7 rad/s
  // 30 degrees in 1/120 s, measured over 1/30 + 1/120 s: 12.6 rad/s, motion a person makes
  CHECK(sequence(1.0 / 120.0, 30.f * kDeg).label[static_cast<std::size_t>(el)] == Label::confident);
  const ConfidenceLabels gap = sequence(1.0, 30.f * kDeg);  // a one-second gap: not judged
  CHECK(gap.continuity[static_cast<std::size_t>(el)] == 0.f);
  CHECK(gap.label[static_cast<std::size_t>(el)] == Label::confident);
}

TEST_CASE("Hysteresis: a score hovering at a threshold does not flicker", "[confidence][hysteresis]") {
  const Skeleton s = layouts::kinect_v2();
  const LimitTable limits = LimitTable::defaults_for(s);
  const int el = s.index_of("ElbowLeft");
  const glm::vec3 h = limits.limit(el).reference;
  ConfidenceConfig cfg;
  // flexion around the hyperextension limit (-10): violation alternating 4 and 6 degrees,
  // straddling the 5-degree entry threshold, then a clear return inside
  std::vector<Frame> frames(60, Frame(s.joint_count()));
  for (std::size_t t = 0; t < frames.size(); ++t) {
    frames[t].time_s = static_cast<double>(t) / 30.0;
    const float flex = t < 5 ? 20.f : t < 45 ? ((t % 2) ? -14.f : -16.f) : 20.f;
    frames[t].pose.local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(h, flex * kDeg);
  }
  cfg.continuity_enabled = false;  // the first step into the range is itself fast
  JointConfidence<> rom_only(s, limits, cfg);
  const std::vector<ConfidenceLabels> out = run(rom_only, frames);
  int changes = 0;
  for (std::size_t t = 1; t < out.size(); ++t) changes += out[t].label[static_cast<std::size_t>(el)] != out[t - 1].label[static_cast<std::size_t>(el)];
  CHECK(changes == 2);  // in once, out once
  CHECK(out[6].label[static_cast<std::size_t>(el)] == Label::low);
  CHECK(out[44].label[static_cast<std::size_t>(el)] == Label::low);
  // released after release_s of frames below the exit threshold (30 fps)
  const auto release_frames = static_cast<std::size_t>(std::lround(cfg.release_s * 30.f));
  CHECK(out[45 + release_frames].label[static_cast<std::size_t>(el)] == Label::confident);
}

TEST_CASE("Jitter: a joint shaking back and forth is low by continuity and noisy; a jump, a flip, a freeze are not noisy", "[confidence][continuity]") {
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const LimitTable limits = LimitTable::defaults_for(s);
    JointConfidence<> jc(s, limits);
    for (bool leg : {false, true}) {
      const int joint = limb_of(limbs, leg, true)->chain[0];
      const auto uj = static_cast<std::size_t>(joint);
      // +-20 degrees about the limit's reference axis on alternate frames for 0.5 s: a
      // 40-degree step every frame (21 rad/s), each one reversing the last
      std::vector<Frame> frames = to_frames(synthetic_motion(s, 90));
      for (std::size_t t = 30; t < 45; ++t)
        frames[t].pose.local_rotations[uj] = math::normalize_or_identity(
            frames[t].pose.local_rotations[uj] * math::from_axis_angle(limits.limit(joint).reference, (t % 2 ? 20.f : -20.f) * kDeg));
      const int needed = ConfidenceConfig().jitter_reversals;
      for (const bool mirror : {false, true}) {
        const int j = mirror ? s.mirror(joint) : joint;
        const auto u = static_cast<std::size_t>(j);
        const std::vector<ConfidenceLabels> out = run(jc, mirror ? mirrored(s, frames) : frames);
        for (std::size_t t = 0; t < frames.size(); ++t) {
          INFO("frame " << t);
          for (int k = 0; k < s.joint_count(); ++k)
            if (k != j) CHECK_FALSE(out[t].noisy[static_cast<std::size_t>(k)]);  // only the shaking joint
        }
        // reversals from frame 31 on (the velocities of 30 and 31 point apart): fires once
        // `needed` have come in a row, and stays noisy to the end of the burst
        for (std::size_t t = static_cast<std::size_t>(30 + needed); t < 45; ++t) {
          INFO("frame " << t);
          check_flagged(s, out[t], j, Cue::continuity);
          CHECK(out[t].noisy[u]);
        }
        for (std::size_t t = 60; t < frames.size(); ++t) CHECK(out[t].label[u] == Label::confident);
      }
    }
    // a 90-degree jump, a twist flip held for 0.8 s, a freeze: low by continuity, never noisy
    const int el = limb_of(limbs, false, true)->hinge;
    const auto ue = static_cast<std::size_t>(el);
    std::vector<Frame> jump = to_frames(synthetic_motion(s, 90)), flip = jump, frozen = jump;
    for (std::size_t t = 30; t < jump.size(); ++t)
      jump[t].pose.local_rotations[ue] = math::normalize_or_identity(jump[t].pose.local_rotations[ue] * math::from_axis_angle(limits.limit(el).reference, 90.f * kDeg));
    for (std::size_t t = 30; t < 54; ++t)
      flip[t].pose.local_rotations[ue] = math::normalize_or_identity(flip[t].pose.local_rotations[ue] * math::from_axis_angle(limits.limit(el).axis, 170.f * kDeg));
    for (std::size_t t = 31; t < 50; ++t) frozen[t].pose.local_rotations[ue] = frozen[30].pose.local_rotations[ue];
    for (const std::vector<Frame>* fs : {&jump, &flip, &frozen}) {
      const std::vector<ConfidenceLabels> out = run(jc, *fs);
      int low = 0;
      for (std::size_t t = 0; t < fs->size(); ++t) {
        low += out[t].label[ue] == Label::low;
        for (int k = 0; k < s.joint_count(); ++k) CHECK_FALSE(out[t].noisy[static_cast<std::size_t>(k)]);
      }
      CHECK(low > 0);
    }
  }
}

TEST_CASE("Jitter on a limb: the child is released with its shaking parent, not release_s later", "[confidence][continuity][hierarchy]") {
  // The shoulder and the elbow shake together (a tracker's burst on the arm); the elbow's own
  // shaking ends a few frames before the shoulder's. The elbow, low all along (first by its
  // own cue, then under the shaking shoulder), must be trusted again when the shoulder is:
  // a label taken from a shaking parent lasts release_s only when the joint was not low
  // that long already.
  const Skeleton s = layouts::kinect_v2();
  const LimitTable limits = LimitTable::defaults_for(s);
  const int sh = s.index_of("ShoulderLeft"), el = s.index_of("ElbowLeft");
  const auto us = static_cast<std::size_t>(sh), ue = static_cast<std::size_t>(el);
  for (double fps : {30.0, 120.0}) {
    INFO(fps << " fps");
    const auto at = [&](double seconds) { return static_cast<std::size_t>(std::lround(seconds * fps)); };
    std::vector<Frame> frames = to_frames(synthetic_motion(s, static_cast<int>(3 * fps), fps));
    // +-20 degrees, the sign turning every 1/30 s (visible over the continuity baseline at any rate)
    const auto shake = [&](int j, std::size_t from, std::size_t to) {
      for (std::size_t t = from; t < to; ++t) {
        const bool up = (static_cast<long>(std::floor(frames[t].time_s * 30.0 + 1e-6)) % 2) != 0;
        glm::quat& q = frames[t].pose.local_rotations[static_cast<std::size_t>(j)];
        q = math::normalize_or_identity(q * math::from_axis_angle(limits.limit(j).reference, (up ? 20.f : -20.f) * kDeg));
      }
    };
    shake(sh, at(1.0), at(1.5));
    shake(el, at(1.0), at(1.5) - at(1.0 / 30.0));
    JointConfidence<> jc(s, limits);
    const std::vector<ConfidenceLabels> out = run(jc, frames);
    CHECK(out[at(1.4)].label[us] == Label::low);
    CHECK(out[at(1.4)].noisy[us]);
    CHECK(out[at(1.4)].label[ue] == Label::low);
    std::size_t parent_back = at(1.5);
    while (parent_back < frames.size() && out[parent_back].label[us] != Label::confident) ++parent_back;
    REQUIRE(parent_back < frames.size() - at(0.5));
    for (std::size_t t = parent_back + 1; t < frames.size(); ++t) {
      INFO("frame " << t << ", shoulder trusted again at " << parent_back);
      CHECK(out[t].label[ue] == Label::confident);
    }
  }
}

TEST_CASE("Frozen: a limb that stops while the body moves; a still scene is not frozen", "[confidence][continuity]") {
  for (const Skeleton& s : all_skeletons()) {
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const eval::Limb* arm = limb_of(limbs, false, true);
    const int el = arm->hinge;
    std::vector<Frame> frames = to_frames(synthetic_motion(s, 80));
    for (std::size_t t = 30; t < frames.size(); ++t)
      frames[t].pose.local_rotations[static_cast<std::size_t>(el)] = frames[29].pose.local_rotations[static_cast<std::size_t>(el)];
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    const std::vector<ConfidenceLabels> out = run(jc, frames);
    const int k = static_cast<int>(std::lround(ConfidenceConfig().frozen_s * 30.f));  // frames at 30 fps
    // frames 29 .. 29 + k - 1 are k identical frames: frozen from the k-th
    CHECK(out[static_cast<std::size_t>(27 + k)].label[static_cast<std::size_t>(el)] == Label::confident);
    for (std::size_t t = static_cast<std::size_t>(28 + k); t < frames.size(); ++t) check_flagged(s, out[t], el, Cue::continuity);
    // the whole scene still (a person standing still in a noiseless recording): not frozen
    std::vector<Frame> still = to_frames(synthetic_motion(s, 80));
    for (std::size_t t = 30; t < still.size(); ++t) {
      still[t].pose = still[29].pose;
    }
    const std::vector<ConfidenceLabels> calm = run(jc, still);
    for (std::size_t t = 0; t < still.size(); ++t) CHECK(count_flagged(calm[t]) == 0);
  }
}

TEST_CASE("Frozen: a joint that came to rest before it repeats is still, not stale", "[confidence][continuity]") {
  // A capture solver can hold a standing knee exactly while the body moves (the Bandai Namco
  // actors): the joint slows to steps of a few microradians, then repeats. A tracker's stale
  // value cuts a moving joint instead (the case above).
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const int el = limb_of(eval::find_limbs(s), false, true)->hinge;
    const auto ue = static_cast<std::size_t>(el);
    const glm::vec3 axis = LimitTable::defaults_for(s).limit(el).axis;
    std::vector<Frame> rest = to_frames(synthetic_motion(s, 80));
    // frames 20..29 creep at 2e-6 rad per frame (below the 1e-4 rad per 1/30 s floor), then repeat
    for (std::size_t t = 20; t < rest.size(); ++t)
      rest[t].pose.local_rotations[ue] =
          math::normalize_or_identity(rest[19].pose.local_rotations[ue] * math::from_axis_angle(axis, 2e-6f * static_cast<float>(std::min<std::size_t>(t, 29) - 19)));
    std::vector<Frame> cut = rest;  // the same repeats after a step of 1e-3 rad: a stale value
    cut[29].pose.local_rotations[ue] = math::normalize_or_identity(cut[28].pose.local_rotations[ue] * math::from_axis_angle(axis, 1e-3f));
    for (std::size_t t = 30; t < cut.size(); ++t) cut[t].pose.local_rotations[ue] = cut[29].pose.local_rotations[ue];
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    const std::vector<ConfidenceLabels> a = run(jc, rest), b = run(jc, cut);
    for (std::size_t t = 30; t < rest.size(); ++t) CHECK(a[t].label[ue] == Label::confident);
    for (std::size_t t = 40; t < cut.size(); ++t) check_flagged(s, b[t], el, Cue::continuity);
    // the same stale value reported missing for two frames: coming back is a fault's edge, not
    // motion, so the repeats after it are judged afresh (not frozen until the joint moves again)
    std::vector<Frame> gap = cut;
    for (std::size_t t = 50; t < 52; ++t) gap[t].state[ue] = JointState::missing;
    const std::vector<ConfidenceLabels> g = run(jc, gap);
    // (from frame 56: the hold the freeze started at frame 49, continuity_hold_s, runs out first)
    for (std::size_t t = 56; t < gap.size(); ++t) CHECK(g[t].label[ue] == Label::confident);
    // A joint the capture holds exactly throughout, with a flip from frame 30 to 40: the flip
    // and its undo are a fault's edges, not motion, so the repeats after the undo are not a
    // stale value either.
    std::vector<Frame> held = to_frames(synthetic_motion(s, 90));
    for (std::size_t t = 0; t < held.size(); ++t) {
      held[t].pose.local_rotations[ue] = held[0].pose.local_rotations[ue];
      if (t >= 30 && t < 40)
        held[t].pose.local_rotations[ue] = math::normalize_or_identity(held[0].pose.local_rotations[ue] * math::from_axis_angle(axis, 150.f * kDeg));
    }
    const std::vector<ConfidenceLabels> c = run(jc, held);
    check_flagged(s, c[30], el, Cue::continuity);  // the flip
    // (the range-of-motion cue, which the flip about the hinge axis also fired, releases within 0.1 s)
    for (std::size_t t = 45; t < held.size(); ++t) CHECK(c[t].label[ue] == Label::confident);
  }
}

TEST_CASE("Resumption: the step that ends a long flip or a freeze neither fires nor holds", "[confidence][continuity]") {
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const LimitTable limits = LimitTable::defaults_for(s);
    const int el = limb_of(limbs, false, true)->hinge;
    const auto ue = static_cast<std::size_t>(el);
    // a 170-degree twist flip of the elbow for 0.8 s (longer than the 0.5 s latch, within
    // the 2 s the flip is remembered, ConfidenceConfig::flip_memory_s), then undone
    std::vector<Frame> flip = to_frames(synthetic_motion(s, 120));
    for (std::size_t t = 30; t < 54; ++t)
      flip[t].pose.local_rotations[ue] = math::normalize_or_identity(flip[t].pose.local_rotations[ue] * math::from_axis_angle(limits.limit(el).axis, 170.f * kDeg));
    ConfidenceConfig off;
    off.resume_after_faults = false;
    off.range_of_motion_enabled = false;  // continuity alone
    ConfidenceConfig on = off;
    on.resume_after_faults = true;
    JointConfidence<> with(s, limits, on), without(s, limits, off);
    const std::vector<ConfidenceLabels> a = run(with, flip), b = run(without, flip);
    check_flagged(s, a[30], el, Cue::continuity);  // the flip itself
    for (std::size_t t = 54; t < 120; ++t) CHECK(a[t].label[ue] == Label::confident);  // back: confident from the undo on
    // a roll flip is held until its undo, beyond jump_latch_max_s (0.5 s), and repaired in
    // place: the measurement times unflip is the elbow without the flip
    CHECK(a[50].label[ue] == Label::low);
    CHECK(a[50].flipped[ue]);
    CHECK(math::geodesic_angle(flip[50].pose.local_rotations[ue] * a[50].unflip[ue],
                               math::normalize_or_identity(flip[50].pose.local_rotations[ue] *
                                                           math::from_axis_angle(limits.limit(el).axis, -170.f * kDeg))) < 1e-3f);
    // without the rule the undo still ends the latch (a step back), but fires itself and
    // holds the tracker's first good frames low until the elbow moves consistently again
    CHECK(b[54].label[ue] == Label::low);
    CHECK(b[70].label[ue] == Label::confident);
    // a frozen elbow for 20 frames, then tracked again
    std::vector<Frame> frozen = to_frames(synthetic_motion(s, 120));
    for (std::size_t t = 31; t < 50; ++t) frozen[t].pose.local_rotations[ue] = frozen[30].pose.local_rotations[ue];
    const std::vector<ConfidenceLabels> f = run(with, frozen), g = run(without, frozen);
    check_flagged(s, f[45], el, Cue::continuity);
    for (std::size_t t = 50; t < 120; ++t) CHECK(f[t].label[ue] == Label::confident);
    // without the rule the freeze's hold outlasts it, until the joint has moved consistently
    // for release_s (re-acquisition: 3 frames at 30 fps from the first good one, frame 50)
    CHECK(g[50].label[ue] == Label::low);
    CHECK(g[51].label[ue] == Label::low);
    for (std::size_t t = 52; t < 120; ++t) CHECK(g[t].label[ue] == Label::confident);
    // the mirror image behaves the same
    const int er = s.mirror(el);
    const std::vector<ConfidenceLabels> m = run(with, mirrored(s, flip));
    check_flagged(s, m[30], er, Cue::continuity);
    for (std::size_t t = 60; t < 120; ++t) CHECK(m[t].label[static_cast<std::size_t>(er)] == Label::confident);
    // a roll flip of 4 s, longer than flip_memory_s, while the arm moves on: held and
    // repaired in place until its undo, whatever the memory, and the undo is a resumption
    std::vector<Frame> longer = to_frames(synthetic_motion(s, 200));
    for (std::size_t t = 30; t < 150; ++t)
      longer[t].pose.local_rotations[ue] = math::normalize_or_identity(longer[t].pose.local_rotations[ue] * math::from_axis_angle(limits.limit(el).axis, 170.f * kDeg));
    ConfidenceConfig short_memory = on;
    short_memory.flip_memory_s = 1.f;
    JointConfidence<> forgetful(s, limits, short_memory);
    for (JointConfidence<>* jc : {&with, &forgetful}) {
      const std::vector<ConfidenceLabels> l = run(*jc, longer);
      for (std::size_t t = 30; t < 150; ++t) {
        CHECK(l[t].label[ue] == Label::low);
        CHECK(l[t].flipped[ue]);
      }
      for (std::size_t t = 150; t < 200; ++t) CHECK(l[t].label[ue] == Label::confident);
    }
    // a jump that is no roll (the elbow swung 130 degrees off its bone) is held for
    // jump_latch_max_s and remembered for flip_memory_s: its undo 1.5 s later is a resumption
    // by default, and latches as a new jump with a memory of 1 s
    const glm::vec3 across = glm::normalize(glm::cross(limits.limit(el).axis, limits.limit(el).reference + limits.limit(el).axis));
    std::vector<Frame> swung = to_frames(synthetic_motion(s, 120));
    for (std::size_t t = 30; t < 75; ++t)
      swung[t].pose.local_rotations[ue] = math::normalize_or_identity(swung[t].pose.local_rotations[ue] * math::from_axis_angle(across, 130.f * kDeg));
    const std::vector<ConfidenceLabels> sw = run(with, swung), sf = run(forgetful, swung);
    CHECK(sw[31].label[ue] == Label::low);
    CHECK_FALSE(sw[31].flipped[ue]);
    for (std::size_t t = 75; t < 120; ++t) CHECK(sw[t].label[ue] == Label::confident);
    CHECK(sf[75].label[ue] == Label::low);
  }
}

/// The left upper arm, its hinge (the elbow) and its bone axis in its own frame, for the tests
/// of rolls at a high rate; judged by continuity alone.
struct UpperArm {
  LimitTable limits;
  int hinge, upper;
  glm::vec3 axis;
  ConfidenceConfig config;
  explicit UpperArm(const Skeleton& s)
      : limits(LimitTable::defaults_for(s)), hinge(limb_of(eval::find_limbs(s), false, true)->hinge), upper(s.parent(hinge)),
        axis(glm::normalize(s.offset(hinge))) {
    config.range_of_motion_enabled = false;
    config.interference_enabled = false;
  }
};

TEST_CASE("A roll flip undone over several frames at a high rate is released", "[confidence][continuity]") {
  // At 120 fps a tracker may turn a roll back over a few frames, none of them half the flip,
  // after the arm has swung far from where the flip began (so it is not back where it was):
  // the undo is found from the baseline frame after the flip too, and the hold that lasts
  // until the undo ends, not at the end of the stream.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const UpperArm arm(s);
    const LimitTable& limits = arm.limits;
    const int hinge = arm.hinge, upper = arm.upper;
    const auto uu = static_cast<std::size_t>(upper);
    const glm::vec3 axis = arm.axis;
    const glm::vec3 across = glm::normalize(glm::cross(axis, std::abs(axis.x) < 0.9f ? glm::vec3(1.f, 0.f, 0.f) : glm::vec3(0.f, 1.f, 0.f)));
    const int fps = 120, start = 120, stop = 480, ramp = 4, count = 720;  // a 3 s flip, undone over 4 frames
    for (bool child_turned : {false, true}) {  // the flip in the bone's local rotation, or in its global one
      INFO("child turned back: " << child_turned);
      std::vector<Frame> frames = to_frames(synthetic_motion(s, count, fps));
      for (int t = start; t < count; ++t) {
        // the arm swings 100 degrees off the motion during the flip, and stays there
        const float swing = 100.f * kDeg * std::min(1.f, static_cast<float>(t - start) / static_cast<float>(stop - start));
        const float share = t < stop ? 1.f : std::max(0.f, 1.f - static_cast<float>(t - stop + 1) / static_cast<float>(ramp));
        const glm::quat roll = math::from_axis_angle(axis, share * 170.f * kDeg);
        glm::quat& r = frames[static_cast<std::size_t>(t)].pose.local_rotations[uu];
        glm::quat& h = frames[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(hinge)];
        r = math::normalize_or_identity(r * math::from_axis_angle(across, swing) * roll);
        if (child_turned) h = math::normalize_or_identity(glm::conjugate(roll) * h);
      }
      const ConfidenceConfig& c = arm.config;
      JointConfidence<> jc(s, limits, c);
      const std::vector<ConfidenceLabels> l = run(jc, frames);
      CHECK(l[static_cast<std::size_t>(start)].flipped[uu]);
      for (int t = start; t < stop; ++t) CHECK(l[static_cast<std::size_t>(t)].label[uu] == Label::low);
      // the steps of the undo are as fast as a jump: held for continuity_hold_s after them, then
      // trusted (at most the baseline later: its span still holds the last step), the arm and
      // the limb below it
      const double done_s = frames[static_cast<std::size_t>(stop + ramp - 1)].time_s + static_cast<double>(c.continuity_hold_s) + c.continuity_baseline_s;
      for (int t = stop + ramp; t < count; ++t)
        if (frames[static_cast<std::size_t>(t)].time_s > done_s + 1e-6) {
          CHECK(l[static_cast<std::size_t>(t)].label[uu] == Label::confident);
          CHECK(l[static_cast<std::size_t>(t)].label[static_cast<std::size_t>(hinge)] == Label::confident);
        }
    }
  }
}

TEST_CASE("A flip ramped in over a few frames at a high rate: its undo is no new flip", "[confidence][continuity]") {
  // The calibration's flip is a step of jump_latch_rad within 1/30 s (one frame at 30 fps). At
  // 120 fps a tracker may turn the roll over 3 frames, no step reaching the latch, and back in
  // one: the speed test flags the turn, and the step back must be its undo (a resumption), not
  // a new flip of the flipped roll trusted meanwhile, held while the tracker is right again.
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const UpperArm arm(s);
    const auto uu = static_cast<std::size_t>(arm.upper);
    const int fps = 120, start = 120, stop = 240, ramp = 3, count = 480;  // a 1 s flip, ramped in over 3 frames
    std::vector<Frame> frames = to_frames(synthetic_motion(s, count, fps));
    for (int t = start; t < stop; ++t) {
      const float share = std::min(1.f, static_cast<float>(t - start + 1) / static_cast<float>(ramp));
      glm::quat& r = frames[static_cast<std::size_t>(t)].pose.local_rotations[uu];
      r = math::normalize_or_identity(r * math::from_axis_angle(arm.axis, share * 180.f * kDeg));
    }
    JointConfidence<> jc(s, arm.limits, arm.config);
    const std::vector<ConfidenceLabels> l = run(jc, frames);
    check_flagged(s, l[static_cast<std::size_t>(start + ramp - 1)], arm.upper, Cue::continuity);
    for (int t = stop; t < count; ++t) CHECK(l[static_cast<std::size_t>(t)].label[uu] == Label::confident);
  }
}

TEST_CASE("Roll steps: a bone rolled about itself, its child turned back, keeps every centre and is no fault", "[confidence][continuity]") {
  // A tracker that flips a bone's roll in its global orientation (the child turned back by
  // as much, ConfidenceConfig::roll_steps_keep_centres) moves no joint centre: below the flip
  // latch it is no jump, above it a flip as before, and the hinge below reads bent backwards
  // only in the flipped roll. The same roll with the child's rotation kept moves the limb
  // below the hinge: a fault, flagged as before.
  for (const Skeleton& s : all_skeletons()) {
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const LimitTable limits = LimitTable::defaults_for(s);
    for (bool leg : {false, true}) {
      const int hinge = limb_of(limbs, leg, true)->hinge;
      const int upper = s.parent(hinge);
      const glm::vec3 axis = glm::normalize(s.offset(hinge));  // the upper bone, in its own frame
      ConfidenceConfig on;  // the hinge judged by its bend alone, as the Pipeline does
      on.range_of_motion_hinge_bend_only = true;
      on.range_of_motion_joints.fill(false);
      on.range_of_motion_joints[static_cast<std::size_t>(hinge)] = true;
      ConfidenceConfig off = on;
      off.roll_steps_keep_centres = false;
      // at 30 fps in one frame; at 120 fps over 3 frames, and back (no single step reaches
      // half the flip latch there: the speed over the 1/30 s baseline finds it)
      for (const int fps : {30, 120}) {
        const int ramp = fps == 30 ? 1 : 3, start = fps, stop = 2 * fps, count = 3 * fps;
        for (float deg : {100.f, 180.f}) {
          for (bool child_turned : {true, false}) {
            INFO(s.name() << " " << s.joint_name(upper) << " rolled " << deg << " deg at " << fps << " fps over " << ramp
                          << " frames for 1 s, child turned back: " << child_turned);
            // the hinge bent 30 degrees further: a roll of the upper bone shows in where the limb
            // below lies (a straight limb lies along the roll's axis: nothing to tell)
            std::vector<Frame> clean = to_frames(synthetic_motion(s, count, fps));
            for (Frame& f : clean) {
              glm::quat& h = f.pose.local_rotations[static_cast<std::size_t>(hinge)];
              h = math::normalize_or_identity(h * math::from_axis_angle(limits.limit(hinge).reference, 30.f * kDeg));
            }
            std::vector<Frame> frames = clean;
            for (int t = start; t < stop; ++t) {
              const float share = std::min({1.f, static_cast<float>(t - start + 1) / static_cast<float>(ramp),
                                            static_cast<float>(stop - t) / static_cast<float>(ramp)});
              const glm::quat roll = math::from_axis_angle(axis, share * deg * kDeg);
              glm::quat& u = frames[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(upper)];
              glm::quat& h = frames[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(hinge)];
              u = math::normalize_or_identity(u * roll);
              if (child_turned) h = math::normalize_or_identity(glm::conjugate(roll) * h);
            }
            // the centres: as before the roll, or the limb below the hinge moved
            GlobalPose a, b;
            forward_kinematics(s, clean[static_cast<std::size_t>(start + fps / 2)].pose, a);
            forward_kinematics(s, frames[static_cast<std::size_t>(start + fps / 2)].pose, b);
            float moved = 0.f;
            for (int j = 0; j < s.joint_count(); ++j)
              moved = std::max(moved, glm::length(a.positions_m[static_cast<std::size_t>(j)] - b.positions_m[static_cast<std::size_t>(j)]));
            CHECK((moved < 1e-4f) == child_turned);
            JointConfidence<> with(s, limits, on), without(s, limits, off);
            const std::vector<ConfidenceLabels> la = run(with, frames), lb = run(without, frames);
            int flagged_with = 0, flagged_without = 0;
            bool jump_seen = false;
            for (std::size_t t = 0; t < frames.size(); ++t) {
              flagged_with += count_flagged(la[t]);
              flagged_without += count_flagged(lb[t]);
              const bool onset = static_cast<int>(t) >= start && static_cast<int>(t) < start + ramp + 2;
              jump_seen = jump_seen || (onset && la[t].label[static_cast<std::size_t>(upper)] == Label::low &&
                                        la[t].decided_by[static_cast<std::size_t>(upper)] == Cue::continuity);
            }
            // judged as any step without the rule; with it, a roll below the flip latch is no
            // fault, one above it a flip repaired in place (its hinge never judged bent
            // backwards); a roll that moves the limb is a jump
            CHECK(flagged_without > 0);
            const bool latched = ramp == 1 && deg * kDeg >= on.jump_latch_rad;
            if (child_turned && !latched) {
              CHECK(flagged_with == 0);
            } else if (child_turned) {
              CHECK(la[static_cast<std::size_t>(start)].flipped[static_cast<std::size_t>(upper)]);
              for (std::size_t t = 0; t < frames.size(); ++t) CHECK(la[t].decided_by[static_cast<std::size_t>(hinge)] != Cue::range_of_motion);
            } else {
              CHECK(jump_seen);
            }
          }
        }
      }
    }
  }
}

TEST_CASE("Joints without data are not evaluated (CMU fingers and eyes, or by mask)", "[confidence]") {
  const Skeleton s = cmu_skeleton();
  JointConfidence<> jc(s, LimitTable::defaults_for(s));
  int excluded = 0;
  for (int j = 0; j < s.joint_count(); ++j) {
    excluded += !jc.evaluated(j);
    const std::string& n = s.joint_name(j);
    const bool finger = n.find("Thumb") != std::string::npos || n.find("Index") != std::string::npos || n.find("Mid") != std::string::npos ||
                        n.find("Ring") != std::string::npos || n.find("Pinky") != std::string::npos || n.find("Eye") != std::string::npos;
    CHECK(jc.evaluated(j) == !finger);
  }
  CHECK(excluded == 22);
  // a wildly moving finger is never flagged by its own cues
  std::vector<Frame> frames = to_frames(synthetic_motion(s, 20));
  const int finger = s.index_of("lIndex1");
  for (std::size_t t = 0; t < frames.size(); ++t)
    frames[t].pose.local_rotations[static_cast<std::size_t>(finger)] = math::from_axis_angle(glm::vec3(0.f, 0.f, 1.f), (t % 2) ? 3.f : -3.f);
  const std::vector<ConfidenceLabels> out = run(jc, frames);
  for (const ConfidenceLabels& l : out) {
    CHECK(l.label[static_cast<std::size_t>(finger)] == Label::confident);
    CHECK_FALSE(l.evaluated[static_cast<std::size_t>(finger)]);
  }
  // by mask on a sensor layout
  const Skeleton k = layouts::kinect_v2();
  ConfidenceConfig cfg;
  cfg.evaluate[static_cast<std::size_t>(k.index_of("HandTipLeft"))] = false;
  JointConfidence<> masked(k, LimitTable::defaults_for(k), cfg);
  CHECK_FALSE(masked.evaluated(k.index_of("HandTipLeft")));
  CHECK(masked.evaluated(k.index_of("HandLeft")));
  CHECK(is_dataless_joint_name("rPinky2"));
  CHECK(is_dataless_joint_name("leftEye"));
  CHECK_FALSE(is_dataless_joint_name("ThumbLeft"));
  CHECK_FALSE(is_dataless_joint_name("lHand"));
  CHECK_FALSE(is_dataless_joint_name("rMiddleFinger"));
}

TEST_CASE("evaluate() allocates nothing per frame", "[confidence][alloc]") {
  for (const Skeleton& s : {cmu_skeleton(), layouts::kinect_v2()}) {
    std::vector<Frame> frames = to_frames(synthetic_motion(s, 300));
    // some of everything: a jump, a backwards elbow, a missing joint, an inferred joint
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    const eval::Limb* arm = limb_of(limbs, false, true);
    frames[100].pose.local_rotations[static_cast<std::size_t>(arm->chain[0])] = math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), 2.f);
    frames[150].state[static_cast<std::size_t>(arm->hinge)] = JointState::missing;
    frames[151].state[static_cast<std::size_t>(arm->hinge)] = JointState::inferred;
    frames[200].pose = forearm_through_torso(s, *arm);
    JointConfidence<> jc(s, LimitTable::defaults_for(s));
    ConfidenceLabels l;
    int flagged = 0;
    g_allocations = 0;
    g_counting = true;
    for (const Frame& f : frames) {
      jc.evaluate(f, l);
      flagged += count_flagged(l);
    }
    jc.reset();
    g_counting = false;
    CHECK(g_allocations.load() == 0);
    CHECK(flagged > 0);
  }
  // the counter itself works
  g_allocations = 0;
  g_counting = true;
  std::vector<int>* v = new std::vector<int>(100);
  g_counting = false;
  delete v;
  CHECK(g_allocations.load() >= 1);
}

// --- clean CMU motion and injected faults ---------------------------------------------

namespace {

/// Files whose false-flag figure exceeds 0.5 % for a documented reason (docs/confidence.md,
/// "Clean CMU motion"), with the bound the test holds them to. Everything else: 0.5 %.
double allowed_false_flags_percent(const std::string& file) {
  static const std::map<std::string, double> known = {
      // dance (subject 05): legs crossing in 5th position and rond de jambe (thigh and
      // shank capsules of the one CMU rig, whose proportions are not the dancer's, pass
      // through each other: interference), flips of the raw data held by the flip latch
      // after the defect window, foot and thigh excursions beyond the learned limits.
      // Figures of 14 Dec (tapered leg capsules): 05_05 0.54, 05_06 3.45, 05_08 2.34, 05_11 1.61,
      // 05_14 1.02, 05_16 3.83 %. (05_02 and 05_03, 0.61 / 1.19 % before, are now at or below
      // 0.5 %: their flags lay in roll transfers of the raw data, defect (4) of defect_mask.)
      {"05_05.bvh", 1.0}, {"05_06.bvh", 3.5}, {"05_08.bvh", 3.0}, {"05_11.bvh", 2.0}, {"05_14.bvh", 1.5}, {"05_16.bvh", 4.0},
      // the capture holds the neck and shoulders exactly for 4-9 frames at the start
      // (frozen in the data, shorter than defect (3)'s 32 native frames): 4.03 %
      {"03_02.bvh", 4.5},
      // a broken clip: knee and thigh spins through the take, a shoulder step of 76 degrees
      // out of rest in its first frame: 4.98 %
      {"09_10.bvh", 5.5},
      // brisk walk, 1365 joint-frames: one 5-frame knee excursion beyond the limits learned
      // from the 17 sample clips (0 % with the limits of the 67 shared clips): 0.73 %
      {"07_12.bvh", 1.0},
  };
  const auto it = known.find(file);
  return it == known.end() ? 0.5 : it->second;
}

/// The limit table a CMU-database user would run with: learned from the whole set
/// (percentile 99.9 + 10 degrees, rig artefacts screened) united with the literature table.
void check_clean(const std::vector<std::string>& files, const char* title) {
  const std::map<std::string, CleanFigures> figs = clean_figures(files, OperatingPoint{});
  long ev = 0, fl = 0, runs = 0, short_runs = 0;
  std::printf("\n%s: false flags on clean CMU motion at 30 fps (fingers, eyes and data defects aside)\n", title);
  for (const auto& [file, f] : figs) {
    const double pct = f.percent();
    const double raw = percent_of(f.flagged + f.defect_flagged, f.evaluated + f.defect);
    std::printf("  %s  %6.3f %%  (%ld of %ld joint-frames; %ld in data defects, %ld of them flagged; %.3f %% counting them)\n", file.c_str(), pct,
                f.flagged, f.evaluated, f.defect, f.defect_flagged, raw);
    INFO(file << ": " << pct << " %");
    CHECK(pct <= allowed_false_flags_percent(file));
    ev += f.evaluated;
    fl += f.flagged;
    runs += f.low_runs;
    short_runs += f.short_runs;
  }
  const double total = percent_of(fl, ev);
  std::printf("  all %zu files  %6.3f %%; %ld runs of low frames, %ld of them shorter than 3 frames\n", figs.size(), total, runs, short_runs);
  CHECK(total <= 0.5);
  CHECK(short_runs == 0);  // no flicker: hysteresis and holds keep every low label for 3 frames or more
}

void check_recall(const std::vector<std::string>& files, const char* title) {
  const Recall r = fault_recall(files, OperatingPoint{});
  std::printf("\n%s: recall of corrupted joint-frames per fault type, and the deciding cue\n", title);
  std::printf("  %-16s %9s %7s  %7s %10s %15s %12s %9s\n", "fault", "corrupted", "recall", "sensor", "continuity", "range_of_motion", "interference", "hierarchy");
  for (int k = 0; k < eval::kFaultTypeCount; ++k) {
    const auto ku = static_cast<std::size_t>(k);
    std::printf("  %-16s %9ld %7.3f  %7ld %10ld %15ld %12ld %9ld\n", eval::to_string(static_cast<eval::FaultType>(k)), r.corrupted[ku], r.of(k),
                r.by_cue[ku][1], r.by_cue[ku][2], r.by_cue[ku][3], r.by_cue[ku][4], r.by_cue[ku][5]);
    CHECK(r.corrupted[ku] > 0);
  }
  const double overall = r.overall();
  std::printf("  overall recall %.3f (%ld of %ld)\n", overall, r.total_found(), r.total_corrupted());
  CHECK(overall >= 0.9);
}

bool sanitized() {
#if defined(__SANITIZE_ADDRESS__)
  return true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  return true;
#else
  return false;
#endif
#else
  return false;
#endif
}

std::vector<std::string> shared_files() {
  std::vector<std::string> files = bvh_files(shared_cmu_dir());
  if (sanitized()) {  // keep the sanitizer build fast: every third file
    std::vector<std::string> some;
    for (std::size_t i = 0; i < files.size(); i += 3) some.push_back(files[i]);
    files = some;
  }
  return files;
}

}  // namespace

TEST_CASE("Clean CMU sample clips: at most 0.5 % of joint-frames flagged", "[confidence][data]") {
  const std::vector<std::string> files = bvh_files(sample_cmu_dir());
  REQUIRE(files.size() >= 10);
  check_clean(files, "sample clips");
}

TEST_CASE("Clean CMU shared clips: at most 0.5 % of joint-frames flagged", "[confidence][data][shared]") {
  const std::vector<std::string> files = shared_files();
  if (files.empty()) {
    WARN("shared CMU data not found at " << shared_cmu_dir() << ": skipped");
    return;
  }
  check_clean(files, "shared clips");
}

TEST_CASE("Faults injected into the CMU sample clips: recall >= 0.9", "[confidence][faults]") {
  check_recall(bvh_files(sample_cmu_dir()), "sample clips");
}

TEST_CASE("Faults injected into the CMU shared clips: recall >= 0.9", "[confidence][faults][shared]") {
  const std::vector<std::string> files = shared_files();
  if (files.empty()) {
    WARN("shared CMU data not found at " << shared_cmu_dir() << ": skipped");
    return;
  }
  check_recall(files, "shared clips");
}

TEST_CASE("Rates: clean motion at 30, 60 and 120 fps is flagged alike; a jump is seen at each", "[confidence][continuity][rates]") {
  // The sample clips at their native 120 fps and resampled: the continuity cue measures
  // over a 1/30 s baseline, so the share of clean joint-frames it flags must not grow with
  // the rate (before the baseline: 120 fps flagged several times more).
  ConfidenceConfig cc;
  cc.range_of_motion_enabled = false;  // as in the pipeline
  for (const std::string& file : bvh_files(sample_cmu_dir())) {
    INFO(base_name(file));
    const Motion native = load_cmu_native(file);
    std::array<double, 3> share{};
    const std::array<double, 3> rates = {30.0, 60.0, 120.0};
    for (std::size_t r = 0; r < rates.size(); ++r) {
      const Motion m = resample(native, rates[r]);
      JointConfidence<> jc(m.skeleton, LimitTable::defaults_for(m.skeleton), cc);
      long flagged = 0, total = 0;
      for (const ConfidenceLabels& l : run(jc, to_frames(m)))
        for (int j = 0; j < l.joint_count; ++j) {
          if (!l.evaluated[static_cast<std::size_t>(j)]) continue;
          ++total;
          flagged += l.decided_by[static_cast<std::size_t>(j)] == Cue::continuity;
        }
      share[r] = percent_of(flagged, total);
    }
    INFO("continuity flags % at 30 / 60 / 120 fps: " << share[0] << " / " << share[1] << " / " << share[2]);
    CHECK(share[1] <= 1.5 * share[0] + 0.1);
    CHECK(share[2] <= 1.5 * share[0] + 0.1);
  }
  // a 90-degree jump of the elbow for 0.5 s is flagged from its first frame at every rate
  const Skeleton s = layouts::kinect_v2();
  const int el = s.index_of("ElbowLeft");
  const LimitTable limits = LimitTable::defaults_for(s);
  for (double fps : {30.0, 60.0, 120.0}) {
    INFO(fps << " fps");
    std::vector<Frame> frames = to_frames(synthetic_motion(s, static_cast<int>(3 * fps), fps));
    const auto first = static_cast<std::size_t>(fps), last = static_cast<std::size_t>(1.5 * fps);
    for (std::size_t t = first; t < last; ++t)
      frames[t].pose.local_rotations[static_cast<std::size_t>(el)] =
          math::normalize_or_identity(frames[t].pose.local_rotations[static_cast<std::size_t>(el)] * math::from_axis_angle(limits.limit(el).reference, 90.f * kDeg));
    JointConfidence<> jc(s, limits);
    const std::vector<ConfidenceLabels> out = run(jc, frames);
    check_flagged(s, out[first], el, Cue::continuity);
  }
}

TEST_CASE("Re-acquisition: an inferred guess that ends, and a jump that settles, are trusted again within release_s", "[confidence][continuity]") {
  const Skeleton s = layouts::kinect_v2();
  const int el = s.index_of("ElbowLeft");
  const auto ue = static_cast<std::size_t>(el);
  const LimitTable limits = LimitTable::defaults_for(s);
  const ConfidenceConfig cfg;
  for (double fps : {30.0, 120.0}) {
    INFO(fps << " fps");
    const auto at = [&](double seconds) { return static_cast<std::size_t>(std::lround(seconds * fps)); };
    // the tracker's guess for 0.8 s: the elbow bent 90 degrees further, state inferred;
    // then tracked again (one step back to the truth)
    std::vector<Frame> frames = to_frames(synthetic_motion(s, static_cast<int>(3 * fps), fps));
    for (std::size_t t = at(1.0); t < at(1.8); ++t) {
      frames[t].pose.local_rotations[ue] =
          math::normalize_or_identity(frames[t].pose.local_rotations[ue] * math::from_axis_angle(limits.limit(el).reference, 90.f * kDeg));
      frames[t].state[ue] = JointState::inferred;
    }
    JointConfidence<> jc(s, limits, cfg);
    const std::vector<ConfidenceLabels> out = run(jc, frames);
    check_flagged(s, out[at(1.5)], el, Cue::sensor);
    // the step back is the measurement coming back: confident at once
    for (std::size_t t = at(1.8); t < frames.size(); ++t) CHECK(out[t].label[ue] == Label::confident);
    // the same guess without the sensor's word: the step back fires, and the hold ends
    // once the elbow has moved consistently for release_s (the step and the settling after
    // it span two baselines), before continuity_hold_s
    for (Frame& f : frames) f.state[ue] = JointState::tracked;
    JointConfidence<> blind(s, limits, cfg);
    const std::vector<ConfidenceLabels> b = run(blind, frames);
    CHECK(b[at(1.8)].label[ue] == Label::low);
    const std::size_t released = at(1.8) + at(2.0 * cfg.continuity_baseline_s + static_cast<double>(cfg.release_s)) + 1;
    CHECK(released < at(1.8) + at(static_cast<double>(cfg.continuity_hold_s) + cfg.continuity_baseline_s));
    for (std::size_t t = released; t < frames.size(); ++t) CHECK(b[t].label[ue] == Label::confident);
    // bent 70 degrees backwards instead (tracked): the range-of-motion cue holds it, so the
    // step back comes out of a fault the body cues saw, and the motion after it is judged from
    // the new value on: trusted again release_s after the step, one baseline sooner
    std::vector<Frame> bent = to_frames(synthetic_motion(s, static_cast<int>(3 * fps), fps));
    for (std::size_t t = at(1.0); t < at(1.8); ++t)
      bent[t].pose.local_rotations[ue] =
          math::from_axis_angle(limits.limit(el).reference, (-70.f + 5.f * std::sin(static_cast<float>(t) / static_cast<float>(fps))) * kDeg);
    JointConfidence<> body(s, limits, cfg);
    const std::vector<ConfidenceLabels> c = run(body, bent);
    check_flagged(s, c[at(1.5)], el, Cue::range_of_motion);
    CHECK(c[at(1.8)].label[ue] == Label::low);
    const std::size_t back = at(1.8) + at(cfg.continuity_baseline_s + static_cast<double>(cfg.release_s)) + 1;
    for (std::size_t t = back; t < bent.size(); ++t) CHECK(c[t].label[ue] == Label::confident);
  }
}

TEST_CASE("abrupt: low only for a sudden move, not for a flip, a freeze or shaking", "[confidence][continuity]") {
  const Skeleton s = layouts::kinect_v2();
  const int el = s.index_of("ElbowLeft");
  const auto ue = static_cast<std::size_t>(el);
  const LimitTable limits = LimitTable::defaults_for(s);
  const glm::vec3 h = limits.limit(el).reference, axis = limits.limit(el).axis;
  auto run_with = [&](const std::function<void(std::vector<Frame>&)>& edit) {
    std::vector<Frame> frames = to_frames(synthetic_motion(s, 90));
    edit(frames);
    JointConfidence<> jc(s, limits);
    return run(jc, frames);
  };
  // a sudden 90-degree jump of the bend that stays: abrupt while flagged
  const auto jump = run_with([&](std::vector<Frame>& f) {
    for (std::size_t t = 30; t < f.size(); ++t)
      f[t].pose.local_rotations[ue] = math::normalize_or_identity(f[t].pose.local_rotations[ue] * math::from_axis_angle(h, 90.f * kDeg));
  });
  check_flagged(s, jump[30], el, Cue::continuity);
  CHECK(jump[30].abrupt[ue]);
  CHECK_FALSE(jump[30].flipped[ue]);
  for (std::size_t t = 0; t < 30; ++t) CHECK_FALSE(jump[t].abrupt[ue]);
  // a roll flip: flipped, not abrupt
  const auto flip = run_with([&](std::vector<Frame>& f) {
    for (std::size_t t = 30; t < 50; ++t)
      f[t].pose.local_rotations[ue] = math::normalize_or_identity(f[t].pose.local_rotations[ue] * math::from_axis_angle(axis, 170.f * kDeg));
  });
  CHECK(flip[35].flipped[ue]);
  CHECK_FALSE(flip[35].abrupt[ue]);
  // a freeze: not abrupt
  const auto frozen = run_with([&](std::vector<Frame>& f) {
    for (std::size_t t = 31; t < 60; ++t) f[t].pose.local_rotations[ue] = f[30].pose.local_rotations[ue];
  });
  check_flagged(s, frozen[45], el, Cue::continuity);
  CHECK_FALSE(frozen[45].abrupt[ue]);
  // shaking: noisy, not abrupt
  const auto shaking = run_with([&](std::vector<Frame>& f) {
    for (std::size_t t = 30; t < 60; ++t)
      f[t].pose.local_rotations[ue] = math::normalize_or_identity(f[t].pose.local_rotations[ue] * math::from_axis_angle(h, (t % 2 ? 25.f : -25.f) * kDeg));
  });
  CHECK(shaking[45].noisy[ue]);
  CHECK_FALSE(shaking[45].abrupt[ue]);
}
