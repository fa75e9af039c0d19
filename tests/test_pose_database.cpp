// PoseDatabase: feature embedding, build from real CMU clips (skip, resample,
// mirror, root, provenance, successors), binary cache round trip and damage.
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/setup/retarget.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <sys/wait.h>
#include <unistd.h>

using namespace posegraft;

namespace {

const std::string kCmu = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/";

glm::quat random_rotation(std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 1.f);
  return math::normalize_or_identity(math::quat_wxyz(n(rng), n(rng), n(rng), n(rng)));
}

float feature_sq_distance(const glm::quat& a, const glm::quat& b) {
  float fa[9], fb[9];
  PoseDatabase::rotation_feature(a, fa);
  PoseDatabase::rotation_feature(b, fb);
  float s = 0.f;
  for (int i = 0; i < 9; ++i) s += (fa[i] - fb[i]) * (fa[i] - fb[i]);
  return s;
}

std::vector<Motion> kinect_clips(const std::vector<std::string>& names) {
  const Skeleton k = layouts::kinect_v2();
  const JointMap map = cmu_joint_map(k);
  std::vector<Motion> out;
  for (const std::string& n : names) out.push_back(retarget(io::read_bvh(kCmu + n + ".bvh").motion, k, map));
  return out;
}

const PoseDatabase& small_db() {
  static const PoseDatabase db = PoseDatabase::build(layouts::kinect_v2(), kinect_clips({"09_01", "07_12", "13_11"}));
  return db;
}

// In the system temporary directory, unique per process (the normal and the
// sanitizer builds may run at the same time).
std::string temp_path(const std::string& name) {
  static const std::string tag = std::to_string(std::random_device{}());
  return (std::filesystem::temp_directory_path() / ("posegraft-test-" + tag + "-" + name)).string();
}

