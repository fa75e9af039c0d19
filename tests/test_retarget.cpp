// Retargeting the CMU BVH rig onto the built-in sensor layouts: bone directions of
// the target's forward kinematics against the source BVH's, twist, errors.
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/adapters/positions_to_rotations.hpp>
#include <posegraft/runtime/limbs.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

const std::string kCmu = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/";

float angle_deg(const glm::vec3& a, const glm::vec3& b) {
  const float c = glm::dot(glm::normalize(a), glm::normalize(b));
  return std::acos(std::max(-1.f, std::min(1.f, c))) * 180.f / math::kPi;
}

/// Largest angle, over the frames, between the target bone (joint -> first child)
/// and the source direction between the same two points, for every joint with
/// children. Also the largest angle of the named right -> left line.
struct BoneCheck {
  float worst_bone_deg = 0.f;
  std::string worst_bone;
  float worst_line_deg = 0.f;
  int frames = 0;
};

BoneCheck check_bones(const Motion& source, const Skeleton& target, const char* line_left, const char* line_right,
                      int frame_step) {
  const Retargeter r(source.skeleton, target, cmu_joint_map(target));
  BoneCheck out;
  const int left = line_left ? target.index_of(line_left) : -1;
  const int right = line_right ? target.index_of(line_right) : -1;
  for (int f = 1; f < source.frame_count(); f += frame_step) {
    Pose t;
    r.apply(source.frames[static_cast<std::size_t>(f)], t);
    GlobalPose gs, gt;
    forward_kinematics(source.skeleton, source.frames[static_cast<std::size_t>(f)], gs);
    forward_kinematics(target, t, gt);
    for (int j = 0; j < target.joint_count(); ++j) {
      if (target.children(j).empty()) continue;
      const int c = target.children(j).front();
      const float a = angle_deg(gt.positions_m[static_cast<std::size_t>(c)] - gt.positions_m[static_cast<std::size_t>(j)],
                                r.source_point(c, gs) - r.source_point(j, gs));
      if (a > out.worst_bone_deg) {
        out.worst_bone_deg = a;
        out.worst_bone = target.joint_name(j) + "->" + target.joint_name(c);
      }
    }
    if (left >= 0) {
      const float a = angle_deg(gt.positions_m[static_cast<std::size_t>(left)] - gt.positions_m[static_cast<std::size_t>(right)],
                                r.source_point(left, gs) - r.source_point(right, gs));
      out.worst_line_deg = std::max(out.worst_line_deg, a);
    }
    ++out.frames;
  }
  return out;
}

}  // namespace

TEST_CASE("Retargeted CMU poses have the source's bone directions (NiTE2, Kinect v2, Azure Kinect)", "[retarget]") {
  // Clips with large motions: dance, basketball, jumping jacks/twists/squats, kicks.
  for (const char* clip : {"05_02", "06_15", "13_30", "10_01"}) {
    const Motion m = io::read_bvh(kCmu + clip + ".bvh").motion;
    INFO("clip " << clip);
    const BoneCheck kinect = check_bones(m, layouts::kinect_v2(), "HipLeft", "HipRight", 2);
    INFO("kinect_v2 worst bone " << kinect.worst_bone);
    CHECK(kinect.frames > 100);
    CHECK(kinect.worst_bone_deg < 1.f);
    CHECK(kinect.worst_line_deg < 1.f);  // the hip line follows the source's exactly
    const BoneCheck nite = check_bones(m, layouts::nite2(), nullptr, nullptr, 2);
    INFO("nite2 worst bone " << nite.worst_bone);
    CHECK(nite.worst_bone_deg < 1.f);
    const BoneCheck azure = check_bones(m, layouts::azure_kinect(), "HIP_LEFT", "HIP_RIGHT", 4);
    INFO("azure worst bone " << azure.worst_bone);
    CHECK(azure.worst_bone_deg < 1.f);
    CHECK(azure.worst_line_deg < 1.f);
  }
}

