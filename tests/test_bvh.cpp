// BVH reader/writer: conventions on constructed files, malformed inputs with their
// exact messages, and acceptance on the real CMU files (sample set always, the
// shared set when ../shared/data exists).
#include <posegraft/core/layouts.hpp>
#include <posegraft/setup/io/bvh.hpp>

#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

using namespace posegraft;
namespace fs = std::filesystem;

#if defined(__SANITIZE_ADDRESS__)
#define POSEGRAFT_TEST_SANITIZED 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define POSEGRAFT_TEST_SANITIZED 1
#endif
#endif

namespace {

/// Geodesic angle between two float rotations, computed in double, degrees.
double angle_deg(const glm::quat& a, const glm::quat& b) {
  glm::dquat x, y;
  x.w = a.w, x.x = a.x, x.y = a.y, x.z = a.z;
  y.w = b.w, y.x = b.x, y.y = b.y, y.z = b.z;
  const glm::dquat r = glm::conjugate(x) * y;
  const double v = std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z);
  const double n = std::sqrt(r.w * r.w + v * v);
  return 2.0 * std::atan2(v, std::fabs(r.w)) * 180.0 / math::kPiD * (n > 0 ? 1.0 : 0.0);
}

/// Rotation about a principal axis built with GLM's angleAxis (independent of math.hpp).
glm::dquat axis_deg(int axis, double deg) {
  glm::dvec3 a(0.0);
  a[axis] = 1.0;
  return glm::angleAxis(glm::radians(deg), a);
}

glm::quat to_float(const glm::dquat& q) {
  return math::quat_wxyz(static_cast<float>(q.w), static_cast<float>(q.x), static_cast<float>(q.y), static_cast<float>(q.z));
}

std::string join(const std::vector<std::string>& lines, const char* eol = "\n") {
  std::string s;
  for (const auto& l : lines) s += l + eol;
  return s;
}

// A small valid file; the malformed cases below edit its lines (1-based numbers in comments).
std::vector<std::string> base_lines() {
  return {
      "HIERARCHY",                                                                // 1
      "ROOT Hips",                                                                // 2
      "{",                                                                        // 3
      "  OFFSET 0 0 0",                                                           // 4
      "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",  // 5
      "  JOINT Spine",                                                            // 6
      "  {",                                                                      // 7
      "    OFFSET 0 10 0",                                                        // 8
      "    CHANNELS 3 Xrotation Yrotation Zrotation",                             // 9
      "    End Site",                                                             // 10
      "    {",                                                                    // 11
      "      OFFSET 0 5 0",                                                       // 12
      "    }",                                                                    // 13
      "  }",                                                                      // 14
      "}",                                                                        // 15
      "MOTION",                                                                   // 16
      "Frames: 2",                                                                // 17
      "Frame Time: 0.0333333",                                                    // 18
      "0 90 0 0 0 0 10 20 30",                                                    // 19
      "1 91 0 0 0 0 11 21 31",                                                    // 20
  };
}

struct Malformed {
  const char* name;
  std::string text;
  long long line;
  std::string message;
};

std::string edit(std::vector<std::string> lines, int line, const std::string& replacement) {
  lines[static_cast<std::size_t>(line - 1)] = replacement;
  return join(lines);
}

std::string erase_line(std::vector<std::string> lines, int line) {
  lines.erase(lines.begin() + (line - 1));
  return join(lines);
}

std::string cut_after(std::vector<std::string> lines, int line) {
  lines.resize(static_cast<std::size_t>(line));
  return join(lines);
}

std::string too_many_joints() {
  std::string s = "HIERARCHY\nROOT j0\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n";
  for (int i = 1; i <= kMaxJoints; ++i)
    s += "JOINT j" + std::to_string(i) + "\n{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n";
  for (int i = 0; i <= kMaxJoints; ++i) s += "}\n";
  s += "MOTION\nFrames: 0\nFrame Time: 0.01\n";
  return s;
}

void check_error(const std::string& name, const std::string& text, long long line, const std::string& message) {
  INFO("case " << name);
  try {
    (void)io::parse_bvh(text, name);
    FAIL("no error thrown");
  } catch (const Error& e) {
    INFO("message: " << e.what());
    CHECK(e.file() == name);
    CHECK(e.line() == line);
    const std::string prefix = name + ":" + std::to_string(line) + ": ";
    CHECK(std::string(e.what()).rfind(prefix, 0) == 0);
    CHECK_THAT(e.what(), Catch::Contains(message));
  }
}

std::vector<std::string> bvh_files(const fs::path& dir) {
  std::vector<std::string> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".bvh") files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

struct CmuFigures {
  int files = 0;
  long long frames = 0;
  double round_trip_deg = 0.0;
  double round_trip_translation_m = 0.0;
  double bone_deviation_m = 0.0;
  double upper_symmetry_m = 0.0;   // arms, hands, fingers, eyes in frame 0, torso lean removed
  double leg_symmetry_m = 0.0;     // legs in frame 0, measured in the hip frame
  double rest_symmetry_m = 0.0;    // all twins, rest pose
};

// Position of joint j "with the torso lean removed": its offset from the nearest
// midline ancestor a, taken into a's frame and placed at a's rest position. This
// keeps every rotation of the limb itself and removes the lean of root..a.
struct LeanFree {
  const Skeleton& sk;
  const GlobalPose& g;
  const GlobalPose& rest;
  int midline_ancestor(int j) const {
    int a = sk.parent(j);
    while (a > 0 && sk.mirror(a) != a) a = sk.parent(a);
    return a;
  }
  glm::vec3 joint(int j) const {
    const int a = midline_ancestor(j);
    return rest.positions_m[a] + glm::conjugate(g.rotations[a]) * (g.positions_m[j] - g.positions_m[a]);
  }
  glm::vec3 tip(int j) const {
    const int a = midline_ancestor(j);
    return rest.positions_m[a] + glm::conjugate(g.rotations[a]) * (g.end_positions_m[j] - g.positions_m[a]);
  }
};

