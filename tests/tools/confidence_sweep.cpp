// posegraft-confidence-sweep: the confidence stage's two acceptance measurements -- false
// flags per clean CMU file (data defects aside) and recall of injected faults -- at any
// operating point, with exactly the protocols of tests/test_joint_confidence.cpp
// (docs/confidence.md, "What 0.5 % on every file would cost").
//
//   posegraft-confidence-sweep [--data DIR] [--seed N] [NAME VALUE]...
//
// NAME: jump_latch_max_s, flip_memory_s, frozen_s, interference_enter_m (the exit threshold follows
// at 2/3, as in the defaults), continuity_hold_s, speed_max_rad_s, accel_max_rad_s2,
// learn_margin_deg, learn_percentile. Prints one line: all files' false flags, the files
// above 0.5 %, overall recall and recall per fault type.
#include "confidence_data.hpp"

#include <cstdio>
#include <cstdlib>
#include <string>

using namespace posegraft;
using namespace confidence_test;

namespace {

[[noreturn]] void usage(const std::string& problem) {
  std::fprintf(stderr,
               "posegraft-confidence-sweep: %s\nusage: posegraft-confidence-sweep [--data DIR] [--seed N] [NAME VALUE]...\n"
               "NAME: jump_latch_max_s flip_memory_s frozen_s interference_enter_m continuity_hold_s speed_max_rad_s accel_max_rad_s2 "
               "learn_margin_deg learn_percentile\n",
               problem.c_str());
  std::exit(2);
}

double number(const std::string& name, const char* text) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v) || v < 0.0) usage("'" + name + "' needs a finite number >= 0, got '" + text + "'");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir = shared_cmu_dir();
  OperatingPoint op;
  for (int i = 1; i < argc; i += 2) {
    const std::string name = argv[i];
    if (i + 1 >= argc) usage("'" + name + "' needs a value");
    const char* text = argv[i + 1];
    ConfidenceConfig& c = op.confidence;
    if (name == "--data") {
      dir = text;
    } else if (name == "--seed") {
      op.seed = static_cast<std::uint64_t>(number(name, text));
    } else {
      const double v = number(name, text);
      if (name == "jump_latch_max_s") c.jump_latch_max_s = static_cast<float>(v);
      else if (name == "flip_memory_s") c.flip_memory_s = static_cast<float>(v);
      else if (name == "frozen_s") c.frozen_s = static_cast<float>(v);
      else if (name == "interference_enter_m") c.interference_enter_m = static_cast<float>(v), c.interference_exit_m = static_cast<float>(v * 2.0 / 3.0);
      else if (name == "continuity_hold_s") c.continuity_hold_s = static_cast<float>(v);
      else if (name == "speed_max_rad_s") c.speed_max_rad_s = static_cast<float>(v);
      else if (name == "accel_max_rad_s2") c.accel_max_rad_s2 = static_cast<float>(v);
      else if (name == "learn_margin_deg") op.learn.margin_rad = static_cast<float>(v * math::kPiD / 180.0);
      else if (name == "learn_percentile") op.learn.percentile = v;
      else usage("unknown setting '" + name + "'");
    }
  }
  const std::vector<std::string> files = bvh_files(dir);
  if (files.empty()) usage("no .bvh files in '" + dir + "'");

  const std::map<std::string, CleanFigures> clean = clean_figures(files, op);
  long evaluated = 0, flagged = 0;
  int over = 0;
  std::string above;
  for (const auto& [file, f] : clean) {
    evaluated += f.evaluated;
    flagged += f.flagged;
    if (f.percent() > 0.5) {
      ++over;
      char b[64];
      std::snprintf(b, sizeof b, " %s %.2f", file.c_str(), f.percent());
      above += b;
    }
  }
  const Recall r = fault_recall(files, op);
  std::string per_type;
  for (int k = 0; k < eval::kFaultTypeCount; ++k) {
    char b[64];
    std::snprintf(b, sizeof b, " %s %.3f", eval::to_string(static_cast<eval::FaultType>(k)), r.of(k));
    per_type += b;
  }
  std::printf("clean %.3f %%, %d of %zu files above 0.5 %%:%s | recall %.3f:%s\n", percent_of(flagged, evaluated), over, files.size(),
              above.c_str(), r.overall(), per_type.c_str());
  return 0;
}
