// Pipeline<Components>: each stage replaced alone (docs/api.md, "Replacing a stage").
// A stage type that only wraps the default one must give the default pipeline's
// outputs bit for bit, and the pipeline must call the user's stage, not the default.
// Limits is no stage but the type two stages read: it is replaced together with them.
//
// Protocol: the held-out clip of tests/pipeline_pool.hpp with one fault sequence
// (eval::inject_faults, seed 3), the first 120 frames.
#include <posegraft/runtime/pipeline.hpp>
#include <posegraft/tools/fault_injector.hpp>

#include "pipeline_pool.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

using namespace posegraft;

namespace {

constexpr std::size_t kFrames = 120;

const pipeline_pool::HeldOut& held_out() {
  static const pipeline_pool::HeldOut h = pipeline_pool::make_held_out(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu", "07_12");
  return h;
}

const std::vector<Frame>& frames() {
  static const std::vector<Frame> f = [] {
    eval::FaultConfig faults;
    faults.events_per_second = 1.5;
    std::vector<Frame> out = eval::inject_faults(held_out().truth, faults, 3u).frames;
    if (out.size() > kFrames) out.resize(kFrames);
    return out;
  }();
  return f;
}

/// The exact search on every frame, so that a brute-force solver must agree.
PipelineConfig exact_config() {
  PipelineConfig c;
  c.search_work_limit = 0;
  return c;
}

bool same_output(const PipelineOutput& a, const PipelineOutput& b) {
  const std::size_t n = static_cast<std::size_t>(a.pose.joint_count);
  return a.pose.joint_count == b.pose.joint_count &&
         std::memcmp(a.pose.local_rotations.data(), b.pose.local_rotations.data(), n * sizeof(glm::quat)) == 0 &&
         std::memcmp(&a.pose.root_translation_m, &b.pose.root_translation_m, sizeof(glm::vec3)) == 0 &&
         a.labels.label == b.labels.label && a.replaced == b.replaced && a.match_count == b.match_count &&
         a.candidate_used == b.candidate_used && a.from_history == b.from_history;
}

template <class Components>
std::vector<PipelineOutput> run(Pipeline<Components>& pipeline) {
  std::vector<PipelineOutput> out;
  for (const Frame& f : frames()) out.push_back(pipeline.process(f));
  return out;
}

template <class Components, class Limits>
std::vector<PipelineOutput> run_with(Limits limits) {
  Pipeline<Components> pipeline(held_out().database, std::move(limits), exact_config());
  return run(pipeline);
}

int mismatches(const std::vector<PipelineOutput>& got, const std::vector<PipelineOutput>& expected) {
  if (got.size() != expected.size()) return -1;
  int bad = 0;
  for (std::size_t f = 0; f < got.size(); ++f) bad += !same_output(got[f], expected[f]);
  return bad;
}

const std::vector<PipelineOutput>& reference() {
  static const std::vector<PipelineOutput> r = run_with<DefaultComponents>(held_out().limits);
  return r;
}

// --- stage 1 alone ---------------------------------------------------------------
struct CountingConfidence : JointConfidence<LimitTable> {
  using JointConfidence::JointConfidence;
  int calls = 0;
  void evaluate(const Frame& frame, ConfidenceLabels& out) noexcept {
    ++calls;
    JointConfidence::evaluate(frame, out);
  }
};
struct WithConfidence : DefaultComponents {
  using Confidence = CountingConfidence;
};

/// Stage 1 that also reports one joint missing in every frame.
struct OneJointMissing : JointConfidence<LimitTable> {
  using JointConfidence::JointConfidence;
  static constexpr int kJoint = 5;
  void evaluate(const Frame& frame, ConfidenceLabels& out) noexcept {
    JointConfidence::evaluate(frame, out);
    out.label[kJoint] = Label::missing;
    out.decided_by[kJoint] = Cue::sensor;
  }
};
struct WithMissingJoint : DefaultComponents {
  using Confidence = OneJointMissing;
};

// --- stage 2 alone ---------------------------------------------------------------
struct WithBruteForce : DefaultComponents {
  using Solver = ReplacementSolver<BruteForceSearch>;
};

// --- stage 3 alone ---------------------------------------------------------------
struct CountingIntegrator : Integrator<LimitTable, CapsuleBody> {
  using Integrator::Integrator;
  static inline int calls = 0;  // the pipeline's integrator is private: counted here
  int integrate(const IntegratorInput& in, Pose& out, std::array<float, kMaxJoints>& shown_weight) noexcept {
    ++calls;
    return Integrator::integrate(in, out, shown_weight);
  }
};
struct WithIntegrator : DefaultComponents {
  using Integrator = CountingIntegrator;
};

// --- Limits, with the two stages that read it ------------------------------------
struct OwnLimits : LimitTable {
  explicit OwnLimits(LimitTable table) : LimitTable(std::move(table)) {}
};
struct WithLimits : DefaultComponents {
  using Limits = OwnLimits;
  using Confidence = JointConfidence<OwnLimits>;
  using Integrator = posegraft::Integrator<OwnLimits, CapsuleBody>;
};

}  // namespace

TEST_CASE("The confidence stage replaced alone runs in place of the default", "[components]") {
  Pipeline<WithConfidence> pipeline(held_out().database, held_out().limits, exact_config());
  const std::vector<PipelineOutput> got = run(pipeline);
  CHECK(pipeline.confidence().calls == static_cast<int>(frames().size()));
  CHECK(mismatches(got, reference()) == 0);

  // Its labels are the ones the pipeline acts on.
  Pipeline<WithMissingJoint> forced(held_out().database, held_out().limits, exact_config());
  const std::vector<PipelineOutput> out = run(forced);
  int replaced = 0;
  for (const PipelineOutput& o : out) {
    CHECK(o.labels.label[OneJointMissing::kJoint] == Label::missing);
    replaced += o.replaced[OneJointMissing::kJoint];
  }
  CHECK(replaced == static_cast<int>(out.size()));
}

TEST_CASE("The solver replaced alone (brute force) gives the exact default's outputs", "[components]") {
  Pipeline<WithBruteForce> pipeline(held_out().database, held_out().limits, exact_config());
  CHECK(std::string(pipeline.model().search()->name()) == BruteForceSearch(held_out().database).name());
  CHECK(mismatches(run(pipeline), reference()) == 0);
}

TEST_CASE("The integrator replaced alone runs in place of the default", "[components]") {
  Pipeline<WithIntegrator> pipeline(held_out().database, held_out().limits, exact_config());
  CountingIntegrator::calls = 0;
  const std::vector<PipelineOutput> got = run(pipeline);
  CHECK(CountingIntegrator::calls == static_cast<int>(frames().size()));
  CHECK(mismatches(got, reference()) == 0);
}

TEST_CASE("Limits replaced with the stages that read them", "[components]") {
  CHECK(mismatches(run_with<WithLimits>(OwnLimits(held_out().limits)), reference()) == 0);
  static_assert(std::is_same_v<PipelineModel<WithLimits>::Limits, OwnLimits>);
}