void check_cmu_file(const std::string& path, CmuFigures& fig, int frame_stride) {
  INFO("file " << path);
  const io::BvhFile file = io::read_bvh(path);
  const Motion& m = file.motion;
  const Skeleton& sk = m.skeleton;
  REQUIRE(sk.joint_count() == 43);
  REQUIRE(file.layout.channel_count() == 132);
  CHECK(file.layout.unit_scale_m == 0.01);
  CHECK(m.frame_time_s == Approx(1.0 / 120.0).epsilon(1e-4));
  REQUIRE(m.frame_count() > 100);
  CHECK(sk.joint_name(0) == "hip");
  CHECK(sk.joint_name(sk.mirror(sk.index_of("lShldr"))) == "rShldr");
  CHECK(sk.joint_name(sk.mirror(sk.index_of("leftEye"))) == "rightEye");
  CHECK(sk.mirror(sk.index_of("chest")) == sk.index_of("chest"));
  // Figure height about 1.6 m (SOURCES.md): foot tip 83.0 cm below hip, eye tips 69.7 above.
  Pose rest_pose(sk.joint_count());
  GlobalPose rest;
  forward_kinematics(sk, rest_pose, rest);
  float lo = 1e9f, hi = -1e9f;
  for (int j = 0; j < sk.joint_count(); ++j) {
    lo = std::min(lo, rest.end_positions_m[j].y);
    hi = std::max(hi, rest.end_positions_m[j].y);
  }
  CHECK(hi - lo == Approx(0.830 + 0.697).margin(0.01));
  ++fig.files;
  fig.frames += m.frame_count();

  // Rest pose: twin joints (and their end sites, where the file's End Site offsets
  // are mirror images; the eye End Sites are both OFFSET 1 0 0) mirror across x.
  for (int j = 0; j < sk.joint_count(); ++j) {
    const int t = sk.mirror(j);
    if (t == j) continue;
    const double d = glm::length(rest.positions_m[j] - math::mirror_x(rest.positions_m[t]));
    fig.rest_symmetry_m = std::max(fig.rest_symmetry_m, d);
    CHECK(d <= 1e-6);
  }

  // Bone lengths constant in every frame (joints and end sites).
  double bone_dev = 0.0;
  GlobalPose g;
  for (int f = 0; f < m.frame_count(); f += (f == 0 ? 1 : frame_stride)) {
    forward_kinematics(sk, m.frames[static_cast<std::size_t>(f)], g);
    for (int j = 1; j < sk.joint_count(); ++j) {
      const double len = glm::length(glm::dvec3(g.positions_m[j]) - glm::dvec3(g.positions_m[sk.parent(j)]));
      bone_dev = std::max(bone_dev, std::fabs(len - sk.bone_length(j)));
      if (sk.joint(j).has_end_site) {
        const double tip = glm::length(glm::dvec3(g.end_positions_m[j]) - glm::dvec3(g.positions_m[j]));
        bone_dev = std::max(bone_dev, std::fabs(tip - glm::length(sk.joint(j).end_site_m)));
      }
    }
  }
  CHECK(bone_dev <= 1e-5);
  fig.bone_deviation_m = std::max(fig.bone_deviation_m, bone_dev);

  // T-pose frame 0 symmetry, torso lean removed (see LeanFree).
  forward_kinematics(sk, m.frames[0], g);
  const LeanFree lf{sk, g, rest};
  double upper = 0.0, legs = 0.0;
  for (int j = 0; j < sk.joint_count(); ++j) {
    const int t = sk.mirror(j);
    if (t == j) continue;
    double d = glm::length(lf.joint(j) - math::mirror_x(lf.joint(t)));
    const bool tips_mirror =
        glm::length(sk.joint(j).end_site_m - math::mirror_x(sk.joint(t).end_site_m)) < 1e-6f;
    if (sk.joint(j).has_end_site && tips_mirror) d = std::max<double>(d, glm::length(lf.tip(j) - math::mirror_x(lf.tip(t))));
    double& worst = lf.midline_ancestor(j) == 0 ? legs : upper;
    worst = std::max(worst, d);
  }
  CHECK(upper <= 1e-3);
  // The legs of frame 0 carry small unequal rotations in the files (SOURCES.md:
  // "finger, toe and leg values are up to about 10 degrees"), so they are not
  // mirror images to 1 mm; bound the effect so that a convention error shows.
  CHECK(legs <= 0.05);
  fig.upper_symmetry_m = std::max(fig.upper_symmetry_m, upper);
  fig.leg_symmetry_m = std::max(fig.leg_symmetry_m, legs);

  // Round trip: write, read back, compare rotations geodesically.
  const std::string text = io::format_bvh(m, file.layout);
  const io::BvhFile back = io::parse_bvh(text, path + " (round trip)");
  REQUIRE(back.motion.frame_count() == m.frame_count());
  REQUIRE(back.motion.skeleton.joint_count() == sk.joint_count());
  CHECK(back.layout.channels == file.layout.channels);
  CHECK(back.layout.unit_scale_m == file.layout.unit_scale_m);
  CHECK(back.motion.frame_time_s == m.frame_time_s);
  for (int j = 0; j < sk.joint_count(); ++j) {
    CHECK(back.motion.skeleton.joint_name(j) == sk.joint_name(j));
    CHECK(glm::length(back.motion.skeleton.offset(j) - sk.offset(j)) <= 1e-7f);
    CHECK(glm::length(back.motion.skeleton.joint(j).end_site_m - sk.joint(j).end_site_m) <= 1e-7f);
  }
  double rt = 0.0, rt_pos = 0.0;
  for (int f = 0; f < m.frame_count(); ++f) {
    const Pose& a = m.frames[static_cast<std::size_t>(f)];
    const Pose& b = back.motion.frames[static_cast<std::size_t>(f)];
    for (int j = 0; j < sk.joint_count(); ++j) rt = std::max(rt, angle_deg(a.local_rotations[j], b.local_rotations[j]));
    rt_pos = std::max<double>(rt_pos, glm::length(a.root_translation_m - b.root_translation_m));
  }
  CHECK(rt <= 1e-4);
  CHECK(rt_pos <= 1e-6);
  fig.round_trip_deg = std::max(fig.round_trip_deg, rt);
  fig.round_trip_translation_m = std::max(fig.round_trip_translation_m, rt_pos);
}

void report(const char* what, const CmuFigures& fig, double parse_s) {
  std::ostringstream s;
  s << what << ": " << fig.files << " files, " << fig.frames << " frames, parse " << parse_s
    << " s; round trip max " << fig.round_trip_deg << " deg / " << fig.round_trip_translation_m
    << " m; bone length max deviation " << fig.bone_deviation_m << " m; rest symmetry " << fig.rest_symmetry_m
    << " m; frame-0 symmetry (lean removed) upper body " << fig.upper_symmetry_m << " m, legs "
    << fig.leg_symmetry_m << " m";
  WARN(s.str());
}

}  // namespace

