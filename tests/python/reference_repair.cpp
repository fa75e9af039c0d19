// posegraft-python-reference: the C++ Pipeline over a clip, frame by frame, as the
// Python module's tests and bench (python/bench_repair.py) compare it with.
//
//   posegraft-python-reference --database DIR --input FILE [--kinect] [--states STATES.csv]
//                              [--exclude FILE] [--out PREFIX] [--repeat N] [--offline]
//
// The database and input are set up as posegraft-repair does (the input left out of the
// database, the database at the input's rate, limits learned from its motions); every
// frame of the input goes through Pipeline::process (BVH: all joints tracked, time f x
// frame time; --states: posegraft-repair's STATES.csv; --exclude: one more file left out
// of the database). --out writes PREFIX.rotations (float32 frames x joints x (x, y, z, w)),
// PREFIX.labels and PREFIX.replaced (uint8 frames x joints). Prints one line
// "frames F joints J loop_s S1 S2 ...": the loop's time in each of the N runs (the
// pipeline reset between runs; the outputs are those of the last run). --offline: the
// rotations then come from OfflineRepair over the last run (posegraft-repair --offline).
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/states_csv.hpp>

#include "support/database_setup.hpp"
#include "support/kinect_input.hpp"

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

void write_file(const std::string& path, const void* data, std::size_t bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f || std::fwrite(data, 1, bytes, f) != bytes || std::fclose(f) != 0) throw Error(path, 0, "cannot write");
}

}  // namespace

int main(int argc, char** argv) try {
  std::string database_dir, input, out, states_csv, exclude;
  bool kinect = false, offline = false;
  int repeat = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw Error("", 0, a + ": missing value");
      return argv[++i];
    };
    if (a == "--database") database_dir = value();
    else if (a == "--input") input = value();
    else if (a == "--out") out = value();
    else if (a == "--kinect") kinect = true;
    else if (a == "--offline") offline = true;
    else if (a == "--states") states_csv = value();
    else if (a == "--exclude") exclude = value();
    else if (a == "--repeat") repeat = std::max(1, std::atoi(value().c_str()));
    else throw Error("", 0, "unknown option '" + a + "'");
  }
  if (database_dir.empty() || input.empty()) throw Error("", 0, "usage: --database DIR --input FILE [--kinect] [--out PREFIX] [--repeat N]");

  // --- setup, as posegraft-repair -------------------------------------------------
  Skeleton skeleton;
  std::vector<Frame> frames;
  double frame_time_s = 1.0 / 30.0;
  if (kinect) {
    posegraft_examples::KinectInput sensor = posegraft_examples::load_kinect2_recording(input);
    skeleton = sensor.skeleton;
    frames = std::move(sensor.frames);
    if (frames.size() > 1) frame_time_s = (frames.back().time_s - frames.front().time_s) / static_cast<double>(frames.size() - 1);
  } else {
    const io::BvhFile clip = io::read_bvh(input);
    skeleton = clip.motion.skeleton;
    frame_time_s = clip.motion.frame_time_s;
    for (std::size_t f = 0; f < clip.motion.frames.size(); ++f) {
      Frame frame(skeleton.joint_count());
      frame.time_s = static_cast<double>(f) * frame_time_s;
      frame.pose = clip.motion.frames[f];
      frames.push_back(frame);
    }
    if (!states_csv.empty()) {
      const std::vector<io::JointStates> states = io::read_states_csv(states_csv, skeleton, clip.motion.frame_count());
      for (std::size_t f = 0; f < frames.size(); ++f) frames[f].state = states[f];
    }
  }
  std::vector<std::string> skipped;
  const std::vector<Motion> motions =
      posegraft_examples::load_motions_for(skeleton, posegraft_examples::bvh_files(database_dir, {input, exclude}, &skipped), &skipped);
  DatabaseOptions options;
  options.frame_rate_hz = 1.0 / frame_time_s;
  options.skip_leading_frames = 0;
  const PoseDatabase database = PoseDatabase::build(skeleton, motions, options);
  const PipelineModel<> model(database, posegraft_examples::limits_for(skeleton, motions));
  Pipeline<> pipeline(model);

  // --- the loop ----------------------------------------------------------------------
  const auto nj = static_cast<std::size_t>(skeleton.joint_count());
  std::vector<float> rotations(frames.size() * nj * 4);
  std::vector<std::uint8_t> labels(frames.size() * nj), replaced(frames.size() * nj);
  auto write_rotation = [&](std::size_t f, std::size_t j, const glm::quat& q) {
    float* r = &rotations[(f * nj + j) * 4];
    r[0] = q.x;
    r[1] = q.y;
    r[2] = q.z;
    r[3] = q.w;
  };
  std::printf("frames %zu joints %zu loop_s", frames.size(), nj);
  OfflineRepair both_sides(skeleton.joint_count());
  for (int run = 0; run < repeat; ++run) {
    pipeline.reset();
    both_sides = OfflineRepair(skeleton.joint_count());
    Frame frame(skeleton.joint_count());
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t f = 0; f < frames.size(); ++f) {
      frame = frames[f];  // as a sensor loop fills its frame
      const PipelineOutput& o = pipeline.process(frame);
      if (offline) both_sides.add(frame, o);
      for (std::size_t j = 0; j < nj; ++j) {
        write_rotation(f, j, o.pose.local_rotations[j]);
        labels[f * nj + j] = static_cast<std::uint8_t>(o.labels.label[j]);
        replaced[f * nj + j] = o.replaced[j];
      }
    }
    std::printf(" %.6f", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::printf("\n");
  if (offline) {
    const std::vector<Pose> repaired = both_sides.finish(pipeline);
    for (std::size_t f = 0; f < frames.size(); ++f)
      for (std::size_t j = 0; j < nj; ++j) write_rotation(f, j, repaired[f].local_rotations[j]);
  }
  if (!out.empty()) {
    write_file(out + ".rotations", rotations.data(), rotations.size() * sizeof(float));
    write_file(out + ".labels", labels.data(), labels.size());
    write_file(out + ".replaced", replaced.data(), replaced.size());
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "posegraft-python-reference: %s\n", e.what());
  return 1;
}
