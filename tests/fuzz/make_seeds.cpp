// tests/fuzz/make_seeds.cpp -- writes the generated part of the seed corpora
// (tests/fuzz/corpus/<target>/seed-*): small real files cut from the sample data,
// files written by posegraft's own writers, and hand-made malformed cases. Files
// named finding-* in the corpus are reproducers of fuzzing findings, kept by hand
// (except finding-nan_feature_row.pgdb, rewritten here for the current cache format).
//
//   cmake --build build --target posegraft-fuzz-make-seeds
//   build/bin/posegraft-fuzz-make-seeds tests/fuzz/corpus
//
// Run it again when a format changes (e.g. the cache format version), then commit.
#include <posegraft/core/layouts.hpp>
#include <posegraft/core/motion.hpp>
#include <posegraft/runtime/limit_table.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/io/stream_csv.hpp>
#include <posegraft/setup/io/text_file.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/setup/rig_map.hpp>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {

std::string g_out;

void put(const std::string& target, const std::string& file, const std::string& content) {
  const fs::path dir = fs::path(g_out) / target;
  fs::create_directories(dir);
  io::write_text_file_atomic((dir / ("seed-" + file)).string(), content);
}

std::string sample(const std::string& rel) { return std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/" + rel; }

/// The first `lines` lines of `text` that are not blank.
std::string head_lines(const std::string& text, int lines) {
  std::string out;
  std::size_t pos = 0;
  while (lines > 0 && pos < text.size()) {
    std::size_t e = text.find('\n', pos);
    if (e == std::string::npos) e = text.size();
    const std::string line = text.substr(pos, e - pos);
    if (!io::detail::trim(line).empty()) {
      out += line + "\n";
      --lines;
    }
    pos = e + 1;
  }
  return out;
}

/// A CMU file cut to its hierarchy plus `frames` motion lines (Frames: fixed up).
std::string cut_bvh(const std::string& path, int frames) {
  const std::string text = io::read_text_file(path);
  const std::size_t motion = text.find("MOTION");
  const std::size_t after_time = text.find('\n', text.find("Frame Time:", motion));
  std::string out = text.substr(0, motion) + "MOTION\nFrames: " + std::to_string(frames) + "\n" +
                    text.substr(text.find("Frame Time:", motion), after_time + 1 - text.find("Frame Time:", motion));
  std::size_t pos = after_time + 1;
  for (int f = 0; f < frames; ++f) {
    const std::size_t e = text.find('\n', pos);
    out += text.substr(pos, e + 1 - pos);
    pos = e + 1;
  }
  return out;
}

glm::quat random_rotation(std::mt19937& rng, float max_angle_rad) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  glm::vec3 axis(u(rng), u(rng), u(rng));
  if (glm::length(axis) < 1e-3f) axis = glm::vec3(0.f, 1.f, 0.f);
  return math::from_axis_angle(glm::normalize(axis), max_angle_rad * 0.5f * (u(rng) + 1.f));
}

