// examples/support/kinect_input.hpp -- a Kinect v2 recording (positions + tracking
// states, setup/io/kinect2_csv.hpp) turned into Frames of the kinect_v2 layout: camera
// space -> body frame, the person's proportions fitted from the tracked frames, and
// local rotations from the positions (runtime/adapters/positions_to_rotations.hpp). Shared by
// posegraft-repair --input-format kinect2-csv and the evaluation. Examples only.
#pragma once

#include <posegraft/posegraft.hpp>

#include <string>
#include <vector>

namespace posegraft_examples {

struct KinectInput {
  posegraft::Skeleton skeleton;              ///< kinect_v2 layout with the person's fitted proportions
  std::vector<posegraft::Frame> frames;      ///< rotations solved, positions (body frame) and states kept
  posegraft::adapters::FitReport fit;
};

inline KinectInput load_kinect2_recording(const std::string& path) {
  using namespace posegraft;
  const std::vector<io::Kinect2Frame> raw = io::read_kinect2_csv(path);
  if (raw.empty()) throw Error(path, 0, "the recording has no frames");
  const Skeleton layout = layouts::kinect_v2();
  const adapters::SensorJointMap map(layout);
  KinectInput in;
  in.frames.resize(raw.size(), Frame(layout.joint_count()));
  for (std::size_t f = 0; f < raw.size(); ++f)
    adapters::set_sensor_positions(map, layout.joint_count(), adapters::CameraToBody::kinect_v2(), raw[f].position_m.data(),
                                   raw[f].state.data(), nullptr, 25, raw[f].time_s, in.frames[f]);
  in.skeleton = adapters::fit_proportions(layout, in.frames, {}, &in.fit);
  const adapters::PositionsToRotations solver(in.skeleton);
  for (Frame& f : in.frames) solver.solve(f, f);
  return in;
}

}  // namespace posegraft_examples
