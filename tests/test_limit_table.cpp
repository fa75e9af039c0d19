// LimitTable: swing-twist limits, literature defaults, mirror symmetry, hinges, clamp,
// learning from CMU data (with the screening of rig artefacts), the text format.
#include "confidence_data.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <random>

using namespace posegraft;
using namespace confidence_test;

namespace {

constexpr float kDeg = math::kPi / 180.f;

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  return math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
}

Skeleton cmu_skeleton() { return io::read_bvh(sample_cmu_dir() + "/07_01.bvh").motion.skeleton; }

std::vector<Skeleton> all_skeletons() { return {cmu_skeleton(), layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}; }

int hinge_of(const Skeleton& s, bool leg, bool left) {
  for (const eval::Limb& l : eval::find_limbs(s))
    if (l.leg == leg && l.left == left) return l.hinge;
  return -1;
}

}  // namespace

TEST_CASE("Default limits: roles found by name for every skeleton, the rest T-pose inside", "[limits]") {
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable t = LimitTable::defaults_for(s);
    REQUIRE(t.joint_count() == s.joint_count());
    int hinges = 0, cones = 0;
    for (int j = 0; j < s.joint_count(); ++j) {
      INFO(s.joint_name(j));
      CHECK(t.violation_rad(j, math::identity()) == 0.f);
      hinges += t.limit(j).kind == LimitKind::hinge;
      cones += t.limit(j).kind == LimitKind::cone;
      CHECK(std::fabs(glm::length(t.limit(j).axis) - 1.f) < 1e-4f);
      CHECK(std::fabs(glm::dot(t.limit(j).axis, t.limit(j).reference)) < 1e-4f);
      if (t.limit(j).kind != LimitKind::free) CHECK(!t.limit(j).source.empty());
    }
    CHECK(hinges == 4);  // two elbows, two knees
    CHECK(cones >= (s.name() == "nite2" ? 2 : 8));
    CHECK(t.limit(s.joint_count() > 0 ? 0 : 0).kind == LimitKind::free);  // the root: the body's heading
  }
}

TEST_CASE("Limits are mirror-symmetric: violation(j, q) == violation(mirror(j), mirror(q))", "[limits]") {
  // Exact for the built-in layouts; the CMU rig's midline is slightly asymmetric (its head
  // offset has x = -0.24 cm), so there only the left/right pairs are compared.
  std::mt19937 rng(7);
  for (const Skeleton& s : all_skeletons()) {
    INFO(s.name());
    const LimitTable t = LimitTable::defaults_for(s);
    const bool symmetric_rig = s.find("lForeArm") < 0;
    for (int k = 0; k < 400; ++k) {
      const glm::quat q = random_rotation(rng);
      for (int j = 0; j < s.joint_count(); ++j) {
        if (!symmetric_rig && s.mirror(j) == j) continue;
        INFO(s.joint_name(j));
        CHECK(t.violation_rad(j, q) == Approx(t.violation_rad(s.mirror(j), math::mirror_x(q))).margin(2e-4));
      }
    }
  }
}

