// The loop behind posegraft.Pipeline.repair() (python/clip_loop.hpp): no heap allocation,
// and the same bits as Pipeline::process called frame by frame, also when the output
// rotations overwrite the input's.
#include "../../python/clip_loop.hpp"

#include "allocation_counter.hpp"
#include "support/database_setup.hpp"
#include "support/kinect_input.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <string>
#include <vector>

using namespace posegraft;
using posegraft_python::ClipInputs;
using posegraft_python::ClipOutputs;

namespace {

struct Flat {
  std::vector<float> rotations, root_translation, positions, weight;
  std::vector<std::uint8_t> states, labels, decided_by;
  std::vector<double> times;
  std::unique_ptr<bool[]> replaced, search_complete, from_history, legs_exchanged;

  Flat(const std::vector<Frame>& frames, int joints) {
    const std::size_t n = frames.size(), nj = static_cast<std::size_t>(joints);
    for (const Frame& f : frames) {
      for (std::size_t j = 0; j < nj; ++j) {
        const glm::quat& q = f.pose.local_rotations[j];
        rotations.insert(rotations.end(), {q.x, q.y, q.z, q.w});
        positions.insert(positions.end(), {f.position_m[j].x, f.position_m[j].y, f.position_m[j].z});
        states.push_back(static_cast<std::uint8_t>(f.state[j]));
      }
      root_translation.insert(root_translation.end(), {f.pose.root_translation_m.x, f.pose.root_translation_m.y, f.pose.root_translation_m.z});
      times.push_back(f.time_s);
    }
    weight.resize(n * nj);
    labels.resize(n * nj);
    decided_by.resize(n * nj);
    replaced.reset(new bool[n * nj]);
    search_complete.reset(new bool[n]);
    from_history.reset(new bool[n]);
    legs_exchanged.reset(new bool[n]);
  }
  ClipInputs inputs(int joints) const {
    ClipInputs in;
    in.frames = times.size();
    in.joints = joints;
    in.rotations = rotations.data();
    in.states = states.data();
    in.times = times.data();
    in.root_translation = root_translation.data();
    in.positions = positions.data();
    return in;
  }
  ClipOutputs outputs(float* rotations_out) {
    return {rotations_out, root_translation.data(), weight.data(), labels.data(), decided_by.data(), replaced.get(),
            search_complete.get(), from_history.get(), legs_exchanged.get()};
  }
};

}  // namespace

TEST_CASE("the whole-clip loop allocates nothing and equals process() frame by frame") {
  const std::string data = POSEGRAFT_SAMPLE_DATA_DIR;
  const posegraft_examples::KinectInput sensor = posegraft_examples::load_kinect2_recording(data + "/kinect/Ges01_wavehand.csv");
  const Skeleton& skeleton = sensor.skeleton;
  const int nj = skeleton.joint_count();
  const std::vector<Motion> motions = posegraft_examples::load_motions_for(skeleton, posegraft_examples::bvh_files(data + "/cmu"));
  const PoseDatabase database = PoseDatabase::build(skeleton, motions);
  const PipelineModel<> model(database, posegraft_examples::limits_for(skeleton, motions));

  // by hand: the C++ loop of docs/api.md
  Pipeline<> by_hand(model);
  std::vector<float> expected;
  std::vector<std::uint8_t> expected_labels;
  for (const Frame& f : sensor.frames) {
    const PipelineOutput& out = by_hand.process(f);
    for (int j = 0; j < nj; ++j) {
      const glm::quat& q = out.pose.local_rotations[static_cast<std::size_t>(j)];
      expected.insert(expected.end(), {q.x, q.y, q.z, q.w});
      expected_labels.push_back(static_cast<std::uint8_t>(out.labels.label[static_cast<std::size_t>(j)]));
    }
  }
  REQUIRE(std::count(expected_labels.begin(), expected_labels.end(), std::uint8_t{0}) < static_cast<long>(expected_labels.size()));

  Flat flat(sensor.frames, nj);
  std::vector<float> rotations_out(flat.rotations.size(), -7.f);
  Pipeline<> pipeline(model);
  Frame frame(nj);
  {
    test_support::AllocationScope scope;
    posegraft_python::repair_clip(pipeline, frame, flat.inputs(nj), flat.outputs(rotations_out.data()));
    CHECK(scope.count() == 0);
  }
  CHECK(std::memcmp(rotations_out.data(), expected.data(), expected.size() * sizeof(float)) == 0);
  CHECK(flat.labels == expected_labels);

  SECTION("output over the input") {
    Flat in_place(sensor.frames, nj);
    pipeline.reset();
    posegraft_python::repair_clip(pipeline, frame, in_place.inputs(nj), in_place.outputs(in_place.rotations.data()));
    CHECK(std::memcmp(in_place.rotations.data(), expected.data(), expected.size() * sizeof(float)) == 0);
  }
}
