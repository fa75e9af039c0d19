// Kinect v2 CSV reader: the 4 real recordings (sample copy always; the shared
// copy too when present) and malformed rows with file:line:field messages.
#include <posegraft/core/layouts.hpp>
#include <posegraft/setup/io/kinect2_csv.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <random>
#include <sstream>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {

struct Recording {
  const char* file;
  std::size_t frames;
};
// Frame counts from examples/data/kinect/SOURCES.md.
const Recording kRecordings[] = {{"KinectReader_joints.csv", 371},
                                 {"Ges01_wavehand.csv", 154},
                                 {"Ges02_balancinghands.csv", 161},
                                 {"Ges03_drawlines.csv", 213}};

int joint(const char* name) {
  for (int j = 0; j < io::kKinect2JointCount; ++j)
    if (std::string(io::kKinect2JointNames[static_cast<std::size_t>(j)]) == name) return j;
  return -1;
}

void check_recording(const fs::path& path, std::size_t expected_frames) {
  INFO(path.string());
  const auto frames = io::read_kinect2_csv(path.string());
  REQUIRE(frames.size() == expected_frames);
  CHECK(frames.front().time_s == 0.0);
  std::vector<double> dt;
  for (std::size_t f = 1; f < frames.size(); ++f) {
    dt.push_back(frames[f].time_s - frames[f - 1].time_s);
    CHECK(dt.back() > 0.0);
  }
  std::sort(dt.begin(), dt.end());
  const double median = dt[dt.size() / 2];
  const double mean = (frames.back().time_s - frames.front().time_s) / static_cast<double>(frames.size() - 1);
  CHECK(median == Approx(1.0 / 30.0).margin(0.002));  // 30 Hz sensor
  CHECK(mean == Approx(1.0 / 30.0).margin(0.002));
  // Every state appears as parsed; spine joints are tracked in most frames.
  std::array<int, 3> counts{};
  int spine_tracked = 0, left_is_minus_x = 0, shoulders_tracked = 0;
  for (const auto& fr : frames) {
    for (JointState s : fr.state) ++counts[static_cast<std::size_t>(s)];
    spine_tracked += fr.state[0] == JointState::tracked;
    const int l = joint("ShoulderLeft"), r = joint("ShoulderRight");
    if (fr.state[l] == JointState::tracked && fr.state[r] == JointState::tracked) {
      ++shoulders_tracked;
      left_is_minus_x += fr.position_m[l].x < fr.position_m[r].x;  // camera space: the person's left is -X
    }
    // Positions are plausible for a person in front of the sensor.
    CHECK(fr.position_m[0].z > 0.5f);
    CHECK(fr.position_m[0].z < 4.5f);
    CHECK(std::fabs(fr.position_m[0].x) < 2.f);
    CHECK(fr.position_m[joint("Head")].y > fr.position_m[0].y);
  }
  CHECK(spine_tracked >= static_cast<int>(frames.size()) * 8 / 10);
  CHECK(shoulders_tracked > 0);
  CHECK(left_is_minus_x == shoulders_tracked);
  CHECK(counts[static_cast<std::size_t>(JointState::tracked)] > 0);
}

void check_error(const std::string& name, const std::string& text, long long line, const std::string& message) {
  INFO("case " << name);
  try {
    (void)io::parse_kinect2_csv(text, name);
    FAIL("no error thrown");
  } catch (const Error& e) {
    INFO("message: " << e.what());
    CHECK(e.file() == name);
    CHECK(e.line() == line);
    CHECK(std::string(e.what()).rfind(name + ":" + std::to_string(line) + ": ", 0) == 0);
    CHECK_THAT(e.what(), Catch::Contains(message));
  }
}

// A synthetic row: ticks, then joint j at (j, 2j, 3 + j) cm with state j % 3.
std::string row(long long ticks) {
  std::ostringstream s;
  s << ticks << ',';
  for (int j = 0; j < 25; ++j) s << j * 0.01 << ',' << j * 0.02 << ',' << 3 + j * 0.01 << ',' << j % 3 << ',';
  return s.str();
}

std::string replace_field(const std::string& line, int field, const std::string& value) {  // field 1-based
  std::vector<std::string> parts;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  parts[static_cast<std::size_t>(field - 1)] = value;
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) out += (i ? "," : "") + parts[i];
  return out;
}

}  // namespace

TEST_CASE("Kinect v2 joint names follow JointType and match layouts::kinect_v2", "[kinect2]") {
  const Skeleton k2 = layouts::kinect_v2();
  const auto map = layouts::source_to_joint(k2);
  REQUIRE(map.size() == 25);
  for (int s = 0; s < 25; ++s) CHECK(k2.joint_name(map[static_cast<std::size_t>(s)]) == io::kKinect2JointNames[static_cast<std::size_t>(s)]);
}

