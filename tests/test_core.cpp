// Core types: Skeleton validation, layouts, FK, rotation math, mirroring.
#include <posegraft/posegraft.hpp>
#include <posegraft/setup/io/bvh.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

using namespace posegraft;

namespace {

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  return math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
}

}  // namespace

TEST_CASE("Skeleton rejects malformed joint tables", "[skeleton]") {
  auto joint = [](const char* name, int parent, const char* mirror = "") {
    JointDesc d;
    d.name = name;
    d.parent = parent;
    d.mirror = mirror;
    d.offset_m = glm::vec3(0.f, 0.1f, 0.f);
    return d;
  };
  CHECK_THROWS_WITH(Skeleton({}, "s"), Catch::Contains("no joints"));
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), joint("a", 0)}, "s"), Catch::Contains("duplicate joint name 'a'"));
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), joint("b", 2), joint("c", 1)}, "s"),
                    Catch::Contains("parents must come before their children"));
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), joint("b", -1)}, "s"), Catch::Contains("only joint 0 is a root"));
  CHECK_THROWS_WITH(Skeleton({joint("a", 0)}, "s"), Catch::Contains("must be the root"));
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), joint("b", 0, "zz")}, "s"), Catch::Contains("unknown mirror joint 'zz'"));
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), joint("b", 0, "a"), joint("c", 0)}, "s"),
                    Catch::Contains("not symmetric"));
  JointDesc bad = joint("b", 0);
  bad.offset_m.x = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(Skeleton({joint("a", -1), bad}, "s"), Catch::Contains("non-finite offset"));
  std::vector<JointDesc> many;
  many.push_back(joint("root", -1));
  for (int i = 1; i <= kMaxJoints; ++i) many.push_back(joint(("j" + std::to_string(i)).c_str(), i - 1));
  CHECK_THROWS_WITH(Skeleton(many, "s"), Catch::Contains("at most"));
}

TEST_CASE("Built-in layouts have the sensors' joint counts and orders", "[layouts]") {
  const Skeleton nite = layouts::nite2();
  const Skeleton k2 = layouts::kinect_v2();
  const Skeleton az = layouts::azure_kinect();
  CHECK(nite.joint_count() == 15);
  CHECK(k2.joint_count() == 25);
  CHECK(az.joint_count() == 32);
  const auto nite_map = layouts::source_to_joint(nite);
  REQUIRE(nite_map.size() == 15);
  CHECK(nite.joint_name(nite_map[0]) == "HEAD");
  CHECK(nite.joint_name(nite_map[8]) == "TORSO");
  CHECK(nite.joint_name(nite_map[14]) == "RIGHT_FOOT");
  const auto k2_map = layouts::source_to_joint(k2);
  REQUIRE(k2_map.size() == 25);
  CHECK(k2.joint_name(k2_map[0]) == "SpineBase");
  CHECK(k2.joint_name(k2_map[20]) == "SpineShoulder");
  CHECK(k2.joint_name(k2_map[24]) == "ThumbRight");
  const auto az_map = layouts::source_to_joint(az);
  for (int i = 0; i < 32; ++i) CHECK(az_map[static_cast<std::size_t>(i)] == i);
  CHECK(az.joint_name(31) == "EAR_RIGHT");

  for (const Skeleton* s : {&nite, &k2, &az}) {
    INFO(s->name());
    Pose rest(s->joint_count());
    GlobalPose g;
    forward_kinematics(*s, rest, g);
    float lo = 1e9f, hi = -1e9f;
    for (int j = 0; j < s->joint_count(); ++j) {
      const glm::vec3 p = g.positions_m[static_cast<std::size_t>(j)];
      lo = std::min(lo, p.y);
      hi = std::max(hi, p.y);
      // Rest T-pose is mirror-symmetric: the twin sits at x -> -x.
      const glm::vec3 t = g.positions_m[static_cast<std::size_t>(s->mirror(j))];
      CHECK(glm::length(t - math::mirror_x(p)) < 1e-5f);
    }
    CHECK(lo >= 0.f);
    CHECK(lo < 0.1f);
    CHECK(hi > 1.4f);
    CHECK(hi < layouts::kRestHeight_m);
  }
}