TEST_CASE("Euler decomposition inverts composition for all 6 orders", "[bvh][math]") {
  const int orders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-180.0, 180.0);
  double worst = 0.0;
  for (const auto& o : orders) {
    for (int t = 0; t < 4000; ++t) {
      double a = u(rng), b = u(rng) * 0.5, c = u(rng);
      if (t % 5 == 0) b = (t % 10 == 0 ? 90.0 : -90.0) - (t % 3) * 1e-6;  // at and near gimbal lock
      const glm::dquat q = axis_deg(o[0], a) * axis_deg(o[1], b) * axis_deg(o[2], c);
      const glm::dvec3 e = math::euler_deg_from_quat_d(q, o[0], o[1], o[2]);
      CHECK(std::fabs(e[1]) <= 90.0);
      const glm::dquat r = axis_deg(o[0], e[0]) * axis_deg(o[1], e[1]) * axis_deg(o[2], e[2]);
      const glm::dquat d = glm::conjugate(q) * r;
      worst = std::max(worst, 2.0 * std::atan2(std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z), std::fabs(d.w)) * 180.0 / math::kPiD);
      if (std::fabs(b) < 89.0 && t % 5 != 0) {  // away from lock the angles themselves come back
        CHECK(e[1] == Approx(b).margin(1e-9));
      }
    }
  }
  CHECK(worst < 1e-9);
}

TEST_CASE("BVH rotation is R(first) * R(second) * R(third) in degrees", "[bvh]") {
  // Zrotation 90 then Xrotation 90: R = Rz(90) Rx(90) maps +Z to +X.
  std::vector<std::string> lines = base_lines();
  lines[4] = "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation";
  lines[18] = "0 0 0 90 90 0 0 0 0";
  lines[19] = "0 0 0 0 0 0 0 0 0";
  const io::BvhFile f = io::parse_bvh(join(lines), "order.bvh", {1.0, true});
  const glm::vec3 v = f.motion.frames[0].local_rotations[0] * glm::vec3(0, 0, 1);
  CHECK(v.x == Approx(1.0f).margin(1e-6));
  CHECK(v.y == Approx(0.0f).margin(1e-6));
  CHECK(v.z == Approx(0.0f).margin(1e-6));
}

TEST_CASE("BVH: every rotation order, position channels anywhere, end sites, units", "[bvh]") {
  const char* orders[6] = {"Xrotation Yrotation Zrotation", "Xrotation Zrotation Yrotation",
                           "Yrotation Xrotation Zrotation", "Yrotation Zrotation Xrotation",
                           "Zrotation Xrotation Yrotation", "Zrotation Yrotation Xrotation"};
  const int axes[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  // Root with rotations first and positions in Z X Y order; joint 3 also has
  // position channels; tabs, CRLF, scientific notation, a '+' sign and a BOM.
  std::string text = "\xEF\xBB\xBFHIERARCHY\r\nROOT root\r\n{\r\n\tOFFSET 1 2 3\r\n"
                     "\tCHANNELS 6 Yrotation Xrotation Zrotation Zposition Xposition Yposition\r\n";
  for (int j = 1; j <= 6; ++j) {
    text += "JOINT j" + std::to_string(j) + "\n{\n\tOFFSET 0 1.5e1 -2.5E-1\n\tCHANNELS ";
    text += j == 3 ? std::string("5 Yposition ") + orders[j - 1] + " Xposition" : std::string("3 ") + orders[j - 1];
    text += "\n";
  }
  text += "End Site\n{\nOFFSET 0 0 7\n}\n";
  for (int j = 0; j <= 6; ++j) text += "}\r\n";
  text += "MOTION\nFrames:\t3\r\nFrame Time: 8.33333e-3\n";
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-170.0, 170.0);
  std::vector<std::vector<double>> values(3);
  for (auto& row : values) {
    for (int k = 0; k < 6 + 6 * 3 + 2; ++k) row.push_back(u(rng));
    for (std::size_t k = 0; k < row.size(); ++k) {
      char buf[64];
      std::snprintf(buf, sizeof buf, k % 4 == 0 ? "%.9e" : "%+.9g", row[k]);
      text += (k ? " " : "") + std::string(buf);
    }
    text += "\n";
  }
  const io::BvhFile f = io::parse_bvh(text, "orders.bvh", {0.025, true});
  const Skeleton& sk = f.motion.skeleton;
  REQUIRE(sk.joint_count() == 7);
  CHECK(f.layout.unit_scale_m == 0.025);
  CHECK(sk.offset(0).x == Approx(0.025f));
  CHECK(sk.offset(0).z == Approx(0.075f));
  CHECK(sk.offset(2).y == Approx(15 * 0.025f));
  CHECK(sk.offset(2).z == Approx(-0.25f * 0.025f));
  CHECK(sk.joint(6).has_end_site);
  CHECK_FALSE(sk.joint(5).has_end_site);
  CHECK(sk.joint(6).end_site_m.z == Approx(7 * 0.025f));
  CHECK(f.layout.joint_position_channel_count() == 2);
  REQUIRE(f.layout.joint_position_values.size() == 6);
  for (int fr = 0; fr < 3; ++fr) {
    const auto& row = values[static_cast<std::size_t>(fr)];
    const Pose& p = f.motion.frames[static_cast<std::size_t>(fr)];
    // Root: rotations Y X Z, positions Z X Y (added to the OFFSET by FK).
    const glm::quat root = to_float(axis_deg(1, row[0]) * axis_deg(0, row[1]) * axis_deg(2, row[2]));
    CHECK(angle_deg(p.local_rotations[0], root) < 1e-5);
    CHECK(p.root_translation_m.z == Approx(row[3] * 0.025));
    CHECK(p.root_translation_m.x == Approx(row[4] * 0.025));
    CHECK(p.root_translation_m.y == Approx(row[5] * 0.025));
    std::size_t k = 6;
    for (int j = 1; j <= 6; ++j) {
      if (j == 3) {
        CHECK(f.layout.joint_position_values[static_cast<std::size_t>(fr) * 2] == Approx(row[k]).epsilon(1e-8));
        ++k;
      }
      const auto& a = axes[j - 1];
      const glm::quat expected = to_float(axis_deg(a[0], row[k]) * axis_deg(a[1], row[k + 1]) * axis_deg(a[2], row[k + 2]));
      CHECK(angle_deg(p.local_rotations[static_cast<std::size_t>(j)], expected) < 1e-5);
      k += 3;
      if (j == 3) {
        CHECK(f.layout.joint_position_values[static_cast<std::size_t>(fr) * 2 + 1] == Approx(row[k]).epsilon(1e-8));
        ++k;
      }
    }
  }
  // FK ignores the non-root position channels: joint 3 sits at its rest OFFSET.
  GlobalPose g;
  forward_kinematics(sk, f.motion.frames[1], g);
  const glm::vec3 expected3 = g.positions_m[2] + g.rotations[2] * sk.offset(3);
  CHECK(glm::length(g.positions_m[3] - expected3) < 1e-6f);

  // Round trip keeps orders, units, non-root position values and the motion.
  const std::string written = io::format_bvh(f.motion, f.layout);
  const io::BvhFile back = io::parse_bvh(written, "orders-written.bvh");
  CHECK(back.layout.channels == f.layout.channels);
  CHECK(back.layout.unit_scale_m == 0.01);  // automatic: the figure is 97 file units tall
  const io::BvhFile back_scaled = io::parse_bvh(written, "orders-written.bvh", {0.025, true});
  REQUIRE(back_scaled.layout.joint_position_values.size() == 6);
  for (std::size_t i = 0; i < 6; ++i)
    CHECK(back_scaled.layout.joint_position_values[i] == Approx(f.layout.joint_position_values[i]).epsilon(1e-8));
  for (int fr = 0; fr < 3; ++fr)
    for (int j = 0; j < 7; ++j)
      CHECK(angle_deg(back_scaled.motion.frames[static_cast<std::size_t>(fr)].local_rotations[static_cast<std::size_t>(j)],
                      f.motion.frames[static_cast<std::size_t>(fr)].local_rotations[static_cast<std::size_t>(j)]) < 1e-4);
  CHECK(glm::length(back_scaled.motion.frames[2].root_translation_m - f.motion.frames[2].root_translation_m) < 1e-6f);
  // OFFSETs are written with the fewest digits that give the same float back.
  CHECK_THAT(written, Catch::Contains("\tOFFSET 1 2 3\n") && Catch::Contains("\t\tOFFSET 0 15 -0.25\n"));
  // Another motion with the same layout but another frame count: joint 3 is written at its OFFSET.
  Motion shorter = f.motion;
  shorter.frames.resize(1);
  const io::BvhFile back_short = io::parse_bvh(io::format_bvh(shorter, f.layout), "short.bvh", {0.025, true});
  REQUIRE(back_short.layout.joint_position_values.size() == 2);
  CHECK(back_short.layout.joint_position_values[0] == Approx(15.0));  // Yposition = OFFSET y
  CHECK(back_short.layout.joint_position_values[1] == Approx(0.0));   // Xposition = OFFSET x
}

