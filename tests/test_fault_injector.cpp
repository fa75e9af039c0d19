// Fault injector: determinism, each fault model does what its comment says, the
// ground-truth mask, limbs of every skeleton, dropped frames; the repair error metric.
#include "confidence_data.hpp"

#include <posegraft/tools/metrics.hpp>

#include <catch2/catch.hpp>

using namespace posegraft;
using namespace confidence_test;

namespace {

Motion cmu_walk() { return at_30fps(load_cmu_native(sample_cmu_dir() + "/09_12.bvh")); }  // 16 s of walking

eval::FaultConfig only(eval::FaultType type) {
  eval::FaultConfig c;
  c.enabled.fill(false);
  c.enabled[static_cast<std::size_t>(type)] = true;
  c.events_per_second = 1.0;
  return c;
}

std::vector<Motion> test_motions() {
  return {cmu_walk(), synthetic_motion(layouts::kinect_v2(), 300), synthetic_motion(layouts::nite2(), 300),
          synthetic_motion(layouts::azure_kinect(), 300)};
}

}  // namespace

TEST_CASE("Limbs of the CMU skeleton and the sensor layouts", "[faults]") {
  for (const Motion& m : test_motions()) {
    const Skeleton& s = m.skeleton;
    INFO(s.name());
    const std::vector<eval::Limb> limbs = eval::find_limbs(s);
    REQUIRE(limbs.size() == 4);
    int legs = 0, left = 0;
    for (const eval::Limb& l : limbs) {
      legs += l.leg;
      left += l.left;
      CHECK(l.hinge >= 0);
      CHECK(l.mirror_limb >= 0);
      CHECK(limbs[static_cast<std::size_t>(l.mirror_limb)].leg == l.leg);
      CHECK(limbs[static_cast<std::size_t>(l.mirror_limb)].left != l.left);
      CHECK(l.chain.size() >= 2);
    }
    CHECK(legs == 2);
    CHECK(left == 2);
  }
  // no mirror pairs: an error, not a crash
  Motion single;
  JointDesc d;
  d.name = "root";
  single.skeleton = Skeleton({d}, "one");
  single.frames.push_back(Pose(1));
  CHECK_THROWS_WITH(eval::inject_faults(single, eval::FaultConfig(), 1), Catch::Contains("no limbs"));
  Motion empty;
  empty.skeleton = layouts::nite2();
  CHECK_THROWS_WITH(eval::inject_faults(empty, eval::FaultConfig(), 1), Catch::Contains("no frames"));
}

TEST_CASE("Deterministic per seed", "[faults]") {
  const Motion m = cmu_walk();
  const eval::FaultedSequence a = eval::inject_faults(m, eval::FaultConfig(), 42);
  const eval::FaultedSequence b = eval::inject_faults(m, eval::FaultConfig(), 42);
  const eval::FaultedSequence c = eval::inject_faults(m, eval::FaultConfig(), 43);
  REQUIRE(a.frames.size() == b.frames.size());
  REQUIRE(a.events.size() == b.events.size());
  REQUIRE(!a.events.empty());
  for (std::size_t i = 0; i < a.events.size(); ++i) {
    CHECK(a.events[i].type == b.events[i].type);
    CHECK(a.events[i].first_frame == b.events[i].first_frame);
    CHECK(a.events[i].joints == b.events[i].joints);
  }
  for (std::size_t t = 0; t < a.frames.size(); ++t)
    for (int j = 0; j < m.skeleton.joint_count(); ++j) {
      CHECK(math::dot(a.frames[t].pose.local_rotations[static_cast<std::size_t>(j)], b.frames[t].pose.local_rotations[static_cast<std::size_t>(j)]) ==
            Approx(1.f).margin(0.f));
      CHECK(a.corrupted[t][static_cast<std::size_t>(j)] == b.corrupted[t][static_cast<std::size_t>(j)]);
    }
  bool differs = a.events.size() != c.events.size();
  for (std::size_t i = 0; !differs && i < a.events.size(); ++i)
    differs = a.events[i].type != c.events[i].type || a.events[i].first_frame != c.events[i].first_frame;
  CHECK(differs);
}

