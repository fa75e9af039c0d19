// The translation unit that sets posegraft up, compiled with exceptions: setup
// errors (posegraft::Error) are caught here and never cross into engine.cpp.
#include <posegraft/posegraft.hpp>

#include <cstdio>
#include <memory>
#include <vector>

#include "avatar.hpp"

namespace avatar {

struct Repair {
  posegraft::Motion motion;
  std::unique_ptr<const posegraft::PoseDatabase> database;
  std::unique_ptr<posegraft::Pipeline<>> pipeline;
};

Repair* make_repair(const char* bvh_path) noexcept {
  try {
    auto repair = std::make_unique<Repair>();
    const posegraft::Skeleton layout = posegraft::layouts::kinect_v2();
    posegraft::Motion cmu = posegraft::io::read_bvh(bvh_path).motion;
    posegraft::drop_conversion_frames(cmu);
    repair->motion = posegraft::retarget(cmu, layout, posegraft::cmu_joint_map(layout));
    posegraft::DatabaseOptions options;
    options.skip_leading_frames = 0;
    repair->database = std::make_unique<const posegraft::PoseDatabase>(posegraft::PoseDatabase::build(layout, {repair->motion}, options));
    repair->pipeline = std::make_unique<posegraft::Pipeline<>>(*repair->database, posegraft::LimitTable::defaults_for(layout));
    return repair.release();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "no_exceptions: setup failed: %s\n", e.what());
    return nullptr;
  }
}

int run_frames(Repair& repair, int frames) noexcept {
  posegraft::Frame frame(repair.motion.skeleton.joint_count());
  int done = 0;
  for (int f = 0; f < frames && f < repair.motion.frame_count(); ++f, ++done) {
    frame.time_s = f * repair.motion.frame_time_s;
    frame.pose = repair.motion.frames[static_cast<std::size_t>(f)];
    repair.pipeline->process(frame);
  }
  return done;
}

void destroy(Repair* repair) noexcept { delete repair; }

}  // namespace avatar