TEST_CASE("Mapped joints are the CMU joints: elbow-wrist, knee-ankle directions straight from the BVH", "[retarget]") {
  const Motion m = io::read_bvh(kCmu + "13_30.bvh").motion;
  const Skeleton k = layouts::kinect_v2();
  const Retargeter r(m.skeleton, k, cmu_joint_map(k));
  const Skeleton& s = m.skeleton;
  const std::pair<const char*, const char*> pairs[][2] = {
      {{"ElbowLeft", "WristLeft"}, {"lForeArm", "lHand"}},   {{"ShoulderRight", "ElbowRight"}, {"rShldr", "rForeArm"}},
      {{"KneeLeft", "AnkleLeft"}, {"lShin", "lFoot"}},       {{"HipRight", "KneeRight"}, {"rThigh", "rShin"}},
      {{"SpineBase", "SpineMid"}, {"hip", "abdomen"}},       {{"SpineMid", "SpineShoulder"}, {"abdomen", "neck"}},
  };
  float worst = 0.f;
  for (int f = 1; f < m.frame_count(); f += 3) {
    Pose t;
    r.apply(m.frames[static_cast<std::size_t>(f)], t);
    GlobalPose gs, gt;
    forward_kinematics(s, m.frames[static_cast<std::size_t>(f)], gs);
    forward_kinematics(k, t, gt);
    for (const auto& p : pairs) {
      const glm::vec3 dt = gt.positions_m[static_cast<std::size_t>(k.index_of(p[0].second))] -
                           gt.positions_m[static_cast<std::size_t>(k.index_of(p[0].first))];
      const glm::vec3 ds = gs.positions_m[static_cast<std::size_t>(s.index_of(p[1].second))] -
                           gs.positions_m[static_cast<std::size_t>(s.index_of(p[1].first))];
      worst = std::max(worst, angle_deg(dt, ds));
    }
  }
  CHECK(worst < 1.f);
}

TEST_CASE("Rest alignment: target identity is the target T-pose; the CMU rest maps to its own bone directions", "[retarget]") {
  const Motion m = io::read_bvh(kCmu + "07_01.bvh").motion;
  const Skeleton k = layouts::kinect_v2();
  const Retargeter r(m.skeleton, k, cmu_joint_map(k));
  Pose rest(m.skeleton.joint_count());
  Pose t;
  r.apply(rest, t);
  GlobalPose gs, gt;
  forward_kinematics(m.skeleton, rest, gs);
  forward_kinematics(k, t, gt);
  // The CMU forearm->wrist offset points 17 degrees forward: the retargeted elbow
  // carries that as a rotation, so the target forearm points where the CMU one does.
  const int e = k.index_of("ElbowLeft"), w = k.index_of("WristLeft");
  const glm::vec3 cmu_forearm = gs.positions_m[static_cast<std::size_t>(m.skeleton.index_of("lHand"))] -
                                gs.positions_m[static_cast<std::size_t>(m.skeleton.index_of("lForeArm"))];
  CHECK(angle_deg(cmu_forearm, glm::vec3(1.f, 0.f, 0.f)) > 10.f);
  CHECK(angle_deg(gt.positions_m[static_cast<std::size_t>(w)] - gt.positions_m[static_cast<std::size_t>(e)], cmu_forearm) < 0.1f);
  // ... and every local rotation stays small (both rigs stand in a T-pose), but for the
  // upper arms: they carry cmu_joint_map's arm roll (kCmuArmRollRad, about the bone), since
  // the CMU T-pose holds its arms rolled by that much against the target's hinge plane.
  for (int j = 0; j < k.joint_count(); ++j) {
    INFO(k.joint_name(j));
    const float a = math::angle(t.local_rotations[static_cast<std::size_t>(j)]);
    if (k.joint_name(j) == "ShoulderLeft" || k.joint_name(j) == "ShoulderRight") {
      CHECK(a > std::abs(kCmuArmRollRad));
      CHECK(a < std::abs(kCmuArmRollRad) + 0.25f);
    } else {
      CHECK(a < 0.6f);
    }
  }
  // Root: the CMU hip height scaled to the target's rest root height.
  const Pose f1 = m.frames[1];
  Pose t1;
  r.apply(f1, t1);
  GlobalPose g1;
  forward_kinematics(k, t1, g1);
  CHECK(g1.positions_m[0].y == Approx(f1.root_translation_m.y * r.translation_scale()).margin(1e-4));
  CHECK(r.translation_scale() > 1.f);  // the built-in figure (1.70 m) is taller than the CMU rig (1.6 m)
}

