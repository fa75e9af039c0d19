// Stream CSV: exact round trips (constructed frames and real CMU motion), header
// variants, writer checks, and malformed inputs with file:line:field messages.
#include <posegraft/core/layouts.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/io/stream_csv.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <random>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {

Skeleton three_joints() {
  auto joint = [](const char* name, int parent, glm::vec3 offset, const char* mirror) {
    JointDesc d;
    d.name = name;
    d.parent = parent;
    d.offset_m = offset;
    d.mirror = mirror;
    return d;
  };
  return Skeleton({joint("root", -1, {0, 1, 0}, ""), joint("left", 0, {0.2f, 0, 0}, "right"),
                   joint("right", 0, {-0.2f, 0, 0}, "left")},
                  "three");
}

std::string join(const std::vector<std::string>& lines, const char* eol = "\n") {
  std::string s;
  for (const auto& l : lines) s += l + eol;
  return s;
}

// Two frames of the three-joint skeleton, with positions and confidence.
std::vector<std::string> base_lines() {
  return {
      "# two frames",                                                   // 1
      "frame,time_s,joint,state,qw,qx,qy,qz,px,py,pz,confidence",       // 2
      "0,0,root,tracked,1,0,0,0,0,1,0,0.9",                             // 3
      "0,0,left,inferred,0.70710678,0,0,0.70710678,0.2,1,0,0.5",        // 4
      "0,0,right,missing,1,0,0,0,-0.2,1,0,",                            // 5
      "1,0.0333,root,tracked,1,0,0,0,0.1,1,0,1",                        // 6
      "1,0.0333,left,tracked,1,0,0,0,0.3,1,0,1",                        // 7
      "1,0.0333,right,tracked,1,0,0,0,-0.1,1,0,1",                      // 8
  };
}

std::string edit(std::vector<std::string> lines, int line, const std::string& replacement) {
  lines[static_cast<std::size_t>(line - 1)] = replacement;
  return join(lines);
}

void check_error(const std::string& name, const std::string& text, long long line, const std::string& message) {
  INFO("case " << name);
  try {
    (void)io::parse_stream_csv(text, name, three_joints());
    FAIL("no error thrown");
  } catch (const Error& e) {
    INFO("message: " << e.what());
    CHECK(e.file() == name);
    CHECK(e.line() == line);
    CHECK(std::string(e.what()).rfind(name + ":" + std::to_string(line) + ": ", 0) == 0);
    CHECK_THAT(e.what(), Catch::Contains(message));
  }
}

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  return math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
}

}  // namespace

TEST_CASE("Stream CSV reads the base example", "[stream_csv]") {
  const Skeleton sk = three_joints();
  const auto frames = io::parse_stream_csv(join(base_lines()), "base.csv", sk);
  REQUIRE(frames.size() == 2);
  CHECK(frames[0].time_s == 0.0);
  CHECK(frames[1].time_s == 0.0333);
  CHECK(frames[0].joint_count() == 3);
  CHECK(frames[0].state[1] == JointState::inferred);
  CHECK(frames[0].state[2] == JointState::missing);
  CHECK(frames[0].confidence[0] == 0.9f);
  CHECK(frames[0].confidence[2] == kNoConfidence);
  CHECK(frames[0].has_positions);
  CHECK(math::geodesic_angle(frames[0].pose.local_rotations[1], math::from_axis_angle({0, 0, 1}, math::kPi / 2)) < 1e-6f);
  // Root row position = root joint's global position; the pose's root translation
  // is that minus the root's rest offset, so FK puts the root there.
  CHECK(frames[1].position_m[0] == glm::vec3(0.1f, 1.f, 0.f));
  CHECK(glm::length(frames[1].pose.root_translation_m - glm::vec3(0.1f, 0.f, 0.f)) < 1e-7f);
  GlobalPose g;
  forward_kinematics(sk, frames[1].pose, g);
  CHECK(glm::length(g.positions_m[0] - frames[1].position_m[0]) < 1e-7f);
}

