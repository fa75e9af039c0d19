// OfflineRepair: every run of untrusted frames of a joint joined to the measurements on
// both sides of it (posegraft/setup/offline.hpp), on constructed runs and on a real clip.
#include <catch2/catch.hpp>

#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/offline.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/setup/retarget.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/tools/metrics.hpp>

#include "test_support.hpp"

#include <filesystem>
#include <string>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {

glm::quat about_y(float deg) { return math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), deg * math::kPi / 180.f); }
glm::quat about_x(float deg) { return math::from_axis_angle(glm::vec3(1.f, 0.f, 0.f), deg * math::kPi / 180.f); }

/// The simplest live repair, for the backward pass of constructed streams: a joint the
/// frame does not report tracked is missing and shows the last tracked rotation.
struct HoldingPipeline {
  PipelineOutput out;
  Pose held;
  bool have = false;
  void reset() { have = false; }
  const PipelineOutput& process(const Frame& f) {
    out.pose = f.pose;
    out.labels.joint_count = f.joint_count();
    for (int j = 0; j < f.joint_count(); ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const bool tracked = f.state[ju] == JointState::tracked;
      if (tracked) held.local_rotations[ju] = f.pose.local_rotations[ju];
      out.labels.label[ju] = tracked ? Label::confident : Label::missing;
      if (!tracked && have) out.pose.local_rotations[ju] = held.local_rotations[ju];
    }
    have = true;
    return out;
  }
};

/// A synthetic stream: every joint turns about y by 2 degrees a frame; the live output
/// shows the measurement except on the frames given, where it shows `shown` and the
/// joint is reported missing (so the backward pass repairs it too).
struct Stream {
  int n = 0;
  std::vector<Frame> frames;
  std::vector<PipelineOutput> live;
  Stream(int joints, int count) : n(joints) {
    for (int t = 0; t < count; ++t) {
      Frame f(n);
      f.time_s = t / 30.0;
      for (int j = 0; j < n; ++j) f.pose.local_rotations[static_cast<std::size_t>(j)] = about_y(2.f * static_cast<float>(t) + static_cast<float>(j));
      PipelineOutput o;
      o.pose = f.pose;
      o.labels.joint_count = n;
      o.labels.label.fill(Label::confident);
      o.labels.decided_by.fill(Cue::none);
      o.own_estimate.fill(false);
      frames.push_back(f);
      live.push_back(o);
    }
  }
  void untrust(int j, int first, int last, const glm::quat& shown, Cue cue = Cue::sensor, bool own = false) {
    for (int t = first; t < last; ++t) {
      const auto ju = static_cast<std::size_t>(j);
      PipelineOutput& o = live[static_cast<std::size_t>(t)];
      o.labels.label[ju] = cue == Cue::sensor ? Label::missing : Label::low;
      o.labels.decided_by[ju] = cue;
      o.own_estimate[ju] = own;
      o.pose.local_rotations[ju] = shown;
      frames[static_cast<std::size_t>(t)].state[ju] = JointState::missing;
    }
  }
  std::vector<Pose> repair() const {
    OfflineRepair r(n);
    for (std::size_t t = 0; t < frames.size(); ++t) r.add(frames[t], live[t]);
    REQUIRE(r.frame_count() == frames.size());
    HoldingPipeline backward;
    return r.finish(backward);
  }
  const glm::quat& measured(int t, int j) const { return frames[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(j)]; }
};

float angle_between(const glm::quat& a, const glm::quat& b) { return math::geodesic_angle(a, b); }

}  // namespace

