// CapsuleBody: segment distance against brute force, capsules and pairs per skeleton,
// penetration and blame on constructed poses (with mirror images), clean CMU contact.
#include "confidence_data.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace posegraft;
using namespace confidence_test;

namespace {

float brute_segment_distance(const glm::vec3& p0, const glm::vec3& p1, const glm::vec3& q0, const glm::vec3& q1) {
  // dense grid, then a local refinement around the best cell
  float best = 1e30f, bs = 0.f, bt = 0.f;
  const int N = 200;
  for (int i = 0; i <= N; ++i)
    for (int k = 0; k <= N; ++k) {
      const float s = static_cast<float>(i) / N, t = static_cast<float>(k) / N;
      const float d = glm::length((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0)));
      if (d < best) {
        best = d;
        bs = s;
        bt = t;
      }
    }
  for (int i = -50; i <= 50; ++i)
    for (int k = -50; k <= 50; ++k) {
      const float s = std::clamp(bs + i * 1e-4f, 0.f, 1.f), t = std::clamp(bt + k * 1e-4f, 0.f, 1.f);
      best = std::min(best, glm::length((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))));
    }
  return best;
}

// min over s, t of |a(s) - b(t)| - r_a(s) - r_b(t) (round cones): dense grid, then a
// local refinement around the best cell
float brute_tapered_distance(const glm::vec3& p0, const glm::vec3& p1, float ra0, float ra1, const glm::vec3& q0,
                             const glm::vec3& q1, float rb0, float rb1) {
  const auto g = [&](float s, float t) {
    return glm::length((p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))) - (ra0 + (ra1 - ra0) * s) - (rb0 + (rb1 - rb0) * t);
  };
  float best = 1e30f, bs = 0.f, bt = 0.f;
  const int N = 200;
  for (int i = 0; i <= N; ++i)
    for (int k = 0; k <= N; ++k) {
      const float s = static_cast<float>(i) / N, t = static_cast<float>(k) / N, d = g(s, t);
      if (d < best) {
        best = d;
        bs = s;
        bt = t;
      }
    }
  for (int i = -50; i <= 50; ++i)
    for (int k = -50; k <= 50; ++k) best = std::min(best, g(std::clamp(bs + i * 1e-4f, 0.f, 1.f), std::clamp(bt + k * 1e-4f, 0.f, 1.f)));
  return best;
}

Skeleton cmu_skeleton() { return io::read_bvh(sample_cmu_dir() + "/07_01.bvh").motion.skeleton; }

int capsule_owned_by(const CapsuleBody& b, int joint) {
  for (int i = 0; i < b.capsule_count(); ++i)
    if (b.capsule(i).owner == joint && !b.is_trunk(i)) return i;
  return -1;
}


}  // namespace

TEST_CASE("segment_distance agrees with a brute-force search", "[body]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int k = 0; k < 300; ++k) {
    glm::vec3 p0(u(rng), u(rng), u(rng)), p1(u(rng), u(rng), u(rng)), q0(u(rng), u(rng), u(rng)), q1(u(rng), u(rng), u(rng));
    if (k % 5 == 0) q1 = q0 + (p1 - p0) * 0.7f;       // parallel
    if (k % 7 == 0) p1 = p0;                          // a point
    if (k % 11 == 0) q0 = q1 = 0.5f * (p0 + p1);      // a point on the other segment
    INFO(k);
    CHECK(segment_distance(p0, p1, q0, q1) == Approx(brute_segment_distance(p0, p1, q0, q1)).margin(2e-4));
    CHECK(segment_distance(p0, p1, q0, q1) == Approx(segment_distance(q1, q0, p1, p0)).margin(1e-5));
  }
}