void bvh_seeds() {
  put("bvh", "cmu_07_12_3frames.bvh", cut_bvh(sample("cmu/07_12.bvh"), 3));
  put("bvh", "cmu_13_26_2frames.bvh", cut_bvh(sample("cmu/13_26.bvh"), 2));
  // Channel orders, partial rotations, a non-root position channel, end sites, CRLF.
  put("bvh", "orders_crlf.bvh",
      "HIERARCHY\r\nROOT Hips\r\n{\r\n\tOFFSET 0 90 0\r\n\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\r\n"
      "\tJOINT LeftUpLeg\r\n\t{\r\n\t\tOFFSET 9 -3 0\r\n\t\tCHANNELS 3 Xrotation Zrotation Yrotation\r\n"
      "\t\tJOINT LeftLeg\r\n\t\t{\r\n\t\t\tOFFSET 0 -40 0\r\n\t\t\tCHANNELS 1 Xrotation\r\n"
      "\t\t\tEnd Site\r\n\t\t\t{\r\n\t\t\t\tOFFSET 0 -40 0\r\n\t\t\t}\r\n\t\t}\r\n\t}\r\n"
      "\tJOINT RightUpLeg\r\n\t{\r\n\t\tOFFSET -9 -3 0\r\n\t\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\r\n"
      "\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 -80 0\r\n\t\t}\r\n\t}\r\n}\r\nMOTION\r\nFrames: 2\r\nFrame Time: 0.0333333\r\n"
      "1 2 3 10 20 30 5 6 7 45 0 0 0 10 20 30\r\n-1.5 2e1 3 -170 89 179 0.5 -6 7e-3 -45 -9 -3 0 100 -80 90\r\n");
  // Two rotation channels on a joint, one of them at 90 degrees (gimbal lock of the
  // X-Y-(Z) decomposition the writer uses).
  put("bvh", "two_axes_gimbal.bvh",
      "HIERARCHY\nROOT root\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n JOINT arm\n {\n  OFFSET 0 10 0\n"
      "  CHANNELS 2 Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 10 0\n  }\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.01\n"
      "0 0 0 30 90\n0 0 0 -45 -90\n0 0 0 12.5 89.9999\n");
  // Metres and millimetres (automatic units), zero frames.
  put("bvh", "metres_zero_frames.bvh",
      "HIERARCHY\nROOT a\n{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n JOINT b\n {\n  OFFSET 0 0.5 0\n"
      "  CHANNELS 0\n  End Site\n  {\n   OFFSET 0 0.25 0\n  }\n }\n}\nMOTION\nFrames: 0\nFrame Time: 0.1\n");
  put("bvh", "millimetres.bvh",
      "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n JOINT b\n {\n"
      "  OFFSET 0 900 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.008333\n"
      "10 900 -20 1 2 3 4 5 6\n");
  // Malformed.
  const std::string small_head =
      "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\n";
  put("bvh", "bad_frames_1e12.bvh", small_head + "Frames: 1000000000000\nFrame Time: 0.01\n0 0 0\n");
  put("bvh", "bad_frames_overflow.bvh", small_head + "Frames: 99999999999999999999999\nFrame Time: 0.01\n0 0 0\n");
  put("bvh", "bad_truncated.bvh", small_head + "Frames: 3\nFrame Time: 0.01\n0 0 0\n1 2");
  put("bvh", "bad_nan.bvh", small_head + "Frames: 1\nFrame Time: 0.01\n0 nan 0\n");
  put("bvh", "bad_huge_value.bvh", small_head + "Frames: 1\nFrame Time: 0.01\n0 1e300 0\n");
  put("bvh", "bad_frame_time.bvh", small_head + "Frames: 1\nFrame Time: -0.01\n0 0 0\n");
  // Frame rates outside 1..1000 Hz (issue 23: Frame Time drove the database's resampling).
  put("bvh", "bad_frame_time_1e-9.bvh", small_head + "Frames: 2\nFrame Time: 1e-9\n0 0 0\n1 1 1\n");
  put("bvh", "bad_frame_time_1e-300.bvh", small_head + "Frames: 1\nFrame Time: 1e-300\n0 0 0\n");
  put("bvh", "bad_frame_time_slow.bvh", small_head + "Frames: 1\nFrame Time: 1.5\n0 0 0\n");
  put("bvh", "frame_time_1khz.bvh", small_head + "Frames: 2\nFrame Time: 0.001\n0 0 0\n1 1 1\n");
  put("bvh", "bad_extra_line.bvh", small_head + "Frames: 1\nFrame Time: 0.01\n0 0 0\n1 1 1\n");
  put("bvh", "bad_channel.bvh", "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Wrotation\n}\nMOTION\nFrames: 0\nFrame Time: 1\n");
  put("bvh", "bad_duplicate.bvh",
      "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n JOINT a\n {\n  OFFSET 0 1 0\n  CHANNELS 1 Xrotation\n }\n}\nMOTION\nFrames: 0\nFrame Time: 1\n");
  // More joints than kMaxJoints (64), nested: the reader must stop at the limit,
  // not recurse or allocate per announced joint.
  {
    std::string deep = "HIERARCHY\nROOT j0\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n";
    for (int j = 1; j < 200; ++j) deep += "JOINT j" + std::to_string(j) + "\n{\nOFFSET 0 1 0\nCHANNELS 1 Xrotation\n";
    for (int j = 0; j < 200; ++j) deep += "}\n";
    put("bvh", "bad_200_nested_joints.bvh", deep + "MOTION\nFrames: 0\nFrame Time: 1\n");
  }
  put("bvh", "bad_empty.bvh", "");
  put("bvh", "bad_binary.bvh", std::string("HIERARCHY\nROOT \x01\x02\xff\n{\0\0\0", 24));
}

