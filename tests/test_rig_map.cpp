// Rig maps (rig_map.hpp): the text format, the shipped maps, recognition from joint
// names, the way onto a layout and back (round trip), and that a mapped clip means the
// same body pose (renamed CMU clips as Mixamo and UE mannequin rigs; the Bandai rig
// when ../shared/data is present).
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/limbs.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>
#include <posegraft/setup/rig_map.hpp>

#include <catch2/catch.hpp>

#include "rig_test_support.hpp"
#include "test_support.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

using namespace posegraft;
using rig_test_support::mixamo_names;
using rig_test_support::renamed;
using rig_test_support::ue_names;

namespace {

const std::string kCmu = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/";

std::string bandai_dir() {
  const std::string dir = std::string(POSEGRAFT_SHARED_DATA_DIR) + "/mocap/bandai";
  std::error_code ec;
  return std::filesystem::is_regular_file(dir + "/dataset-1_walk_normal_001.bvh", ec) ? dir : std::string();
}

/// Largest distance (m) between the FK joint and end-site positions of two poses.
float max_distance_m(const Skeleton& s, const Pose& a, const Pose& b) {
  GlobalPose ga, gb;
  forward_kinematics(s, a, ga);
  forward_kinematics(s, b, gb);
  float worst = 0.f;
  for (int j = 0; j < s.joint_count(); ++j) {
    const auto ju = static_cast<std::size_t>(j);
    worst = std::max(worst, glm::length(ga.positions_m[ju] - gb.positions_m[ju]));
    worst = std::max(worst, glm::length(ga.end_positions_m[ju] - gb.end_positions_m[ju]));
  }
  return worst;
}

/// Largest round-trip error (m) of every `step`-th frame: rig -> layout -> rig unchanged.
float round_trip_m(const RigAdapter& a, const Motion& m, int step) {
  float worst = 0.f;
  for (std::size_t f = 0; f < m.frames.size(); f += static_cast<std::size_t>(step)) {
    Pose layout, back;
    a.to_layout(m.frames[f], layout);
    a.to_rig(m.frames[f], layout, layout, back);
    worst = std::max(worst, max_distance_m(m.skeleton, m.frames[f], back));
  }
  return worst;
}

/// Median bend direction (degrees about the bone, 0 = the layout's hinge plane of
/// LimitTable::defaults_for) of the elbows (legs = false) or knees bent > 20 degrees.
float bend_direction_median_deg(const Motion& layout_motion, bool legs, int only_side = 0) {
  const Skeleton& k = layout_motion.skeleton;
  const LimitTable limits = LimitTable::defaults_for(k);
  std::vector<float> psi;
  for (const Pose& t : layout_motion.frames) {
    for (const Limb& limb : find_limbs(k)) {
      if (limb.leg != legs || (only_side > 0 && !limb.left) || (only_side < 0 && limb.left)) continue;
      const auto h = static_cast<std::size_t>(limb.hinge);
      const JointLimit& l = limits.limit(limb.hinge);
      const glm::vec3 d = t.local_rotations[h] * l.axis;
      if (glm::dot(d, l.axis) > std::cos(20.f * math::kPi / 180.f)) continue;
      const float side = limb.left || legs ? 1.f : -1.f;
      psi.push_back(side * std::atan2(glm::dot(d, l.reference), glm::dot(d, glm::cross(l.reference, l.axis))) * 180.f / math::kPi);
    }
  }
  if (psi.size() < 20) return 999.f;
  std::sort(psi.begin(), psi.end());
  return psi[psi.size() / 2];
}

/// Largest distance (m) between the root-relative joint positions of two layout motions.
float max_layout_difference_m(const Motion& a, const Motion& b, int step) {
  float worst = 0.f;
  for (std::size_t f = 0; f < a.frames.size(); f += static_cast<std::size_t>(step)) {
    GlobalPose ga, gb;
    forward_kinematics(a.skeleton, a.frames[f], ga);
    forward_kinematics(b.skeleton, b.frames[f], gb);
    for (int j = 0; j < a.skeleton.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      worst = std::max(worst, glm::length((ga.positions_m[ju] - ga.positions_m[0]) - (gb.positions_m[ju] - gb.positions_m[0])));
    }
  }
  return worst;
}

}  // namespace

