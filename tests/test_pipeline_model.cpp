// PipelineModel and several tracked people: pipelines built from one model share its
// search index, move like values (a std::vector of them), and run in parallel threads
// with the outputs each would give alone. Also built under ThreadSanitizer by .ci/run.
//
// Protocol: the held-out clip of tests/pipeline_pool.hpp (database = the other sample
// clips); the six streams are that clip with six fault sequences (eval::inject_faults,
// seeds 1..6), so every stream takes its own path through the database.
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/tools/fault_injector.hpp>

#include "pipeline_pool.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

using namespace posegraft;

namespace {

constexpr int kStreams = 6;
// Frames per stream: enough for faults, searches and history hits; short enough for TSan.
constexpr std::size_t kFrames = 150;

const pipeline_pool::HeldOut& held_out() {
  static const pipeline_pool::HeldOut h = pipeline_pool::make_held_out(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", "07_12");
  return h;
}

std::vector<Frame> stream_frames(int stream) {
  eval::FaultConfig faults;
  faults.events_per_second = 1.5;
  std::vector<Frame> frames = eval::inject_faults(held_out().truth, faults, static_cast<std::uint64_t>(stream + 1)).frames;
  if (frames.size() > kFrames) frames.resize(kFrames);
  return frames;
}

/// Bit for bit: the pose, the labels and what was replaced, from which candidates.
bool same_output(const PipelineOutput& a, const PipelineOutput& b) {
  const std::size_t n = static_cast<std::size_t>(a.pose.joint_count);
  auto same_bytes = [](const auto& x, const auto& y, std::size_t count) { return std::memcmp(x.data(), y.data(), count * sizeof(x[0])) == 0; };
  return a.pose.joint_count == b.pose.joint_count && same_bytes(a.pose.local_rotations, b.pose.local_rotations, n) &&
         std::memcmp(&a.pose.root_translation_m, &b.pose.root_translation_m, sizeof(glm::vec3)) == 0 &&
         a.labels.label == b.labels.label && a.replaced == b.replaced && same_bytes(a.replacement_weight, b.replacement_weight, n) &&
         a.match_count == b.match_count && a.candidate_used == b.candidate_used && a.search_complete == b.search_complete &&
         a.legs_exchanged == b.legs_exchanged && a.from_history == b.from_history;
}

/// Every output of `pipeline` over frames [begin, end) of `frames`, appended to `out`.
void run(Pipeline<>& pipeline, const std::vector<Frame>& frames, std::size_t begin, std::size_t end, std::vector<PipelineOutput>& out) {
  for (std::size_t f = begin; f < end && f < frames.size(); ++f) out.push_back(pipeline.process(frames[f]));
}

/// The stream alone: a pipeline with a model of its own (the constructor callers had
/// before PipelineModel), single-threaded.
std::vector<PipelineOutput> alone(const std::vector<Frame>& frames) {
  Pipeline<> pipeline(held_out().database, held_out().limits);
  std::vector<PipelineOutput> out;
  run(pipeline, frames, 0, frames.size(), out);
  return out;
}

int count_mismatches(const std::vector<PipelineOutput>& got, const std::vector<PipelineOutput>& expected) {
  if (got.size() != expected.size()) return -1;
  int bad = 0;
  for (std::size_t f = 0; f < got.size(); ++f) bad += !same_output(got[f], expected[f]);
  return bad;
}

}  // namespace

TEST_CASE("A model holds one search index that its pipelines share", "[pipeline_model]") {
  const pipeline_pool::HeldOut& h = held_out();
  const PipelineModel<> model(h.database, h.limits);
  REQUIRE(model.search() != nullptr);
  Pipeline<> a(model), b(model);
  CHECK(&a.solver().search() == model.search().get());
  CHECK(&b.solver().search() == model.search().get());
  CHECK(&a.database() == &h.database);
  // The model's config is what the pipelines run, and stage 1 runs the bend tests
  // applied to it, as a pipeline with a model of its own does.
  const Pipeline<> own(h.database, h.limits);
  CHECK(a.confidence().config().range_of_motion_enabled == own.confidence().config().range_of_motion_enabled);
  CHECK(a.confidence().config().range_of_motion_joints == own.confidence().config().range_of_motion_joints);
  CHECK(&a.config() == &model.config());

  // The model's state lives as long as a pipeline does: the model object may go first.
  const std::vector<Frame> frames = stream_frames(0);
  std::vector<PipelineOutput> got;
  {
    std::unique_ptr<Pipeline<>> p;
    {
      const PipelineModel<> scoped(h.database, h.limits);
      p = std::make_unique<Pipeline<>>(scoped);
    }
    run(*p, frames, 0, frames.size(), got);
  }
  CHECK(count_mismatches(got, alone(frames)) == 0);
}

TEST_CASE("A model rejects limits that do not fit its skeleton", "[pipeline_model]") {
  const pipeline_pool::HeldOut& h = held_out();
  CHECK_THROWS_AS(PipelineModel<>(h.database, LimitTable::defaults_for(layouts::kinect_v2())), Error);
}

TEST_CASE("Pipelines move: six in a std::vector, moved mid-stream, give a fresh pipeline's output", "[pipeline_model]") {
  static_assert(std::is_nothrow_move_constructible<Pipeline<>>::value, "std::vector moves pipelines when it grows");
  static_assert(std::is_move_assignable<Pipeline<>>::value, "");
  static_assert(!std::is_copy_constructible<Pipeline<>>::value, "");
  const pipeline_pool::HeldOut& h = held_out();
  const PipelineModel<> model(h.database, h.limits);
  std::vector<std::vector<Frame>> frames;
  for (int s = 0; s < kStreams; ++s) frames.push_back(stream_frames(s));
  std::vector<std::vector<PipelineOutput>> got(kStreams);

  // Each push_back may reallocate and move the pipelines already in; each runs a third of
  // its frames before the next one joins.
  std::vector<Pipeline<>> people;
  for (int s = 0; s < kStreams; ++s) {
    people.push_back(Pipeline<>(model));
    for (int p = 0; p <= s; ++p) {
      const std::size_t done = got[static_cast<std::size_t>(p)].size();
      run(people[static_cast<std::size_t>(p)], frames[static_cast<std::size_t>(p)], done, done + kFrames / 18, got[static_cast<std::size_t>(p)]);
    }
  }
  // Move the whole vector, then the people around by move assignment (swap), and back.
  std::vector<Pipeline<>> moved = std::move(people);
  std::swap(moved[0], moved[5]);
  std::swap(moved[0], moved[5]);
  Pipeline<> spare(std::move(moved[2]));
  moved[2] = std::move(spare);
  for (int s = 0; s < kStreams; ++s) {
    const auto su = static_cast<std::size_t>(s);
    run(moved[su], frames[su], got[su].size(), frames[su].size(), got[su]);
    INFO("stream " << s);
    CHECK(count_mismatches(got[su], alone(frames[su])) == 0);
  }
}

TEST_CASE("Six streams in six threads over one model give what each gives alone", "[pipeline_model]") {
  const pipeline_pool::HeldOut& h = held_out();
  std::vector<std::vector<Frame>> frames;
  std::vector<std::vector<PipelineOutput>> expected;
  for (int s = 0; s < kStreams; ++s) {
    frames.push_back(stream_frames(s));
    expected.push_back(alone(frames.back()));
  }
  const PipelineModel<> model(h.database, h.limits);
  std::vector<std::vector<PipelineOutput>> got(kStreams);
  std::vector<std::thread> threads;
  for (int s = 0; s < kStreams; ++s)
    threads.emplace_back([&, s] {
      // built in the thread too: construction from a shared model is concurrent reading
      const auto su = static_cast<std::size_t>(s);
      Pipeline<> pipeline(model);
      got[su].reserve(frames[su].size());
      run(pipeline, frames[su], 0, frames[su].size(), got[su]);
    });
  for (std::thread& t : threads) t.join();
  int searched = 0;
  for (int s = 0; s < kStreams; ++s) {
    const auto su = static_cast<std::size_t>(s);
    INFO("stream " << s);
    CHECK(count_mismatches(got[su], expected[su]) == 0);
    for (const PipelineOutput& out : got[su]) searched += out.match_count > 0;
  }
  CHECK(searched > 0);  // the streams did search the shared index
}