void stream_seeds() {
  const io::BvhFile clip = io::read_bvh(sample("cmu/07_12.bvh"));
  const Skeleton& cmu = clip.motion.skeleton;
  std::vector<Frame> frames;
  for (int f = 1; f <= 2; ++f) {
    Frame fr(cmu.joint_count());
    fr.time_s = f / 120.0;
    fr.pose = clip.motion.frames[static_cast<std::size_t>(f)];
    fr.state[5] = JointState::inferred;
    fr.state[9] = JointState::missing;
    frames.push_back(fr);
  }
  put("stream_csv", "cmu_07_12_2frames.csv", io::format_stream_csv(cmu, frames));

  const Skeleton kinect = layouts::kinect_v2();
  std::mt19937 rng(7);
  std::vector<Frame> kf;
  for (int f = 0; f < 3; ++f) {
    Frame fr(kinect.joint_count());
    fr.time_s = 1000.0 + f * 0.0333;
    for (int j = 0; j < kinect.joint_count(); ++j) fr.pose.local_rotations[static_cast<std::size_t>(j)] = random_rotation(rng, 0.8f);
    fr.pose.root_translation_m = glm::vec3(0.1f * f, 0.9f, 2.5f);
    GlobalPose g;
    forward_kinematics(kinect, fr.pose, g);
    fr.has_positions = true;
    for (int j = 0; j < kinect.joint_count(); ++j) {
      fr.position_m[static_cast<std::size_t>(j)] = g.positions_m[static_cast<std::size_t>(j)];
      fr.confidence[static_cast<std::size_t>(j)] = j % 4 == 0 ? kNoConfidence : (j % 4) / 4.f;
    }
    fr.state[static_cast<std::size_t>(3 + f)] = JointState::missing;
    kf.push_back(fr);
  }
  put("stream_csv", "kinect_v2_positions_confidence.csv", io::format_stream_csv(kinect, kf));

  const std::string header = "frame,time_s,joint,state,qw,qx,qy,qz\n";
  put("stream_csv", "bad_state.csv", header + "0,0,SpineBase,lost,1,0,0,0\n");
  put("stream_csv", "bad_non_unit.csv", header + "0,0,SpineBase,tracked,0.5,0,0,0\n");
  put("stream_csv", "bad_zero_quat.csv", header + "0,0,hip,missing,0,0,0,0\n");
  put("stream_csv", "bad_inf.csv", header + "0,inf,hip,tracked,1,0,0,0\n");
  put("stream_csv", "bad_columns.csv", "frame,time_s,joint,state,qw,qx,qy\n0,0,hip,tracked,1,0,0\n");
  put("stream_csv", "bad_positions_partial.csv", "frame,time_s,joint,state,qw,qx,qy,qz,px,py\n");
  put("stream_csv", "bad_time_back.csv",
      header + "0,1,SpineBase,tracked,1,0,0,0\n1,0.5,SpineBase,tracked,1,0,0,0\n");
  put("stream_csv", "bad_frame_huge.csv", header + "99999999999999999999999,0,hip,tracked,1,0,0,0\n");
  put("stream_csv", "bad_confidence.csv", "frame,time_s,joint,state,qw,qx,qy,qz,confidence\n0,0,hip,tracked,1,0,0,0,1.5\n");
  put("stream_csv", "bad_empty.csv", "# only a comment\n\n");
}

void kinect_seeds() {
  for (const char* f : {"Ges01_wavehand.csv", "Ges02_balancinghands.csv", "KinectReader_joints.csv"})
    put("kinect2_csv", std::string(f).substr(0, std::strlen(f) - 4) + "_3lines.csv", head_lines(io::read_text_file(sample(std::string("kinect/") + f)), 3));
  const std::string line = head_lines(io::read_text_file(sample("kinect/Ges03_drawlines.csv")), 1);
  put("kinect2_csv", "bad_truncated.csv", line.substr(0, line.size() / 2) + "\n");
  put("kinect2_csv", "bad_time_repeats.csv", line + line);
  std::string bad_state = line;
  bad_state.replace(bad_state.rfind(",2"), 2, ",3");
  put("kinect2_csv", "bad_state.csv", bad_state);
  const std::string rest = line.substr(line.find(','));
  // Ticks near the 2^62 limit: consecutive ticks must still give increasing times (since
  // issue 23 both are rejected: ticks 2 apart, and a mean rate far below 1 Hz).
  put("kinect2_csv", "ticks_span_limit.csv", "7" + rest + "1125899906842622" + rest + "1125899906842624" + rest);
  put("kinect2_csv", "bad_ticks_span.csv", "0" + rest + "4611686018427387903" + rest + "4611686018427387904" + rest);
  put("kinect2_csv", "bad_ticks_overflow.csv", "99999999999999999999999" + rest);
  // Tick spacing: at least 1 ms (10000 ticks), a mean rate of at least 1 Hz (issue 23).
  put("kinect2_csv", "bad_ticks_1_apart.csv", "1000" + rest + "1001" + rest);
  put("kinect2_csv", "ticks_1ms_apart.csv", "1000" + rest + "11000" + rest + "21000" + rest);
  put("kinect2_csv", "bad_mean_below_1hz.csv", "1000" + rest + "30001000" + rest);
}