TEST_CASE("The shipped rig maps parse and the CMU one gives cmu_joint_map's maps", "[rig_map]") {
  REQUIRE(builtin_rig_maps().size() == 4);
  const Skeleton cmu = io::read_bvh(kCmu + "07_01.bvh").motion.skeleton;
  const RigMap* m = rig_map_for(cmu);
  REQUIRE(m);
  CHECK(m->name == "cmu");
  for (const Skeleton& layout : {layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}) {
    INFO(layout.name());
    const JointMap a = cmu_joint_map(layout), b = joint_map_for(*m, cmu, layout);
    REQUIRE(a.entries.size() == b.entries.size());
    for (const JointMapEntry& x : a.entries) {
      INFO(x.target);
      const auto it = std::find_if(b.entries.begin(), b.entries.end(), [&](const JointMapEntry& y) { return y.target == x.target; });
      REQUIRE(it != b.entries.end());
      CHECK(it->source == x.source);
      CHECK(it->source_tip == x.source_tip);
      CHECK(it->tip_fraction == x.tip_fraction);
      CHECK(glm::length(it->source_offset_m - x.source_offset_m) < 1e-6f);
      CHECK(it->twist_source == x.twist_source);
      CHECK(it->side_left == x.side_left);
      CHECK(it->side_right == x.side_right);
      CHECK(it->roll_rad == x.roll_rad);
    }
  }
}

TEST_CASE("Rigs are recognised from their joint names", "[rig_map]") {
  const Motion cmu = io::read_bvh(kCmu + "07_01.bvh").motion;
  const Motion mixamo = renamed(cmu, mixamo_names(), "mixamorig:", "LeftToeBase", "RightToeBase");
  const Motion ue = renamed(cmu, ue_names(), "", "ball_l", "ball_r");
  REQUIRE(rig_map_for(mixamo.skeleton));
  CHECK(rig_map_for(mixamo.skeleton)->name == "mixamo");
  REQUIRE(rig_map_for(ue.skeleton));
  CHECK(rig_map_for(ue.skeleton)->name == "ue_mannequin");
  CHECK(find_rig_joint(mixamo.skeleton, "LeftArm") == mixamo.skeleton.index_of("mixamorig:LeftArm"));
  CHECK(!rig_map_for(layouts::kinect_v2()));
  CHECK(builtin_layout_name(layouts::kinect_v2()) == "kinect_v2");
  CHECK(builtin_layout_name(cmu.skeleton).empty());
  // A user map is tried first.
  RigMap mine = *rig_map_for(cmu.skeleton);
  mine.name = "mine";
  CHECK(rig_map_for(cmu.skeleton, {mine})->name == "mine");
}

TEST_CASE("A clip mapped onto a layout and back changes by at most 0.1 mm", "[rig_map]") {
  const Skeleton k = layouts::kinect_v2();
  for (const char* clip : {"07_01", "13_30", "05_02"}) {
    INFO(clip);
    const Motion cmu = io::read_bvh(kCmu + clip + ".bvh").motion;
    const Motion mixamo = renamed(cmu, mixamo_names(), "mixamorig:", "LeftToeBase", "RightToeBase");
    const Motion ue = renamed(cmu, ue_names(), "", "ball_l", "ball_r");
    for (const Motion* m : {&cmu, &mixamo, &ue}) {
      for (const Skeleton& layout : {k, layouts::nite2(), layouts::azure_kinect()}) {
        const RigAdapter a(m->skeleton, *rig_map_for(m->skeleton), layout);
        const float e = round_trip_m(a, *m, 7);
        INFO(a.map().name << " via " << layout.name() << ": " << e * 1000.f << " mm");
        CHECK(e < 1e-4f);
      }
    }
  }
}