TEST_CASE("BVH line endings: LF, CRLF and mixed read alike", "[bvh]") {
  const auto lines = base_lines();
  const io::BvhFile lf = io::parse_bvh(join(lines, "\n"), "lf.bvh");
  const io::BvhFile crlf = io::parse_bvh(join(lines, "\r\n"), "crlf.bvh");
  std::string mixed;
  for (std::size_t i = 0; i < lines.size(); ++i) mixed += lines[i] + (i % 2 ? "\r\n" : "\n");
  mixed.pop_back();  // and no final newline
  const io::BvhFile mix = io::parse_bvh(mixed, "mixed.bvh");
  for (const io::BvhFile* f : {&crlf, &mix}) {
    REQUIRE(f->motion.frame_count() == 2);
    CHECK(f->motion.skeleton.joint_count() == 2);
    for (int fr = 0; fr < 2; ++fr) {
      CHECK(f->motion.frames[fr].root_translation_m == lf.motion.frames[fr].root_translation_m);
      for (int j = 0; j < 2; ++j)
        CHECK(angle_deg(f->motion.frames[fr].local_rotations[j], lf.motion.frames[fr].local_rotations[j]) == 0.0);
    }
  }
  // Trailing blank lines after the last frame are fine.
  CHECK(io::parse_bvh(join(lines) + "\n\r\n  \n", "blank.bvh").motion.frame_count() == 2);
}

TEST_CASE("BVH unit scale: automatic from the rest figure, explicit override", "[bvh]") {
  auto figure = [](double height) {
    std::ostringstream s;
    s << "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 " << height
      << " 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n";
    return s.str();
  };
  CHECK(io::parse_bvh(figure(1.7), "m.bvh").layout.unit_scale_m == 1.0);
  CHECK(io::parse_bvh(figure(170), "cm.bvh").layout.unit_scale_m == 0.01);
  CHECK(io::parse_bvh(figure(1700), "mm.bvh").layout.unit_scale_m == 0.001);
  const io::BvhFile inches = io::parse_bvh(figure(67), "in.bvh", {0.0254, true});
  CHECK(inches.layout.unit_scale_m == 0.0254);
  CHECK(inches.motion.skeleton.joint(0).end_site_m.y == Approx(67 * 0.0254));
  CHECK_THROWS_WITH(io::parse_bvh(figure(1), "neg.bvh", {-1.0, true}), Catch::Contains("unit_scale_m"));
}

TEST_CASE("BVH mirror twins derived from names", "[bvh]") {
  const std::vector<std::string> names = {"hip",       "lShldr",   "rShldr",    "LeftArm",  "RightArm", "leftEye",
                                          "rightEye",  "Hand_L",   "Hand_R",    "L_Foot",   "R_Foot",   "LThigh",
                                          "RThigh",    "lower",    "rotate",    "LEFT_HIP", "RIGHT_HIP", "Toe.L",
                                          "Toe.R",     "lonely_L", "mixamorig:LeftHand", "mixamorig:RightHand"};
  const auto m = io::derive_mirror_names(names);
  auto twin = [&](const char* n) {
    const auto it = std::find(names.begin(), names.end(), n);
    return m[static_cast<std::size_t>(it - names.begin())];
  };
  CHECK(twin("hip").empty());
  CHECK(twin("lShldr") == "rShldr");
  CHECK(twin("rShldr") == "lShldr");
  CHECK(twin("LeftArm") == "RightArm");
  CHECK(twin("leftEye") == "rightEye");
  CHECK(twin("Hand_R") == "Hand_L");
  CHECK(twin("L_Foot") == "R_Foot");
  CHECK(twin("RThigh") == "LThigh");
  CHECK(twin("LEFT_HIP") == "RIGHT_HIP");
  CHECK(twin("Toe.L") == "Toe.R");
  CHECK(twin("mixamorig:RightHand") == "mixamorig:LeftHand");
  CHECK(twin("lower").empty());
  CHECK(twin("rotate").empty());
  CHECK(twin("lonely_L").empty());  // no twin in the skeleton: midline
}

