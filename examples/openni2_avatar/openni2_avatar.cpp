// posegraft-openni2-avatar: an OpenNI2 device or .oni recording -> depth playback summary,
// and, where NiTE2 is available, tracked user skeletons -> posegraft frames -> a BVH of
// the avatar.
//
//   posegraft-openni2-avatar FILE.oni [--max-frames N] [--realtime] [--out OUT.bvh] [--depth-png IMG.png] [--expect-frames N]
//   posegraft-openni2-avatar --live   [--max-frames N] [--out OUT.bvh] [--depth-png IMG.png]
//
// Without NiTE2 (Debian packages OpenNI2 but not NiTE2) it plays the depth stream and
// reports frame count, resolution, timing and depth range, and says how to enable
// skeleton tracking. With NiTE2 (configure with -DNITE2_ROOT=<NiTE2 folder>) it starts
// skeleton tracking for every new user, converts the first tracked user's skeleton of
// every frame with posegraft::adapters::NiteSkeletonAdapter (NiTE2 layout, rotations
// from the joint positions, camera levelled with NiTE's floor plane), runs the frames
// through the posegraft Pipeline (database: the CMU clips of --database, retargeted
// to NiTE2) and writes the repaired avatar to OUT.bvh and its per-frame
// labels to --labels. --depth-png writes the middle depth frame read as a greyscale
// picture (near = bright, no depth = black). --expect-frames makes the exit status 1 unless exactly N depth
// frames were read (the ctest smoke test uses it on the sample recording).
#include <posegraft/core/motion.hpp>
#include <posegraft/runtime/adapters/openni2.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/tools/states_csv.hpp>

#include "../support/database_setup.hpp"

#include "depth_png.hpp"
#include "openni2_playback.hpp"

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

struct Options {
  std::string uri;  // empty with --live
  bool live = false;
  bool realtime = false;
  int max_frames = -1;
  int expect_frames = -1;
  std::string out_bvh;
  std::string out_labels;
  std::string depth_png;
  std::string database = "examples/data/cmu";  // CMU BVH clips, retargeted to the NiTE2 layout
};

/// What the run produced: the depth frames seen and the avatar frames converted.
struct Recording {
  std::vector<openni2_example::DepthFrameInfo> depth;
  std::vector<std::uint16_t> picture_mm;  // the depth frame for --depth-png
  int picture_index = -1;
  Motion avatar;             // NiTE2 layout, one repaired pose per frame with a tracked skeleton
  std::vector<double> avatar_times_s;
  std::vector<std::array<const char*, kMaxJoints>> labels;  // per avatar frame
  int users_seen = 0;
  // The repair pipeline (set up once tracking starts; the database must outlive it).
  std::unique_ptr<PoseDatabase> database;
  std::unique_ptr<Pipeline<>> pipeline;
};

/// The pose database for the NiTE2 layout: every BVH of `dir`, retargeted (CMU ->
/// NiTE2), at the sensor's 30 fps, mirrored; and the pipeline over it.
[[maybe_unused]] void setup_pipeline(const Skeleton& layout, const std::string& dir, Recording& recording) {
  const std::vector<Motion> motions =
      posegraft_examples::load_motions_for(layout, posegraft_examples::bvh_files(dir));
  recording.database = std::make_unique<PoseDatabase>(PoseDatabase::build(layout, motions, DatabaseOptions{}));
  recording.pipeline = std::make_unique<Pipeline<>>(*recording.database, LimitTable::defaults_for(layout));
  std::printf("repair: database of %d poses from %zu clips in %s\n", recording.database->sample_count(), motions.size(),
              dir.c_str());
}

// ---- Pipeline hook -----------------------------------------------------------------
// Every converted skeleton frame passes through here: the pipeline labels its joints,
// replaces the ones it cannot trust and gives the avatar's pose (no allocation).
[[maybe_unused]] void on_skeleton_frame(const Frame& frame, Recording& recording) {
  const PipelineOutput& out = recording.pipeline->process(frame);
  recording.avatar.frames.push_back(out.pose);
  recording.avatar_times_s.push_back(frame.time_s);
  std::array<const char*, kMaxJoints> labels{};
  for (int j = 0; j < out.labels.joint_count; ++j) labels[static_cast<std::size_t>(j)] = to_string(out.labels.label[static_cast<std::size_t>(j)]);
  recording.labels.push_back(labels);
}

