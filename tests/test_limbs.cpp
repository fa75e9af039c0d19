// Limbs (posegraft/runtime/limbs.hpp): the legs of every skeleton, and exchange_legs -- each leg's
// joints moved to the other leg's positions, bones re-aimed -- on real CMU poses and the
// sensor layouts: where the bones point, that twice comes back close to the start, that
// the hips and the rest of the body stay, that it allocates nothing.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

#include "confidence_data.hpp"

#include <posegraft/runtime/limbs.hpp>

#include <catch2/catch.hpp>

#include "allocation_counter.hpp"

using namespace posegraft;
using namespace confidence_test;

namespace {

std::vector<Motion> test_motions() {
  return {at_30fps(load_cmu_native(sample_cmu_dir() + "/09_12.bvh")), synthetic_motion(layouts::kinect_v2(), 120),
          synthetic_motion(layouts::nite2(), 120), synthetic_motion(layouts::azure_kinect(), 120)};
}

}  // namespace

TEST_CASE("find_legs: the two legs' subtrees, hip first, mirror images of each other", "[limbs]") {
  for (const Motion& m : test_motions()) {
    const Skeleton& s = m.skeleton;
    INFO(s.name());
    const LegPair legs = find_legs(s);
    REQUIRE_FALSE(legs.empty());
    REQUIRE(legs.a.size() == legs.b.size());
    CHECK(s.mirror(legs.a.front()) == legs.b.front());
    for (std::size_t i = 0; i < legs.a.size(); ++i) {
      CHECK(s.mirror(legs.a[i]) == legs.b[i]);
      for (int k = legs.a[i]; k != legs.a.front(); k = s.parent(k)) REQUIRE(k > 0);  // inside the leg
    }
  }
  JointDesc d;
  d.name = "root";
  CHECK(find_legs(Skeleton({d}, "one")).empty());
}

TEST_CASE("exchange_legs points each leg where the other was; twice comes back close to the start", "[limbs]") {
  for (const Motion& m : test_motions()) {
    const Skeleton& s = m.skeleton;
    INFO(s.name());
    const LegPair legs = find_legs(s);
    float worst_rest = 0.f;
    double moved_once = 0.0, moved_twice = 0.0;
    for (std::size_t t = 0; t < m.frames.size(); t += 7) {
      const Pose& p = m.frames[t];
      Pose once = p;
      exchange_legs(s, legs, once);
      Pose twice = once;
      exchange_legs(s, legs, twice);
      GlobalPose g, g1, g2;
      forward_kinematics(s, p, g);
      forward_kinematics(s, once, g1);
      forward_kinematics(s, twice, g2);
      for (int j = 0; j < s.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const bool in_leg = std::count(legs.a.begin(), legs.a.end(), j) || std::count(legs.b.begin(), legs.b.end(), j);
        if (is_dataless_joint_name(s.joint_name(j))) continue;
        if (!in_leg || j == legs.a.front() || j == legs.b.front()) {
          // the rest of the body and the hip joints do not move
          worst_rest = std::max(worst_rest, glm::length(g1.positions_m[ju] - g.positions_m[ju]));
        } else {
          moved_once += glm::length(g1.positions_m[ju] - g.positions_m[ju]);
          moved_twice += glm::length(g2.positions_m[ju] - g.positions_m[ju]);
        }
      }
    }
    // The hips are apart, so a knee cannot reach its twin's position, only point at it:
    // the exchange is not exactly its own inverse, but close.
    INFO("leg joints moved: once " << moved_once << " m, twice " << moved_twice << " m (summed); rest " << worst_rest << " m");
    CHECK(worst_rest < 1e-5f);
    CHECK(moved_twice < 0.25 * moved_once);
    // a knee cannot reach the other knee exactly from its own hip; its bone points there
    const LegPair& l = legs;
    GlobalPose g, g1;
    Pose once = m.frames[m.frames.size() / 2];
    forward_kinematics(s, once, g);
    exchange_legs(s, l, once);
    forward_kinematics(s, once, g1);
    const int hip = l.a.front(), knee = l.a[1];
    const glm::vec3 to_twin = glm::normalize(g.positions_m[static_cast<std::size_t>(s.mirror(knee))] - g.positions_m[static_cast<std::size_t>(hip)]);
    const glm::vec3 bone = glm::normalize(g1.positions_m[static_cast<std::size_t>(knee)] - g1.positions_m[static_cast<std::size_t>(hip)]);
    CHECK(glm::dot(to_twin, bone) > 0.9999f);
  }
}

TEST_CASE("exchange_legs allocates nothing", "[limbs][alloc]") {
  const Motion m = synthetic_motion(layouts::kinect_v2(), 30);
  const LegPair legs = find_legs(m.skeleton);
  Pose p = m.frames[10];
  test_support::g_allocations = 0;
  test_support::g_counting = true;
  for (int i = 0; i < 10; ++i) exchange_legs(m.skeleton, legs, p);
  test_support::g_counting = false;
  CHECK(test_support::g_allocations == 0);
}