TEST_CASE("BVH writer: built-in layouts with the default layout round-trip", "[bvh]") {
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.f, 1.f);
  for (const Skeleton& sk : {layouts::nite2(), layouts::kinect_v2(), layouts::azure_kinect()}) {
    INFO(sk.name());
    Motion m;
    m.skeleton = sk;
    m.frame_time_s = 1.0 / 30.0;
    m.source = sk.name();
    for (int f = 0; f < 20; ++f) {
      Pose p(sk.joint_count());
      p.root_translation_m = glm::vec3(n(rng), 1.f + 0.1f * n(rng), n(rng));
      for (int j = 0; j < sk.joint_count(); ++j)
        p.local_rotations[j] = math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
      m.frames.push_back(p);
    }
    const io::BvhFile back = io::parse_bvh(io::format_bvh(m, io::default_bvh_layout(sk)), sk.name() + ".bvh");
    REQUIRE(back.motion.skeleton.joint_count() == sk.joint_count());
    CHECK(back.layout.unit_scale_m == 0.01);
    // azure_kinect is not stored depth first (HEAD comes after the legs): compare by name.
    const Skeleton& bs = back.motion.skeleton;
    std::vector<int> to_back(static_cast<std::size_t>(sk.joint_count()));
    for (int j = 0; j < sk.joint_count(); ++j) {
      const int b = bs.find(sk.joint_name(j));
      REQUIRE(b >= 0);
      to_back[static_cast<std::size_t>(j)] = b;
      if (j > 0) CHECK(bs.joint_name(bs.parent(b)) == sk.joint_name(sk.parent(j)));
      CHECK(bs.joint_name(bs.mirror(b)) == sk.joint_name(sk.mirror(j)));  // twins found again from the names
      CHECK(glm::length(bs.offset(b) - sk.offset(j)) < 1e-6f);
    }
    if (sk.name() != "azure_kinect")
      for (int j = 0; j < sk.joint_count(); ++j) CHECK(to_back[static_cast<std::size_t>(j)] == j);  // depth first already
    for (int f = 0; f < 20; ++f) {
      CHECK(glm::length(back.motion.frames[f].root_translation_m - m.frames[f].root_translation_m) < 1e-6f);
      for (int j = 0; j < sk.joint_count(); ++j)
        CHECK(angle_deg(back.motion.frames[f].local_rotations[static_cast<std::size_t>(to_back[static_cast<std::size_t>(j)])],
                        m.frames[f].local_rotations[j]) < 1e-4);
    }
  }
}

TEST_CASE("BVH writer: depth-first order, partial rotation channels, errors", "[bvh]") {
  auto joint = [](const char* name, int parent, glm::vec3 offset) {
    JointDesc d;
    d.name = name;
    d.parent = parent;
    d.offset_m = offset;
    return d;
  };
  // Not depth first: b (child of root) comes before c (child of a).
  Motion m;
  m.skeleton = Skeleton({joint("root", -1, {0, 1, 0}), joint("a", 0, {0.1f, 0, 0}), joint("b", 0, {-0.1f, 0, 0}),
                         joint("c", 1, {0, 0.2f, 0})},
                        "t");
  m.frame_time_s = 0.05;
  Pose p(4);
  p.local_rotations[1] = math::from_axis_angle({0, 0, 1}, 0.5f);
  p.local_rotations[3] = math::from_axis_angle({1, 0, 0}, -0.25f);
  m.frames = {p};
  io::BvhLayout layout = io::default_bvh_layout(m.skeleton);
  layout.channels[1] = {io::BvhChannel::z_rotation};   // a hinge about Z
  layout.channels[2] = {};                              // no channels at all
  layout.channels[3] = {io::BvhChannel::x_rotation, io::BvhChannel::y_rotation};
  const io::BvhFile back = io::parse_bvh(io::format_bvh(m, layout), "dfs.bvh", {1.0, true});
  REQUIRE(back.motion.skeleton.joint_count() == 4);
  CHECK(back.motion.skeleton.joint_name(1) == "a");
  CHECK(back.motion.skeleton.joint_name(2) == "c");
  CHECK(back.motion.skeleton.joint_name(3) == "b");
  CHECK(back.layout.channels[1].size() == 1);
  CHECK(back.layout.channels[3].empty());
  CHECK(angle_deg(back.motion.frames[0].local_rotations[1], p.local_rotations[1]) < 1e-4);
  CHECK(angle_deg(back.motion.frames[0].local_rotations[2], p.local_rotations[3]) < 1e-4);
  CHECK(angle_deg(back.motion.frames[0].local_rotations[3], math::identity()) == 0.0);

  // A rotation about an axis without a channel cannot be written.
  Motion bad = m;
  bad.frames[0].local_rotations[1] = math::from_axis_angle({1, 0, 0}, 0.3f);
  CHECK_THROWS_WITH(io::format_bvh(bad, layout), Catch::Contains("joint 'a' rotates") && Catch::Contains("about X"));
  bad = m;
  bad.frames[0].local_rotations[2] = math::from_axis_angle({0, 1, 0}, 0.3f);
  CHECK_THROWS_WITH(io::format_bvh(bad, layout), Catch::Contains("joint 'b'"));
  // A root translation without root position channels cannot be written.
  io::BvhLayout no_pos = layout;
  no_pos.channels[0] = {io::BvhChannel::z_rotation, io::BvhChannel::x_rotation, io::BvhChannel::y_rotation};
  bad = m;
  bad.frames[0].root_translation_m = glm::vec3(0, 0.5f, 0);
  CHECK_THROWS_WITH(io::format_bvh(bad, no_pos), Catch::Contains("no Yposition channel"));
  CHECK_NOTHROW(io::format_bvh(m, no_pos));
  // Layout that does not fit.
  io::BvhLayout wrong = layout;
  wrong.channels.pop_back();
  CHECK_THROWS_WITH(io::format_bvh(m, wrong), Catch::Contains("layout has channels for 3 joints"));
  wrong = layout;
  wrong.channels[1] = {io::BvhChannel::z_rotation, io::BvhChannel::z_rotation};
  CHECK_THROWS_WITH(io::format_bvh(m, wrong), Catch::Contains("twice"));
  Motion spaced = m;
  spaced.skeleton = Skeleton({joint("root", -1, {0, 1, 0}), joint("left arm", 0, {0.1f, 0, 0}), joint("b", 0, {-0.1f, 0, 0}),
                              joint("c", 1, {0, 0.2f, 0})},
                             "t");
  CHECK_THROWS_WITH(io::format_bvh(spaced, layout), Catch::Contains("'left arm' contains white space"));
}