TEST_CASE("A changed layout pose turns the rig's bones the same way", "[rig_map]") {
  const Motion cmu = io::read_bvh(kCmu + "06_15.bvh").motion;
  const Motion ue = renamed(cmu, ue_names(), "", "ball_l", "ball_r");
  const Skeleton k = layouts::kinect_v2();
  const RigAdapter a(ue.skeleton, *rig_map_for(ue.skeleton), k);
  const int elbow = k.index_of("ElbowLeft"), wrist = k.index_of("WristLeft"), knee = k.index_of("KneeRight"), ankle = k.index_of("AnkleRight");
  const int r_elbow = ue.skeleton.index_of("lowerarm_l"), r_wrist = ue.skeleton.index_of("hand_l");
  const int r_knee = ue.skeleton.index_of("calf_r"), r_ankle = ue.skeleton.index_of("foot_r");
  for (int f : {20, 200, 400}) {
    REQUIRE(f < ue.frame_count());
    const Pose& in = ue.frames[static_cast<std::size_t>(f)];
    Pose before, after, out;
    a.to_layout(in, before);
    after = before;
    after.local_rotations[static_cast<std::size_t>(elbow)] =
        math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), 0.7f) * before.local_rotations[static_cast<std::size_t>(elbow)];
    after.local_rotations[static_cast<std::size_t>(knee)] =
        math::from_axis_angle(glm::vec3(1.f, 0.f, 0.f), 0.5f) * before.local_rotations[static_cast<std::size_t>(knee)];
    a.to_rig(in, before, after, out);
    GlobalPose gl, gr;
    forward_kinematics(k, after, gl);
    forward_kinematics(ue.skeleton, out, gr);
    auto dir = [](const GlobalPose& g, int from, int to) {
      return glm::normalize(g.positions_m[static_cast<std::size_t>(to)] - g.positions_m[static_cast<std::size_t>(from)]);
    };
    CHECK(glm::dot(dir(gl, elbow, wrist), dir(gr, r_elbow, r_wrist)) > std::cos(1.f * math::kPi / 180.f));
    CHECK(glm::dot(dir(gl, knee, ankle), dir(gr, r_knee, r_ankle)) > std::cos(1.f * math::kPi / 180.f));
    // and the unchanged joints stay: the right forearm exactly as the input's
    Pose same;
    a.to_rig(in, before, before, same);
    CHECK(max_distance_m(ue.skeleton, in, same) < 1e-4f);
  }
}

TEST_CASE("Renamed CMU clips on the Mixamo and UE maps mean the CMU clip's body pose", "[rig_map]") {
  // The Mixamo and UE maps bring the rest pose to a T-pose themselves ("rest auto"); the
  // CMU map uses the CMU rest as it is. Their layout poses agree within a few cm (the
  // automatic T-pose aims the CMU forearm straight, where the CMU rest bends it 17 degrees
  // forward), and the elbows and knees bend in the layout's hinge planes.
  const Skeleton k = layouts::kinect_v2();
  for (const char* clip : {"07_01", "13_30"}) {
    INFO(clip);
    const Motion cmu = io::read_bvh(kCmu + clip + ".bvh").motion;
    const Motion via_cmu = retarget(cmu, k, cmu_joint_map(k));
    for (const Motion& m : {renamed(cmu, mixamo_names(), "mixamorig:", "LeftToeBase", "RightToeBase"),
                            renamed(cmu, ue_names(), "", "ball_l", "ball_r")}) {
      const RigAdapter a(m.skeleton, *rig_map_for(m.skeleton), k);
      const Motion mapped = a.to_layout(m);
      const float d = max_layout_difference_m(mapped, via_cmu, 5);
      INFO(a.map().name << ": layout joints differ by up to " << d * 100.f << " cm");
      CHECK(d < 0.08f);
      CHECK(std::abs(bend_direction_median_deg(mapped, true)) < 15.f);
    }
  }
}