TEST_CASE("Stream CSV header variants, comments, CRLF, row order within a frame", "[stream_csv]") {
  const Skeleton sk = three_joints();
  // Reordered columns, no positions, no confidence, CRLF, blank and comment lines,
  // state words in any case, rows of a frame in any order, spaces around fields.
  const std::string text = join({"# comment", "", "joint,frame,state,qx,qy,qz,qw,time_s", "right,5,Missing,0,0,0,1,1.5",
                                 "root,5,TRACKED,0,0,0,1,1.5", "  left , 5 , inferred , 0 , 0 , 0 , 1 , 1.5 ", "# end",
                                 "root,9,tracked,1,0,0,0,2.5", "left,9,tracked,0,1,0,0,2.5", "right,9,tracked,0,0,1,0,2.5", ""},
                                "\r\n");
  const auto frames = io::parse_stream_csv(text, "variants.csv", sk);
  REQUIRE(frames.size() == 2);
  CHECK(frames[0].time_s == 1.5);
  CHECK(frames[0].state[0] == JointState::tracked);
  CHECK(frames[0].state[2] == JointState::missing);
  CHECK_FALSE(frames[0].has_positions);
  CHECK(frames[0].pose.root_translation_m == glm::vec3(0.f));
  CHECK(frames[0].confidence[1] == kNoConfidence);
  // qx,qy,qz,qw = 1,0,0,0 is a half turn about X.
  CHECK(frames[1].pose.local_rotations[0].x == 1.f);
  CHECK(frames[1].pose.local_rotations[0].w == 0.f);
  CHECK(frames[1].pose.local_rotations[2].z == 1.f);
  // A header alone is an empty recording.
  CHECK(io::parse_stream_csv("frame,time_s,joint,state,qw,qx,qy,qz\n", "empty.csv", sk).empty());
}

TEST_CASE("Stream CSV round trip is exact", "[stream_csv]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2.f, 2.f);
  for (const Skeleton& sk : {layouts::nite2(), layouts::kinect_v2(), layouts::azure_kinect()}) {
    INFO(sk.name());
    std::vector<Frame> frames;
    double t = 0.25;
    for (int f = 0; f < 30; ++f) {
      Frame fr(sk.joint_count());
      fr.time_s = t;
      t += 1.0 / 30.0 + 1e-4 * f;
      fr.has_positions = f % 2 == 0;
      fr.pose.root_translation_m = glm::vec3(u(rng), u(rng), u(rng));
      for (int j = 0; j < sk.joint_count(); ++j) {
        fr.pose.local_rotations[j] = random_rotation(rng);
        fr.state[j] = static_cast<JointState>((f + j) % 3);
        fr.confidence[j] = (j % 4 == 0) ? kNoConfidence : std::uniform_real_distribution<float>(0.f, 1.f)(rng);
        fr.position_m[j] = glm::vec3(u(rng), u(rng), u(rng));
      }
      fr.position_m[0] = fr.pose.root_translation_m + sk.offset(0);  // consistent root, as a sensor adapter writes it
      frames.push_back(fr);
    }
    const std::string text = io::format_stream_csv(sk, frames);
    CHECK_THAT(text, Catch::Contains("frame,time_s,joint,state,qw,qx,qy,qz,px,py,pz,confidence\n"));
    const auto back = io::parse_stream_csv(text, sk.name() + ".csv", sk);
    REQUIRE(back.size() == frames.size());
    GlobalPose fk;
    for (std::size_t f = 0; f < frames.size(); ++f) {
      const Frame& a = frames[f];
      const Frame& b = back[f];
      CHECK(b.time_s == a.time_s);
      CHECK(b.has_positions);
      CHECK(glm::length(b.pose.root_translation_m - a.pose.root_translation_m) < 1e-5f);
      forward_kinematics(sk, a.pose, fk);
      for (int j = 0; j < sk.joint_count(); ++j) {
        CHECK(b.state[j] == a.state[j]);
        CHECK(b.confidence[j] == a.confidence[j]);
        CHECK(math::geodesic_angle(b.pose.local_rotations[j], a.pose.local_rotations[j]) < 1e-6f);
        // Frames without measured positions get their FK positions in the file.
        CHECK(b.position_m[j] == (a.has_positions ? a.position_m[j] : fk.positions_m[j]));
      }
    }
    // Writing what was read gives the same text: the numbers are exact.
    CHECK(io::format_stream_csv(sk, back) == text);
  }
}