#if defined(POSEGRAFT_HAS_NITE2)
/// NiTE2 reads the device itself; the depth frames come with its user-tracker frames.
bool track_with_nite(openni2_example::Session& session, const Options& options, int recorded_frames, Recording& rec,
                     std::string& error) {
  if (nite::NiTE::initialize() != nite::STATUS_OK) {
    error = "NiTE::initialize failed";
    return false;
  }
  nite::UserTracker tracker;
  if (tracker.create(&session.device()) != nite::STATUS_OK) {
    error = "UserTracker::create failed -- NiTE2 loads its data from ./NiTE2 (the folder beside libNiTE2.so in "
            "NiTE's Redist); run the example from that folder or copy it next to the working directory";
    nite::NiTE::shutdown();
    return false;
  }
  adapters::NiteSkeletonAdapter adapter;
  rec.avatar.skeleton = adapter.layout();
  setup_pipeline(adapter.layout(), options.database, rec);
  rec.avatar.source = options.live ? "OpenNI2 live device" : options.uri;
  bool leveled = false;
  nite::UserId followed = 0;
  std::vector<nite::UserId> seen;
  Frame frame;
  const int limit = recorded_frames >= 0 && (options.max_frames < 0 || options.max_frames > recorded_frames) ? recorded_frames
                                                                                                             : options.max_frames;
  while (limit < 0 || static_cast<int>(rec.depth.size()) < limit) {
    nite::UserTrackerFrameRef user_frame;
    if (tracker.readFrame(&user_frame) != nite::STATUS_OK || !user_frame.isValid()) break;
    openni::VideoFrameRef depth = user_frame.getDepthFrame();
    if (depth.isValid()) {
      const bool keep = !options.depth_png.empty() && static_cast<int>(rec.depth.size()) <= (limit > 0 ? limit / 2 : 0);
      rec.depth.push_back(openni2_example::describe(depth, keep ? &rec.picture_mm : nullptr));
      if (keep) rec.picture_index = static_cast<int>(rec.depth.size()) - 1;
    }
    if (!leveled && user_frame.getFloorConfidence() > 0.5f) {
      const nite::Plane& floor = user_frame.getFloor();
      adapter.set_camera(adapters::CameraToBody::nite2().leveled_to_floor({floor.normal.x, floor.normal.y, floor.normal.z},
                                                                          {floor.point.x, floor.point.y, floor.point.z}));
      leveled = true;
    }
    const double t = static_cast<double>(user_frame.getTimestamp()) * 1e-6;
    const nite::Array<nite::UserData>& users = user_frame.getUsers();
    for (int i = 0; i < users.getSize(); ++i) {
      const nite::UserData& user = users[i];
      if (user.isNew()) {
        tracker.startSkeletonTracking(user.getId());
        seen.push_back(user.getId());
      }
      if (followed != 0 && user.getId() != followed) continue;
      if (adapters::convert_user(adapter, user, t, frame)) {
        followed = user.getId();
        on_skeleton_frame(frame, rec);
      } else if (user.getId() == followed && user.isLost()) {
        followed = 0;
      }
    }
  }
  rec.users_seen = static_cast<int>(seen.size());
  tracker.destroy();
  nite::NiTE::shutdown();
  return true;
}
#endif

int usage() {
  std::fprintf(stderr,
               "usage: posegraft-openni2-avatar FILE.oni|--live [--max-frames N] [--realtime] [--out OUT.bvh] "
               "[--labels LABELS.csv] [--database DIR] [--depth-png IMG.png] [--expect-frames N]\n");
  return 2;
}

int run(int argc, char** argv) {
  Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--live") options.live = true;
    else if (a == "--realtime") options.realtime = true;
    else if (a == "--max-frames" && has_value) options.max_frames = std::atoi(argv[++i]);
    else if (a == "--expect-frames" && has_value) options.expect_frames = std::atoi(argv[++i]);
    else if (a == "--out" && has_value) options.out_bvh = argv[++i];
    else if (a == "--labels" && has_value) options.out_labels = argv[++i];
    else if (a == "--database" && has_value) options.database = argv[++i];
    else if (a == "--depth-png" && has_value) options.depth_png = argv[++i];
    else if (!a.empty() && a[0] != '-' && options.uri.empty()) options.uri = a;
    else return usage();
  }
  if (options.live == !options.uri.empty()) return usage();

  openni2_example::Session session;
  std::string error;
  if (!session.open(options.uri, options.realtime, error)) {
    std::fprintf(stderr, "posegraft-openni2-avatar: %s\n", error.c_str());
    return 1;
  }
  const openni::Version v = openni::OpenNI::getVersion();
  std::printf("OpenNI %d.%d.%d: %s %s\n", v.major, v.minor, v.maintenance, session.is_file() ? "playing" : "reading",
              options.live ? "the first live device" : options.uri.c_str());

  // The recording's length, from a depth stream of our own.
  int recorded = -1;
  Recording rec;
  bool tracked_with_nite = false;
#if defined(POSEGRAFT_HAS_NITE2)
  if (session.is_file()) {
    openni::VideoStream probe;
    if (probe.create(session.device(), openni::SENSOR_DEPTH) == openni::STATUS_OK) {
      recorded = session.device().getPlaybackControl()->getNumberOfFrames(probe);
      probe.destroy();
    }
  }
  if (!track_with_nite(session, options, recorded, rec, error)) {
    std::printf("skeleton tracking: NiTE2 is built in but could not start (%s); playing depth only\n", error.c_str());
  } else {
    tracked_with_nite = true;
  }
