// posegraft-minimal-loop [CMU_DIR] [KINECT_CSV]: the smallest complete use of posegraft in an
// engine-like loop; copy it. Setup: CMU clips retargeted to the Kinect v2 layout become the
// database. Per frame: a Kinect v2 frame (replayed from a recording) -> rotations -> repair.
#include <posegraft/posegraft.hpp>

#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) try {
  namespace pg = posegraft;
  const pg::Skeleton layout = pg::layouts::kinect_v2();
  std::vector<pg::Motion> clips;  // ---- setup: may allocate and throw --------------------
  for (const auto& e : std::filesystem::directory_iterator(argc > 1 ? argv[1] : "examples/data/cmu"))
    if (e.path().extension() == ".bvh")
      clips.push_back(pg::retarget(pg::io::read_bvh(e.path().string()).motion, layout, pg::cmu_joint_map(layout)));
  const pg::PoseDatabase database = pg::PoseDatabase::build(layout, clips);  // 30 Hz; frame 0 (T-pose) skipped
  pg::Pipeline<> pipeline(database, pg::LimitTable::defaults_for(layout), pg::Settings::defaults());  // or paper()
  const pg::adapters::SensorJointMap map(layout);
  const pg::adapters::PositionsToRotations to_rotations(layout);
  const auto sensor = pg::io::read_kinect2_csv(argc > 2 ? argv[2] : "examples/data/kinect/Ges01_wavehand.csv");

  pg::Frame frame(layout.joint_count());  // ---- per frame: no allocation, no exceptions --
  int replaced = 0;
  for (const pg::io::Kinect2Frame& k : sensor) {
    pg::adapters::set_sensor_positions(map, layout.joint_count(), pg::adapters::CameraToBody::kinect_v2(),
                                       k.position_m.data(), k.state.data(), nullptr, 25, k.time_s, frame);
    to_rotations.solve(frame, frame);                          // positions -> local rotations
    const pg::PipelineOutput& out = pipeline.process(frame);   // label, search, graft, integrate
    for (int j = 0; j < layout.joint_count(); ++j) replaced += out.replaced[static_cast<std::size_t>(j)];
    // avatar.apply(out.pose): local rotations relative to the parent + root translation.
  }
  std::printf("%zu frames, %d replaced joint-frames, database of %d poses\n", sensor.size(), replaced,
              database.sample_count());
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "posegraft-minimal-loop: %s\n", e.what());
  return 1;
}