TEST_CASE("Stream CSV on real motion: CMU sample clip with FK positions", "[stream_csv][data]") {
  const io::BvhFile bvh = io::read_bvh((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu" / "07_01.bvh").string());
  const Motion& m = bvh.motion;
  std::vector<Frame> frames;
  for (int f = 1; f < m.frame_count(); f += 4) {  // skip the T-pose frame 0
    Frame fr(m.skeleton.joint_count());
    fr.time_s = f * m.frame_time_s;
    fr.pose = m.frames[static_cast<std::size_t>(f)];
    frames.push_back(fr);
  }
  const std::string path = (fs::current_path() / "stream-csv-cmu.csv").string();
  io::write_stream_csv(path, m.skeleton, frames);  // root translates: positions written automatically
  const auto back = io::read_stream_csv(path, m.skeleton);
  REQUIRE(back.size() == frames.size());
  GlobalPose g, h;
  double worst_m = 0.0, worst_rad = 0.0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    forward_kinematics(m.skeleton, frames[f].pose, g);
    forward_kinematics(m.skeleton, back[f].pose, h);
    for (int j = 0; j < m.skeleton.joint_count(); ++j) {
      worst_m = std::max<double>(worst_m, glm::length(back[f].position_m[j] - g.positions_m[j]));
      worst_m = std::max<double>(worst_m, glm::length(h.positions_m[j] - g.positions_m[j]));
      worst_rad = std::max<double>(worst_rad, math::geodesic_angle(back[f].pose.local_rotations[j], frames[f].pose.local_rotations[j]));
    }
  }
  CHECK(worst_m < 1e-5);
  CHECK(worst_rad < 1e-6);
  fs::remove(path);
  // Disabling positions would drop the root translation: refused.
  io::StreamCsvWriteOptions never;
  never.positions = io::CsvColumns::never;
  CHECK_THROWS_WITH(io::format_stream_csv(m.skeleton, frames, never), Catch::Contains("translates its root"));
}

TEST_CASE("Stream CSV writer refuses frames it cannot store faithfully", "[stream_csv]") {
  const Skeleton sk = three_joints();
  std::vector<Frame> frames(2, Frame(3));
  frames[1].time_s = 0.1;
  CHECK_NOTHROW(io::format_stream_csv(sk, frames));
  auto bad = frames;
  bad[1].time_s = 0.0;
  CHECK_THROWS_WITH(io::format_stream_csv(sk, bad), Catch::Contains("frame 1: time does not increase"));
  bad = frames;
  bad[0].pose.local_rotations[1] = math::quat_wxyz(2.f, 0.f, 0.f, 0.f);
  CHECK_THROWS_WITH(io::format_stream_csv(sk, bad), Catch::Contains("joint 'left' has a non-unit"));
  bad[0].state[1] = JointState::missing;  // meaningless value of a missing joint: written as identity
  const auto read = io::parse_stream_csv(io::format_stream_csv(sk, bad), "m.csv", sk);
  CHECK(read[0].pose.local_rotations[1] == math::identity());
  bad = frames;
  bad[1].confidence[2] = 1.5f;
  CHECK_THROWS_WITH(io::format_stream_csv(sk, bad), Catch::Contains("confidence 1.5"));
  bad = frames;
  bad[1] = Frame(2);
  CHECK_THROWS_WITH(io::format_stream_csv(sk, bad), Catch::Contains("frame 1: has 2 joints"));
  bad = frames;
  bad[0].has_positions = true;
  bad[0].position_m[2].x = std::numeric_limits<float>::infinity();
  CHECK_THROWS_WITH(io::format_stream_csv(sk, bad), Catch::Contains("non-finite position"));
  // Column options.
  io::StreamCsvWriteOptions always;
  always.positions = io::CsvColumns::always;
  always.confidence = io::CsvColumns::always;
  CHECK_THAT(io::format_stream_csv(sk, frames, always), Catch::Contains("qz,px,py,pz,confidence\n"));
  CHECK_THAT(io::format_stream_csv(sk, frames), Catch::Contains("qw,qx,qy,qz\n0,0,root,tracked,1,0,0,0\n"));
}

TEST_CASE("Stream CSV malformed inputs: each names file, line and field", "[stream_csv][malformed]") {
  const auto L = base_lines();
  struct Case {
    const char* name;
    std::string text;
    long long line;
    const char* message;
  };
  const std::vector<Case> cases = {
      {"non_unit.csv", edit(L, 4, "0,0,left,inferred,0.8,0,0,0.8,0.2,1,0,0.5"), 4, "field 'qw' (column 5): quaternion (qw,qx,qy,qz) has length 1.131371; expected unit length within 0.001"},
      {"nan_quat.csv", edit(L, 7, "1,0.0333,left,tracked,1,nan,0,0,0.3,1,0,1"), 7, "field 'qx' (column 6): value is not finite"},
      {"inf_position.csv", edit(L, 8, "1,0.0333,right,tracked,1,0,0,0,-0.1,inf,0,1"), 8, "field 'py' (column 10): value is not finite"},
      {"bad_number.csv", edit(L, 6, "1,0.0333,root,tracked,1,0,0,zero,0.1,1,0,1"), 6, "field 'qz' (column 8): expected a number, found 'zero'"},
      {"unknown_joint.csv", edit(L, 4, "0,0,elbow,inferred,1,0,0,0,0.2,1,0,0.5"), 4, "field 'joint' (column 3): unknown joint 'elbow' for skeleton 'three'"},
      {"missing_row.csv", [&] { auto l = L; l.erase(l.begin() + 4); return join(l); }(), 4, "frame 0 has 2 joint rows, skeleton 'three' has 3 joints (missing: right)"},
      {"missing_row_last.csv", [&] { auto l = L; l.pop_back(); return join(l); }(), 7, "frame 1 has 2 joint rows"},
      {"extra_row.csv", [&] { auto l = L; l.insert(l.begin() + 5, "0,0,left,tracked,1,0,0,0,0.2,1,0,0.5"); return join(l); }(), 6, "field 'joint' (column 3): joint 'left' appears twice in frame 0"},
      {"out_of_order.csv", [&] { auto l = L; l.push_back("0,0.05,root,tracked,1,0,0,0,0,1,0,1"); return join(l); }(), 9, "field 'frame' (column 1): frame 0 after frame 1: frames must be in increasing order"},
      {"time_backwards.csv", [&] { auto l = L; for (int i = 5; i < 8; ++i) l[i].replace(2, 6, "-0.010"); return join(l); }(), 6, "field 'time_s' (column 2): time '-0.010' of frame 1 does not increase"},
      {"time_within_frame.csv", edit(L, 7, "1,0.0334,left,tracked,1,0,0,0,0.3,1,0,1"), 7, "field 'time_s' (column 2): time '0.0334' differs from the first row of frame 1"},
      {"bad_state.csv", edit(L, 4, "0,0,left,guessed,0.70710678,0,0,0.70710678,0.2,1,0,0.5"), 4, "field 'state' (column 4): expected tracked, inferred or missing, found 'guessed'"},
      {"too_few_columns.csv", edit(L, 3, "0,0,root,tracked,1,0,0,0,0,1,0"), 3, "expected 12 fields (the columns of the header at line 2), found 11"},
      {"too_many_columns.csv", edit(L, 3, "0,0,root,tracked,1,0,0,0,0,1,0,0.9,7"), 3, "expected 12 fields"},
      {"bad_frame.csv", edit(L, 3, "-1,0,root,tracked,1,0,0,0,0,1,0,0.9"), 3, "field 'frame' (column 1): expected a non-negative whole frame number, found '-1'"},
      {"bad_confidence.csv", edit(L, 3, "0,0,root,tracked,1,0,0,0,0,1,0,1.2"), 3, "field 'confidence' (column 12): expected a confidence in [0,1] or an empty field, found '1.2'"},
      {"no_header.csv", "# nothing but a comment\n\n", 2, "no header line"},
      {"unknown_column.csv", edit(L, 2, "frame,time_s,joint,state,qw,qx,qy,qz,px,py,pz,certainty"), 2, "header column 12: unknown column 'certainty'"},
      {"duplicate_column.csv", edit(L, 2, "frame,time_s,joint,state,qw,qx,qy,qw,px,py,pz,confidence"), 2, "header column 8: column 'qw' appears twice"},
      {"missing_column.csv", edit(L, 2, "frame,time_s,joint,state,qw,qx,qy,px,py,pz,confidence"), 2, "required column 'qz' is missing"},
      {"partial_positions.csv", edit(L, 2, "frame,time_s,joint,state,qw,qx,qy,qz,px,py,q,confidence"), 2, "unknown column 'q'"},
      {"positions_xy.csv", join({"frame,time_s,joint,state,qw,qx,qy,qz,px,py", "0,0,root,tracked,1,0,0,0,0,0"}), 1, "position columns must be px, py and pz together"},
      {"header_is_data.csv", [&] { auto l = L; l.erase(l.begin() + 1); return join(l); }(), 2, "header column 1: unknown column '0'"},
  };
  for (const auto& c : cases) check_error(c.name, c.text, c.line, c.message);
  // On disk: the file name is the path.
  const std::string path = (fs::path(POSEGRAFT_TEST_SOURCE_DIR) / "data" / "malformed" / "stream_bad_state.csv").string();
  try {
    (void)io::read_stream_csv(path, three_joints());
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(e.file() == path);
    CHECK(e.line() == 5);
    CHECK_THAT(e.what(), Catch::Contains("field 'state' (column 4): expected tracked, inferred or missing, found 'lost'"));
  }
}

TEST_CASE("Stream CSV reader never crashes: truncations and random byte damage", "[stream_csv][malformed]") {
  const Skeleton sk = three_joints();
  const std::string text = join(base_lines());
  for (std::size_t n = 0; n < text.size(); ++n) {
    try {
      const auto frames = io::parse_stream_csv(std::string_view(text).substr(0, n), "cut.csv", sk);
      for (const auto& f : frames) CHECK(f.joint_count() == 3);
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("cut.csv", 0) == 0);
    }
  }
  std::mt19937 rng(17);
  const char alphabet[] = "0123456789.,-e \r\n#naifrootleftrackedmissing\x01\xff";
  for (int t = 0; t < 3000; ++t) {
    std::string damaged = text;
    for (int k = 0; k < 1 + static_cast<int>(rng() % 3); ++k) {
      const std::size_t at = rng() % damaged.size();
      switch (rng() % 3) {
        case 0: damaged[at] = alphabet[rng() % (sizeof alphabet - 1)]; break;
        case 1: damaged.erase(at, 1 + rng() % 5); break;
        default: damaged.insert(at, 1, alphabet[rng() % (sizeof alphabet - 1)]); break;
      }
      if (damaged.empty()) damaged = "x";
    }
    try {
      const auto frames = io::parse_stream_csv(damaged, "damaged.csv", sk);
      for (const auto& f : frames) CHECK(f.joint_count() == 3);
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("damaged.csv", 0) == 0);
    }
  }
}