TEST_CASE("A broken map is caught by the body-pose comparison", "[rig_map]") {
  // Left and right legs exchanged in a copy of the Mixamo map: the round trip is still
  // exact (it does not depend on the map), the body pose is not.
  const Motion cmu = io::read_bvh(kCmu + "07_01.bvh").motion;
  const Motion m = renamed(cmu, mixamo_names(), "", "LeftToeBase", "RightToeBase");
  std::string text(builtin_rig_map_text("mixamo"));
  for (const char* from : {"LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"}) {
    const std::string f(from), t = "Right" + f.substr(4), tmp = "@@" + f;
    for (auto [a, b] : {std::pair{f, tmp}, std::pair{t, f}, std::pair{tmp, t}}) {
      for (std::size_t p = text.find(" " + a); p != std::string::npos; p = text.find(" " + a, p + 1))
        if (p + 1 + a.size() >= text.size() || !std::isalnum(static_cast<unsigned char>(text[p + 1 + a.size()]))) text.replace(p + 1, a.size(), b);
    }
  }
  const RigMap broken = parse_rig_map(text, "broken.txt");
  const Skeleton k = layouts::kinect_v2();
  const RigAdapter a(m.skeleton, broken, k);
  CHECK(round_trip_m(a, m, 11) < 1e-4f);
  CHECK(max_layout_difference_m(a.to_layout(m), retarget(cmu, k, cmu_joint_map(k)), 5) > 0.1f);
}

TEST_CASE("Bandai clips on the Kinect v2 layout are plausible body poses", "[rig_map][shared]") {
  const std::string dir = bandai_dir();
  if (dir.empty()) {
    WARN("../shared/data/mocap/bandai absent: skipped");
    return;
  }
  const Skeleton k = layouts::kinect_v2();
  const int head = k.index_of("Head"), base = k.index_of("SpineBase"), neck = k.index_of("SpineShoulder");
  for (const char* clip : {"dataset-1_walk_normal_001", "dataset-1_punch_normal_001", "dataset-1_dance-short_normal_001"}) {
    INFO(clip);
    const Motion m = io::read_bvh(dir + "/" + clip + ".bvh").motion;
    const RigMap* map = rig_map_for(m.skeleton);
    REQUIRE(map);
    CHECK(map->name == "bandai");
    const RigAdapter a(m.skeleton, *map, k);
    const float e = round_trip_m(a, m, 3);
    INFO("round trip " << e * 1000.f << " mm");
    CHECK(e < 1e-4f);
    const Motion t = a.to_layout(m);
    int upright = 0;
    std::vector<float> hands_feet, hip;
    for (const Pose& p : t.frames) {
      for (const char* n : {"AnkleLeft", "AnkleRight", "WristLeft", "WristRight", "HandLeft", "HandRight"}) hands_feet.push_back(math::angle(p.local_rotations[static_cast<std::size_t>(k.index_of(n))]));
      for (const char* n : {"HipLeft", "HipRight"}) hip.push_back(math::angle(p.local_rotations[static_cast<std::size_t>(k.index_of(n))]));
      GlobalPose g;
      forward_kinematics(k, p, g);
      const float foot = std::max(g.positions_m[static_cast<std::size_t>(k.index_of("FootLeft"))].y,
                                  g.positions_m[static_cast<std::size_t>(k.index_of("FootRight"))].y);
      upright += g.positions_m[static_cast<std::size_t>(head)].y > g.positions_m[static_cast<std::size_t>(neck)].y &&
                 g.positions_m[static_cast<std::size_t>(neck)].y > g.positions_m[static_cast<std::size_t>(base)].y &&
                 foot < g.positions_m[static_cast<std::size_t>(base)].y - 0.4f;
    }
    CHECK(upright > t.frame_count() * 9 / 10);
    std::sort(hands_feet.begin(), hands_feet.end());
    std::sort(hip.begin(), hip.end());
    WARN(clip << ": local rotation median hip " << hip[hip.size() / 2] * 180.f / math::kPi << ", wrists, hands and ankles " << hands_feet[hands_feet.size() / 2] * 180.f / math::kPi << " deg");
    CHECK(hands_feet[hands_feet.size() * 9 / 10] < 1.2f);  // a half-turn of a roll left over shows as ~3 rad
    for (const int side : {1, -1}) {
      const float knee = bend_direction_median_deg(t, true, side), elbow = bend_direction_median_deg(t, false, side);
      WARN(clip << (side > 0 ? " left" : " right") << ": knee bend direction median " << knee << " deg, elbow " << elbow
                << " deg; round trip " << e * 1000.f << " mm");
      CHECK(std::abs(knee) < 15.f);
      if (elbow < 900.f) CHECK(std::abs(elbow) < 20.f);
    }
  }
}