std::vector<char> read_all(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

void write_all(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

TEST_CASE("Rotation feature: sign-invariant, 4(1 - cos theta), increasing with the angle", "[database][feature]") {
  std::mt19937 rng(7);
  for (int i = 0; i < 2000; ++i) {
    const glm::quat a = random_rotation(rng), b = random_rotation(rng);
    const glm::quat na = math::quat_wxyz(-a.w, -a.x, -a.y, -a.z);
    float fa[9], fna[9];
    PoseDatabase::rotation_feature(a, fa);
    PoseDatabase::rotation_feature(na, fna);
    for (int k = 0; k < 9; ++k) CHECK(fa[k] == fna[k]);  // bit-identical for q and -q
    const float theta = math::geodesic_angle(a, b);
    CHECK(feature_sq_distance(a, b) == Approx(4.f * (1.f - std::cos(theta))).margin(2e-5));
  }
  // Monotone along a geodesic, up to pi.
  const glm::vec3 axis = glm::normalize(glm::vec3(0.3f, -0.8f, 0.5f));
  float previous = -1.f;
  for (int k = 0; k <= 180; ++k) {
    const float d = feature_sq_distance(math::identity(), math::from_axis_angle(axis, math::kPi * static_cast<float>(k) / 180.f));
    CHECK(d > previous);
    previous = d;
  }
  // The feature of a rotation is its matrix.
  const glm::quat q = random_rotation(rng);
  float f[9];
  PoseDatabase::rotation_feature(q, f);
  const glm::mat3 m = glm::mat3_cast(q);
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) CHECK(f[3 * c + r] == Approx(m[c][r]).margin(1e-6));
}

TEST_CASE("Build: frame 0 skipped, 30 Hz, mirrored, provenance and successors", "[database]") {
  const std::vector<Motion> clips = kinect_clips({"09_01", "07_12", "13_11"});
  const PoseDatabase& db = small_db();
  int expected = 0;
  for (const Motion& m : clips) expected += 2 * static_cast<int>(std::floor((m.frame_count() - 2) * m.frame_time_s * 30.0 + 1e-6) + 1);
  CHECK(db.sample_count() == expected);
  CHECK(db.clip_count() == 3);
  CHECK(db.clip_name(0) == clips[0].source);
  int ends = 0;
  for (int s = 0; s < db.sample_count(); ++s) {
    const SampleSource src = db.source(s);
    CHECK(src.frame >= 1);  // never the synthetic T-pose
    CHECK(src.frame < clips[static_cast<std::size_t>(src.clip)].frame_count());
    const int next = db.successor(s);
    if (next < 0) {
      ++ends;
      continue;
    }
    CHECK(db.source(next).clip == src.clip);
    CHECK(db.source(next).mirrored == src.mirrored);
    CHECK(db.source(next).frame == src.frame + 4);  // 120 fps -> 30 fps
  }
  CHECK(ends == 6);  // 3 clips x (original + mirror)
  // Sample rotations: root heading removed; others the clip's frame (30 Hz frames fall on 120 Hz frames).
  const Skeleton& k = db.skeleton();
  for (int s = 0; s < db.sample_count(); s += 37) {
    const SampleSource src = db.source(s);
    const glm::quat* q = db.sample_rotations(s);
    CHECK(math::angle(PoseDatabase::heading(q[0])) < 1e-4f);
    Pose original = clips[static_cast<std::size_t>(src.clip)].frames[static_cast<std::size_t>(src.frame)];
    if (src.mirrored) original = mirror_pose(k, original);
    CHECK(math::geodesic_angle(q[0], PoseDatabase::database_root(original.local_rotations[0], RootHandling::keep_tilt)) < 1e-4f);
    for (int j = 1; j < k.joint_count(); ++j)
      CHECK(math::geodesic_angle(q[j], original.local_rotations[static_cast<std::size_t>(j)]) < 2e-3f);
  }
}

TEST_CASE("Feature rows: 16 varying Kinect joints, leaves constant, rows match the rotations", "[database]") {
  const PoseDatabase& db = small_db();
  const Skeleton& k = db.skeleton();
  CHECK(db.feature_joint_count() == 16);
  CHECK(db.feature_dimension() == 144);
  CHECK(db.feature_stride() % 8 == 0);
  CHECK(reinterpret_cast<std::uintptr_t>(db.features()) % 64 == 0);
  for (const char* leaf : {"Head", "HandTipLeft", "ThumbRight", "FootLeft", "HandLeft"}) CHECK(db.feature_block(k.index_of(leaf)) < 0);
  for (const char* moving : {"SpineBase", "ElbowLeft", "KneeRight", "Neck"}) CHECK(db.feature_block(k.index_of(moving)) >= 0);
  for (int s = 0; s < db.sample_count(); s += 11) {
    const float* row = db.feature_row(s);
    for (int b = 0; b < db.feature_joint_count(); ++b) {
      float f[9];
      PoseDatabase::rotation_feature(db.sample_rotations(s)[db.feature_joint(b)], f);
      for (int i = 0; i < 9; ++i) CHECK(row[9 * b + i] == f[i]);
    }
    for (int i = db.feature_dimension(); i < db.feature_stride(); ++i) CHECK(row[i] == 0.f);
    for (int j = 0; j < k.joint_count(); ++j)
      if (db.feature_block(j) < 0) CHECK(db.sample_rotations(s)[j] == db.constant_rotation(j));
  }
}

TEST_CASE("Root handling remove_tilt makes the root constant", "[database]") {
  DatabaseOptions o;
  o.root = RootHandling::remove_tilt;
  o.mirror = false;
  const PoseDatabase db = PoseDatabase::build(layouts::kinect_v2(), kinect_clips({"09_01"}), o);
  CHECK(db.feature_block(0) < 0);
  CHECK(db.feature_joint_count() == 15);
  CHECK(math::angle(db.constant_rotation(0)) == 0.f);
}

namespace {

/// A Kinect v2 motion at `rate_hz`: ElbowLeft turning at 3 rad/s throughout, KneeLeft
/// still for the first half and turning at 6 rad/s in the second.
Motion turning_joints(double rate_hz, double seconds) {
  Motion m;
  m.skeleton = layouts::kinect_v2();
  m.frame_time_s = 1.0 / rate_hz;
  const int elbow = m.skeleton.index_of("ElbowLeft"), knee = m.skeleton.index_of("KneeLeft");
  const int frames = static_cast<int>(std::lround(seconds * rate_hz));
  for (int f = 0; f < frames; ++f) {
    const double t = f / rate_hz;
    Pose p(m.skeleton.joint_count());
    p.local_rotations[static_cast<std::size_t>(elbow)] = math::from_axis_angle(glm::vec3(0, 0, 1), static_cast<float>(3.0 * t));
    const double k = t < seconds / 2 ? 0.0 : 6.0 * (t - seconds / 2);
    p.local_rotations[static_cast<std::size_t>(knee)] = math::from_axis_angle(glm::vec3(1, 0, 0), static_cast<float>(k));
    m.frames.push_back(p);
  }
  return m;
}

}  // namespace

TEST_CASE("joint_speed_quantiles: each joint's speed in the database's own motion, at any rate", "[database]") {
  const Skeleton k = layouts::kinect_v2();
  const auto elbow = static_cast<std::size_t>(k.index_of("ElbowLeft")), knee = static_cast<std::size_t>(k.index_of("KneeLeft"));
  const auto elbow_r = static_cast<std::size_t>(k.index_of("ElbowRight")), head = static_cast<std::size_t>(k.index_of("Head"));
  for (const double rate : {30.0, 120.0}) {
    INFO(rate << " Hz");
    DatabaseOptions o;
    o.frame_rate_hz = 0.0;  // keep the motion's rate: the database reports it
    const PoseDatabase db = PoseDatabase::build(k, {turning_joints(rate, 4.0)}, o);
    CHECK(db.options().frame_rate_hz == Approx(rate));
    const std::array<float, kMaxJoints> q99 = db.joint_speed_quantiles(0.99, 1.0 / 30.0);
    const std::array<float, kMaxJoints> q25 = db.joint_speed_quantiles(0.25, 1.0 / 30.0);
    CHECK(q99[elbow] == Approx(3.0).epsilon(1e-3));
    CHECK(q99[elbow_r] == Approx(3.0).epsilon(1e-3));  // the mirror image's elbow
    CHECK(q99[knee] == Approx(6.0).epsilon(1e-3));
    CHECK(q25[knee] == Approx(0.0).margin(1e-4));       // still for half the time
    CHECK(q99[head] == 0.f);
  }
  // no common rate: nothing to measure speeds with
  DatabaseOptions o;
  o.frame_rate_hz = 0.0;
  const PoseDatabase mixed = PoseDatabase::build(k, {turning_joints(30.0, 2.0), turning_joints(60.0, 2.0)}, o);
  CHECK(mixed.options().frame_rate_hz == 0.0);
  CHECK(mixed.joint_speed_quantiles(0.99, 1.0 / 30.0)[elbow] == 0.f);
  // a resampling build has that rate
  o.frame_rate_hz = 30.0;
  CHECK(PoseDatabase::build(k, {turning_joints(60.0, 2.0)}, o).options().frame_rate_hz == 30.0);
}

TEST_CASE("joint_speed_quantiles against a brute-force count on real clips", "[database]") {
  const PoseDatabase& db = small_db();  // 30 Hz, mirrored
  const double baseline = 2.0 / 30.0;   // two successor steps
  const std::array<float, kMaxJoints> q = db.joint_speed_quantiles(0.9, baseline);
  for (int j = 0; j < db.joint_count(); ++j) {
    std::vector<float> v;
    for (int i = 0; i < db.sample_count(); ++i) {
      const int a = db.successor(i);
      const int b = a < 0 ? -1 : db.successor(a);
      if (b >= 0) v.push_back(math::geodesic_angle(db.sample_rotations(i)[j], db.sample_rotations(b)[j]) / static_cast<float>(baseline));
    }
    std::sort(v.begin(), v.end());
    INFO(db.skeleton().joint_name(j));
    CHECK(q[static_cast<std::size_t>(j)] == v[static_cast<std::size_t>(0.9 * static_cast<double>(v.size()))]);
  }
}

TEST_CASE("Build rejects motions of another skeleton", "[database]") {
  const Motion cmu = io::read_bvh(kCmu + "09_01.bvh").motion;
  CHECK_THROWS_WITH(PoseDatabase::build(layouts::kinect_v2(), {cmu}), Catch::Contains("retarget it first"));
  Motion tiny = kinect_clips({"09_01"}).front();
  tiny.frames.resize(1);
  CHECK_THROWS_WITH(PoseDatabase::build(layouts::kinect_v2(), {tiny}), Catch::Contains("nothing left after skipping"));
}

TEST_CASE("Cache round trip is bit-exact", "[database][cache]") {
  const PoseDatabase& db = small_db();
  const std::string path = temp_path("roundtrip.pgdb");
  db.save(path);
  const PoseDatabase back = PoseDatabase::load(path);
  REQUIRE(back.sample_count() == db.sample_count());
  REQUIRE(back.joint_count() == db.joint_count());
  REQUIRE(back.feature_stride() == db.feature_stride());
  CHECK(std::memcmp(back.sample_rotations(0), db.sample_rotations(0),
                    sizeof(glm::quat) * static_cast<std::size_t>(db.sample_count() * db.joint_count())) == 0);
  CHECK(std::memcmp(back.features(), db.features(), sizeof(float) * static_cast<std::size_t>(db.sample_count() * db.feature_stride())) == 0);
  for (int s = 0; s < db.sample_count(); ++s) {
    CHECK(back.successor(s) == db.successor(s));
    CHECK(back.source(s).clip == db.source(s).clip);
    CHECK(back.source(s).frame == db.source(s).frame);
    CHECK(back.source(s).mirrored == db.source(s).mirrored);
  }
  for (int c = 0; c < db.clip_count(); ++c) CHECK(back.clip_name(c) == db.clip_name(c));
  for (int j = 0; j < db.joint_count(); ++j) {
    CHECK(back.skeleton().joint_name(j) == db.skeleton().joint_name(j));
    CHECK(back.skeleton().parent(j) == db.skeleton().parent(j));
    CHECK(back.skeleton().mirror(j) == db.skeleton().mirror(j));
    CHECK(back.skeleton().offset(j) == db.skeleton().offset(j));
    CHECK(back.feature_block(j) == db.feature_block(j));
  }
  CHECK(back.skeleton().name() == "kinect_v2");
  CHECK(back.options().frame_rate_hz == db.options().frame_rate_hz);
  CHECK(back.options().mirror == db.options().mirror);
  // Saving the loaded database gives the same bytes.
  const std::string again = temp_path("roundtrip2.pgdb");
  back.save(again);
  CHECK(read_all(path) == read_all(again));
  std::remove(path.c_str());
  std::remove(again.c_str());
}

TEST_CASE("Damaged, truncated and foreign caches give clear errors", "[database][cache]") {
  const PoseDatabase& db = small_db();
  const std::string good = temp_path("good.pgdb");
  const std::string bad = temp_path("bad.pgdb");
  db.save(good);
  const std::vector<char> bytes = read_all(good);
  REQUIRE(bytes.size() > 1000);
  auto error_of = [&](const std::vector<char>& b) -> std::string {
    write_all(bad, b);
    try {
      (void)PoseDatabase::load(bad);
    } catch (const Error& e) {
      CHECK(std::string(e.what()).find(bad) == 0);  // the message starts with the file
      return e.what();
    }
    return "no error";
  };
  SECTION("missing file") {
    CHECK_THROWS_WITH(PoseDatabase::load(temp_path("does-not-exist.pgdb")), Catch::Contains("cannot open"));
  }
  SECTION("truncated anywhere") {
    for (std::size_t keep : {std::size_t(0), std::size_t(10), std::size_t(127), std::size_t(128), std::size_t(300), bytes.size() / 2, bytes.size() - 1}) {
      std::vector<char> b(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(keep));
      const std::string e = error_of(b);
      INFO(e);
      CHECK((e.find("truncated") != std::string::npos));
    }
  }
  SECTION("trailing bytes") {
    std::vector<char> b = bytes;
    b.push_back('x');
    CHECK_THAT(error_of(b), Catch::Contains("trailing data"));
  }
  SECTION("a flipped bit in the payload") {
    for (std::size_t at : {std::size_t(128), std::size_t(200), bytes.size() / 3, bytes.size() - 5}) {
      std::vector<char> b = bytes;
      b[at] = static_cast<char>(b[at] ^ 0x10);
      CHECK_THAT(error_of(b), Catch::Contains("checksum mismatch"));
    }
  }
  SECTION("a flipped bit in the feature rows or the padding") {
    detail::CacheHeader h;
    std::memcpy(&h, bytes.data(), sizeof h);
    const detail::CacheLayout l = detail::CacheLayout::of(h);
    std::vector<char> b = bytes;
    b[l.features + 1000] = static_cast<char>(b[l.features + 1000] ^ 0x04);
    CHECK_THAT(error_of(b), Catch::Contains("checksum mismatch"));
    b = bytes;
    if (l.rotations > l.meta + h.meta_bytes) {  // padding after the metadata
      b[l.rotations - 1] = 1;
      CHECK_THAT(error_of(b), Catch::Contains("non-zero padding"));
    }
  }
  SECTION("a flipped bit in the header") {
    std::vector<char> b = bytes;
    b[30] = static_cast<char>(b[30] ^ 0x01);  // inside sample_count
    CHECK_THAT(error_of(b), Catch::Contains("header checksum mismatch"));
  }
  SECTION("wrong magic, version, byte order") {
    std::vector<char> b = bytes;
    b[0] = 'X';
    CHECK_THAT(error_of(b), Catch::Contains("wrong magic"));
    b = bytes;
    b[8] = 7;
    CHECK_THAT(error_of(b), Catch::Contains("format version 7"));
    b = bytes;
    std::swap(b[12], b[15]);
    std::swap(b[13], b[14]);
    CHECK_THAT(error_of(b), Catch::Contains("byte-order mark"));
    CHECK_THAT(error_of(std::vector<char>(300, 'a')), Catch::Contains("wrong magic"));
  }
  SECTION("absurd sizes with a valid header checksum are rejected before allocating") {
    auto forged = [&](auto edit) {
      std::vector<char> b = bytes;
      detail::CacheHeader h;
      std::memcpy(&h, b.data(), sizeof h);
      edit(h);
      h.header_checksum = detail::checksum64(&h, 120, 0);
      std::memcpy(b.data(), &h, sizeof h);
      return error_of(b);
    };
    CHECK_THAT(forged([](detail::CacheHeader& h) { h.sample_count = 1ull << 40; }), Catch::Contains("absurd sample count"));
    CHECK_THAT(forged([](detail::CacheHeader& h) { h.meta_bytes = 1ull << 50; }), Catch::Contains("absurd metadata size"));
    CHECK_THAT(forged([](detail::CacheHeader& h) { h.joint_count = 100000; }), Catch::Contains("joint count 100000"));
    CHECK_THAT(forged([](detail::CacheHeader& h) {
                 h.sample_count = 1ull << 30;
                 h.file_bytes = detail::CacheLayout::of(h).end;
               }),
               Catch::Contains("truncated"));
    CHECK_THAT(forged([](detail::CacheHeader& h) { h.file_bytes += 64; }), Catch::Contains("does not match its sections"));
    CHECK_THAT(forged([](detail::CacheHeader& h) { h.feature_stride = 1u << 30; }), Catch::Contains("inconsistent feature layout"));
  }
  SECTION("crafted content with valid checksums") {
    auto forged_payload = [&](auto edit) {
      std::vector<char> b = bytes;
      detail::CacheHeader h;
      std::memcpy(&h, b.data(), sizeof h);
      edit(b, detail::CacheLayout::of(h));
      h.payload_checksum = detail::checksum64(b.data() + 128, b.size() - 128, 1);
      h.header_checksum = detail::checksum64(&h, 120, 0);
      std::memcpy(b.data(), &h, sizeof h);
      return error_of(b);
    };
    const float nan = std::numeric_limits<float>::quiet_NaN();
    CHECK_THAT(forged_payload([&](std::vector<char>& b, const detail::CacheLayout& l) { std::memcpy(&b[l.features + 40], &nan, 4); }),
               Catch::Contains("does not match the rotations"));
    CHECK_THAT(forged_payload([&](std::vector<char>& b, const detail::CacheLayout& l) {
                 const float v = 0.5f;
                 std::memcpy(&b[l.features + 4 * 143], &v, 4);  // the last float of row 0
               }),
               Catch::Contains("does not match the rotations"));
    CHECK_THAT(forged_payload([&](std::vector<char>& b, const detail::CacheLayout& l) {
                 const std::int32_t v = 1 << 30;
                 std::memcpy(&b[l.successors + 8], &v, 4);
               }),
               Catch::Contains("outside the database"));
    CHECK_THAT(forged_payload([&](std::vector<char>& b, const detail::CacheLayout& l) {
                 const float v = 2.f;
                 std::memcpy(&b[l.rotations + 16 * 30], &v, 4);
               }),
               Catch::Contains("non-unit rotation"));
  }
  std::remove(good.c_str());
  std::remove(bad.c_str());
}

TEST_CASE("Checksum detects any single changed 8-byte word", "[database][cache]") {
  std::vector<unsigned char> data(1000);
  std::mt19937 rng(1);
  for (unsigned char& c : data) c = static_cast<unsigned char>(rng());
  const std::uint64_t h = detail::checksum64(data.data(), data.size(), 5);
  for (std::size_t i = 0; i < data.size(); ++i) {
    for (int bit : {0, 7}) {
      data[i] = static_cast<unsigned char>(data[i] ^ (1 << bit));
      CHECK(detail::checksum64(data.data(), data.size(), 5) != h);
      data[i] = static_cast<unsigned char>(data[i] ^ (1 << bit));
    }
  }
  CHECK(detail::checksum64(data.data(), data.size() - 1, 5) != h);  // length matters
  CHECK(detail::checksum64(data.data(), data.size(), 6) != h);      // seed matters
}

TEST_CASE("Concurrent saves and loads of one cache never fail and never see a partial file", "[database][cache]") {
  const PoseDatabase& db = small_db();
  const std::string path = temp_path("concurrent.pgdb");
  db.save(path);
  // Three processes save the same cache 15 times each while two load it 30 times each;
  // every child exits with its number of failures.
  auto child = [&](bool saving, int repeats) {
    const pid_t pid = ::fork();
    if (pid != 0) return pid;
    int failures = 0;
    for (int i = 0; i < repeats; ++i) {
      try {
        if (saving) db.save(path);
        else if (PoseDatabase::load(path).sample_count() != db.sample_count()) ++failures;
      } catch (const Error&) {
        ++failures;
      }
    }
    ::_exit(failures > 100 ? 100 : failures);
  };
  std::vector<pid_t> savers, loaders;
  for (int k = 0; k < 3; ++k) savers.push_back(child(true, 15));
  for (int k = 0; k < 2; ++k) loaders.push_back(child(false, 30));
  auto failures_of = [](pid_t pid) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    return WIFEXITED(status) ? WEXITSTATUS(status) : 1000;
  };
  for (pid_t p : savers) CHECK(failures_of(p) == 0);
  for (pid_t p : loaders) CHECK(failures_of(p) == 0);
  CHECK(PoseDatabase::load(path).sample_count() == db.sample_count());
  // Only the cache is left in the folder: no temporary of any save.
  const std::filesystem::path file(path);
  int others = 0;
  for (const auto& e : std::filesystem::directory_iterator(file.parent_path()))
    others += e.path().filename().string().rfind(".posegraft-", 0) == 0 ||
              e.path().filename().string().rfind(file.filename().string() + ".", 0) == 0;
  CHECK(others == 0);
  std::remove(path.c_str());
}