TEST_CASE("Stream CSV memory is bounded by the file's size", "[stream_csv][reliability]") {
  // A one-joint skeleton: a frame is one short row in the file but a whole Frame in memory.
  // The reader holds at most kStreamCsvMemoryFactor x the file + 64 MiB of frames: the
  // largest file at the bound reads, one frame more is refused with its line.
  JointDesc root;
  root.name = "root";
  root.parent = -1;
  const Skeleton one({root}, "one");
  const auto text_of = [](std::size_t frames) {
    std::string t = "frame,time_s,joint,state,qw,qx,qy,qz\n";
    for (std::size_t f = 0; f < frames; ++f) t += std::to_string(f) + "," + std::to_string(f) + ",root,tracked,1,0,0,0\n";
    return t;
  };
  // frames that fit: the budget for a text of that many rows (rows grow by a byte or so
  // with the frame number; search the largest count that fits)
  std::size_t lo = 1000, hi = 200000;
  while (hi - lo > 1) {
    const std::size_t mid = (lo + hi) / 2;
    const std::size_t size = text_of(mid).size();
    const unsigned long long budget = (io::kStreamCsvMemoryFactor * size + io::kStreamCsvMemoryAllowanceBytes) / sizeof(Frame);
    (mid <= budget ? lo : hi) = mid;
  }
  REQUIRE(lo < 199000);  // the bound lies inside the searched range
  CHECK(io::parse_stream_csv(text_of(lo), "fits.csv", one).size() == lo);
  try {
    io::parse_stream_csv(text_of(lo + 200), "beyond.csv", one);
    FAIL("a file beyond the memory bound was read");
  } catch (const Error& e) {
    CHECK_THAT(e.what(), Catch::Contains("beyond.csv") && Catch::Contains("64 MiB"));
  }
}
