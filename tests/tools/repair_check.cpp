// posegraft-repair-check: posegraft-repair judged as a user runs it. A clip at --rate Hz
// (its converter's T-pose and blend kept, as a user's file has them) gets injected faults
// (eval::inject_faults); the faulty motion is written as BVH and the sensor states as
// STATES.csv (dropouts missing, inferred joints inferred), posegraft-repair repairs it with
// a database of the other subjects' clips, and the output is scored against the truth.
//
//   posegraft-repair-check --repair PATH --data DIR --clip NAME --work DIR [--rate HZ] [--seed N]
//                          [--max-duration S] [--check]
//
// Prints one line: faulty frames raw -> repaired mm, clean frames changed mm (mean, max).
// --check: exit 1 unless the repair beats the raw input on the faulty frames and changes the
// clean frames by at most 1 mm on average.
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/tools/metrics.hpp>
#include <posegraft/setup/io/bvh.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

using namespace posegraft;
namespace fs = std::filesystem;

namespace {

const char* const kUsage =
    "usage: posegraft-repair-check --repair PATH --data DIR --clip NAME --work DIR [--rate HZ] [--seed N]\n"
    "                              [--max-duration S] [--repair-option OPT]... [--check]\n";

struct Options {
  std::string repair, data, clip, work;
  std::string extra;  // --repair-option OPT (repeatable): passed on to posegraft-repair
  double rate_hz = 30.0, max_duration_s = 2.0;
  unsigned long long seed = 7;
  bool check = false;
};

int run(const Options& o) {
  const fs::path work(o.work), db = work / "db";
  fs::remove_all(work);
  fs::create_directories(db);
  // the database: every clip of --data but the held-out clip's subject (the name before '_')
  const std::string subject = o.clip.substr(0, o.clip.find('_'));
  for (const auto& e : fs::directory_iterator(o.data))
    if (e.path().extension() == ".bvh" && e.path().stem().string().rfind(subject + "_", 0) != 0) fs::copy_file(e.path(), db / e.path().filename());
  const io::BvhFile file = io::read_bvh((fs::path(o.data) / (o.clip + ".bvh")).string());
  const Motion motion = resample(file.motion, o.rate_hz);
  const int conversion = conversion_frames(motion);
  Motion truth = motion;
  truth.frames.erase(truth.frames.begin(), truth.frames.begin() + conversion);
  eval::FaultConfig faults;
  faults.max_duration_s = o.max_duration_s;
  faults.min_duration_s = std::min(faults.min_duration_s, o.max_duration_s);
  const eval::FaultedSequence in = eval::inject_faults(truth, faults, o.seed);
  Motion faulty = motion;
  faulty.frames.resize(static_cast<std::size_t>(conversion));
  for (const Frame& f : in.frames) faulty.frames.push_back(f.pose);
  faulty.frame_time_s = motion.frame_time_s;
  io::write_bvh((work / "in.bvh").string(), faulty, file.layout);
  {
    std::ofstream states(work / "states.csv");
    states << "frame,joint,state\n";
    for (std::size_t t = 0; t < in.frames.size(); ++t)
      for (int j = 0; j < motion.skeleton.joint_count(); ++j) {
        const JointState s = in.frames[t].state[static_cast<std::size_t>(j)];
        if (s != JointState::tracked)
          states << t + static_cast<std::size_t>(conversion) << "," << motion.skeleton.joint_name(j) << ","
                 << (s == JointState::missing ? "missing" : "inferred") << "\n";
      }
  }
  const std::string command = "\"" + o.repair + "\" --database \"" + db.string() + "\" --input \"" + (work / "in.bvh").string() +
                              "\" --states \"" + (work / "states.csv").string() + "\" --output \"" + (work / "out.bvh").string() + "\" --quiet" + o.extra;
  if (std::system(command.c_str()) != 0) throw Error(o.repair, 0, "posegraft-repair failed");
  const Motion out = io::read_bvh((work / "out.bvh").string()).motion;
  if (out.frame_count() != faulty.frame_count()) throw Error((work / "out.bvh").string(), 0, "frame count differs from the input's");
  double raw = 0, repaired = 0, clean = 0, worst = 0;
  long faulty_n = 0, clean_n = 0;
  const Skeleton& s = motion.skeleton;
  for (std::size_t t = 0; t < in.frames.size(); ++t) {
    bool bad = false;
    for (int j = 0; j < s.joint_count(); ++j) bad = bad || in.corrupted[t][static_cast<std::size_t>(j)];
    const Pose& tr = truth.frames[static_cast<std::size_t>(in.truth_frame[t])];
    const double e_out = 1000.0 * eval::mean_joint_position_error_m(s, out.frames[t + static_cast<std::size_t>(conversion)], tr);
    const double e_raw = 1000.0 * eval::mean_joint_position_error_m(s, in.frames[t].pose, tr);
    if (bad) {
      raw += e_raw;
      repaired += e_out;
      ++faulty_n;
    } else {
      clean += e_out;
      worst = std::max(worst, e_out);
      ++clean_n;
    }
  }
  raw /= std::max(1L, faulty_n);
  repaired /= std::max(1L, faulty_n);
  clean /= std::max(1L, clean_n);
  std::printf("%s at %.0f Hz (%d conversion frames): faulty frames %ld, raw %.2f -> repaired %.2f mm; clean frames %ld, changed %.2f mm (max %.1f)\n",
              o.clip.c_str(), o.rate_hz, conversion, faulty_n, raw, repaired, clean_n, clean, worst);
  return o.check && !(faulty_n > 0 && repaired < raw && clean <= 1.0) ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "posegraft-repair-check: %s: missing value\n%s", a.c_str(), kUsage);
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--repair") o.repair = value();
    else if (a == "--data") o.data = value();
    else if (a == "--clip") o.clip = value();
    else if (a == "--work") o.work = value();
    else if (a == "--rate") o.rate_hz = std::atof(value().c_str());
    else if (a == "--seed") o.seed = std::strtoull(value().c_str(), nullptr, 10);
    else if (a == "--max-duration") o.max_duration_s = std::atof(value().c_str());
    else if (a == "--check") o.check = true;
    else if (a == "--repair-option") o.extra += " " + value();
    else {
      std::fprintf(stderr, "posegraft-repair-check: unknown option '%s'\n%s", a.c_str(), kUsage);
      return 2;
    }
  }
  if (o.repair.empty() || o.data.empty() || o.clip.empty() || o.work.empty() || !(o.rate_hz >= 1.0 && o.rate_hz <= 1000.0) ||
      !(o.max_duration_s > 0.0)) {
    std::fprintf(stderr, "posegraft-repair-check: --repair, --data, --clip, --work are required; rate in 1..1000 Hz\n%s", kUsage);
    return 2;
  }
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-repair-check: %s\n", e.what());
    return 1;
  }
}