#endif
  if (!tracked_with_nite) {
    if (!session.start_depth(error)) {
      std::fprintf(stderr, "posegraft-openni2-avatar: %s\n", error.c_str());
      return 1;
    }
    recorded = session.recorded_frames();
    const int frames_to_read = recorded >= 0 && (options.max_frames < 0 || options.max_frames > recorded) ? recorded : options.max_frames;
    rec.picture_index = frames_to_read > 0 ? frames_to_read / 2 : 0;
    if (!session.read_all(rec.depth, options.max_frames, error, options.depth_png.empty() ? nullptr : &rec.picture_mm,
                          rec.picture_index)) {
      std::fprintf(stderr, "posegraft-openni2-avatar: after %zu frames: %s\n", rec.depth.size(), error.c_str());
      return 1;
    }
  }

  const openni2_example::PlaybackSummary s = openni2_example::summarise(rec.depth);
  if (recorded >= 0) std::printf("recording: %d depth frames\n", recorded);
  std::printf("depth: %d frames read, %dx%d%s, mean interval %.2f ms (%.2f fps), max %.2f ms, timestamps %s; depth %d..%d mm\n",
              s.frames, s.width, s.height, s.same_resolution ? "" : " (resolution changes)", s.mean_interval_ms, s.fps,
              s.max_interval_ms, s.timestamps_increasing ? "increasing" : "NOT increasing", s.min_mm, s.max_mm);

  if (!options.depth_png.empty()) {
    const int k = rec.picture_index < static_cast<int>(rec.depth.size()) ? rec.picture_index : static_cast<int>(rec.depth.size()) - 1;
    if (k < 0 || rec.picture_mm.empty() ||
        !openni2_example::write_depth_png(options.depth_png, rec.picture_mm, rec.depth[static_cast<std::size_t>(k)].width,
                                          rec.depth[static_cast<std::size_t>(k)].height, s.min_mm, s.max_mm)) {
      std::fprintf(stderr, "posegraft-openni2-avatar: could not write %s\n", options.depth_png.c_str());
      return 1;
    }
    std::printf("wrote %s (depth frame %d, %d..%d mm = bright..dark, black = no depth)\n", options.depth_png.c_str(),
                rec.depth[static_cast<std::size_t>(k)].frame_index, s.min_mm, s.max_mm);
  }

  if (tracked_with_nite) {
    std::printf("skeleton tracking: NiTE2, %d user(s) seen, %zu frame(s) with a tracked skeleton\n", rec.users_seen,
                rec.avatar.frames.size());
    if (!options.out_bvh.empty()) {
      if (rec.avatar.frames.empty()) {
        std::printf("no tracked skeleton: %s not written\n", options.out_bvh.c_str());
      } else {
        const std::size_t n = rec.avatar_times_s.size();
        rec.avatar.frame_time_s = n > 1 ? (rec.avatar_times_s.back() - rec.avatar_times_s.front()) / static_cast<double>(n - 1) : 1.0 / 30.0;
        if (!(rec.avatar.frame_time_s > 0.0)) rec.avatar.frame_time_s = 1.0 / 30.0;
        io::write_bvh(options.out_bvh, rec.avatar, io::default_bvh_layout(rec.avatar.skeleton));
        std::printf("wrote %s (%zu frames, NiTE2 layout, repaired by posegraft)\n", options.out_bvh.c_str(),
                    rec.avatar.frames.size());
        if (!options.out_labels.empty()) {
          std::vector<int> joints;
          for (int j = 0; j < rec.avatar.skeleton.joint_count(); ++j) joints.push_back(j);
          io::write_text_file_atomic(options.out_labels, io::format_labels_csv(rec.avatar.skeleton, joints, rec.labels));
          std::printf("wrote %s (per-frame labels)\n", options.out_labels.c_str());
        }
      }
    }
  } else {
#if !defined(POSEGRAFT_HAS_NITE2)
    std::printf(
        "skeleton tracking: not available. Tracking users needs NiTE2, which this build did not find (Debian\n"
        "  packages OpenNI2 but not NiTE2). Install NiTE 2.2 and configure posegraft with\n"
        "    cmake -S . -B build -DNITE2_ROOT=/path/to/NiTE-Linux-x64-2.2\n"
        "  (the folder holding Include/NiTE.h and Redist/libNiTE2.so; the NITE2_INCLUDE and NITE2_REDIST64\n"
        "  variables set by NiTE's installer work too), then run this example from NiTE's Redist folder.\n");
#endif
    if (!options.out_bvh.empty()) std::printf("no skeletons: %s not written\n", options.out_bvh.c_str());
  }

  if (options.expect_frames >= 0 && s.frames != options.expect_frames) {
    std::fprintf(stderr, "posegraft-openni2-avatar: expected %d depth frames, read %d\n", options.expect_frames, s.frames);
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-openni2-avatar: %s\n", e.what());
    return 1;
  }
}