TEST_CASE("tapered_signed_distance agrees with a brute-force search over both segments", "[body]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.4f, 0.4f), r(0.01f, 0.1f);
  for (int k = 0; k < 300; ++k) {
    glm::vec3 p0(u(rng), u(rng), u(rng)), p1(u(rng), u(rng), u(rng)), q0(u(rng), u(rng), u(rng)), q1(u(rng), u(rng), u(rng));
    float ra0 = r(rng), ra1 = r(rng), rb0 = r(rng), rb1 = r(rng);
    if (k % 5 == 0) q1 = q0 + (p1 - p0) * 0.7f;  // parallel: the minimum slides to the thick ends
    if (k % 7 == 0) ra1 = ra0;                   // one of them untapered
    if (k % 9 == 0) q0 = q1 = 0.5f * (p0 + p1);  // a sphere of varying size on the other axis
    if (k % 13 == 0) p1 = p0 + 1e-3f * (p1 - p0);
    INFO(k);
    const float d = tapered_signed_distance(p0, p1, ra0, ra1, q0, q1, rb0, rb1);
    CHECK(d == Approx(brute_tapered_distance(p0, p1, ra0, ra1, q0, q1, rb0, rb1)).margin(2e-4));
    CHECK(d == Approx(tapered_signed_distance(q1, q0, rb1, rb0, p1, p0, ra1, ra0)).margin(1e-5));
  }
  // untapered: the capsules' formula
  const glm::vec3 a(0.f), b(1.f, 0.f, 0.f), c(0.5f, 0.3f, 0.f), e(0.5f, 0.3f, 1.f);
  CHECK(tapered_signed_distance(a, b, 0.1f, 0.1f, c, e, 0.05f, 0.05f) == Approx(segment_distance(a, b, c, e) - 0.15f).margin(1e-6));
}

TEST_CASE("Capsules and pairs for the CMU skeleton and the sensor layouts", "[body]") {
  for (const Skeleton& s : {cmu_skeleton(), layouts::kinect_v2(), layouts::azure_kinect(), layouts::nite2()}) {
    INFO(s.name());
    const CapsuleBody b(s);
    int forearms = 0, thighs = 0, trunk = 0;
    for (int i = 0; i < b.capsule_count(); ++i) {
      const Capsule& c = b.capsule(i);
      CHECK(c.radius_to_m > 0.005f);
      CHECK(c.radius_from_m < 0.15f);
      // thigh and shank taper towards the distal joint (girths of Gordon et al. 1989)
      const bool tapers = c.cls == SegmentClass::thigh || c.cls == SegmentClass::shank;
      if (tapers) CHECK(c.radius_to_m < 0.8f * c.radius_from_m);
      else CHECK(c.radius_to_m == c.radius_from_m);
      forearms += c.cls == SegmentClass::forearm;
      thighs += c.cls == SegmentClass::thigh;
      trunk += b.is_trunk(i);
    }
    CHECK(forearms == 2);
    CHECK(thighs == 2);
    CHECK(trunk >= 2);
    for (int k = 0; k < b.pair_count(); ++k) {
      const Capsule& a = b.capsule(b.pair(k).first);
      const Capsule& c = b.capsule(b.pair(k).second);
      // never adjacent (sharing a joint), never a pair that touches in normal motion
      CHECK(a.from != c.from);
      CHECK(a.to != c.to);
      CHECK(a.from != c.to);
      CHECK(a.to != c.from);
      const bool arm_trunk = (a.cls == SegmentClass::upper_arm && b.is_trunk(b.pair(k).second)) ||
                             (c.cls == SegmentClass::upper_arm && b.is_trunk(b.pair(k).first));
      CHECK_FALSE(arm_trunk);
    }
    // forearm vs torso is tested on both sides
    int forearm_torso = 0;
    for (int k = 0; k < b.pair_count(); ++k) {
      const Capsule& a = b.capsule(b.pair(k).first);
      const Capsule& c = b.capsule(b.pair(k).second);
      forearm_torso += (a.cls == SegmentClass::forearm && c.cls == SegmentClass::torso) ||
                       (c.cls == SegmentClass::forearm && a.cls == SegmentClass::torso);
    }
    CHECK(forearm_torso >= 2);
    // the rest T-pose has no penetration
    GlobalPose g;
    forward_kinematics(s, Pose(s.joint_count()), g);
    std::array<float, kMaxJoints> pen{};
    CHECK(b.evaluate(g, pen) == 0.f);
  }
}