TEST_CASE("Kinect v2 sample recordings: frame counts, states, 30 Hz times", "[kinect2][data]") {
  for (const auto& r : kRecordings) check_recording(fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / r.file, r.frames);
  // KinectReader_joints.csv: the person is 0.8-1.3 m away (SOURCES.md) and the legs
  // are inferred in most frames. Counts per joint made independently with
  // awk -F, '{c[$(5+4*j)]++}' on the file (SOURCES.md says 344-363; KneeRight has 335).
  const auto frames = io::read_kinect2_csv((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "KinectReader_joints.csv").string());
  const std::pair<const char*, int> inferred_counts[] = {{"SpineBase", 47}, {"KneeLeft", 349}, {"KneeRight", 335}, {"AnkleLeft", 363},
                                                         {"AnkleRight", 344}, {"FootLeft", 363}, {"FootRight", 363}};
  for (const auto& c : inferred_counts) {
    INFO(c.first);
    const int j = joint(c.first);
    const auto inferred = std::count_if(frames.begin(), frames.end(), [&](const io::Kinect2Frame& f) { return f.state[j] == JointState::inferred; });
    CHECK(inferred == c.second);
  }
  float nearest = 10.f, farthest = 0.f;
  for (const auto& f : frames) {
    nearest = std::min(nearest, f.position_m[0].z);
    farthest = std::max(farthest, f.position_m[0].z);
  }
  CHECK(nearest > 0.7f);
  CHECK(farthest < 1.4f);
  // Ges01: the person stands at about 2.7 m; the first row's values as in the file.
  const auto wave = io::read_kinect2_csv((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "Ges01_wavehand.csv").string());
  CHECK(wave[0].position_m[0].x == 0.0111604f);
  CHECK(wave[0].position_m[0].y == -0.367822f);
  CHECK(wave[0].position_m[0].z == 2.69467f);
  CHECK(wave[0].state[0] == JointState::tracked);
}

TEST_CASE("Kinect v2 shared recordings (when ../shared/data exists)", "[kinect2][data][shared]") {
  const fs::path dir = fs::path(POSEGRAFT_SHARED_DATA_DIR) / "kinect" / "labanotation";
  if (!fs::is_directory(dir)) {
    WARN("skipped: no shared Kinect data at " << dir.string());
    return;
  }
  int found = 0;
  for (const auto& r : kRecordings) {
    fs::path p;
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.path().filename() == r.file || (std::string(r.file) == "KinectReader_joints.csv" && e.path().filename() == "joints.csv"))
        p = e.path();
    if (p.empty()) continue;
    ++found;
    check_recording(p, r.frames);
  }
  CHECK(found > 0);
}

TEST_CASE("Kinect v2 CSV variants: no trailing comma, CRLF, blank lines, states", "[kinect2]") {
  std::string r0 = row(1000), r1 = row(334333);
  r1.pop_back();  // no trailing comma
  const auto frames = io::parse_kinect2_csv(r0 + "\r\n\r\n" + r1 + "\r\n", "v.csv");
  REQUIRE(frames.size() == 2);
  CHECK(frames[1].time_s == Approx(0.0333333));
  CHECK(frames[0].state[0] == JointState::missing);
  CHECK(frames[0].state[1] == JointState::inferred);
  CHECK(frames[0].state[2] == JointState::tracked);
  CHECK(frames[1].position_m[24].x == Approx(0.24f));
  CHECK(frames[1].position_m[24].z == Approx(3.24f));
  CHECK(io::parse_kinect2_csv("", "empty.csv").empty());
}