TEST_CASE("BVH write is atomic: complete file or untouched", "[bvh]") {
  const fs::path dir = fs::current_path() / "bvh-write-test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const io::BvhFile f = io::parse_bvh(join(base_lines()), "base.bvh");
  const std::string path = (dir / "out.bvh").string();
  io::write_bvh(path, f.motion, f.layout);
  const io::BvhFile back = io::read_bvh(path);
  CHECK(back.motion.frame_count() == 2);
  CHECK(io::read_text_file(path) == io::format_bvh(f.motion, f.layout));
  // A failing format leaves the previous file as it was and no temporary behind.
  const std::string before = io::read_text_file(path);
  io::BvhLayout wrong = f.layout;
  wrong.channels.pop_back();
  CHECK_THROWS_AS(io::write_bvh(path, f.motion, wrong), Error);
  CHECK(io::read_text_file(path) == before);
  int entries = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    (void)e;
    ++entries;
  }
  CHECK(entries == 1);
  // An unwritable destination names the path.
  const std::string missing = (dir / "no-such-dir" / "x.bvh").string();
  CHECK_THROWS_WITH(io::write_bvh(missing, f.motion, f.layout), Catch::StartsWith(missing));
  CHECK_FALSE(fs::exists(missing));
  CHECK_THROWS_WITH(io::read_bvh((dir / "absent.bvh").string()), Catch::Contains("absent.bvh") && Catch::Contains("cannot open"));
  fs::remove_all(dir);
}

TEST_CASE("BVH malformed inputs: each names file, line and what was expected", "[bvh][malformed]") {
  const auto L = base_lines();
  std::vector<std::string> garbage_lines = L;
  garbage_lines[19] = std::string("1 91 0 0 0 \x01\x02\xff 11 21 31");
  const std::vector<Malformed> cases = {
      {"truncated_hierarchy.bvh", cut_after(L, 9), 9, "unexpected end of file (truncated?): expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint 'Spine' (opened at line 6)"},
      {"truncated_motion.bvh", [&] { auto l = L; l[16] = "Frames: 3"; l[18] = "0.000000 90.000000 0.000000 0.000000 0.000000 0.000000 10.000000 20.000000 30.000000"; return join(l); }(), 20, "'Frames: 3' but only 2 motion lines"},
      {"truncated_mid_line.bvh", join(L).substr(0, join(L).size() - 6), 20, "expected 9 values on motion line 2 (frame 1), found 7 (file truncated?)"},
      {"truncated_bytes.bvh", join(L).substr(0, join(L).size() - 12), 17, "'Frames: 2' cannot fit in the 32 bytes that follow (each frame of 9 values needs at least 18 bytes)"},
      {"too_many_values.bvh", edit(L, 19, "0 90 0 0 0 0 10 20 30 40"), 19, "expected 9 values on motion line 1 (frame 0), found 10"},
      {"too_few_values.bvh", edit(L, 20, "1 91 0 0 0 0 11 21"), 20, "expected 9 values on motion line 2 (frame 1), found 8"},
      {"nan.bvh", edit(L, 20, "1 91 0 0 nan 0 11 21 31"), 20, "value 5 (Xrotation of joint 'Hips') of frame 1 is not finite: 'nan'"},
      {"inf.bvh", edit(L, 19, "0 90 0 0 0 0 10 inf 30"), 19, "value 8 (Yrotation of joint 'Spine') of frame 0 is not finite"},
      {"overflow_value.bvh", edit(L, 19, "0 1e999 0 0 0 0 10 20 30"), 19, "value 2 (Yposition of joint 'Hips') of frame 0 is not finite: '1e999'"},
      {"absurd_value.bvh", edit(L, 19, "0 1e15 0 0 0 0 10 20 30"), 19, "absurdly large"},
      {"not_a_number.bvh", edit(L, 19, "0 90 abc 0 0 0 10 20 30"), 19, "expected a number for value 3 (Zposition of joint 'Hips') of frame 0, found 'abc'"},
      {"garbage_bytes.bvh", join(garbage_lines), 20, "expected a number for value 6"},
      {"unknown_channel.bvh", edit(L, 9, "    CHANNELS 3 Xrotation Wrotation Zrotation"), 9, "unknown channel 'Wrotation' in joint 'Spine'"},
      {"channel_twice.bvh", edit(L, 9, "    CHANNELS 3 Xrotation Xrotation Zrotation"), 9, "channel Xrotation listed twice in joint 'Spine'"},
      {"channel_count_mismatch.bvh", edit(L, 9, "    CHANNELS 4 Xrotation Yrotation Zrotation"), 9, "CHANNELS of joint 'Spine' announces 4 channels but lists 3"},
      {"channel_count_huge.bvh", edit(L, 9, "    CHANNELS 4000000000 Xrotation Yrotation Zrotation"), 9, "bad channel count '4000000000' for joint 'Spine': expected 0 to 6"},
      {"channel_count_word.bvh", edit(L, 9, "    CHANNELS three Xrotation Yrotation Zrotation"), 9, "bad channel count 'three'"},
      {"frames_too_few.bvh", edit(L, 17, "Frames: 1"), 20, "'Frames: 1' but the file has more motion lines (this is motion line 2)"},
      {"frames_absurd.bvh", edit(L, 17, "Frames: 1000000000000"), 17, "'Frames: 1000000000000' cannot fit in the 44 bytes that follow"},
      {"frames_overflow.bvh", edit(L, 17, "Frames: 99999999999999999999999"), 17, "absurd frame count"},
      {"frames_negative.bvh", edit(L, 17, "Frames: -3"), 17, "expected a non-negative whole frame count after 'Frames:', found '-3'"},
      {"frames_missing.bvh", erase_line(L, 17), 17, "expected 'Frames:', found 'Frame'"},
      {"frame_time_zero.bvh", edit(L, 18, "Frame Time: 0"), 18, "frame time must be positive"},
      {"frame_time_missing.bvh", edit(L, 18, "Frame Time:"), 18, "expected the frame time in seconds on this line"},
      {"frame_time_1e-9.bvh", edit(L, 18, "Frame Time: 1e-9"), 18, "frame time 1e-09 s is a frame rate of 1e+09 Hz: expected 1 to 1000 Hz (Frame Time 0.001 to 1 s)"},
      {"frame_time_1e-300.bvh", edit(L, 18, "Frame Time: 1e-300"), 18, "frame time 1e-300 s is a frame rate of 1e+300 Hz"},
      {"frame_time_slow.bvh", edit(L, 18, "Frame Time: 2"), 18, "frame time 2 s is a frame rate of 0.5 Hz: expected 1 to 1000 Hz"},
      {"duplicate_joint.bvh", edit(L, 6, "  JOINT Hips"), 6, "duplicate joint name 'Hips' (first defined at line 2)"},
      {"missing_open_brace.bvh", erase_line(L, 7), 7, "expected '{' opening joint 'Spine', found 'OFFSET'"},
      {"missing_close_brace.bvh", erase_line(L, 15), 15, "unexpected 'MOTION': expected OFFSET, CHANNELS, JOINT, End Site or '}' in joint 'Hips'"},
      {"missing_motion.bvh", erase_line(L, 16), 16, "expected MOTION after the hierarchy, found 'Frames:'"},
      {"missing_hierarchy.bvh", erase_line(L, 1), 1, "expected HIERARCHY at the start of the file, found 'ROOT'"},
      {"missing_offset.bvh", erase_line(L, 8), 13, "joint 'Spine' has no OFFSET"},
      {"missing_channels.bvh", erase_line(L, 5), 14, "joint 'Hips' has no CHANNELS line"},
      {"bad_offset.bvh", edit(L, 8, "    OFFSET 0 1O 0"), 8, "expected OFFSET value of 'Spine', found '1O'"},
      {"short_offset.bvh", edit(L, 8, "    OFFSET 0 10"), 8, "expected OFFSET value of 'Spine' on this line, found the end of the line"},
      {"joint_without_name.bvh", edit(L, 6, "  JOINT"), 6, "expected a joint name after ROOT/JOINT on the same line"},
      {"end_without_site.bvh", edit(L, 10, "    End"), 10, "expected 'Site' after 'End'"},
      {"second_end_site.bvh", join([&] { auto l = L; l.insert(l.begin() + 13, {"    End Site", "    {", "      OFFSET 1 0 0", "    }"}); return l; }()), 14, "second End Site in joint 'Spine'"},
      {"second_root.bvh", join([&] { auto l = L; l.insert(l.begin() + 15, {"ROOT Other", "{", "OFFSET 0 0 0", "CHANNELS 0", "}"}); return l; }()), 16, "a second ROOT"},
      {"too_many_joints.bvh", too_many_joints(), 2 + 4 * kMaxJoints, "joint 'j" + std::to_string(kMaxJoints) + "' would be joint number " + std::to_string(kMaxJoints + 1)},
      {"empty.bvh", "", 1, "empty file: expected HIERARCHY"},
      {"no_channels.bvh", "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION\nFrames: 0\nFrame Time: 0.1\n", 7, "the hierarchy has no channels"},
  };
  for (const auto& c : cases) check_error(c.name, c.text, c.line, c.message);
  CHECK(cases.size() == 43);
}

