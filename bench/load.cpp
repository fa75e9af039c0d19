// posegraft-bench-load: PoseDatabase::load of a cache file, timed inside the process,
// and one pass over every feature row afterwards (what a search may touch), so that a
// whole-process measurement (/usr/bin/time -v) shows the load's time and memory.
//
//   posegraft-bench-load CACHE.pgdb
//
// Prints: samples, bytes held (PoseDatabase::memory_bytes), load seconds, the pass's
// seconds, peak RSS (getrusage). docs/benchmarks.md#loading has the figures.
#include <posegraft/setup/pose_database.hpp>

#include <chrono>
#include <cstdio>
#include <exception>

#include <sys/resource.h>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: posegraft-bench-load CACHE.pgdb\n");
    return 2;
  }
  try {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    const posegraft::PoseDatabase db = posegraft::PoseDatabase::load(argv[1]);
    const auto t1 = clock::now();
    double sum = 0.0;  // every row once, as a search might
    const std::size_t floats = static_cast<std::size_t>(db.sample_count()) * static_cast<std::size_t>(db.feature_stride());
    for (std::size_t i = 0; i < floats; i += 16) sum += db.features()[i];
    const auto t2 = clock::now();
    rusage usage{};
    getrusage(RUSAGE_SELF, &usage);
    std::printf("samples %d, bytes held %.1f MB, load %.3f s, pass over the rows %.3f s (sum %g), peak RSS %.1f MB\n",
                db.sample_count(), static_cast<double>(db.memory_bytes()) / 1e6,
                std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count(), sum,
                static_cast<double>(usage.ru_maxrss) / 1024.0);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-bench-load: %s\n", e.what());
    return 1;
  }
}