TEST_CASE("save never writes through a symlink planted beside the cache", "[database][cache]") {
  const PoseDatabase& db = small_db();
  const std::string path = temp_path("planted.pgdb"), victim = temp_path("victim.txt");
  write_all(victim, {'k', 'e', 'e', 'p'});
  std::remove((path + ".tmp").c_str());
  std::filesystem::create_symlink(victim, path + ".tmp");  // the name the old save used
  db.save(path);
  CHECK(read_all(victim) == std::vector<char>{'k', 'e', 'e', 'p'});
  CHECK(PoseDatabase::load(path).sample_count() == db.sample_count());
  // A cache path that is a directory is refused, and nothing is left beside it.
  const std::string folder = temp_path("folder.pgdb");
  std::filesystem::create_directory(folder);
  CHECK_THROWS_WITH(db.save(folder), Catch::StartsWith(folder) && Catch::Contains("refusing to replace a directory"));
  CHECK(std::filesystem::is_empty(folder));
  std::filesystem::remove(folder);
  std::remove((path + ".tmp").c_str());
  std::remove(path.c_str());
  std::remove(victim.c_str());
}

TEST_CASE("A loaded cache does not depend on its file: truncated while a stream runs", "[database][cache]") {
  const PoseDatabase& db = small_db();
  const std::string path = temp_path("truncated-under-a-stream.pgdb");
  db.save(path);
  // In a child, which a mapping of the file killed with SIGBUS: load, start a stream,
  // truncate the file (another process rewriting the cache in place), then read every
  // row and rotation and run frames whose missing joints make the pipeline search.
  const pid_t pid = ::fork();
  if (pid == 0) {
    const PoseDatabase loaded = PoseDatabase::load(path);
    Pipeline<> pipeline(loaded, LimitTable::defaults_for(loaded.skeleton()));
    if (::truncate(path.c_str(), 0) != 0) ::_exit(4);
    double sum = 0.0;
    for (int s = 0; s < loaded.sample_count(); ++s) {
      for (int d = 0; d < loaded.feature_stride(); ++d) sum += loaded.feature_row(s)[d];
      for (int j = 0; j < loaded.joint_count(); ++j) sum += loaded.sample_rotations(s)[j].w;
    }
    Frame frame(loaded.joint_count());
    for (int f = 0; f < 90; ++f) {
      const glm::quat* q = loaded.sample_rotations((f * 37) % loaded.sample_count());
      frame.time_s = f / 30.0;
      for (int j = 0; j < loaded.joint_count(); ++j) {
        frame.pose.local_rotations[static_cast<std::size_t>(j)] = q[j];
        frame.state[static_cast<std::size_t>(j)] = (f >= 30 && j >= 4 && j < 12) ? JointState::missing : JointState::tracked;
      }
      sum += pipeline.process(frame).pose.local_rotations[5].w;
    }
    ::_exit(std::isfinite(sum) ? 0 : 3);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  INFO("wait status " << status << (WIFSIGNALED(status) ? ", killed by signal " + std::to_string(WTERMSIG(status)) : ""));
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  std::remove(path.c_str());
}