TEST_CASE("Kinect v2 malformed rows: each names file, line and field", "[kinect2][malformed]") {
  const std::string a = row(1000), b = row(334333);
  const auto two = [&](const std::string& second) { return a + "\n" + second + "\n"; };
  check_error("state3.csv", two(replace_field(b, 5, "3")), 2, "field 5 (SpineBase TrackingState): expected a tracking state 0 (not tracked), 1 (inferred) or 2 (tracked), found '3'");
  check_error("nan.csv", two(replace_field(b, 30, "nan")), 2, "field 30 (HandLeft X): value is not finite");
  check_error("word.csv", two(replace_field(b, 98, "x")), 2, "field 98 (ThumbRight X): expected a number (metres), found 'x'");
  check_error("few.csv", two(b.substr(0, b.rfind(',', b.size() - 2))), 2, "expected 101 values (timestamp + 25 joints x X,Y,Z,TrackingState), found 100");
  check_error("many.csv", two(b + "7,"), 2, "expected 101 values");
  check_error("backwards.csv", two(row(999)), 2, "field 1 (timestamp): timestamp 999 does not increase (previous line: 1000)");
  check_error("repeat.csv", two(row(1000)), 2, "timestamp 1000 does not increase");
  check_error("ticks_1_apart.csv", two(row(1001)), 2,
              "field 1 (timestamp): timestamp 1001 is only 1 ticks after the previous line's: a frame rate above 1000 Hz");
  check_error("ticks_9999_apart.csv", two(row(10999)), 2, "timestamp 10999 is only 9999 ticks after the previous line's");
  check_error("below_1_hz.csv", two(row(1000 + 20000000)), 2, "2 frames over 2 s: a mean frame rate below 1 Hz");
  CHECK(io::parse_kinect2_csv(two(row(11000)), "1khz.csv").size() == 2);      // 1 ms apart: 1000 Hz
  CHECK(io::parse_kinect2_csv(two(row(10001000)), "1hz.csv").size() == 2);    // 1 s apart: 1 Hz
  check_error("negative.csv", "\n" + row(-5) + "\n", 2, "field 1 (timestamp): expected a non-negative whole number of 100-ns ticks, found '-5'");
  check_error("header.csv", "time,SpineBase_X\n" + a + "\n", 1, "expected 101 values");
  const std::string path = (fs::path(POSEGRAFT_TEST_SOURCE_DIR) / "data" / "malformed" / "kinect2_truncated.csv").string();
  try {
    (void)io::read_kinect2_csv(path);
    FAIL("no error");
  } catch (const Error& e) {
    INFO(e.what());
    CHECK(e.file() == path);
    CHECK(e.line() == 3);
    CHECK_THAT(e.what(), Catch::Contains("found 58"));
  }
}

TEST_CASE("Kinect v2 reader never crashes: truncations and random byte damage", "[kinect2][malformed]") {
  const std::string text = row(1000) + "\n" + row(334333) + "\n";
  for (std::size_t n = 0; n < text.size(); n += 3) {
    try {
      (void)io::parse_kinect2_csv(std::string_view(text).substr(0, n), "cut.csv");
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("cut.csv", 0) == 0);
    }
  }
  std::mt19937 rng(23);
  const char alphabet[] = "0123456789.,-e \r\n\x01\xff";
  for (int t = 0; t < 2000; ++t) {
    std::string damaged = text;
    const std::size_t at = rng() % damaged.size();
    if (rng() % 2) damaged[at] = alphabet[rng() % (sizeof alphabet - 1)];
    else damaged.erase(at, 1 + rng() % 5);
    try {
      const auto frames = io::parse_kinect2_csv(damaged, "damaged.csv");
      CHECK(frames.size() <= 3);
    } catch (const Error& e) {
      CHECK(std::string(e.what()).rfind("damaged.csv", 0) == 0);
    }
  }
}

TEST_CASE("Kinect v2: two people interleaved in one file are refused (no body id to split by)", "[kinect2][malformed]") {
  // Two real recordings, the person at ~2.7 m and the one at ~1 m, line by line, 60 Hz
  // ticks: a 30 Hz stream of each body, as a recorder writing every tracked body gives.
  const fs::path dir = fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect";
  const auto lines_of = [](const fs::path& p) {
    std::vector<std::string> out;
    std::istringstream in(io::read_text_file(p.string()));
    for (std::string l; std::getline(in, l);)
      if (!l.empty()) out.push_back(l);
    return out;
  };
  const std::vector<std::string> a = lines_of(dir / "Ges01_wavehand.csv"), b = lines_of(dir / "KinectReader_joints.csv");
  std::string both;
  for (std::size_t k = 0; k < 40; ++k)
    both += replace_field((k % 2 ? b : a)[k / 2], 1, std::to_string(1000000 + 166667 * static_cast<long long>(k))) + "\n";
  check_error("two_people.csv", both, 2, "two people in one file (interleaved, or the tracker switched bodies); this format has no body id");
  // The same with equal ticks (both bodies of one frame): refused with a hint.
  check_error("same_ticks.csv", a[0] + "\n" + replace_field(b[0], 1, a[0].substr(0, a[0].find(','))) + "\n", 2,
              "two bodies of one frame? this format has no body id");
  // One body alone at 60 Hz is fine: the refusal is the jump, not the rate.
  std::string one;
  for (std::size_t k = 0; k < 40; ++k) one += replace_field(a[k], 1, std::to_string(1000000 + 166667 * static_cast<long long>(k))) + "\n";
  CHECK(io::parse_kinect2_csv(one, "one.csv").size() == 40);
}