TEST_CASE("Forward kinematics keeps bone lengths and composes rotations", "[kinematics]") {
  const Skeleton s = layouts::kinect_v2();
  std::mt19937 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    Pose p(s.joint_count());
    p.root_translation_m = glm::vec3(0.3f, -0.2f, 1.5f);
    for (int j = 0; j < s.joint_count(); ++j) p.local_rotations[static_cast<std::size_t>(j)] = random_rotation(rng);
    GlobalPose g;
    forward_kinematics(s, p, g);
    for (int j = 1; j < s.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j), pu = static_cast<std::size_t>(s.parent(j));
      CHECK(glm::length(g.positions_m[ju] - g.positions_m[pu]) == Approx(s.bone_length(j)).margin(1e-5));
      CHECK(math::geodesic_angle(g.rotations[ju], g.rotations[pu] * p.local_rotations[ju]) < 1e-3f);
    }
  }
}

TEST_CASE("Rotation math: geodesic angle, sign invariance, slerp, swing-twist", "[math]") {
  std::mt19937 rng(11);
  for (int i = 0; i < 200; ++i) {
    const glm::quat a = random_rotation(rng), b = random_rotation(rng);
    const glm::quat nb = math::quat_wxyz(-b.w, -b.x, -b.y, -b.z);
    CHECK(math::geodesic_angle(a, b) == Approx(math::geodesic_angle(a, nb)).margin(1e-6));
    CHECK(math::chordal_distance(a, b) == Approx(math::chordal_distance(a, nb)).margin(1e-6));
    const float theta = math::geodesic_angle(a, b);
    CHECK(math::chordal_distance(a, b) == Approx(2.f * std::sin(theta / 4.f)).margin(1e-4));
    // slerp halfway lies halfway along the geodesic.
    const glm::quat m = math::slerp(a, nb, 0.5f);
    CHECK(math::geodesic_angle(a, m) == Approx(theta / 2.f).margin(2e-3));
    CHECK(math::is_unit(m));
    // swing * twist == q, twist about the axis, swing perpendicular to it.
    const glm::vec3 axis = glm::normalize(glm::vec3(random_rotation(rng) * glm::vec3(1.f, 0.f, 0.f)));
    const math::SwingTwist st = math::swing_twist(a, axis);
    CHECK(math::geodesic_angle(st.swing * st.twist, a) < 2e-3f);
    CHECK(glm::length(glm::cross(glm::vec3(st.twist.x, st.twist.y, st.twist.z), axis)) < 1e-4f);
    CHECK(std::fabs(glm::dot(glm::vec3(st.swing.x, st.swing.y, st.swing.z), axis)) < 1e-4f);
  }
  const glm::vec3 y(0.f, 1.f, 0.f);
  CHECK(math::twist_angle(math::from_axis_angle(y, 0.7f), y) == Approx(0.7f).margin(1e-5));
  CHECK(math::twist_angle(math::from_axis_angle(y, -2.5f), y) == Approx(-2.5f).margin(1e-5));
  CHECK(math::angle(math::from_axis_angle(glm::vec3(1, 0, 0), 1.2f)) == Approx(1.2f).margin(1e-5));
  // Broken quaternions never produce NaN.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  CHECK(math::is_unit(math::normalize_or_identity(math::quat_wxyz(nan, 0, 0, 0))));
  CHECK(math::is_unit(math::normalize_or_identity(math::quat_wxyz(0, 0, 0, 0))));
  CHECK_FALSE(math::is_unit(math::quat_wxyz(2, 0, 0, 0)));
  // rotation_between, including the antiparallel case.
  const glm::vec3 from = glm::normalize(glm::vec3(1, 2, 3));
  for (const glm::vec3 to : {glm::normalize(glm::vec3(-3, 1, 0.5f)), -from, from}) {
    CHECK(glm::length(math::rotation_between(from, to) * from - to) < 1e-4f);
  }
}

TEST_CASE("Mirroring a pose mirrors its FK positions and is an involution", "[kinematics]") {
  const Skeleton s = layouts::azure_kinect();
  std::mt19937 rng(3);
  Pose p(s.joint_count());
  p.root_translation_m = glm::vec3(0.4f, 0.9f, -0.3f);
  for (int j = 0; j < s.joint_count(); ++j) p.local_rotations[static_cast<std::size_t>(j)] = random_rotation(rng);
  const Pose m = mirror_pose(s, p);
  GlobalPose gp, gm;
  forward_kinematics(s, p, gp);
  forward_kinematics(s, m, gm);
  for (int j = 0; j < s.joint_count(); ++j) {
    CHECK(glm::length(gm.positions_m[static_cast<std::size_t>(s.mirror(j))] -
                      math::mirror_x(gp.positions_m[static_cast<std::size_t>(j)])) < 1e-4f);
  }
  const Pose back = mirror_pose(s, m);
  for (int j = 0; j < s.joint_count(); ++j)
    CHECK(math::geodesic_angle(back.local_rotations[static_cast<std::size_t>(j)],
                               p.local_rotations[static_cast<std::size_t>(j)]) < 1e-6f);
}