TEST_CASE("Ground truth: corrupted means missing or off the truth by more than the threshold", "[faults]") {
  for (const Motion& m : test_motions()) {
    const eval::FaultConfig cfg;
    const eval::FaultedSequence fs = eval::inject_faults(m, cfg, 7);
    INFO(m.skeleton.name());
    REQUIRE(fs.frames.size() == static_cast<std::size_t>(m.frame_count()));
    long corrupted = 0;
    for (std::size_t t = 0; t < fs.frames.size(); ++t) {
      CHECK(fs.frames[t].time_s == Approx(static_cast<double>(fs.truth_frame[t]) * m.frame_time_s));
      for (int j = 0; j < m.skeleton.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const bool missing = fs.frames[t].state[ju] == JointState::missing;
        const float dev = math::geodesic_angle(fs.frames[t].pose.local_rotations[ju], m.frames[t].local_rotations[ju]);
        const bool expect = !is_dataless_joint_name(m.skeleton.joint_name(j)) && (missing || dev > cfg.corrupt_threshold_rad);
        CHECK(fs.corrupted[t][ju] == expect);
        if (fs.fault_of[t][ju] < 0) {  // untouched joints carry the truth
          CHECK(dev < 1e-5f);
          CHECK(fs.frames[t].state[ju] == JointState::tracked);
        }
        corrupted += fs.corrupted[t][ju];
      }
    }
    CHECK(corrupted > 0);
    // events never overlap and start after the lead-in
    for (std::size_t i = 0; i < fs.events.size(); ++i) {
      CHECK(fs.events[i].first_frame * m.frame_time_s >= cfg.lead_in_s - 1e-9);
      if (i > 0) CHECK(fs.events[i].first_frame >= fs.events[i - 1].first_frame + fs.events[i - 1].frame_count);
    }
  }
}