TEST_CASE("OfflineRepair: a held value becomes two-sided slerp; trusted frames are the measurement", "[offline]") {
  Stream s(5, 40);
  const int j = 2;
  s.untrust(j, 10, 20, s.measured(9, j));  // the live repair held the last trusted value
  // the live output was still fading back on the two frames after the run
  for (int t = 20; t < 22; ++t) s.live[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(j)] = s.measured(9, j);
  const std::vector<Pose> out = s.repair();
  REQUIRE(out.size() == 40);
  for (int t = 10; t < 20; ++t) {
    const float u = static_cast<float>(t - 9) / 11.f;
    CHECK(angle_between(out[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)],
                        math::slerp(s.measured(9, j), s.measured(20, j), u)) < 1e-4f);
  }
  // The measured motion here turns at a constant rate: two-sided slerp is the truth.
  for (int t = 10; t < 20; ++t)
    CHECK(angle_between(out[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)], s.measured(t, j)) < 1e-3f);
  // Every trusted joint-frame is the measurement, bit for bit, also where live still faded.
  for (int t = 0; t < 40; ++t)
    for (int k = 0; k < 5; ++k) {
      if (k == j && t >= 10 && t < 20) continue;
      CHECK(out[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(k)] == s.measured(t, k));
    }
}

TEST_CASE("OfflineRepair: a replacement with a motion of its own is joined to both ends", "[offline]") {
  Stream s(3, 30);
  const int j = 1;
  s.untrust(j, 8, 18, glm::quat());
  // live shows a motion of its own (about x) that starts at the measurement and drifts away
  for (int t = 8; t < 18; ++t)
    s.live[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(j)] = s.measured(7, j) * about_x(3.f * static_cast<float>(t - 7));
  const std::vector<Pose> out = s.repair();
  // no jump into the run nor out of it: within one eleventh of the end offset of each side
  const float end_offset = angle_between(s.live[17].pose.local_rotations[static_cast<std::size_t>(j)], s.measured(18, j));
  CHECK(angle_between(out[17].local_rotations[static_cast<std::size_t>(j)], s.measured(18, j)) <= end_offset / 11.f + 1e-4f);
  CHECK(angle_between(out[8].local_rotations[static_cast<std::size_t>(j)], s.measured(7, j)) <=
        angle_between(s.live[8].pose.local_rotations[static_cast<std::size_t>(j)], s.measured(7, j)) + end_offset / 11.f + 1e-4f);
  // and the live repair's drift is mostly taken out: closer to the measured motion than live
  double live_sum = 0, out_sum = 0;
  for (int t = 8; t < 18; ++t) {
    live_sum += angle_between(s.live[static_cast<std::size_t>(t)].pose.local_rotations[static_cast<std::size_t>(j)], s.measured(t, j));
    out_sum += angle_between(out[static_cast<std::size_t>(t)].local_rotations[static_cast<std::size_t>(j)], s.measured(t, j));
  }
  CHECK(out_sum < 0.5 * live_sum);
}

TEST_CASE("OfflineRepair: in-place repairs, range-of-motion runs and one-sided runs", "[offline]") {
  Stream s(4, 30);
  const glm::quat wrong = about_x(40.f);
  s.untrust(1, 5, 10, wrong, Cue::continuity, /*own=*/true);      // e.g. a flip turned back in place
  s.untrust(2, 5, 10, wrong, Cue::range_of_motion);                // ends at the range's border
  s.untrust(3, 0, 6, s.measured(6, 3) * about_x(10.f));            // at the start: no frame before
  s.untrust(0, 25, 30, s.measured(24, 0));                         // at the end: no frame after
  const std::vector<Pose> out = s.repair();
  for (int t = 5; t < 10; ++t) {
    CHECK(out[static_cast<std::size_t>(t)].local_rotations[1] == wrong);  // the live repair as it was
    CHECK(out[static_cast<std::size_t>(t)].local_rotations[2] == wrong);
  }
  // at the start: the offset to the first measurement after it held over the run (live
  // shifted by 10 degrees: undone), and the backward pass holds that measurement too
  for (int t = 0; t < 6; ++t) CHECK(angle_between(out[static_cast<std::size_t>(t)].local_rotations[3], s.measured(6, 3)) < 1e-3f);
  // at the end: the live repair (it held the last measurement, as the backward pass cannot)
  for (int t = 25; t < 30; ++t) CHECK(angle_between(out[static_cast<std::size_t>(t)].local_rotations[0], s.measured(24, 0)) < 1e-3f);
}