TEST_CASE("Hinges: flexion inside, 40 degrees backwards outside, off-axis and twist bounded", "[limits]") {
  for (const Skeleton& s : all_skeletons()) {
    const LimitTable t = LimitTable::defaults_for(s);
    for (bool leg : {false, true})
      for (bool left : {true, false}) {
        const int j = hinge_of(s, leg, left);
        INFO(s.name() << " " << (j >= 0 ? s.joint_name(j) : "?"));
        REQUIRE(j >= 0);
        const JointLimit& l = t.limit(j);
        REQUIRE(l.kind == LimitKind::hinge);
        // flexed 90 degrees the right way: inside
        CHECK(t.violation_rad(j, math::from_axis_angle(l.reference, 90.f * kDeg)) == 0.f);
        // bent 40 degrees backwards: outside by 40 - hyperextension tolerance (10)
        const float back = t.violation_rad(j, math::from_axis_angle(l.reference, -40.f * kDeg));
        CHECK(back == Approx(30.f * kDeg).margin(1e-3));
        // beyond maximal flexion
        CHECK(t.violation_rad(j, math::from_axis_angle(l.reference, l.swing_u_pos + 20.f * kDeg)) == Approx(20.f * kDeg).margin(1e-3));
        // off-axis bend (about a x h) beyond the tolerance
        const glm::vec3 off = glm::cross(l.axis, l.reference);
        CHECK(t.violation_rad(j, math::from_axis_angle(off, 45.f * kDeg)) > 20.f * kDeg);
        // a twist inside the range does not make a flexed hinge fail; one beyond does
        const glm::quat flexed = math::from_axis_angle(l.reference, 60.f * kDeg);
        CHECK(t.violation_rad(j, math::from_axis_angle(l.axis, 0.5f * l.twist_max) * flexed) == Approx(0.f).margin(1e-4));
        CHECK(t.violation_rad(j, math::from_axis_angle(l.axis, l.twist_max + 30.f * kDeg) * flexed) == Approx(30.f * kDeg).margin(2e-3));
        // coordinates read the construction back
        const LimitCoordinates c = t.coordinates(j, math::from_axis_angle(l.axis, 0.3f) * flexed);
        CHECK(c.x == Approx(60.f * kDeg).margin(1e-3));
        CHECK(c.y == Approx(0.f).margin(1e-3));
        CHECK(c.twist == Approx(0.3f).margin(1e-3));
      }
  }
}

TEST_CASE("Hinge bend only: where the bone points in the hinge plane; off-axis, twist and ball joints ignored", "[limits]") {
  for (const Skeleton& s : all_skeletons()) {
    const LimitTable t = LimitTable::defaults_for(s);
    for (bool leg : {false, true})
      for (bool left : {true, false}) {
        const int j = hinge_of(s, leg, left);
        INFO(s.name() << " " << s.joint_name(j));
        const JointLimit& l = t.limit(j);
        const glm::vec3 off = glm::cross(l.axis, l.reference);
        CHECK(t.hinge_bend_violation_rad(j, math::from_axis_angle(l.reference, 90.f * kDeg)) == 0.f);
        CHECK(t.hinge_bend_violation_rad(j, math::from_axis_angle(l.reference, -40.f * kDeg)) == Approx(30.f * kDeg).margin(1e-3));
        CHECK(t.hinge_bend_violation_rad(j, math::from_axis_angle(l.reference, l.swing_u_pos + 20.f * kDeg)) == Approx(20.f * kDeg).margin(1e-3));
        // the backward side alone: a flexion past the limit is no hyperextension
        CHECK(t.hinge_hyperextension_rad(j, math::from_axis_angle(l.reference, 90.f * kDeg)) == 0.f);
        CHECK(t.hinge_hyperextension_rad(j, math::from_axis_angle(l.reference, -40.f * kDeg)) == Approx(30.f * kDeg).margin(1e-3));
        CHECK(t.hinge_hyperextension_rad(j, math::from_axis_angle(l.reference, l.swing_u_pos + 20.f * kDeg)) == 0.f);
        // a roll of the bone about itself (applied first, in the bone's own frame) does
        // not move it: never a bend violation, although violation_rad reports it
        const glm::quat twisted = math::from_axis_angle(l.reference, 60.f * kDeg) * math::from_axis_angle(l.axis, 170.f * kDeg);
        CHECK(t.hinge_bend_violation_rad(j, twisted) == Approx(0.f).margin(1e-4));
        CHECK(t.hinge_hyperextension_rad(j, twisted) == Approx(0.f).margin(1e-4));
        CHECK(t.violation_rad(j, twisted) > 50.f * kDeg);
        // an off-axis bend is not judged here
        CHECK(t.hinge_bend_violation_rad(j, math::from_axis_angle(off, 45.f * kDeg)) == Approx(0.f).margin(1e-4));
        // mirror image: the same number on the other side
        const int m = s.mirror(j);
        const glm::quat back = math::from_axis_angle(l.reference, -40.f * kDeg);
        CHECK(t.hinge_bend_violation_rad(m, math::mirror_x(back)) == Approx(t.hinge_bend_violation_rad(j, back)).margin(1e-4));
      }
    // ball joints and the trunk: 0 whatever the rotation
    std::mt19937 rng(3);
    for (int j = 0; j < s.joint_count(); ++j)
      if (t.limit(j).kind != LimitKind::hinge) CHECK(t.hinge_bend_violation_rad(j, random_rotation(rng)) == 0.f);
  }
}