void limit_seeds() {
  const Skeleton cmu = io::read_bvh(sample("cmu/07_12.bvh")).motion.skeleton;
  put("limit_table", "cmu_defaults.txt", LimitTable::defaults_for(cmu).format());
  put("limit_table", "kinect_v2_defaults.txt", LimitTable::defaults_for(layouts::kinect_v2()).format());
  const std::string h = "posegraft-limits 1\n";
  put("limit_table", "edge_values.txt",
      h + "joint lShldr cone 1 0 0 0 1 0 180 0 180 0 -180 180 extremes\rwith a carriage return\n"
          "joint lForeArm hinge 1e-3 0 0 0 0 1 0 0 0 0 0 0\n# comment only\n\n"
          "joint SpineMid free 0 1 0 1 0 0 180 180 180 180 -180 180 \t trailing blanks \t\n");
  put("limit_table", "bad_header.txt", "posegraft-limits 2\n");
  put("limit_table", "bad_fields.txt", h + "joint lShldr cone 1 0 0 0 1 0 90 90 90\n");
  put("limit_table", "bad_parallel.txt", h + "joint lShldr cone 1 0 0 2 0 0 90 90 90 90 -90 90\n");
  put("limit_table", "bad_angle.txt", h + "joint lShldr cone 1 0 0 0 1 0 181 90 90 90 -90 90\n");
  put("limit_table", "bad_twist.txt", h + "joint lShldr cone 1 0 0 0 1 0 90 90 90 90 90 -90\n");
  put("limit_table", "bad_nan.txt", h + "joint lShldr cone nan 0 0 0 1 0 90 90 90 90 -90 90\n");
  put("limit_table", "bad_joint.txt", h + "joint Tail cone 1 0 0 0 1 0 90 90 90 90 -90 90\n");
}

void states_seeds() {
  put("states_csv", "rows.csv", "frame,joint,state\n0,lForeArm,missing\n3,lHand,inferred\n39,hip,missing\n\n7,rShin,inferred\n");
  put("states_csv", "header_only_crlf.csv", "frame,joint,state\r\n");
  put("states_csv", "bad_header.csv", "frame,joint\n");
  put("states_csv", "bad_frame.csv", "frame,joint,state\n40,hip,missing\n");
  put("states_csv", "bad_twice.csv", "frame,joint,state\n1,hip,missing\n1,hip,inferred\n");
  put("states_csv", "bad_state.csv", "frame,joint,state\n1,hip,tracked\n");
  put("states_csv", "bad_joint.csv", "frame,joint,state\n1,Tail,missing\n");
  put("states_csv", "bad_frame_overflow.csv", "frame,joint,state\n99999999999999999999999,hip,missing\n");
}

std::string file_bytes(const std::string& path) { return io::read_text_file(path); }