TEST_CASE("Each fault model does what it says", "[faults]") {
  for (const Motion& m : test_motions()) {
    const Skeleton& s = m.skeleton;
    INFO(s.name());
    const LimitTable limits = LimitTable::defaults_for(s);
    const CapsuleBody body(s);
    for (int k = 0; k < eval::kFaultTypeCount; ++k) {
      const auto type = static_cast<eval::FaultType>(k);
      INFO(eval::to_string(type));
      const eval::FaultedSequence fs = eval::inject_faults(m, only(type), 100 + static_cast<std::uint64_t>(k));
      REQUIRE(!fs.events.empty());
      for (const eval::FaultEvent& e : fs.events) {
        CHECK(e.type == type);
        REQUIRE(!e.joints.empty());
        for (int f = e.first_frame; f < e.first_frame + e.frame_count; ++f) {
          const Frame& fr = fs.frames[static_cast<std::size_t>(f)];
          const Pose& truth = m.frames[static_cast<std::size_t>(fs.truth_frame[static_cast<std::size_t>(f)])];
          const int j = e.joints.front();
          const auto ju = static_cast<std::size_t>(j);
          switch (type) {
            case eval::FaultType::dropout:
              for (int x : e.joints) CHECK(fr.state[static_cast<std::size_t>(x)] == JointState::missing);
              break;
            case eval::FaultType::inferred_wrong:
              for (int x : e.joints) CHECK(fr.state[static_cast<std::size_t>(x)] == JointState::inferred);
              break;
            case eval::FaultType::frozen:
              for (int x : e.joints)
                CHECK(math::geodesic_angle(fr.pose.local_rotations[static_cast<std::size_t>(x)],
                                           fs.frames[static_cast<std::size_t>(e.first_frame)].pose.local_rotations[static_cast<std::size_t>(x)]) < 1e-6f);
              CHECK(fr.state[ju] == JointState::tracked);
              break;
            case eval::FaultType::hyperextension: {
              CHECK(limits.limit(j).kind == LimitKind::hinge);
              const LimitCoordinates c = limits.coordinates(j, fr.pose.local_rotations[ju]);
              CHECK(c.x <= -0.349f + 1e-3f);  // at least 20 degrees past straight
              CHECK(c.x >= -0.873f - 1e-3f);
              CHECK(c.twist == Approx(limits.coordinates(j, truth.local_rotations[ju]).twist).margin(2e-3));
              break;
            }
            case eval::FaultType::twist_flip: {
              const glm::vec3 a = limits.limit(j).axis;
              const glm::quat d = glm::conjugate(truth.local_rotations[ju]) * fr.pose.local_rotations[ju];
              CHECK(std::fabs(math::twist_angle(d, a)) >= 2.61f);  // 150 degrees or more, about the bone
              CHECK(math::geodesic_angle(d, math::from_axis_angle(a, math::twist_angle(d, a))) < 1e-3f);  // only twist
              break;
            }
            case eval::FaultType::jitter_burst:
              for (int x : e.joints) {
                const float dev = math::geodesic_angle(fr.pose.local_rotations[static_cast<std::size_t>(x)], truth.local_rotations[static_cast<std::size_t>(x)]);
                CHECK(dev >= 0.5f * 0.6109f - 1e-3f);
                CHECK(dev <= 0.6109f + 1e-3f);
              }
              break;
            case eval::FaultType::fold_into_body: {
              // the wrist (end of the forearm) is inside the trunk: its forearm capsule
              // penetrates a trunk capsule
              GlobalPose g;
              forward_kinematics(s, fr.pose, g);
              std::array<float, kMaxJoints> pen{};
              body.evaluate(g, pen);
              CHECK(pen[static_cast<std::size_t>(e.joints[1])] > 0.f);
              break;
            }
            case eval::FaultType::left_right_swap: {
              // each knee sits where the other leg's knee was, up to the hip offset
              GlobalPose g, gt;
              forward_kinematics(s, fr.pose, g);
              forward_kinematics(s, truth, gt);
              const std::vector<eval::Limb> limbs = eval::find_limbs(s);
              for (const eval::Limb& l : limbs) {
                if (!l.leg) continue;
                const int knee = l.hinge;
                const float hip_gap = glm::length(gt.positions_m[static_cast<std::size_t>(l.chain[0])] -
                                                  gt.positions_m[static_cast<std::size_t>(s.mirror(l.chain[0]))]);
                CHECK(glm::length(g.positions_m[static_cast<std::size_t>(knee)] - gt.positions_m[static_cast<std::size_t>(s.mirror(knee))]) <=
                      hip_gap + 1e-3f);
              }
              break;
            }
          }
        }
      }
    }
  }
}

TEST_CASE("A global twist flip keeps every joint centre and marks the turned-back children", "[faults]") {
  // twist_flip_keeps_children: the flipped bone's roll alone changes, as a tracker that
  // solves rotations from positions reads it; the local flip (default) moves the limb below.
  for (const Motion& m : test_motions()) {
    const Skeleton& s = m.skeleton;
    INFO(s.name());
    eval::FaultConfig cfg = only(eval::FaultType::twist_flip);
    cfg.twist_flip_keeps_children = true;
    const eval::FaultedSequence global = eval::inject_faults(m, cfg, 7);
    cfg.twist_flip_keeps_children = false;
    const eval::FaultedSequence local = eval::inject_faults(m, cfg, 7);
    REQUIRE(!global.events.empty());
    REQUIRE(global.events.size() == local.events.size());
    GlobalPose g, t;
    double local_moved = 0.0;
    int with_children = 0;
    for (std::size_t e = 0; e < global.events.size(); ++e) {
      const eval::FaultEvent& ev = global.events[e];
      const int j = ev.joints.front();
      CHECK(ev.joints.size() == 1 + s.children(j).size());
      with_children += !s.children(j).empty();
      for (int f = ev.first_frame; f < ev.first_frame + ev.frame_count; ++f) {
        const auto fu = static_cast<std::size_t>(f);
        forward_kinematics(s, m.frames[static_cast<std::size_t>(global.truth_frame[fu])], t);
        forward_kinematics(s, global.frames[fu].pose, g);
        for (int k = 0; k < s.joint_count(); ++k)
          CHECK(glm::length(g.positions_m[static_cast<std::size_t>(k)] - t.positions_m[static_cast<std::size_t>(k)]) < 1e-4f);
        for (int c : s.children(j)) CHECK(global.corrupted[fu][static_cast<std::size_t>(c)]);
        CHECK(global.corrupted[fu][static_cast<std::size_t>(j)]);
        forward_kinematics(s, local.frames[fu].pose, g);
        for (int k = 0; k < s.joint_count(); ++k)
          local_moved = std::max(local_moved, static_cast<double>(glm::length(g.positions_m[static_cast<std::size_t>(k)] - t.positions_m[static_cast<std::size_t>(k)])));
      }
    }
    CHECK(with_children > 0);
    CHECK(local_moved > 0.01);  // the local flip does move joint centres (a limb below turns)
  }
}