TEST_CASE("JointConfidence with the hinge-bend-only range of motion: a backwards elbow fires, a shoulder beyond its cone does not", "[limits][confidence]") {
  const Skeleton s = layouts::kinect_v2();
  const LimitTable t = LimitTable::defaults_for(s);
  const int el = hinge_of(s, false, true);
  const int sh = s.parent(el);
  REQUIRE(t.limit(sh).kind == LimitKind::cone);
  const glm::quat shoulder_out = math::from_axis_angle(t.limit(sh).axis, t.limit(sh).twist_max + 60.f * kDeg);  // twist beyond the cone's range
  REQUIRE(t.violation_rad(sh, shoulder_out) > 30.f * kDeg);
  for (bool bend_only : {false, true}) {
    ConfidenceConfig c;
    c.continuity_enabled = false;
    c.interference_enabled = false;
    c.range_of_motion_hinge_bend_only = bend_only;
    JointConfidence<> jc(s, t, c);
    ConfidenceLabels out;
    for (int f = 0; f < 10; ++f) {
      Frame fr(s.joint_count());
      fr.time_s = f / 30.0;
      fr.pose.local_rotations[static_cast<std::size_t>(sh)] = shoulder_out;
      fr.pose.local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(t.limit(el).reference, -40.f * kDeg);
      jc.evaluate(fr, out);
    }
    INFO("bend only: " << bend_only);
    CHECK(out.label[static_cast<std::size_t>(el)] == Label::low);
    CHECK(out.decided_by[static_cast<std::size_t>(el)] == Cue::range_of_motion);
    CHECK((out.label[static_cast<std::size_t>(sh)] == Label::confident) == bend_only);
  }
}

TEST_CASE("Backwards bend with a large twist is still a backwards bend (swing-twist, not Euler)", "[limits]") {
  // The CMU 01_01 / 13_18 elbows: bent backwards in the rig's frame, with a big twist.
  // Reading twist and bend separately, neither hides the other.
  const Skeleton s = cmu_skeleton();
  const LimitTable t = LimitTable::defaults_for(s);
  const int el = s.index_of("lForeArm");
  const JointLimit& l = t.limit(el);
  const glm::quat back = math::from_axis_angle(l.reference, -90.f * kDeg);
  for (float twist_deg : {0.f, -40.f, -70.f}) {
    const glm::quat q = math::from_axis_angle(l.axis, twist_deg * kDeg) * back;
    const LimitCoordinates c = t.coordinates(el, q);
    CHECK(c.x == Approx(-90.f * kDeg).margin(1e-3));
    CHECK(c.twist == Approx(twist_deg * kDeg).margin(1e-3));
    CHECK(t.violation_rad(el, q) >= 80.f * kDeg - 1e-3f);
  }
}

TEST_CASE("clamp returns the input inside and a rotation on the boundary outside", "[limits]") {
  std::mt19937 rng(11);
  for (const Skeleton& s : all_skeletons()) {
    const LimitTable t = LimitTable::defaults_for(s);
    for (int k = 0; k < 300; ++k) {
      const glm::quat q = random_rotation(rng);
      for (int j = 0; j < s.joint_count(); ++j) {
        const glm::quat c = t.clamp(j, q);
        INFO(s.name() << " " << s.joint_name(j));
        CHECK(t.violation_rad(j, c) < 2e-3f);
        if (t.violation_rad(j, q) == 0.f) CHECK(math::geodesic_angle(c, q) < 1e-5f);
        else CHECK(math::geodesic_angle(c, q) <= t.violation_rad(j, q) + math::kPi * 0.5f);
      }
    }
  }
}