TEST_CASE("conversion_frames: a converted file's T-pose and blend, nothing of performed motion", "[motion]") {
  // Every sample CMU clip starts with the conversion's T-pose and a blend of 3-4 frames at
  // 120 fps (1 frame at 30 fps); without them, nothing is found.
  const std::string dir = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".bvh") continue;
    INFO(e.path().filename().string());
    ++files;
    Motion m = io::read_bvh(e.path().string()).motion;
    const int k = conversion_frames(m);
    CHECK(k >= 4);
    CHECK(k <= 5);
    CHECK(conversion_frames(resample(m, 30.0)) == 2);
    m.frames.erase(m.frames.begin(), m.frames.begin() + k);
    CHECK(conversion_frames(m) == 0);
  }
  CHECK(files > 0);
  // a T-pose held still: only its first frame; a motion that starts elsewhere: none
  Motion held;
  held.skeleton = layouts::kinect_v2();
  held.frames.assign(40, Pose(held.skeleton.joint_count()));
  const int el = held.skeleton.index_of("ElbowLeft");
  for (std::size_t f = 0; f < held.frames.size(); ++f)
    held.frames[f].local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(glm::vec3(1, 0, 0), 0.01f * static_cast<float>(f));
  CHECK(conversion_frames(held) == 1);
  for (Pose& p : held.frames) p.local_rotations[static_cast<std::size_t>(el)] = math::from_axis_angle(glm::vec3(1, 0, 0), 0.5f) * p.local_rotations[static_cast<std::size_t>(el)];
  CHECK(conversion_frames(held) == 0);
  Motion empty;
  CHECK(conversion_frames(empty) == 0);
}

TEST_CASE("conversion_frames: a joint the conversion held at rest past the blend, and its ease", "[motion]") {
  // 120 fps, a T-pose in frame 0; the knees move from frame 1 on, the left shoulder stays
  // exactly at rest until frame 40 and then eases by 80 degrees over 12 frames (0.1 s; a
  // conversion's blend, 03_02's arms in ../shared), then moves slowly as the knees do.
  const Skeleton skel = layouts::kinect_v2();
  const int knee = skel.index_of("KneeLeft"), shoulder = skel.index_of("ShoulderLeft");
  const auto make = [&](int hold_frames, bool rest_frame0) {
    Motion m;
    m.skeleton = skel;
    m.frame_time_s = 1.0 / 120.0;
    m.frames.assign(360, Pose(skel.joint_count()));
    const float deg = math::kPi / 180.f;
    for (int f = 0; f < 360; ++f) {
      Pose& p = m.frames[static_cast<std::size_t>(f)];
      p.local_rotations[static_cast<std::size_t>(knee)] = math::from_axis_angle(glm::vec3(1, 0, 0), (rest_frame0 ? 0.5f : 30.f) * deg + 0.5f * deg * static_cast<float>(f));
      float a = 0.f;
      if (f >= hold_frames + 12) a = 80.f + 0.3f * static_cast<float>(f - hold_frames - 12);
      else if (f > hold_frames) a = 40.f * (1.f - std::cos(math::kPi * static_cast<float>(f - hold_frames) / 12.f));
      p.local_rotations[static_cast<std::size_t>(shoulder)] = math::from_axis_angle(glm::vec3(0, 0, 1), a * deg);
    }
    if (rest_frame0) m.frames[0].local_rotations[static_cast<std::size_t>(knee)] = math::identity();
    return m;
  };
  const Motion late = make(40, true);
  const int k = conversion_frames(late);
  // past the ease's fastest step (frame 46) and at most one frame past its steps above half of it
  CHECK(k > 46);
  CHECK(k <= 51);
  const float step_in = math::geodesic_angle(late.frames[static_cast<std::size_t>(k - 1)].local_rotations[static_cast<std::size_t>(shoulder)],
                                             late.frames[static_cast<std::size_t>(k)].local_rotations[static_cast<std::size_t>(shoulder)]);
  const float peak = math::geodesic_angle(late.frames[45].local_rotations[static_cast<std::size_t>(shoulder)],
                                          late.frames[46].local_rotations[static_cast<std::size_t>(shoulder)]);
  CHECK(step_in <= 0.5f * peak);
  // held for longer than 1 s: the clip's own content (an untracked joint), not the conversion's
  CHECK(conversion_frames(make(150, true)) == 1);
  // no T-pose in frame 0 (studio data that holds a joint exactly, as the Bandai clips' toes): nothing
  CHECK(conversion_frames(make(40, false)) == 0);
}