TEST_CASE("Gradual faults grow out of the truth over onset_s and fade back", "[faults]") {
  // onset_s changes the shape of folds, hyperextensions, jitter and inferred guesses only:
  // the same events, the sudden fault's value in the middle, slerped from the truth at the
  // ends; dropouts, freezes, swaps and flips stay events between two frames.
  const Motion m = cmu_walk();
  const double dt = m.frame_time_s;
  for (int k = 0; k < eval::kFaultTypeCount; ++k) {
    const auto type = static_cast<eval::FaultType>(k);
    INFO(eval::to_string(type));
    eval::FaultConfig cfg = only(type);
    const eval::FaultedSequence sudden = eval::inject_faults(m, cfg, 300 + static_cast<std::uint64_t>(k));
    cfg.onset_s = 0.3;
    const eval::FaultedSequence gradual = eval::inject_faults(m, cfg, 300 + static_cast<std::uint64_t>(k));
    REQUIRE(!sudden.events.empty());
    REQUIRE(gradual.events.size() == sudden.events.size());
    REQUIRE(gradual.frames.size() == sudden.frames.size());
    const bool grows = type == eval::FaultType::fold_into_body || type == eval::FaultType::hyperextension ||
                       type == eval::FaultType::jitter_burst || type == eval::FaultType::inferred_wrong;
    int ramp_frames = 0;
    for (std::size_t e = 0; e < sudden.events.size(); ++e) {
      const eval::FaultEvent& a = sudden.events[e];
      const eval::FaultEvent& b = gradual.events[e];
      REQUIRE(a.first_frame == b.first_frame);
      REQUIRE(a.frame_count == b.frame_count);
      REQUIRE(a.joints == b.joints);
      for (int f = a.first_frame; f < a.first_frame + a.frame_count; ++f) {
        const auto fu = static_cast<std::size_t>(f);
        const double in = (f - a.first_frame + 1) * dt, left = (a.first_frame + a.frame_count - f) * dt;
        const float w = grows ? static_cast<float>(std::min(1.0, std::min(in, left) / 0.3)) : 1.f;
        ramp_frames += w < 1.f;
        for (int j : a.joints) {
          const auto ju = static_cast<std::size_t>(j);
          const glm::quat& truth = m.frames[fu].local_rotations[ju];
          const glm::quat expected = math::slerp(truth, sudden.frames[fu].pose.local_rotations[ju], w);
          CHECK(math::geodesic_angle(gradual.frames[fu].pose.local_rotations[ju], expected) < 1e-4f);
          CHECK(gradual.frames[fu].state[ju] == sudden.frames[fu].state[ju]);
          const float dev = math::geodesic_angle(gradual.frames[fu].pose.local_rotations[ju], truth);
          CHECK(dev <= w * math::geodesic_angle(sudden.frames[fu].pose.local_rotations[ju], truth) + 1e-3f);
        }
      }
    }
    CHECK((ramp_frames > 0) == grows);
    // outside the events nothing changes
    for (std::size_t f = 0; f < sudden.frames.size(); ++f)
      if (std::all_of(sudden.fault_of[f].begin(), sudden.fault_of[f].end(), [](std::int8_t t) { return t < 0; }))
        for (int j = 0; j < m.skeleton.joint_count(); ++j)
          CHECK(math::geodesic_angle(gradual.frames[f].pose.local_rotations[static_cast<std::size_t>(j)],
                                     sudden.frames[f].pose.local_rotations[static_cast<std::size_t>(j)]) == 0.f);
  }
}