void database_seeds() {
  const fs::path tmp = fs::temp_directory_path() / "posegraft-make-seeds.pgdb";
  // A real CMU database: two clips, 10 Hz, a few frames each, mirrored.
  std::vector<Motion> motions;
  for (const char* f : {"cmu/07_12.bvh", "cmu/13_26.bvh"}) {
    Motion m = io::read_bvh(sample(f)).motion;
    m.source = std::string("examples/data/") + f;  // the cache stores it: no path of this machine
    m.frames.resize(40);
    motions.push_back(std::move(m));
  }
  DatabaseOptions o;
  o.frame_rate_hz = 10.0;
  const PoseDatabase cmu = PoseDatabase::build(motions.front().skeleton, motions, o);
  cmu.save(tmp.string());
  const std::string cmu_bytes = file_bytes(tmp.string());
  put("pose_database", "cmu_2clips.pgdb", cmu_bytes);

  // Kinect v2 layout, random samples, no mirror, tilt removed.
  const Skeleton kinect = layouts::kinect_v2();
  std::mt19937 rng(11);
  std::vector<glm::quat> rotations;
  std::vector<SampleSource> sources;
  std::vector<int> successors;
  for (int s = 0; s < 6; ++s) {
    for (int j = 0; j < kinect.joint_count(); ++j) rotations.push_back(j == 0 ? math::identity() : random_rotation(rng, 1.2f));
    sources.push_back(SampleSource{0, s, false});
    successors.push_back(s + 1 < 6 ? s + 1 : -1);
  }
  DatabaseOptions ko;
  ko.mirror = false;
  ko.root = RootHandling::remove_tilt;
  const PoseDatabase kdb = PoseDatabase::from_samples(kinect, rotations, sources, successors, {"random"}, ko);
  kdb.save(tmp.string());
  put("pose_database", "kinect_v2_random.pgdb", file_bytes(tmp.string()));
  fs::remove(tmp);

  // Malformed: truncated, wrong magic, and a header announcing far more samples than
  // the file holds (with a valid header checksum, so the size check is what rejects it).
  put("pose_database", "bad_truncated.pgdb", cmu_bytes.substr(0, cmu_bytes.size() / 2));
  std::string magic = cmu_bytes;
  magic[0] = 'X';
  put("pose_database", "bad_magic.pgdb", magic);
  std::string huge = cmu_bytes;
  const std::uint64_t samples = (1ull << 31) - 2;
  std::memcpy(&huge[24], &samples, 8);
  const std::uint64_t header = detail::checksum64(huge.data(), 120, 0);
  std::memcpy(&huge[120], &header, 8);
  put("pose_database", "bad_huge_sample_count.pgdb", huge);
  put("pose_database", "bad_short.pgdb", cmu_bytes.substr(0, 100));
  // Reproducer of fuzzing finding D1 (docs/reliability.md): a NaN in the first feature
  // row of a cache with valid checksums.
  {
    std::string nan_row = cmu_bytes;
    detail::CacheHeader h;
    std::memcpy(&h, nan_row.data(), sizeof h);
    const detail::CacheLayout layout = detail::CacheLayout::of(h);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(&nan_row[static_cast<std::size_t>(layout.features) + 4], &nan, 4);
    const std::uint64_t payload = detail::checksum64(nan_row.data() + 128, nan_row.size() - 128, 1);
    std::memcpy(&nan_row[112], &payload, 8);
    const std::uint64_t header_sum = detail::checksum64(nan_row.data(), 120, 0);
    std::memcpy(&nan_row[120], &header_sum, 8);
    io::write_text_file_atomic((fs::path(g_out) / "pose_database" / "finding-nan_feature_row.pgdb").string(), nan_row);
  }
}

}  // namespace

void rig_map_seeds() {
  for (const char* n : {"cmu", "bandai", "mixamo", "ue_mannequin"})
    put("rig_map", std::string(n) + ".txt", std::string(builtin_rig_map_text(n)));
  const std::string cmu(builtin_rig_map_text("cmu"));
  put("rig_map", "cmu_auto_rest.txt", "rig cmu_auto\nrest auto\n" + cmu.substr(cmu.find("pelvis")));
  put("rig_map", "bad_no_rig.txt", "pelvis hip\n");
  put("rig_map", "bad_role.txt", "rig x\nelbow_middle lForeArm\n");
  put("rig_map", "bad_offset.txt", "rig x\npelvis hip offset 1 nan 0\n");
  put("rig_map", "bad_options.txt", "rig x\npelvis hip tip\nspine abdomen fraction 0.5\nchest chest roll 999\n");
  // the CMU map with its hands' tips on the hands themselves: zero-length bones
  std::string degenerate = cmu;
  for (std::size_t p = degenerate.find("tip lMid2/end"); p != std::string::npos; p = std::string::npos) degenerate.replace(p, 13, "tip lHand");
  put("rig_map", "degenerate_tip.txt", degenerate);
}

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: posegraft-fuzz-make-seeds <corpus folder>\n");
    return 2;
  }
  g_out = argv[1];
  try {
    bvh_seeds();
    stream_seeds();
    kinect_seeds();
    limit_seeds();
    states_seeds();
    database_seeds();
    rig_map_seeds();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  std::printf("seeds written to %s\n", g_out.c_str());
  return 0;
}