TEST_CASE("BVH malformed files on disk (tests/data/malformed)", "[bvh][malformed]") {
  const fs::path dir = fs::path(POSEGRAFT_TEST_SOURCE_DIR) / "data" / "malformed";
  struct OnDisk {
    const char* file;
    long long line;
    const char* message;
  };
  const OnDisk cases[] = {
      {"cmu_truncated.bvh", 283, "expected 132 values on motion line 8 (frame 7), found 93 (file truncated?)"},
      {"cmu_frames_mismatch.bvh", 285, "'Frames: 12' but only 10 motion lines"},
      {"cmu_nan.bvh", 278, "value 34 (Zrotation of joint 'rHand') of frame 2 is not finite: 'nan'"},
      {"cmu_huge_frames.bvh", 274, "'Frames: 1000000000000' cannot fit in the"},
  };
  for (const auto& c : cases) {
    const std::string path = (dir / c.file).string();
    INFO(path);
    try {
      (void)io::read_bvh(path);
      FAIL("no error");
    } catch (const Error& e) {
      INFO(e.what());
      CHECK(e.file() == path);
      CHECK(e.line() == c.line);
      CHECK_THAT(e.what(), Catch::Contains(c.message));
    }
  }
}

TEST_CASE("Sample CMU files: parse, constant bones, symmetric T-pose, round trip", "[bvh][data]") {
  const auto files = bvh_files(fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu");
  REQUIRE(files.size() >= 10);
  CmuFigures fig;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& f : files) (void)io::read_bvh(f);
  const double parse_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& f : files) check_cmu_file(f, fig, 1);
  report("sample CMU set", fig, parse_s);
}

TEST_CASE("Shared CMU files: parse, constant bones, symmetric T-pose, round trip", "[bvh][data][shared]") {
  const fs::path dir = fs::path(POSEGRAFT_SHARED_DATA_DIR) / "mocap" / "cmu";
  const auto files = bvh_files(dir);
  if (files.empty()) {
    WARN("skipped: no shared CMU data at " << dir.string() << " (a fresh clone has none; the sample set is tested above)");
    return;
  }
  CHECK(files.size() == 67);
#if defined(POSEGRAFT_TEST_SANITIZED)
  const int stride = 7;  // sanitizer build: FK every 7th frame, all files still parsed and round-tripped
#else
  const int stride = 1;
#endif
  CmuFigures fig;
  const auto t0 = std::chrono::steady_clock::now();
  long long frames = 0;
  for (const auto& f : files) frames += io::read_bvh(f).motion.frame_count();
  const double parse_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(frames == 54294);  // SOURCES.md
  for (const auto& f : files) check_cmu_file(f, fig, stride);
  report("shared CMU set", fig, parse_s);
}

TEST_CASE("BVH reader never crashes: every truncation and random byte damage", "[bvh][malformed]") {
  // A CMU file's hierarchy plus three motion lines, then the file cut at every
  // byte, and 3000 random mutations: each outcome is a full parse or an Error.
  const std::string full = io::read_text_file((fs::path(POSEGRAFT_TEST_SOURCE_DIR) / "data" / "malformed" / "cmu_frames_mismatch.bvh").string());
  std::string text = full.substr(0, full.find("Frames:")) + "Frames: 3\nFrame Time: 0.00833333\n";
  {
    std::size_t at = full.find("Frame Time:");
    at = full.find('\n', at) + 1;
    for (int k = 0; k < 3; ++k) {
      const std::size_t e = full.find('\n', at) + 1;
      text += full.substr(at, e - at);
      at = e;
    }
  }
  REQUIRE(io::parse_bvh(text, "ok.bvh").motion.frame_count() == 3);
  int parsed = 0, errors = 0;
  const std::size_t step = text.size() > 4000 ? 7 : 1;
  for (std::size_t n = 0; n < text.size(); n += step) {
    try {
      const io::BvhFile f = io::parse_bvh(std::string_view(text).substr(0, n), "cut.bvh");
      CHECK(f.motion.frame_count() == 3);
      ++parsed;
    } catch (const Error& e) {
      ++errors;
      CHECK(e.line() >= 1);
    }
  }
  CHECK(errors > 0);
  CHECK(parsed <= 2);  // only a cut inside the last number of the last line can still parse
  std::mt19937 rng(99);
  const char alphabet[] = "0123456789.-+eE \t\r\n{}#nanifOFFSETJOINTx\x01\xff";
  for (int t = 0; t < 3000; ++t) {
    std::string damaged = text;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits; ++k) {
      const std::size_t at = rng() % damaged.size();
      switch (rng() % 3) {
        case 0: damaged[at] = alphabet[rng() % (sizeof alphabet - 1)]; break;
        case 1: damaged.erase(at, 1 + rng() % 8); break;
        default: damaged.insert(at, 1, alphabet[rng() % (sizeof alphabet - 1)]); break;
      }
      if (damaged.empty()) damaged = "x";
    }
    try {
      const io::BvhFile f = io::parse_bvh(damaged, "damaged.bvh");
      CHECK(f.motion.frame_count() == 3);  // whatever parses is complete
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("damaged.bvh", 0) == 0);
    }
  }
}