TEST_CASE("A forearm pushed through the torso penetrates, the forearm is blamed; mirror image too", "[body]") {
  for (const Skeleton& s : {cmu_skeleton(), layouts::kinect_v2(), layouts::azure_kinect(), layouts::nite2()}) {
    const CapsuleBody b(s);
    for (const eval::Limb& arm : eval::find_limbs(s)) {
      if (arm.leg) continue;
      INFO(s.name() << (arm.left ? " left" : " right"));
      const Pose p = forearm_through_torso(s, arm);
      GlobalPose g;
      forward_kinematics(s, p, g);
      std::array<float, kMaxJoints> pen{};
      const float deepest = b.evaluate(g, pen);
      const int el = arm.chain[1];
      CHECK(deepest > 0.07f);
      CHECK(pen[static_cast<std::size_t>(el)] > 0.07f);  // the bone owner of the forearm
      for (int j = 0; j < s.joint_count(); ++j)
        if (s.mirror(j) == j) CHECK(pen[static_cast<std::size_t>(j)] == 0.f);  // the trunk is never blamed
      // the mirror image: the other forearm, the same depth
      const Pose m = mirror_pose(s, p);
      GlobalPose gm;
      forward_kinematics(s, m, gm);
      std::array<float, kMaxJoints> pm{};
      b.evaluate(gm, pm);
      CHECK(pm[static_cast<std::size_t>(s.mirror(el))] == Approx(pen[static_cast<std::size_t>(el)]).margin(0.01));
      CHECK(pm[static_cast<std::size_t>(el)] < 0.01f);
      // contacts() reports the same pair, deepest first
      std::array<Contact, kMaxContacts> cs{};
      const int count = b.contacts(g, cs.data(), kMaxContacts);
      REQUIRE(count >= 1);
      CHECK(cs[0].depth_m == Approx(deepest));
      for (int i = 1; i < count; ++i) CHECK(cs[static_cast<std::size_t>(i - 1)].depth_m >= cs[static_cast<std::size_t>(i)].depth_m);
      const int fa = capsule_owned_by(b, el);
      REQUIRE(fa >= 0);
      CHECK(b.capsule(fa).cls == SegmentClass::forearm);
    }
  }
}

TEST_CASE("Crossed legs: both thighs blamed (limb against limb)", "[body]") {
  const Skeleton s = layouts::kinect_v2();
  const CapsuleBody b(s);
  Pose p(s.joint_count());
  // each thigh swung 25 degrees across the midline: the thighs cross in an X
  const int hl = s.index_of("HipLeft"), hr = s.index_of("HipRight");
  p.local_rotations[static_cast<std::size_t>(hl)] = math::from_axis_angle(glm::vec3(0.f, 0.f, 1.f), -0.45f);
  p.local_rotations[static_cast<std::size_t>(hr)] = math::from_axis_angle(glm::vec3(0.f, 0.f, 1.f), 0.45f);
  GlobalPose g;
  forward_kinematics(s, p, g);
  std::array<float, kMaxJoints> pen{};
  CHECK(b.evaluate(g, pen) > 0.07f);
  CHECK(pen[static_cast<std::size_t>(hl)] > 0.07f);
  CHECK(pen[static_cast<std::size_t>(hr)] == Approx(pen[static_cast<std::size_t>(hl)]));
}

TEST_CASE("Clean CMU sample motion: tested pairs rarely touch", "[body][data]") {
  long frames = 0, over = 0;
  for (const std::string& f : bvh_files(sample_cmu_dir())) {
    const Motion m = at_30fps(load_cmu_native(f));
    const CapsuleBody b(m.skeleton);
    GlobalPose g;
    std::array<float, kMaxJoints> pen{};
    std::array<Contact, kMaxContacts> cs{};
    for (const Pose& p : m.frames) {
      forward_kinematics(m.skeleton, p, g);
      ++frames;
      const float deepest = b.evaluate(g, pen);
      over += deepest > ConfidenceConfig().interference_enter_m;
      // evaluate / contacts (which skip the taper refinement for pairs out of reach) agree
      // with signed_distance on every pair
      float ref_deepest = 0.f;
      int ref_count = 0;
      for (int i = 0; i < b.pair_count(); ++i) {
        const float d = b.signed_distance(g, b.pair(i).first, b.pair(i).second);
        ref_deepest = std::max(ref_deepest, -d);
        ref_count += d < 0.f;
      }
      CHECK(deepest == ref_deepest);
      const int count = b.contacts(g, cs.data(), kMaxContacts);
      CHECK(count == std::min(ref_count, kMaxContacts));
      if (count > 0) CHECK(cs[0].depth_m == ref_deepest);
    }
  }
  INFO(over << " of " << frames << " frames above the interference threshold");
  CHECK(frames > 3000);
  CHECK(over <= frames / 400);  // 0.25 %: the entry threshold sits above every pair's 99.9th percentile
}