TEST_CASE("Twist about a bone is carried over from the source joint", "[retarget]") {
  const Motion m = io::read_bvh(kCmu + "06_15.bvh").motion;
  const Skeleton k = layouts::kinect_v2();
  const Retargeter r(m.skeleton, k, cmu_joint_map(k));
  const int forearm = m.skeleton.index_of("lForeArm");
  const glm::vec3 axis = glm::normalize(m.skeleton.offset(m.skeleton.index_of("lHand")));
  const int elbow = k.index_of("ElbowLeft");
  for (int f : {10, 200, 400}) {
    Pose a = m.frames[static_cast<std::size_t>(f)];
    Pose b = a;
    // Twist the CMU forearm by 40 degrees about its own bone.
    b.local_rotations[static_cast<std::size_t>(forearm)] =
        a.local_rotations[static_cast<std::size_t>(forearm)] * math::from_axis_angle(axis, 0.6981f);
    Pose ta, tb;
    r.apply(a, ta);
    r.apply(b, tb);
    GlobalPose ga, gb;
    forward_kinematics(k, ta, ga);
    forward_kinematics(k, tb, gb);
    // The target elbow's global rotation differs by exactly that twist.
    const glm::quat diff = glm::conjugate(ga.rotations[static_cast<std::size_t>(elbow)]) * gb.rotations[static_cast<std::size_t>(elbow)];
    CHECK(math::angle(diff) == Approx(0.6981f).margin(1e-3));
    // The bone direction itself does not move.
    const int w = k.index_of("WristLeft");
    CHECK(angle_deg(ga.positions_m[static_cast<std::size_t>(w)] - ga.positions_m[static_cast<std::size_t>(elbow)],
                    gb.positions_m[static_cast<std::size_t>(w)] - gb.positions_m[static_cast<std::size_t>(elbow)]) < 0.05f);
  }
}

TEST_CASE("retarget() keeps timing and provenance", "[retarget]") {
  const Motion m = io::read_bvh(kCmu + "09_01.bvh").motion;
  const Motion t = retarget(m, layouts::nite2(), cmu_joint_map(layouts::nite2()));
  CHECK(t.frame_count() == m.frame_count());
  CHECK(t.frame_time_s == m.frame_time_s);
  CHECK(t.source == m.source);
  CHECK(t.skeleton.name() == "nite2");
  for (const Pose& p : t.frames)
    for (int j = 0; j < p.joint_count; ++j) CHECK(math::is_unit(p.local_rotations[static_cast<std::size_t>(j)]));
}

TEST_CASE("Joint maps are validated", "[retarget]") {
  const Motion m = io::read_bvh(kCmu + "09_01.bvh").motion;
  const Skeleton k = layouts::kinect_v2();
  Skeleton other({JointDesc{"root", -1, glm::vec3(0.f), "", false, glm::vec3(0.f), -1}}, "custom");
  CHECK_THROWS_WITH(cmu_joint_map(other), Catch::Contains("no built-in map for layout 'custom'"));
  JointMap map = cmu_joint_map(k);
  JointMap missing = map;
  missing.entries.pop_back();
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, missing), Catch::Contains("has no entry"));
  JointMap twice = map;
  twice.entries.push_back(map.entries.front());
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, twice), Catch::Contains("mapped twice"));
  JointMap unknown = map;
  unknown.entries[3].source = "tail";
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, unknown), Catch::Contains("no joint 'tail'"));
  JointMap no_twist = map;
  for (JointMapEntry& e : no_twist.entries)
    if (e.target == "ElbowLeft") e.twist_source.clear();
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, no_twist), Catch::Contains("needs twist_source"));
  JointMap bad_roll = map;
  for (JointMapEntry& e : bad_roll.entries)
    if (e.target == "HandTipLeft") e.roll_rad = 0.1f;
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, bad_roll), Catch::Contains("'HandTipLeft': roll_rad on a joint without children"));
  JointMap side_roll = map;
  for (JointMapEntry& e : side_roll.entries)
    if (e.target == "SpineBase") e.roll_rad = 0.1f;
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, side_roll), Catch::Contains("'SpineBase': roll_rad with side_left/side_right"));
  JointMap nan_roll = map;
  nan_roll.entries[5].roll_rad = std::nanf("");
  CHECK_THROWS_WITH(Retargeter(m.skeleton, k, nan_roll), Catch::Contains("roll_rad is not finite"));
}