TEST_CASE("OfflineRepair refuses frames of another layout", "[offline]") {
  CHECK_THROWS_AS(OfflineRepair(0), Error);
  CHECK_THROWS_AS(OfflineRepair(kMaxJoints + 1), Error);
  Stream s(3, 2);
  OfflineRepair r(4);
  CHECK_THROWS_WITH(r.add(s.frames[0], s.live[0]), Catch::Contains("joint count"));
  HoldingPipeline p;
  CHECK(r.finish(p).empty());
  CHECK(r.frame_count() == 0);
}

TEST_CASE("OfflineRepair on a real clip: faults repaired from both sides beat the live repair", "[offline][data]") {
  // Sample clips of other subjects as the database; a held-out clip with injected faults,
  // every corrupted joint reported missing (as a STATES file from perfect detection).
  const std::string dir = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu";
  std::vector<Motion> clips;
  auto load = [&](const std::string& f) {
    Motion m = io::read_bvh(dir + "/" + f).motion;
    drop_conversion_frames(m);
    return m;
  };
  for (const std::string& f : test_support::sorted_files(dir, ".bvh"))
    if (fs::path(f).filename().string().rfind("09_", 0) != 0) clips.push_back(load(fs::path(f).filename().string()));
  const PoseDatabase database = PoseDatabase::build(clips.front().skeleton, clips);
  Pipeline<> pipeline(database, LimitTable::defaults_for(database.skeleton()));
  const Motion truth = resample(load("09_12.bvh"), 30.0);  // subject 09 is not in the database
  double live_sum = 0, offline_sum = 0, live_clean = 0, offline_clean = 0;
  long long faulty = 0, clean = 0;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    eval::FaultedSequence input = eval::inject_faults(truth, eval::FaultConfig{}, seed);
    for (std::size_t t = 0; t < input.frames.size(); ++t)
      for (int j = 0; j < truth.skeleton.joint_count(); ++j)
        if (input.corrupted[t][static_cast<std::size_t>(j)]) input.frames[t].state[static_cast<std::size_t>(j)] = JointState::missing;
    pipeline.reset();
    OfflineRepair offline(truth.skeleton.joint_count());
    std::vector<Pose> live;
    for (const Frame& f : input.frames) {
      const PipelineOutput& o = pipeline.process(f);
      offline.add(f, o);
      live.push_back(o.pose);
    }
    const std::vector<Pose> both = offline.finish(pipeline);
    REQUIRE(both.size() == input.frames.size());
    for (std::size_t t = 0; t < input.frames.size(); ++t) {
      const Pose& tp = truth.frames[static_cast<std::size_t>(input.truth_frame[t])];
      const double el = eval::mean_joint_position_error_m(truth.skeleton, live[t], tp);
      const double eo = eval::mean_joint_position_error_m(truth.skeleton, both[t], tp);
      bool is_faulty = false;
      for (int j = 0; j < truth.skeleton.joint_count(); ++j) is_faulty = is_faulty || input.corrupted[t][static_cast<std::size_t>(j)];
      (is_faulty ? live_sum : live_clean) += el;
      (is_faulty ? offline_sum : offline_clean) += eo;
      ++(is_faulty ? faulty : clean);
    }
  }
  REQUIRE(faulty > 100);
  INFO("faulty mm live " << 1000 * live_sum / faulty << " offline " << 1000 * offline_sum / faulty << "; clean mm live "
                         << 1000 * live_clean / clean << " offline " << 1000 * offline_clean / clean);
  CHECK(offline_sum < live_sum);
  CHECK(offline_clean <= live_clean);
}
