// posegraft-pipeline-pool: the pooled-faults figure of tests/test_pipeline.cpp ("Injected
// faults are repaired to at most 40% of the raw error") for any seed base and number of
// draws, with exactly the test's protocol (tests/pipeline_pool.hpp; docs/pipeline.md, "How
// well it repairs").
//
//   posegraft-pipeline-pool [--data DIR] [--seed-base N] [--draws K] [--search-work-limit W] [--per-clip] [--by-fault-type]
//
// Defaults: the project's sample clips, seed base 20261213, 8 draws (the test's pool), the
// default PipelineConfig (--search-work-limit sets PipelineConfig::search_work_limit; the
// line then starts with it, or with "exact search" for 0).
// Prints one line (and first, with --per-clip one line per held-out clip, with
// --by-fault-type one line per fault type); the line ends with
// the same figures without the frames whose truth lies in a defect of the raw CMU data
// (tests/pipeline_pool.hpp).
#include "pipeline_pool.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {

[[noreturn]] void usage(const std::string& problem) {
  std::fprintf(stderr,
               "posegraft-pipeline-pool: %s\nusage: posegraft-pipeline-pool [--data DIR] [--seed-base N] [--draws K] [--search-work-limit W] [--per-clip] [--by-fault-type]\n",
               problem.c_str());
  std::exit(2);
}

unsigned long long integer(const std::string& name, const char* text, unsigned long long lo, unsigned long long hi) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (end == text || *end != '\0' || errno != 0 || text[0] == '-' || v < lo || v > hi)
    usage(name + " needs an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" + text + "'");
  return v;
}

}  // namespace

int main(int argc, char** argv) try {
  std::string dir = std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu";
  unsigned long long seed_base = 20261213;
  int draws = 8;
  bool per_clip = false, by_fault_type = false;
  posegraft::PipelineConfig config;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--per-clip") {
      per_clip = true;
      continue;
    }
    if (a == "--by-fault-type") {
      by_fault_type = true;
      continue;
    }
    if (i + 1 >= argc) usage(a == "--data" || a == "--seed-base" || a == "--draws" || a == "--search-work-limit" ? a + ": missing value" : "unknown option '" + a + "'");
    if (a == "--data") dir = argv[++i];
    else if (a == "--seed-base") seed_base = integer(a, argv[++i], 0, 1ull << 62);
    else if (a == "--draws") draws = static_cast<int>(integer(a, argv[++i], 1, 1000));
    else if (a == "--search-work-limit") config.search_work_limit = static_cast<long long>(integer(a, argv[++i], 0, 1ull << 62));
    else usage("unknown option '" + a + "'");
  }
  if (test_support::sorted_files(dir, ".bvh").size() < 2) usage("--data " + dir + ": needs at least two *.bvh files");
  const pipeline_pool::Pool pool = pipeline_pool::run_pool(dir, seed_base, draws, config);
  if (per_clip)
    for (const pipeline_pool::Sums& c : pool.clips)
      std::printf("%s: faulty frames %lld, raw %.2f mm, repaired %.2f mm; clean frames %lld, changed %.2f mm; in a data defect %lld frames, "
                  "outside: repaired %.2f of raw %.2f mm\n",
                  c.clip.c_str(), c.faulty_frames, c.raw_mm(), c.repaired_mm(), c.clean_frames, c.clean_mm(), c.defect_frames,
                  c.outside_defects.repaired_mm(), c.outside_defects.raw_mm());
  const pipeline_pool::Sums& s = pool.all;
  if (s.faulty_frames == 0) usage("no faulty frames in the pool");
  if (by_fault_type)
    for (int t = 0; t < posegraft::eval::kFaultTypeCount; ++t) {
      const pipeline_pool::TypeFigures& f = pool.by_type[static_cast<std::size_t>(t)];
      if (f.all.faulty_frames == 0) continue;
      const pipeline_pool::Figures& o = f.outside_defects;
      std::printf("%s: faulty frames %lld, raw %.2f mm, repaired %.2f mm (%.1f %% of raw, %.1f %% of the pool's repaired error), "
                  "corrupted joint-frames detected %.3f; outside the data defects: %lld frames, %.1f %% of raw; "
                  "frames with a corrupted joint not detected: %lld, %.1f %% of the type's repaired error\n",
                  posegraft::eval::to_string(static_cast<posegraft::eval::FaultType>(t)), f.all.faulty_frames, f.all.raw_mm(),
                  f.all.repaired_mm(), 100.0 * f.all.repaired / f.all.raw, 100.0 * f.all.repaired / s.repaired, f.recall(),
                  o.faulty_frames, o.raw > 0 ? 100.0 * o.repaired / o.raw : 0.0, f.undetected.faulty_frames,
                  f.all.repaired > 0 ? 100.0 * f.undetected.repaired / f.all.repaired : 0.0);
    }
  if (config.search_work_limit == 0) std::printf("exact search: ");
  else if (config.search_work_limit != posegraft::PipelineConfig{}.search_work_limit) std::printf("search work limit %lld: ", config.search_work_limit);
  std::printf("seed base %llu, %d draws per clip: faulty frames %lld, raw %.3f mm, repaired %.3f mm (%.2f %% of raw); clean frames %lld, changed %.3f mm",
              seed_base, draws, s.faulty_frames, s.raw_mm(), s.repaired_mm(), 100.0 * s.repaired_mm() / s.raw_mm(), s.clean_frames,
              s.clean_mm());
  const pipeline_pool::Figures& o = s.outside_defects;
  if (o.faulty_frames > 0)
    std::printf("; without the %lld frames whose truth lies in a data defect: faulty frames %lld, raw %.3f mm, repaired %.3f mm (%.2f %% of raw); clean frames %lld, changed %.3f mm",
                s.defect_frames, o.faulty_frames, o.raw_mm(), o.repaired_mm(), 100.0 * o.repaired_mm() / o.raw_mm(), o.clean_frames, o.clean_mm());
  std::printf("\n");
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "posegraft-pipeline-pool: %s\n", e.what());
  return 1;
}
