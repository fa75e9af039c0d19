// posegraft-bench-confidence: per-frame cost of JointConfidence::evaluate().
//
//   posegraft-bench-confidence [--reps R] [--json]
//
// Two skeletons: the 25-joint Kinect v2 layout (a synthetic minute of motion with the
// fault injector's faults, so that every cue's code path runs) and the 43-joint CMU BVH
// skeleton (the sample clip 13_26, 25 s at 30 fps, with faults). Each frame's evaluate()
// is timed on its own (steady_clock); the sequence is run R times (default 20) with a
// reset() in between. Reported: median and 99th percentile microseconds per frame over
// all timed frames, and the same for a baseline measured in the same run on the same
// frames: forward kinematics alone (which evaluate() also does, for the capsule body).
// The ratio median(evaluate) / median(FK) says what the cues cost beyond FK.
// Nothing is asserted: benchmarks print figures (docs/confidence.md has them).
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/joint_confidence.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>
#include <posegraft/tools/fault_injector.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

using namespace posegraft;
using Clock = std::chrono::steady_clock;

namespace {

std::string cpu_model() {
  std::ifstream f("/proc/cpuinfo");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown CPU";
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size() - 1)))];
}

Motion synthetic(const Skeleton& s, int frames) {
  // arms swinging, elbows and knees flexing (as in the tests' synthetic motion)
  const LimitTable lim = LimitTable::defaults_for(s);
  Motion m;
  m.skeleton = s;
  m.frame_time_s = 1.0 / 30.0;
  for (int f = 0; f < frames; ++f) {
    const double t = f / 30.0;
    Pose p(s.joint_count());
    p.local_rotations[0] = math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), static_cast<float>(0.3 * std::sin(0.4 * t)));
    for (const eval::Limb& limb : eval::find_limbs(s)) {
      const float w = static_cast<float>(std::sin(2.0 * t + (limb.left ? 0.0 : 3.14159)));
      for (std::size_t k = 0; k < limb.chain.size(); ++k) {
        const int j = limb.chain[k];
        const JointLimit& l = lim.limit(j);
        float x = 0.15f * w;
        if (l.kind == LimitKind::hinge) x = limb.leg ? 0.35f + 0.25f * w : 0.6f + 0.3f * w;
        else if (k == 0 && !limb.leg) x = -1.05f - 0.15f * w;
        p.local_rotations[static_cast<std::size_t>(j)] = math::from_axis_angle(l.reference, x);
      }
    }
    m.frames.push_back(p);
  }
  return m;
}

struct Result {
  std::string name;
  int joints = 0;
  long frames = 0;
  double median_us = 0, p99_us = 0, fk_median_us = 0, fk_p99_us = 0;
};

Result measure(const std::string& name, const Motion& truth, int reps) {
  const eval::FaultedSequence fs = eval::inject_faults(truth, eval::FaultConfig(), 1);
  const Skeleton& s = truth.skeleton;
  LearnOptions lo;
  lo.widen_only = true;
  const LimitTable limits = LimitTable::learn(s, {truth}, LimitTable::defaults_for(s), lo);
  JointConfidence<> jc(s, limits);
  ConfidenceLabels labels;
  GlobalPose global;
  std::vector<double> t_eval, t_fk;
  t_eval.reserve(fs.frames.size() * static_cast<std::size_t>(reps));
  t_fk.reserve(fs.frames.size() * static_cast<std::size_t>(reps));
  long sink = 0;
  for (int r = 0; r < reps + 1; ++r) {  // the first repetition warms the caches, not timed
    jc.reset();
    for (const Frame& f : fs.frames) {
      const auto a = Clock::now();
      jc.evaluate(f, labels);
      const auto b = Clock::now();
      forward_kinematics(s, f.pose, global);
      const auto c = Clock::now();
      sink += labels.label[1] != Label::confident;
      sink += global.positions_m[1].y > 100.f;
      if (r > 0) {
        t_eval.push_back(std::chrono::duration<double, std::micro>(b - a).count());
        t_fk.push_back(std::chrono::duration<double, std::micro>(c - b).count());
      }
    }
  }
  if (sink < 0) std::printf("impossible\n");
  Result res;
  res.name = name;
  res.joints = s.joint_count();
  res.frames = static_cast<long>(t_eval.size());
  res.median_us = percentile(t_eval, 0.5);
  res.p99_us = percentile(t_eval, 0.99);
  res.fk_median_us = percentile(t_fk, 0.5);
  res.fk_p99_us = percentile(t_fk, 0.99);
  return res;
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 20;
  bool json = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--reps") && i + 1 < argc) reps = std::max(1, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--json")) json = true;
    else {
      std::fprintf(stderr, "usage: posegraft-bench-confidence [--reps R] [--json]\n");
      return 2;
    }
  }
  std::vector<Result> results;
  results.push_back(measure("kinect_v2 (synthetic, faults)", synthetic(layouts::kinect_v2(), 1800), reps));
  try {
    Motion cmu = io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/13_26.bvh").motion;
    cmu.frames.erase(cmu.frames.begin(), cmu.frames.begin() + kCmuConversionFrames);
    results.push_back(measure("cmu_bvh 13_26 (faults)", resample(cmu, 30.0), reps));
  } catch (const Error& e) {
    std::fprintf(stderr, "CMU sample clip not available: %s\n", e.what());
  }
  if (!json) {
    std::printf("posegraft-bench-confidence on %s, %d repetitions\n", cpu_model().c_str(), reps);
    std::printf("%-32s %6s %8s %12s %10s %12s %10s %8s\n", "sequence", "joints", "frames", "median_us", "p99_us", "fk_median_us", "fk_p99_us", "ratio");
  }
  for (const Result& r : results) {
    const double ratio = r.fk_median_us > 0 ? r.median_us / r.fk_median_us : 0.0;
    if (json)
      std::printf("{\"sequence\":\"%s\",\"joints\":%d,\"frames\":%ld,\"median_us\":%.3f,\"p99_us\":%.3f,\"fk_median_us\":%.3f,\"fk_p99_us\":%.3f,\"ratio\":%.2f}\n",
                  r.name.c_str(), r.joints, r.frames, r.median_us, r.p99_us, r.fk_median_us, r.fk_p99_us, ratio);
    else
      std::printf("%-32s %6d %8ld %12.3f %10.3f %12.3f %10.3f %8.1f\n", r.name.c_str(), r.joints, r.frames, r.median_us, r.p99_us, r.fk_median_us,
                  r.fk_p99_us, ratio);
  }
  return 0;
}