TEST_CASE("Rig map text errors name the file, the line and the field", "[rig_map]") {
  const std::string good(builtin_rig_map_text("bandai"));
  auto error_of = [](const std::string& text) -> std::string {
    try {
      parse_rig_map(text, "m.txt");
    } catch (const Error& e) {
      return e.what();
    }
    return "";
  };
  CHECK(error_of(good).empty());
  CHECK_THAT(error_of(""), Catch::Contains("m.txt:") && Catch::Contains("'rig'"));
  CHECK_THAT(error_of("pelvis Hips\n"), Catch::Contains("m.txt:1: field 'rig'"));
  CHECK_THAT(error_of("rig a b\n"), Catch::Contains("m.txt:1: field 'rig'"));
  CHECK_THAT(error_of("rig a\nrest lying\n"), Catch::Contains("m.txt:2: field 'rest'"));
  CHECK_THAT(error_of("rig a\nelbow_middle x\n"), Catch::Contains("m.txt:2: field 'role': unknown landmark"));
  CHECK_THAT(error_of("rig a\npelvis\n"), Catch::Contains("m.txt:2: field 'joint'"));
  CHECK_THAT(error_of(good + "pelvis Hips\n"), Catch::Contains("given twice"));
  CHECK_THAT(error_of("rig a\npelvis Hips offset 1 2\n"), Catch::Contains("m.txt:2: field 'offset': missing number"));
  CHECK_THAT(error_of("rig a\npelvis Hips offset 1 nan 0\n"), Catch::Contains("field 'offset': expected a finite number"));
  CHECK_THAT(error_of("rig a\npelvis Hips offset 1 1e300 0\n"), Catch::Contains("field 'offset'"));
  CHECK_THAT(error_of("rig a\npelvis Hips roll 400\n"), Catch::Contains("field 'roll'"));
  CHECK_THAT(error_of("rig a\npelvis Hips fraction 0.5\n"), Catch::Contains("field 'fraction': needs a tip"));
  CHECK_THAT(error_of("rig a\nrest tpose\npelvis Hips rest_roll 5\n"), Catch::Contains("m.txt:3: field 'rest_roll': only with 'rest auto'"));
  CHECK_THAT(error_of("rig a\npelvis Hips tip X fraction 0\n"), Catch::Contains("field 'fraction'"));
  CHECK_THAT(error_of("rig a\npelvis Hips tip\n"), Catch::Contains("field 'tip'"));
  CHECK_THAT(error_of("rig a\npelvis Hips twist X\n"), Catch::Contains("field 'option'"));
  CHECK_THAT(error_of("rig a\npelvis Hips\n"), Catch::Contains("landmark 'spine' is missing"));
  CHECK_THAT(error_of("rig a\npelvis Hi\x01ps\n"), Catch::Contains("control character"));
  // A map that does not fit: the adapter names the joint.
  const Skeleton cmu = io::read_bvh(kCmu + "07_01.bvh").motion.skeleton;
  CHECK_THROWS_WITH(RigAdapter(cmu, parse_rig_map(good, "m.txt"), layouts::kinect_v2()), Catch::Contains("no joint 'Hips'"));
  // A map lacking what a layout needs (Azure's eyes) works on Kinect v2 and names the landmark for Azure.
  std::string no_eyes;
  for (std::size_t p = 0; p < good.size();) {
    const std::size_t e = good.find('\n', p);
    const std::string line = good.substr(p, e - p);
    if (line.rfind("eye_", 0) != 0) no_eyes += line + "\n";
    p = e == std::string::npos ? good.size() : e + 1;
  }
  const RigMap partial = parse_rig_map(no_eyes, "m.txt");
  const std::string dir = bandai_dir();
  if (!dir.empty()) {
    const Skeleton bandai = io::read_bvh(dir + "/dataset-1_walk_normal_001.bvh").motion.skeleton;
    CHECK_NOTHROW(RigAdapter(bandai, partial, layouts::kinect_v2()));
    CHECK_THROWS_WITH(RigAdapter(bandai, partial, layouts::azure_kinect()), Catch::Contains("no landmark 'eye_left'"));
  }
}