TEST_CASE("Editing: set_symmetric mirrors, combine_union widens", "[limits]") {
  const Skeleton s = layouts::kinect_v2();
  LimitTable t = LimitTable::defaults_for(s);
  const int knee = s.index_of("KneeLeft");
  JointLimit l = t.limit(knee);
  l.swing_u_pos = 100.f * kDeg;
  t.set_symmetric(s, knee, l);
  CHECK(t.limit(s.index_of("KneeRight")).swing_u_pos == Approx(100.f * kDeg));
  const glm::quat q = math::from_axis_angle(l.reference, 120.f * kDeg);
  CHECK(t.violation_rad(knee, q) == Approx(20.f * kDeg).margin(1e-3));
  CHECK(t.violation_rad(s.index_of("KneeRight"), math::mirror_x(q)) == Approx(20.f * kDeg).margin(1e-3));
  const LimitTable u = LimitTable::combine_union(t, LimitTable::defaults_for(s));
  CHECK(u.violation_rad(knee, q) == 0.f);
  CHECK_THROWS_WITH(t.set(knee, [&] { JointLimit b = l; b.reference = b.axis; return b; }()), Catch::Contains("parallel"));
}

TEST_CASE("Text format: round trip, documented errors with file:line and field", "[limits][io]") {
  const Skeleton s = cmu_skeleton();
  const LimitTable t = LimitTable::defaults_for(s);
  const std::string text = t.format();
  const LimitTable back = LimitTable::parse(text, "mem.limits", s);
  std::mt19937 rng(3);
  for (int k = 0; k < 200; ++k) {
    const glm::quat q = random_rotation(rng);
    for (int j = 0; j < s.joint_count(); ++j) CHECK(back.violation_rad(j, q) == Approx(t.violation_rad(j, q)).margin(1e-4));
  }
  CHECK(back.limit(s.index_of("lForeArm")).source == t.limit(s.index_of("lForeArm")).source);
  // a file on disk
  const std::string path = "test_limit_table_roundtrip.limits";
  t.save(path);
  const LimitTable disk = LimitTable::load(path, s);
  CHECK(disk.format() == back.format());  // stable after one round (normalisation on load)
  std::remove(path.c_str());

  const std::string head = "posegraft-limits 1\n";
  const std::string good = "joint lShin hinge 0 -1 0 1 0 0 135 10 10 10 -30 30 AAOS\n";
  CHECK_NOTHROW(LimitTable::parse(head + good, "f", s));
  CHECK_THROWS_WITH(LimitTable::parse("posegraft-limits 2\n", "f.limits", s), Catch::Contains("f.limits:1: field 'header'"));
  CHECK_THROWS_WITH(LimitTable::parse("", "f.limits", s), Catch::Contains("field 'header'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "# c\n" + "joint nosuch hinge 0 -1 0 1 0 0 1 1 1 1 -1 1\n", "f.limits", s),
                    Catch::Contains("f.limits:3: field 'name'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin elbow 0 -1 0 1 0 0 1 1 1 1 -1 1\n", "f.limits", s),
                    Catch::Contains("f.limits:2: field 'kind'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 -1 0 1 0 0 135 x 10 10 -30 30\n", "f.limits", s),
                    Catch::Contains("f.limits:2: field 'u_neg'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 -1 0 1 0 0 135 10 10\n", "f.limits", s),
                    Catch::Contains("f.limits:2: field 'v_neg': missing"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 0 0 1 0 0 135 10 10 10 -30 30\n", "f.limits", s),
                    Catch::Contains("field 'axis_x'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 -1 0 0 -2 0 135 10 10 10 -30 30\n", "f.limits", s),
                    Catch::Contains("field 'reference_x'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 -1 0 1 0 0 200 10 10 10 -30 30\n", "f.limits", s),
                    Catch::Contains("field 'u_pos'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + "joint lShin hinge 0 -1 0 1 0 0 135 10 10 10 30 -30\n", "f.limits", s),
                    Catch::Contains("field 'twist_min'"));
  CHECK_THROWS_WITH(LimitTable::parse(head + good + good, "f.limits", s), Catch::Contains("f.limits:3: field 'name'"));
  CHECK_THROWS_WITH(LimitTable::load("no/such/file.limits", s), Catch::Contains("no/such/file.limits"));
}

TEST_CASE("Learned limits on the sample CMU clips: contain the data, reject a backwards-elbow clip", "[limits][data]") {
  std::vector<Motion> motions;
  for (const std::string& f : bvh_files(sample_cmu_dir())) motions.push_back(at_30fps(load_cmu_native(f)));
  REQUIRE(motions.size() >= 10);
  const Skeleton& s = motions.front().skeleton;
  const LimitTable ref = LimitTable::defaults_for(s);
  LearnReport report;
  const LimitTable learned = LimitTable::learn(s, motions, ref, {}, &report);
  CHECK(report.excluded.empty());  // the sample clips have no rig artefact
  // at most 0.2 % of the training samples of each joint lie outside (percentile 99.9, two
  // tails, plus a margin: usually none)
  for (int j = 0; j < s.joint_count(); ++j) {
    if (learned.limit(j).kind == LimitKind::free) continue;
    long outside = 0, total = 0;
    for (const Motion& m : motions)
      for (const Pose& p : m.frames) {
        ++total;
        outside += learned.violation_rad(j, p.local_rotations[static_cast<std::size_t>(j)]) > 0.f;
      }
    INFO(s.joint_name(j) << ": " << outside << " of " << total);
    CHECK(outside <= total / 500);
    CHECK(report.samples[static_cast<std::size_t>(j)] == total);
  }
  // A clip whose left elbow is bent 60 degrees backwards in every frame (the 01_01 / 13_18
  // artefact) is screened out and does not widen the elbow's hyperextension side.
  Motion bad = motions.front();
  bad.source = "artefact.bvh";
  const int el = s.index_of("lForeArm");
  const JointLimit& h = ref.limit(el);
  for (Pose& p : bad.frames) p.local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(h.reference, -60.f * kDeg);
  std::vector<Motion> with_bad = motions;
  with_bad.push_back(bad);
  LearnReport r2;
  const LimitTable screened = LimitTable::learn(s, with_bad, ref, {}, &r2);
  REQUIRE(r2.excluded.size() == 1);
  CHECK(r2.excluded[0].find("artefact.bvh: lForeArm") != std::string::npos);
  CHECK(screened.limit(el).swing_u_neg == Approx(learned.limit(el).swing_u_neg));
  LearnOptions no_screen;
  no_screen.screen_fraction = 2.0;
  const LimitTable widened = LimitTable::learn(s, with_bad, ref, no_screen);
  CHECK(widened.limit(el).swing_u_neg > 50.f * kDeg);  // what the screening prevents
  // widen_only: the union with the reference
  LearnOptions w;
  w.widen_only = true;
  const LimitTable u = LimitTable::learn(s, motions, ref, w);
  for (int j = 0; j < s.joint_count(); ++j) CHECK(u.violation_rad(j, math::identity()) == 0.f);
}

TEST_CASE("Learned limits on the shared CMU set: the rig artefacts are screened out", "[limits][data][shared]") {
  const std::vector<std::string> files = bvh_files(shared_cmu_dir());
  if (files.empty()) {
    WARN("shared CMU data not found at " << shared_cmu_dir() << ": skipped");
    return;
  }
  std::vector<Motion> motions;
  for (const std::string& f : files) motions.push_back(at_30fps(load_cmu_native(f)));
  const Skeleton& s = motions.front().skeleton;
  LearnReport report;
  const LimitTable learned = LimitTable::learn(s, motions, LimitTable::defaults_for(s), {}, &report);
  std::string all;
  for (const std::string& e : report.excluded) all += e + "\n";
  INFO(all);
  CHECK(all.find("01_01.bvh: lForeArm") != std::string::npos);
  CHECK(all.find("13_18.bvh: lForeArm") != std::string::npos);
  CHECK(all.find("13_18.bvh: rForeArm") != std::string::npos);
  CHECK(all.find("rShldr") == std::string::npos);  // ball joints are never screened
  // the learned elbows still reject a 40-degree backwards bend
  for (const char* name : {"lForeArm", "rForeArm"}) {
    const int j = s.index_of(name);
    CHECK(learned.violation_rad(j, math::from_axis_angle(learned.limit(j).reference, -40.f * kDeg)) > 10.f * kDeg);
  }
}