TEST_CASE("BVH frame time: 1 to 1000 Hz accepted at both ends", "[bvh]") {
  const auto L = base_lines();
  for (const char* frame_time : {"0.001", "1", "0.0083333"}) {
    INFO(frame_time);
    const io::BvhFile f = io::parse_bvh(edit(L, 18, std::string("Frame Time: ") + frame_time), "rate.bvh");
    CHECK(f.motion.frame_time_s == std::stod(frame_time));
  }
  CHECK_THROWS_WITH(io::parse_bvh(edit(L, 18, "Frame Time: 0.000999"), "rate.bvh"), Catch::StartsWith("rate.bvh:18: frame time"));
  CHECK_THROWS_WITH(io::parse_bvh(edit(L, 18, "Frame Time: 1.001"), "rate.bvh"), Catch::StartsWith("rate.bvh:18: frame time"));
}

TEST_CASE("resample guards its arguments before allocating", "[motion]") {
  const auto L = base_lines();
  Motion m = io::parse_bvh(join(L), "m.bvh").motion;
  CHECK(resample(m, 1000.0).frame_count() >= 2);
  CHECK(resample(m, 1.0).frame_count() >= 1);
  for (const double rate : {1e9, 1e300, 0.5, 0.0, -30.0, std::nan(""), HUGE_VAL}) {
    INFO(rate);
    CHECK_THROWS_WITH(resample(m, rate), Catch::StartsWith("m.bvh: resample: frame rate") && Catch::Contains("outside 1..1000 Hz"));
  }
  m.frame_time_s = 1e300;  // built in code: a duration of 1e300 s
  CHECK_THROWS_WITH(resample(m, 30.0), Catch::Contains("more than 2^31 - 1 frames"));
  m.frame_time_s = std::nan("");
  CHECK_THROWS_WITH(resample(m, 30.0), Catch::Contains("frame time must be finite and positive"));
}

namespace {

/// A one-joint, one-channel BVH of `frames` motion lines "0" (2 bytes per frame).
std::string one_channel_bvh(unsigned long long frames) {
  std::string text = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: " + std::to_string(frames) +
                     "\nFrame Time: 0.01\n";
  text.reserve(text.size() + 2 * frames);
  for (unsigned long long f = 0; f < frames; ++f) text += "0\n";
  return text;
}

/// Bytes of address space the process has mapped now (/proc/self/statm).
unsigned long long address_space_bytes() {
  std::ifstream statm("/proc/self/statm");
  unsigned long long pages = 0;
  statm >> pages;
  return pages * static_cast<unsigned long long>(::sysconf(_SC_PAGESIZE));
}

}  // namespace

TEST_CASE("BVH memory is bounded by the file: 16 x its size + 64 MiB", "[bvh][memory]") {
  // The issue's case: 2M one-channel frames in 4 MB took 2.1 GB.
  const std::string huge = one_channel_bvh(2000000);
  CHECK_THROWS_WITH(io::parse_bvh(huge, "huge.bvh"),
                    Catch::StartsWith("huge.bvh:8: 'Frames: 2000000' would take 2080 MB in memory (1040 bytes per frame, 1 values") &&
                        Catch::Contains("more than 16 x the file's 4000097 bytes + 64 MiB, so at most"));
  // At the bound: read, and the frames take no more than promised.
  const unsigned long long per_frame = sizeof(Pose);
  unsigned long long n = io::kBvhMemoryAllowanceBytes / per_frame;
  while ((n + 1) * per_frame <= io::kBvhMemoryFactor * one_channel_bvh(n + 1).size() + io::kBvhMemoryAllowanceBytes) n += 64;
  while (n * per_frame > io::kBvhMemoryFactor * one_channel_bvh(n).size() + io::kBvhMemoryAllowanceBytes) --n;
  const std::string at_bound = one_channel_bvh(n), beyond = one_channel_bvh(n + 1);
  CHECK_THROWS_WITH(io::parse_bvh(beyond, "beyond.bvh"), Catch::Contains("at most " + std::to_string(n) + " frames"));
  const io::BvhFile f = io::parse_bvh(at_bound, "at_bound.bvh");
  CHECK(static_cast<unsigned long long>(f.motion.frame_count()) == n);
  CHECK(f.motion.frames.capacity() * sizeof(Pose) <= io::kBvhMemoryFactor * at_bound.size() + io::kBvhMemoryAllowanceBytes);
  // Both again in a child whose address space may grow by only the promise (plus 16 MiB
  // for the allocator): the refusal must come before any large allocation, and the
  // file at the bound must fit. (Not under AddressSanitizer, which maps terabytes.)
  if (!test_support::kSanitized) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      const unsigned long long limit =
          address_space_bytes() + io::kBvhMemoryFactor * at_bound.size() + io::kBvhMemoryAllowanceBytes + (16ULL << 20);
      const rlimit r{static_cast<rlim_t>(limit), static_cast<rlim_t>(limit)};
      ::setrlimit(RLIMIT_AS, &r);
      try {
        (void)io::parse_bvh(huge, "huge.bvh");
        ::_exit(3);
      } catch (const Error&) {
      } catch (...) {
        ::_exit(4);  // bad_alloc: the refusal came too late
      }
      try {
        if (static_cast<unsigned long long>(io::parse_bvh(at_bound, "at_bound.bvh").motion.frame_count()) != n) ::_exit(5);
      } catch (...) {
        ::_exit(6);
      }
      ::_exit(0);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    CHECK(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
  }
}