TEST_CASE("LimitTable::defaults_for: T-pose rigs keep their limits, a non-T-pose rest gets none instead of failing", "[rig_map]") {
  const Skeleton cmu = io::read_bvh(kCmu + "07_01.bvh").motion.skeleton;
  for (const Skeleton& s : {cmu, layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}) {
    const LimitTable t = LimitTable::defaults_for(s);
    for (int j = 0; j < s.joint_count(); ++j) {
      INFO(s.name() << " " << s.joint_name(j));
      CHECK_THAT(t.limit(j).source, !Catch::Contains("not where a T-pose puts it"));
    }
  }
  const std::string dir = bandai_dir();
  if (dir.empty()) return;
  // It threw "Neck: reference parallel to the bone axis".
  const Skeleton bandai = io::read_bvh(dir + "/dataset-1_walk_normal_001.bvh").motion.skeleton;
  const LimitTable t = LimitTable::defaults_for(bandai);
  CHECK(t.limit(bandai.index_of("Neck")).kind == LimitKind::free);
  CHECK_THAT(t.limit(bandai.index_of("Neck")).source, Catch::Contains("not where a T-pose puts it"));
}

TEST_CASE("Round trip over every shared clip (a measurement, docs/formats.md)", "[.measure][rig_map]") {
  // build/bin/posegraft-test-rig_map "[.measure]": every frame of the shared CMU clips (as
  // the CMU rig and renamed as Mixamo and UE mannequin rigs) and of the Bandai clips, onto
  // each built-in layout and back. Prints the largest joint displacement.
  const std::string cmu_dir = test_support::shared_cmu_dir(), bandai = bandai_dir();
  if (cmu_dir.empty() && bandai.empty()) {
    WARN("../shared/data absent: nothing measured");
    return;
  }
  std::map<std::string, std::pair<float, long long>> worst;  // rig -> max m, frames
  auto measure = [&](const Motion& m) {
    for (const Skeleton& layout : {layouts::kinect_v2(), layouts::nite2(), layouts::azure_kinect()}) {
      const RigAdapter a(m.skeleton, *rig_map_for(m.skeleton), layout);
      auto& w = worst[a.map().name + " via " + layout.name()];
      w.first = std::max(w.first, round_trip_m(a, m, 1));
      w.second += m.frame_count();
    }
  };
  if (!cmu_dir.empty())
    for (const std::string& f : test_support::sorted_files(cmu_dir, ".bvh")) {
      const Motion cmu = io::read_bvh(f).motion;
      measure(cmu);
      measure(renamed(cmu, mixamo_names(), "mixamorig:", "LeftToeBase", "RightToeBase"));
      measure(renamed(cmu, ue_names(), "", "ball_l", "ball_r"));
    }
  if (!bandai.empty())
    for (const std::string& f : test_support::sorted_files(bandai, ".bvh")) measure(io::read_bvh(f).motion);
  for (const auto& [name, w] : worst) {
    WARN(name << ": " << w.second << " frames, round trip at most " << w.first * 1000.f << " mm");
    CHECK(w.first < 1e-4f);
  }
}