TEST_CASE("Dropped frames leave real gaps in the time stamps", "[faults]") {
  const Motion m = cmu_walk();
  eval::FaultConfig cfg;
  cfg.drop_frame_probability = 0.2;
  const eval::FaultedSequence fs = eval::inject_faults(m, cfg, 9);
  CHECK(fs.frames.size() < static_cast<std::size_t>(m.frame_count()));
  CHECK(fs.frames.size() > static_cast<std::size_t>(m.frame_count()) / 2);
  int gaps = 0;
  for (std::size_t t = 1; t < fs.frames.size(); ++t) {
    const double dt = fs.frames[t].time_s - fs.frames[t - 1].time_s;
    CHECK(dt > 0.0);
    gaps += dt > 1.5 * m.frame_time_s;
    CHECK(fs.truth_frame[t] > fs.truth_frame[t - 1]);
  }
  CHECK(gaps > 0);
  for (const eval::FaultEvent& e : fs.events) {
    REQUIRE(e.frame_count > 0);
    CHECK(fs.fault_of[static_cast<std::size_t>(e.first_frame)][static_cast<std::size_t>(e.joints.front())] == static_cast<std::int8_t>(e.type));
  }
  // and the confidence stage copes with them: no continuity spike from a gap alone
  JointConfidence<> jc(m.skeleton, LimitTable::defaults_for(m.skeleton));
  const eval::FaultedSequence clean = [&] {
    eval::FaultConfig none = cfg;
    none.events_per_second = 0.0;
    return eval::inject_faults(m, none, 9);
  }();
  ConfidenceLabels l;
  long flagged = 0;
  for (const Frame& f : clean.frames) {
    jc.evaluate(f, l);
    for (int j = 0; j < l.joint_count; ++j) flagged += l.evaluated[static_cast<std::size_t>(j)] && l.decided_by[static_cast<std::size_t>(j)] == Cue::continuity;
  }
  CHECK(flagged == 0);
}

TEST_CASE("mean_joint_position_error_m: root translation ignored, fingers and eyes left out", "[faults][metrics]") {
  const Motion walk = cmu_walk();
  const Skeleton& s = walk.skeleton;
  const Pose& a = walk.frames[10];
  CHECK(eval::mean_joint_position_error_m(s, a, a) == 0.0);
  Pose moved = a;
  moved.root_translation_m += glm::vec3(1.f, 2.f, 3.f);  // the sensor's translation, not the repair's
  CHECK(eval::mean_joint_position_error_m(s, a, moved) == 0.0);
  Pose finger = a;  // a joint without data moves only itself and other dataless joints
  const int thumb = s.find("lThumb1");
  REQUIRE(thumb >= 0);
  finger.local_rotations[static_cast<std::size_t>(thumb)] = math::from_axis_angle(glm::vec3(0.f, 0.f, 1.f), 1.f);
  CHECK(eval::mean_joint_position_error_m(s, a, finger) == 0.0);
  // a real change: 60 frames later (2 s of walking) the legs and arms are elsewhere
  const Pose& b = walk.frames[70];
  const double e = eval::mean_joint_position_error_m(s, a, b);
  CHECK(e > 0.01);
  CHECK(e < 1.0);
  CHECK(eval::mean_joint_position_error_m(s, b, a) == Approx(e).epsilon(1e-12));
}