TEST_CASE("Retargeted elbows bend in the target layout's hinge plane, as the positions adapter's do", "[retarget]") {
  // Every frame of four sample clips whose elbow is bent more than 20 degrees: the
  // direction of the bend about the bone (0 = the plane of the target's
  // LimitTable::defaults_for hinge) is within a few degrees of 0, on both arms of every
  // built-in layout; without cmu_joint_map's arm roll it is ~27 degrees off. The upper
  // arm agrees with adapters::PositionsToRotations solved from the retargeted positions
  // (which takes its twist from the elbow bend).
  for (const Skeleton& k : {layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}) {
    const LimitTable limits = LimitTable::defaults_for(k);
    const adapters::PositionsToRotations p2r(k);
    for (bool rolled : {true, false}) {
      JointMap map = cmu_joint_map(k);
      if (!rolled)
        for (JointMapEntry& e : map.entries) e.roll_rad = 0.f;
      std::vector<float> psi, upper_arm;
      for (const char* clip : {"05_02", "07_12", "13_30", "06_15"}) {
        const Motion m = io::read_bvh(kCmu + clip + ".bvh").motion;
        const Retargeter r(m.skeleton, k, map);
        for (int f = kCmuConversionFrames; f < m.frame_count(); f += 4) {
          Pose t;
          r.apply(m.frames[static_cast<std::size_t>(f)], t);
          GlobalPose g;
          forward_kinematics(k, t, g);
          Frame in(k.joint_count()), solved(k.joint_count());
          for (int j = 0; j < k.joint_count(); ++j) in.position_m[static_cast<std::size_t>(j)] = g.positions_m[static_cast<std::size_t>(j)];
          in.has_positions = true;
          p2r.solve(in, solved);
          for (const Limb& limb : find_limbs(k)) {
            if (limb.leg) continue;
            const auto h = static_cast<std::size_t>(limb.hinge);
            const JointLimit& l = limits.limit(limb.hinge);
            const glm::vec3 d = t.local_rotations[h] * l.axis;
            if (glm::dot(d, l.axis) > std::cos(20.f * math::kPi / 180.f)) continue;
            const float side = limb.left ? 1.f : -1.f;
            psi.push_back(side * std::atan2(glm::dot(d, l.reference), glm::dot(d, glm::cross(l.reference, l.axis))) * 180.f / math::kPi);
            const auto u = static_cast<std::size_t>(limb.chain.front());
            upper_arm.push_back(math::geodesic_angle(t.local_rotations[u], solved.pose.local_rotations[u]) * 180.f / math::kPi);
          }
        }
      }
      REQUIRE(psi.size() > 500);
      std::sort(psi.begin(), psi.end());
      std::sort(upper_arm.begin(), upper_arm.end());
      const float median = psi[psi.size() / 2], upper_median = upper_arm[upper_arm.size() / 2];
      WARN(k.name() << (rolled ? "" : ", without the roll") << ": bend direction median " << median << " deg, upper arm against the adapter median "
                    << upper_median << " deg (" << psi.size() << " joint-frames)");
      if (rolled) {  // 65 shared clips: median within 1 degree; these four: 2.7-3.2 degrees
        CHECK(std::abs(median) < 5.f);
        CHECK(upper_median < 10.f);
      } else {
        CHECK(std::abs(median) > 20.f);
        CHECK(upper_median > 20.f);
      }
    }
  }
}
