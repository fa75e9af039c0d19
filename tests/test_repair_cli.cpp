// posegraft-repair: the relied-upon command-line contract (docs/pipeline.md).
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/metrics.hpp>
#include <posegraft/tools/states_csv.hpp>
#include <posegraft/runtime/limbs.hpp>

#include "rig_test_support.hpp"
#include "test_support.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include <csignal>
#include <sys/inotify.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace posegraft;

namespace {

struct Run {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Workspace {
  fs::path dir;
  fs::path db;
  fs::path input;
  Workspace() {
    dir = fs::temp_directory_path() / ("posegraft-cli-" + std::to_string(std::rand()) + "-" +
                                       std::to_string(reinterpret_cast<std::uintptr_t>(this)));
    fs::remove_all(dir);
    db = dir / "db";
    fs::create_directories(db);
    const fs::path sample = fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu";
    for (const char* f : {"09_01.bvh", "09_05.bvh", "07_12.bvh", "13_11.bvh"}) fs::copy_file(sample / f, db / f);
    input = dir / "input.bvh";
    fs::copy_file(sample / "07_01.bvh", input);
  }
  ~Workspace() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
  Run run(const std::string& args) const {
    Run r;
    const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
    const std::string cmd = std::string("\"") + POSEGRAFT_TOOLS_DIR + "/posegraft-repair\" " + args + " >\"" +
                            out.string() + "\" 2>\"" + err.string() + "\"";
    const int status = std::system(cmd.c_str());
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }
  /// Starts the tool in a child process (stdout and stderr to files, as run() does),
  /// with a file-size limit of `file_size_limit` bytes when > 0; returns its pid.
  pid_t start(const std::string& args, long long file_size_limit = 0) const {
    const std::string cmd = std::string("exec \"") + POSEGRAFT_TOOLS_DIR + "/posegraft-repair\" " + args + " >\"" +
                            (dir / "stdout.txt").string() + "\" 2>\"" + (dir / "stderr.txt").string() + "\"";
    const pid_t pid = ::fork();
    if (pid == 0) {
      std::signal(SIGTERM, SIG_DFL);  // Catch2's handlers are not the tool's
      std::signal(SIGINT, SIG_DFL);
      if (file_size_limit > 0) {
        const rlimit limit{static_cast<rlim_t>(file_size_limit), static_cast<rlim_t>(file_size_limit)};
        ::setrlimit(RLIMIT_FSIZE, &limit);
      }
      ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    return pid;
  }
  /// Waits for a child of start(): its wait status; `r` gets its exit code and output.
  int wait(pid_t pid, Run& r) const {
    int status = 0;
    ::waitpid(pid, &status, 0);
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(dir / "stdout.txt");
    r.err = slurp(dir / "stderr.txt");
    return status;
  }
  std::string base() const { return "--database \"" + db.string() + "\" --input \"" + input.string() + "\""; }
  void write(const fs::path& p, const std::string& text) const {
    std::ofstream o(p, std::ios::binary);
    o << text;
  }
  /// `edited` (the input with a fault put in) repaired with `option_a` and with
  /// `option_b`; both must succeed. Returns the two repaired motions.
  std::pair<Motion, Motion> repair_two_ways(const io::BvhFile& edited, const std::string& option_a,
                                            const std::string& option_b) const {
    const fs::path in = dir / "edited.bvh", a = dir / "a.bvh", b = dir / "b.bvh";
    io::write_bvh(in.string(), edited.motion, edited.layout);
    const std::string args = "--database \"" + db.string() + "\" --input \"" + in.string() + "\"";
    const Run def = run(args + " --output \"" + a.string() + "\" " + option_a);
    const Run other = run(args + " --output \"" + b.string() + "\" " + option_b);
    INFO(def.err << other.err);
    REQUIRE(def.exit_code == 0);
    REQUIRE(other.exit_code == 0);
    return {io::read_bvh(a.string()).motion, io::read_bvh(b.string()).motion};
  }
  /// The same with the default options and with `option`.
  std::pair<Motion, Motion> repair_with_and_without(const io::BvhFile& edited, const std::string& option) const {
    return repair_two_ways(edited, "", option);
  }
};

/// Mean joint position error (mm) of `m` against `truth` over frames [first, last).
double mean_error_mm(const Skeleton& s, const Motion& m, const Motion& truth, int first, int last) {
  double sum = 0.0;
  for (int f = first; f < last; ++f)
    sum += eval::mean_joint_position_error_m(s, m.frames[static_cast<std::size_t>(f)], truth.frames[static_cast<std::size_t>(f)]);
  return 1000.0 * sum / (last - first);
}

/// Joint `joint` of frames [first, first + count) bent 25-45 degrees backwards about its
/// hinge axis (LimitTable::defaults_for), moving (a joint held still while the body moves
/// would read frozen).
void bend_backwards(Motion& m, int joint, int first, int count) {
  const glm::vec3 hinge_axis = LimitTable::defaults_for(m.skeleton).limit(joint).reference;
  for (int f = first; f < first + count; ++f)
    m.frames[static_cast<std::size_t>(f)].local_rotations[static_cast<std::size_t>(joint)] =
        math::from_axis_angle(hinge_axis, -(35.f + 10.f * std::sin(static_cast<float>(f - first) * 0.105f)) * math::kPi / 180.f);
}

/// mean_error_mm of the edited input and of the two repairs (default, with an option).
struct ThreeErrors {
  double input, with_default, with_option;
};
ThreeErrors three_errors_mm(const Skeleton& s, const Motion& input, const std::pair<Motion, Motion>& repairs, const Motion& truth,
                            int first, int last) {
  return {mean_error_mm(s, input, truth, first, last), mean_error_mm(s, repairs.first, truth, first, last),
          mean_error_mm(s, repairs.second, truth, first, last)};
}

int line_count(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

}  // namespace

TEST_CASE("posegraft-repair writes the repaired motion and the labels", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh", labels = w.dir / "labels.csv", html = w.dir / "player.html";
  const Run r = w.run(w.base() + " --output \"" + out.string() + "\" --labels \"" + labels.string() + "\" --html \"" +
                      html.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.empty());
  // One-line summary: frames, flagged per cue, replaced joint-frames, time per frame.
  CHECK(line_count(r.out) == 1);
  CHECK_THAT(r.out, Catch::Contains("317 frames") && Catch::Contains("continuity") &&
                        Catch::Contains("range_of_motion") && Catch::Contains("interference") &&
                        Catch::Contains("hierarchy") && Catch::Contains("replaced joint-frames") &&
                        Catch::Contains("us/frame"));

  const io::BvhFile in = io::read_bvh(w.input.string());
  const io::BvhFile rep = io::read_bvh(out.string());
  // Same hierarchy (names, parents, offsets, channels), frame count and frame time.
  REQUIRE(rep.motion.skeleton.joint_count() == in.motion.skeleton.joint_count());
  for (int j = 0; j < in.motion.skeleton.joint_count(); ++j) {
    CHECK(rep.motion.skeleton.joint_name(j) == in.motion.skeleton.joint_name(j));
    CHECK(rep.motion.skeleton.parent(j) == in.motion.skeleton.parent(j));
    CHECK(glm::length(rep.motion.skeleton.offset(j) - in.motion.skeleton.offset(j)) < 1e-6f);
    CHECK(rep.layout.channels[static_cast<std::size_t>(j)] == in.layout.channels[static_cast<std::size_t>(j)]);
  }
  CHECK(rep.motion.frame_count() == in.motion.frame_count());
  CHECK(rep.motion.frame_time_s == Approx(in.motion.frame_time_s).epsilon(1e-9));
  // Root translation kept.
  for (int f = 0; f < in.motion.frame_count(); ++f)
    CHECK(glm::length(rep.motion.frames[static_cast<std::size_t>(f)].root_translation_m -
                      in.motion.frames[static_cast<std::size_t>(f)].root_translation_m) < 1e-6f);

  // Labels: header, one row per frame per joint with rotation channels, known words.
  const std::string text = slurp(labels);
  std::istringstream lines(text);
  std::string line;
  std::getline(lines, line);
  CHECK(line == "frame,joint,label");
  int rows = 0;
  while (std::getline(lines, line)) {
    ++rows;
    const std::string label = line.substr(line.rfind(',') + 1);
    CHECK((label == "confident" || label == "low" || label == "missing"));
  }
  CHECK(rows == in.motion.frame_count() * in.motion.skeleton.joint_count());  // every CMU joint rotates

  // --html: the self-contained player page of the run (docs/viewer.md).
  const std::string page = slurp(html);
  CHECK_THAT(page, Catch::StartsWith("<!DOCTYPE html>") && Catch::Contains("input.bvh repaired by posegraft"));
  CHECK_THAT(page, !Catch::Contains("http://") && !Catch::Contains("https://"));
}

TEST_CASE("posegraft-repair: a limb written in the other roll convention is found and said", "[cli]") {
  // The input's left arm turned into the other convention (limb_conventions.hpp: upper arm
  // rolled by half a turn, the elbow bent the other way; every joint centre as before): the
  // summary names the elbow whose limb the stream follows in it, and a clean clip still comes
  // out where it went in. The input as it is names none.
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const Skeleton& s = in.motion.skeleton;
  const int hinge = s.index_of("lForeArm");
  bool found = false;
  for (const LimbTurn& t : find_limb_turns(s))
    if (t.hinge == hinge) {
      for (Pose& p : in.motion.frames) turn_limb(t, p);
      found = true;
    }
  REQUIRE(found);
  const fs::path turned = w.dir / "turned.bvh", out = w.dir / "out.bvh";
  io::write_bvh(turned.string(), in.motion, in.layout);
  const Run plain = w.run(w.base() + " --output \"" + out.string() + "\"");
  REQUIRE(plain.exit_code == 0);
  CHECK_THAT(plain.out, !Catch::Contains("other roll convention"));
  const Run r = w.run("--database \"" + w.db.string() + "\" --input \"" + turned.string() + "\" --output \"" + out.string() + "\"");
  INFO(r.err << r.out);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("limbs written in the other roll convention") && Catch::Contains("lForeArm") &&
                        !Catch::Contains("rForeArm"));
  const io::BvhFile rep = io::read_bvh(out.string());
  REQUIRE(rep.motion.frame_count() == in.motion.frame_count());
  CHECK(mean_error_mm(s, rep.motion, in.motion, 0, rep.motion.frame_count()) < 1.0);
}

TEST_CASE("posegraft-repair: a clean clip comes out as it went in; its T-pose and blend pass through with the input's states", "[cli]") {
  // 07_01 at its own 120 fps, no fault: the conversion's T-pose and blend (frames 0-4) are
  // passed through and kept out of the stream and the database; the motion after them is
  // left as measured (before: 27 mm off over the first second, the pipeline taking the
  // T-pose for motion). Their labels are the input's states (no row: tracked, confident):
  // before, every joint there was labelled missing, a flag on frames nothing had judged.
  Workspace w;
  const fs::path out = w.dir / "out.bvh", labels = w.dir / "labels.csv", states = w.dir / "states.csv";
  w.write(states, "frame,joint,state\n2,lShin,missing\n3,rHand,inferred\n");
  const Run r = w.run(w.base() + " --output \"" + out.string() + "\" --labels \"" + labels.string() + "\" --states \"" +
                      states.string() + "\"");
  INFO(r.err << r.out);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("leading conversion frames (T-pose and blend) passed through unrepaired 5"));
  const io::BvhFile in = io::read_bvh(w.input.string());
  const io::BvhFile rep = io::read_bvh(out.string());
  REQUIRE(rep.motion.frame_count() == in.motion.frame_count());
  const Skeleton& s = in.motion.skeleton;
  for (int f = 0; f < 5; ++f) CHECK(mean_error_mm(s, rep.motion, in.motion, f, f + 1) < 0.01);
  const int second = static_cast<int>(std::lround(1.0 / in.motion.frame_time_s));
  CHECK(mean_error_mm(s, rep.motion, in.motion, 5, second) < 1.0);
  CHECK(mean_error_mm(s, rep.motion, in.motion, 5, in.motion.frame_count()) < 1.0);
  std::istringstream lines(slurp(labels));
  std::string line;
  std::getline(lines, line);
  while (std::getline(lines, line)) {
    const int frame = std::stoi(line.substr(0, line.find(',')));
    const std::string label = line.substr(line.rfind(',') + 1);
    if (frame >= 5) continue;
    INFO(line);
    const bool given_missing = line == "2,lShin,missing", given_inferred = line == "3,rHand,low";
    CHECK((label == "confident" || given_missing || given_inferred));
  }
  const std::string text = slurp(labels);
  CHECK_THAT(text, Catch::Contains("\n2,lShin,missing\n") && Catch::Contains("\n3,rHand,low\n") && Catch::Contains("\n4,lShin,confident\n"));
}

TEST_CASE("posegraft-repair --search-work-limit cuts the search and the summary says how often", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh";
  // the number after "searches cut by the work limit " in a summary line, -1 without it
  auto cut_count = [](const std::string& summary) {
    const std::string key = "searches cut by the work limit ";
    const std::size_t at = summary.find(key);
    return at == std::string::npos ? -1LL : std::stoll(summary.substr(at + key.size()));
  };
  // a clean clip needs no search: a knee bent backwards for 2 s makes the pipeline search
  io::BvhFile edited = io::read_bvh(w.input.string());
  bend_backwards(edited.motion, edited.motion.skeleton.index_of("lShin"), 60, 240);
  const fs::path faulty = w.dir / "faulty.bvh";
  io::write_bvh(faulty.string(), edited.motion, edited.layout);
  const std::string base = "--database \"" + w.db.string() + "\" --input \"" + faulty.string() + "\"";
  const Run exact = w.run(base + " --output \"" + out.string() + "\" --search-work-limit 0");
  REQUIRE(exact.exit_code == 0);
  CHECK_THAT(exact.out, !Catch::Contains("searches cut"));  // the exact search: nothing to report
  const Run bounded = w.run(base + " --output \"" + out.string() + "\"");  // the default: PipelineConfig's limit
  REQUIRE(bounded.exit_code == 0);
  CHECK(cut_count(bounded.out) >= 0);
  const Run cut = w.run(base + " --output \"" + out.string() + "\" --search-work-limit 1");
  INFO(cut.err);
  REQUIRE(cut.exit_code == 0);
  CHECK(line_count(cut.out) == 1);
  // one unit of work never proves an answer on this database: every search was cut
  CHECK(cut_count(cut.out) > 0);
  CHECK(cut_count(cut.out) >= cut_count(bounded.out));
  const io::BvhFile in = io::read_bvh(w.input.string()), rep = io::read_bvh(out.string());
  CHECK(rep.motion.frame_count() == in.motion.frame_count());
}

TEST_CASE("posegraft-repair --noisy-smoothing: a shaking joint from its own low-passed measurement or from the database", "[cli]") {
  // The input with a jitter burst on the left forearm: with the default the repaired
  // forearm is its own low-passed measurement, with --noisy-smoothing 0 it comes from
  // the database (here, with the subject's own walk in it, about as good: which source
  // is better on held-out clips is measured in tests/test_pipeline.cpp). The stream's
  // history is off in both runs: it holds the same walk's earlier steps, which come within
  // a degree of the low-passed forearm and would hide which source was taken.
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const int fore = in.motion.skeleton.index_of("lForeArm");
  REQUIRE(fore >= 0);
  const auto uf = static_cast<std::size_t>(fore);
  const Motion truth = in.motion;
  for (int f = 200; f < 240; ++f) {
    glm::quat& q = in.motion.frames[static_cast<std::size_t>(f)].local_rotations[uf];
    q = math::normalize_or_identity(q * math::from_axis_angle(glm::vec3(0, 0, 1), (f % 2 ? 25.f : -25.f) * math::kPi / 180.f));
  }
  const auto [ra, rb] = w.repair_two_ways(in, "--history-frames 0", "--history-frames 0 --noisy-smoothing 0");
  for (int f = 0; f < 200; ++f) {  // before the burst the option changes nothing
    const auto uf2 = static_cast<std::size_t>(f);
    CHECK(math::geodesic_angle(ra.frames[uf2].local_rotations[uf], rb.frames[uf2].local_rotations[uf]) < 1e-4f);
  }
  double err_in = 0, err_a = 0, err_b = 0, differ = 0;
  for (int f = 205; f < 240; ++f) {
    const auto uf2 = static_cast<std::size_t>(f);
    const glm::quat& t = truth.frames[uf2].local_rotations[uf];
    err_in += math::geodesic_angle(in.motion.frames[uf2].local_rotations[uf], t);
    err_a += math::geodesic_angle(ra.frames[uf2].local_rotations[uf], t);
    err_b += math::geodesic_angle(rb.frames[uf2].local_rotations[uf], t);
    differ += math::geodesic_angle(ra.frames[uf2].local_rotations[uf], rb.frames[uf2].local_rotations[uf]);
  }
  INFO("mean forearm error, degrees: input " << err_in / 35 * 180 / math::kPi << ", default " << err_a / 35 * 180 / math::kPi
                                             << ", --noisy-smoothing 0 " << err_b / 35 * 180 / math::kPi);
  CHECK(err_a < 0.5 * err_in);
  CHECK(err_b < 0.5 * err_in);
  CHECK(differ / 35 > 1.f * math::kPi / 180.f);  // two different sources: more than 1 degree apart on average
}

TEST_CASE("posegraft-repair --no-undo-leg-swap: swapped legs exchanged back by default, from the database with it", "[cli]") {
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const Skeleton& s = in.motion.skeleton;
  const Motion truth = in.motion;
  const LegPair legs = find_legs(s);
  REQUIRE_FALSE(legs.empty());
  for (int f = 200; f < 260; ++f) exchange_legs(s, legs, in.motion.frames[static_cast<std::size_t>(f)]);
  const auto [err_in, err_a, err_b] = three_errors_mm(s, in.motion, w.repair_with_and_without(in, "--no-undo-leg-swap"), truth, 205, 260);
  INFO("mean joint error, mm: input " << err_in << ", default " << err_a << ", --no-undo-leg-swap " << err_b);
  CHECK(err_a < 0.5 * err_b);
  CHECK(err_a < 0.3 * err_in);
}

TEST_CASE("posegraft-repair --no-knee-bend-test: a knee bent backwards is replaced by default, passed through with it", "[cli]") {
  // The left knee bent 25-45 degrees backwards for half a second of the walk: by default the
  // knees' hinge-bend test (PipelineConfig::knee_bend_test) holds it low and it is
  // replaced; with --no-knee-bend-test only the jump at its start and end is noticed.
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const Skeleton& s = in.motion.skeleton;
  const Motion truth = in.motion;
  const int knee = s.index_of("lShin");
  REQUIRE(knee >= 0);
  bend_backwards(in.motion, knee, 200, 60);
  // frames 230-259: past the onset, where only the bend can tell
  const auto [err_in, err_a, err_b] = three_errors_mm(s, in.motion, w.repair_with_and_without(in, "--no-knee-bend-test"), truth, 230, 260);
  INFO("mean joint error, mm: input " << err_in << ", default " << err_a << ", --no-knee-bend-test " << err_b);
  CHECK(err_a < 0.5 * err_b);
  CHECK(err_a < 0.5 * err_in);
}

TEST_CASE("posegraft-repair --no-elbow-bend-test: an elbow bent backwards is replaced by default, passed through with it", "[cli]") {
  // The left elbow bent 25-45 degrees backwards for 0.4 s, after the convention gate's
  // first 2 s and below its 20 % share (the clip is 2.6 s long): by default the elbows' hinge-bend test
  // (PipelineConfig::elbow_bend_test) holds it low and it is replaced; with
  // --no-elbow-bend-test only the jump at its start and end is noticed.
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const Skeleton& s = in.motion.skeleton;
  const Motion truth = in.motion;
  const int elbow = s.index_of("lForeArm");
  REQUIRE(elbow >= 0);
  const int first = static_cast<int>(std::ceil(2.05 / in.motion.frame_time_s)), count = static_cast<int>(0.4 / in.motion.frame_time_s);
  REQUIRE(in.motion.frame_count() >= first + count);
  bend_backwards(in.motion, elbow, first, count);
  // the second half: past the onset, where only the bend can tell
  const auto [err_in, err_a, err_b] =
      three_errors_mm(s, in.motion, w.repair_with_and_without(in, "--no-elbow-bend-test"), truth, first + count / 2, first + count);
  INFO("mean joint error, mm: input " << err_in << ", default " << err_a << ", --no-elbow-bend-test " << err_b);
  CHECK(err_a < 0.5 * err_b);
  CHECK(err_a < 0.5 * err_in);
}

TEST_CASE("posegraft-repair --history-frames: a frozen arm from the walk's own earlier steps or from the database", "[cli]") {
  // The left arm held still for 0.8 s of a walk (a tracker that lost it): by
  // default the replacement may come from the input's own earlier steps, with
  // --history-frames 0 from the database alone (which holds the same subject's brisk
  // walk, 07_12).
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  const Skeleton& s = in.motion.skeleton;
  const Motion truth = in.motion;
  const int first = 192, last = 288;  // 1.6 .. 2.4 s at 120 fps
  REQUIRE(in.motion.frame_count() > last);
  for (const char* name : {"lShldr", "lForeArm", "lHand"}) {
    const int j = s.index_of(name);
    REQUIRE(j >= 0);
    const auto ju = static_cast<std::size_t>(j);
    for (int f = first; f < last; ++f)
      in.motion.frames[static_cast<std::size_t>(f)].local_rotations[ju] = in.motion.frames[static_cast<std::size_t>(first)].local_rotations[ju];
  }
  const auto [err_in, err_a, err_b] = three_errors_mm(s, in.motion, w.repair_with_and_without(in, "--history-frames 0"), truth, first, last);
  INFO("mean joint error, mm: input " << err_in << ", default " << err_a << ", --history-frames 0 " << err_b);
  CHECK(err_a < err_b);
  CHECK(err_a < 0.7 * err_in);

  // --history-top-k 1: the nearest earlier step alone instead of a blend of four steps.
  const auto [err_in1, err_blend, err_nearest] = three_errors_mm(s, in.motion, w.repair_with_and_without(in, "--history-top-k 1"), truth, first, last);
  INFO("mean joint error, mm: default (4 steps blended) " << err_blend << ", --history-top-k 1 " << err_nearest);
  CHECK(err_in1 == err_in);
  CHECK(err_blend != err_nearest);
  CHECK(err_nearest < 0.7 * err_in);

  // From the database alone (--history-frames 0), --search-top-k 4 --match-separation 0:
  // the database's four best matches as Eq. 1 ranks them instead of four apart in time
  // out of the best eight.
  const auto [err_in2, err_apart, err_ranked] = three_errors_mm(
      s, in.motion, w.repair_two_ways(in, "--history-frames 0", "--history-frames 0 --search-top-k 4 --match-separation 0"), truth,
      first, last);
  INFO("database alone, mean joint error, mm: matches apart (default) " << err_apart << ", --search-top-k 4 --match-separation 0 "
                                                                         << err_ranked);
  CHECK(err_in2 == err_in);
  CHECK(err_apart == Approx(err_b).epsilon(1e-12));
  CHECK(err_apart != err_ranked);
  CHECK(err_ranked < err_in);

  // The summary says how many frames took the history's answer, and only when it is on.
  const fs::path edited = w.dir / "edited.bvh", out = w.dir / "out.bvh";
  const std::string args = "--database \"" + w.db.string() + "\" --input \"" + edited.string() + "\" --output \"" + out.string() + "\"";
  const Run on = w.run(args), off = w.run(args + " --history-frames 0");
  REQUIRE(on.exit_code == 0);
  REQUIRE(off.exit_code == 0);
  const std::string key = "frames replaced from the stream's own history ";
  const auto at = on.out.find(key);
  REQUIRE(at != std::string::npos);
  CHECK(std::stoll(on.out.substr(at + key.size())) > 0);
  CHECK(off.out.find(key) == std::string::npos);
}

TEST_CASE("posegraft-repair uses the sensor states and completes missing joints", "[cli]") {
  Workspace w;
  const io::BvhFile in = io::read_bvh(w.input.string());
  std::string states = "frame,joint,state\n";
  for (int f = 100; f < 160; ++f) states += std::to_string(f) + ",lForeArm,missing\n";
  for (int f = 200; f < 210; ++f) states += std::to_string(f) + ",rShin,inferred\n";
  const fs::path states_path = w.dir / "states.csv", out = w.dir / "out.bvh", labels = w.dir / "labels.csv";
  w.write(states_path, states);
  const Run r = w.run(w.base() + " --states \"" + states_path.string() + "\" --output \"" + out.string() +
                      "\" --labels \"" + labels.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const std::string text = slurp(labels);
  for (int f = 100; f < 160; ++f) CHECK_THAT(text, Catch::Contains(std::to_string(f) + ",lForeArm,missing\n"));
  for (int f = 200; f < 210; ++f) CHECK_THAT(text, Catch::Contains(std::to_string(f) + ",rShin,low\n"));
  CHECK_THAT(text, Catch::Contains("130,lHand,low\n"));  // a child of a missing joint is low
  // ... but not its fingers, which have no data: nothing measured there to doubt (they are
  // still replaced with the hand)
  CHECK_THAT(text, Catch::Contains("130,lThumb1,confident\n") && Catch::Contains("130,lPinky2,confident\n"));
  const io::BvhFile rep = io::read_bvh(out.string());
  const auto elbow = static_cast<std::size_t>(in.motion.skeleton.index_of("lForeArm"));
  // The missing elbow was completed from the database: valid, and not the (ignored) input value.
  int differs = 0;
  for (int f = 110; f < 160; ++f) {
    const glm::quat q = rep.motion.frames[static_cast<std::size_t>(f)].local_rotations[elbow];
    CHECK(math::is_unit(q));
    differs += math::geodesic_angle(q, in.motion.frames[static_cast<std::size_t>(f)].local_rotations[elbow]) > 1e-3f;
  }
  CHECK(differs > 40);
  // A state holds for its own frame only: after the rows end the joints are the sensor's
  // again (they stayed missing / inferred to the end of the clip before), trusted within
  // release_s and shown as measured once the crossfade back is over.
  const int back = static_cast<int>(std::lround((ConfidenceConfig{}.release_s + IntegratorConfig{}.crossfade_s) / in.motion.frame_time_s));
  for (int f = 160 + back; f < in.motion.frame_count(); ++f)
    CHECK_THAT(text, Catch::Contains(std::to_string(f) + ",lForeArm,confident\n"));
  for (int f = 210 + back; f < in.motion.frame_count(); ++f) CHECK_THAT(text, Catch::Contains(std::to_string(f) + ",rShin,confident\n"));
  CHECK(mean_error_mm(in.motion.skeleton, rep.motion, in.motion, 210 + 2 * back, in.motion.frame_count()) < 0.5);
}

TEST_CASE("posegraft-repair: --search-top-k below --top-k runs as it always has, with --top-k's value", "[cli]") {
  // The command line is relied upon: the library no longer raises search_top_k silently, so the
  // tool does, says so, and repairs exactly as with --search-top-k equal to --top-k.
  Workspace w;
  const fs::path a = w.dir / "a.bvh", b = w.dir / "b.bvh";
  const Run below = w.run(w.base() + " --output \"" + a.string() + "\" --quiet --top-k 4 --search-top-k 2");
  const Run equal = w.run(w.base() + " --output \"" + b.string() + "\" --quiet --top-k 4 --search-top-k 4");
  INFO(below.err << equal.err);
  REQUIRE(below.exit_code == 0);
  REQUIRE(equal.exit_code == 0);
  CHECK_THAT(below.err, Catch::Contains("--search-top-k 2 is below --top-k 4"));
  CHECK(equal.err.empty());
  CHECK(slurp(a) == slurp(b));
}

TEST_CASE("posegraft-repair --offline repairs a gap from both sides; labels and trusted frames as live", "[cli]") {
  Workspace w;
  const io::BvhFile in = io::read_bvh(w.input.string());
  std::string states = "frame,joint,state\n";
  // frames 200-259 (1.7 s into 07_01 at 120 fps, 0.5 s missing); at frames 100-159, where the live replacement
  // is already within 1.7 mm, offline is no better (docs/pipeline.md, "Offline repair")
  for (int f = 200; f < 260; ++f) states += std::to_string(f) + ",lForeArm,missing\n";
  const fs::path states_path = w.dir / "states.csv";
  w.write(states_path, states);
  const std::string args = w.base() + " --states \"" + states_path.string() + "\"";
  const fs::path live_out = w.dir / "live.bvh", live_labels = w.dir / "live.csv";
  const fs::path off_out = w.dir / "offline.bvh", off_labels = w.dir / "offline.csv";
  const Run live = w.run(args + " --output \"" + live_out.string() + "\" --labels \"" + live_labels.string() + "\"");
  const Run off = w.run(args + " --output \"" + off_out.string() + "\" --labels \"" + off_labels.string() + "\" --offline");
  INFO(live.err << off.err);
  REQUIRE(live.exit_code == 0);
  REQUIRE(off.exit_code == 0);
  CHECK_THAT(off.out, Catch::Contains("--offline"));
  CHECK(slurp(off_labels) == slurp(live_labels));  // the labels are the live pass's
  const Motion a = io::read_bvh(live_out.string()).motion, b = io::read_bvh(off_out.string()).motion;
  REQUIRE(b.frame_count() == in.motion.frame_count());
  const Skeleton& s = in.motion.skeleton;
  // the gap and the fade back after it (the elbow and, under it, the hand; the input is
  // the truth, its elbow only reported missing) come closer to the truth from both sides
  const double live_gap = mean_error_mm(s, a, in.motion, 200, 275), off_gap = mean_error_mm(s, b, in.motion, 200, 275);
  INFO("gap and fade back: live " << live_gap << " mm, offline " << off_gap << " mm");
  CHECK(off_gap < live_gap);
  // after the gap the offline output is the measurement again at once (no fade back)
  CHECK(mean_error_mm(s, b, in.motion, 275, in.motion.frame_count()) < 0.01);
  CHECK(mean_error_mm(s, b, in.motion, 260, 275) < mean_error_mm(s, a, in.motion, 260, 275));
}

TEST_CASE("posegraft-repair: a Kinect v2 CSV given without its format gets the option that reads it", "[cli]") {
  Workspace w;
  const fs::path csv = w.dir / "recording.csv", out = w.dir / "out.bvh";
  fs::copy_file(fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "KinectReader_joints.csv", csv);
  const Run r = w.run("--database \"" + w.db.string() + "\" --input \"" + csv.string() + "\" --output \"" + out.string() + "\"");
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::Contains("recording.csv:1:") && Catch::Contains("--input-format kinect2-csv"));
  CHECK(line_count(r.err) == 1);
  CHECK_FALSE(fs::exists(out));
  const Run ok = w.run("--database \"" + w.db.string() + "\" --input \"" + csv.string() + "\" --input-format kinect2-csv --output \"" +
                       out.string() + "\"");
  CHECK(ok.exit_code == 0);
}

TEST_CASE("posegraft-repair --floor stands a camera-space recording on y = 0", "[cli]") {
  // A Kinect v2 recording keeps camera space: the feet below y = 0 by the sensor's height.
  Workspace w;
  const fs::path csv = fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "KinectReader_joints.csv";
  const fs::path plain = w.dir / "plain.bvh", floored = w.dir / "floored.bvh";
  const std::string args = "--database \"" + w.db.string() + "\" --input \"" + csv.string() + "\" --input-format kinect2-csv";
  REQUIRE(w.run(args + " --output \"" + plain.string() + "\"").exit_code == 0);
  const Run r = w.run(args + " --floor --output \"" + floored.string() + "\"");
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("--floor moved the output up by"));
  // the 5th percentile of each frame's lowest joint
  const auto floor_of = [](const Motion& m) {
    std::vector<double> lowest;
    GlobalPose g;
    for (const Pose& p : m.frames) {
      forward_kinematics(m.skeleton, p, g);
      double y = 1e9;
      for (int j = 0; j < m.skeleton.joint_count(); ++j)
        y = std::min({y, static_cast<double>(g.positions_m[static_cast<std::size_t>(j)].y),
                      static_cast<double>(g.end_positions_m[static_cast<std::size_t>(j)].y)});
      lowest.push_back(y);
    }
    std::sort(lowest.begin(), lowest.end());
    return lowest[lowest.size() / 20];
  };
  const Motion a = io::read_bvh(plain.string()).motion, b = io::read_bvh(floored.string()).motion;
  INFO("floor without --floor " << floor_of(a) << " m, with " << floor_of(b) << " m");
  CHECK(floor_of(a) < -0.5);
  CHECK(std::abs(floor_of(b)) < 0.002);
  // only the height moved: every rotation and the horizontal root path as without
  REQUIRE(a.frame_count() == b.frame_count());
  for (int f = 0; f < a.frame_count(); ++f) {
    const Pose &pa = a.frames[static_cast<std::size_t>(f)], &pb = b.frames[static_cast<std::size_t>(f)];
    CHECK(std::abs(pa.root_translation_m.x - pb.root_translation_m.x) < 1e-5f);
    CHECK(std::abs(pa.root_translation_m.z - pb.root_translation_m.z) < 1e-5f);
    for (int j = 0; j < a.skeleton.joint_count(); ++j)
      CHECK(math::geodesic_angle(pa.local_rotations[static_cast<std::size_t>(j)], pb.local_rotations[static_cast<std::size_t>(j)]) < 1e-4f);
  }
}

TEST_CASE("posegraft-repair accepts a 30 fps input with a 120 fps database", "[cli]") {
  Workspace w;
  io::BvhFile in = io::read_bvh(w.input.string());
  in.motion = resample(in.motion, 30.0);
  const fs::path input30 = w.dir / "input30.bvh", out = w.dir / "out.bvh";
  io::write_bvh(input30.string(), in.motion, in.layout);
  const Run r = w.run("--database \"" + w.db.string() + "\" --input \"" + input30.string() + "\" --output \"" +
                      out.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  const io::BvhFile rep = io::read_bvh(out.string());
  CHECK(rep.motion.frame_count() == in.motion.frame_count());
  CHECK(rep.motion.frame_time_s == Approx(1.0 / 30.0).epsilon(1e-6));
}

TEST_CASE("posegraft-repair rejects bad input with one clear line and no output", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh";
  const std::string out_arg = " --output \"" + out.string() + "\"";
  struct Case {
    const char* what;
    std::string args;
    std::string file_text;  // written to bad.* when not empty
    const char* file_name;
    int exit_code;
    std::vector<std::string> message;
  };
  const fs::path bad_bvh = w.dir / "bad.bvh", bad_states = w.dir / "bad_states.csv";
  std::string truncated = slurp(w.input);
  truncated.resize(truncated.size() / 2);
  std::string fast = slurp(w.input);  // Frame Time: 1e-9 asked the database for 3.7 TB
  const std::size_t frame_time_at = fast.find("Frame Time:");
  const long long frame_time_line = 1 + std::count(fast.begin(), fast.begin() + static_cast<std::ptrdiff_t>(frame_time_at), '\n');
  fast.replace(frame_time_at, fast.find('\n', frame_time_at) - frame_time_at, "Frame Time: 1e-9");
  const std::string kinect_text = slurp(fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "Ges01_wavehand.csv");
  const std::string kinect_line = kinect_text.substr(0, kinect_text.find('\n') + 1);
  const std::size_t comma = kinect_line.find(',');  // the first line again, its ticks 1 later
  const std::string kinect = kinect_line + std::to_string(std::stoll(kinect_line.substr(0, comma)) + 1) + kinect_line.substr(comma);
  const std::string near = slurp(fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "KinectReader_joints.csv");
  const std::string near_line = near.substr(0, near.find('\n') + 1);  // another person, 1.7 m nearer
  const std::string two_people =
      kinect_line + std::to_string(std::stoll(kinect_line.substr(0, comma)) + 333333) + near_line.substr(near_line.find(','));
  const std::vector<Case> cases = {
      {"two people in one Kinect recording", "--database \"" + w.db.string() + "\" --input \"" + (w.dir / "bad.csv").string() +
                                                 "\" --input-format kinect2-csv" + out_arg,
       two_people, "bad.csv", 1, {"bad.csv:2:", "two people in one file"}},
      {"Frame Time: 1e-9", "--database \"" + w.db.string() + "\" --input \"" + bad_bvh.string() + "\"" + out_arg, fast, "bad.bvh",
       1, {"bad.bvh:" + std::to_string(frame_time_line) + ":", "frame rate of 1e+09 Hz"}},
      {"Kinect ticks 1 apart", "--database \"" + w.db.string() + "\" --input \"" + (w.dir / "bad.csv").string() +
                                   "\" --input-format kinect2-csv" + out_arg,
       kinect, "bad.csv", 1, {"bad.csv:2:", "above 1000 Hz"}},
      {"no --input", "--database \"" + w.db.string() + "\"" + out_arg, "", "", 2, {"--input is required"}},
      {"unknown option", w.base() + out_arg + " --frobnicate", "", "", 2, {"unknown option '--frobnicate'"}},
      {"input file missing", "--database \"" + w.db.string() + "\" --input \"" + (w.dir / "nope.bvh").string() + "\"" + out_arg,
       "", "", 1, {"nope.bvh", "cannot open"}},
      {"truncated input BVH", "--database \"" + w.db.string() + "\" --input \"" + bad_bvh.string() + "\"" + out_arg,
       truncated, "bad.bvh", 1, {"bad.bvh:"}},
      {"states: bad state word", w.base() + " --states \"" + bad_states.string() + "\"" + out_arg,
       "frame,joint,state\n3,lShin,lost\n", "bad_states.csv", 1, {"bad_states.csv:2:", "state"}},
      {"states: unknown joint", w.base() + " --states \"" + bad_states.string() + "\"" + out_arg,
       "frame,joint,state\n3,lElbow,missing\n", "bad_states.csv", 1, {"bad_states.csv:2:", "lElbow"}},
      {"states: frame outside the motion", w.base() + " --states \"" + bad_states.string() + "\"" + out_arg,
       "frame,joint,state\n99999,lShin,missing\n", "bad_states.csv", 1, {"bad_states.csv:2:", "outside the motion"}},
      {"states: wrong header", w.base() + " --states \"" + bad_states.string() + "\"" + out_arg,
       "frame;joint;state\n", "bad_states.csv", 1, {"bad_states.csv:1:", "header"}},
      {"states: joint-frame twice", w.base() + " --states \"" + bad_states.string() + "\"" + out_arg,
       "frame,joint,state\n3,lShin,missing\n3,lShin,inferred\n", "bad_states.csv", 1, {"bad_states.csv:3:", "twice"}},
      {"database folder missing", "--database \"" + (w.dir / "nodb").string() + "\" --input \"" + w.input.string() + "\"" + out_arg,
       "", "", 1, {"nodb", "not a directory"}},
      {"bad --top-k", w.base() + out_arg + " --top-k 0", "", "", 2, {"--top-k"}},
      {"bad --search-work-limit", w.base() + out_arg + " --search-work-limit 2.5", "", "", 2, {"--search-work-limit"}},
      {"bad --noisy-smoothing", w.base() + out_arg + " --noisy-smoothing -1", "", "", 2, {"--noisy-smoothing"}},
      {"bad --history-frames", w.base() + out_arg + " --history-frames -1", "", "", 2, {"--history-frames"}},
      {"fractional --history-frames", w.base() + out_arg + " --history-frames 1.5", "", "", 2, {"--history-frames"}},
      {"bad --noisy-history-weight", w.base() + out_arg + " --noisy-history-weight 1.5", "", "", 2, {"--noisy-history-weight"}},
      {"--history-top-k 0", w.base() + out_arg + " --history-top-k 0", "", "", 2, {"--history-top-k"}},
      {"--history-top-k 9", w.base() + out_arg + " --history-top-k 9", "", "", 2, {"--history-top-k"}},
      {"bad --history-separation", w.base() + out_arg + " --history-separation -2", "", "", 2, {"--history-separation"}},
      {"--search-top-k 9", w.base() + out_arg + " --search-top-k 9", "", "", 2, {"--search-top-k"}},
      {"bad --match-separation", w.base() + out_arg + " --match-separation x", "", "", 2, {"--match-separation"}},
      {"--match-separation too large", w.base() + out_arg + " --match-separation 20000", "", "", 2, {"--match-separation"}},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    if (!c.file_text.empty()) w.write(w.dir / c.file_name, c.file_text);
    const Run r = w.run(c.args);
    INFO(r.err);
    CHECK(r.exit_code == c.exit_code);
    CHECK(r.out.empty());
    CHECK_FALSE(fs::exists(out));
    // One clear first line on stderr (a usage error adds the usage text after it).
    const std::string first = r.err.substr(0, r.err.find('\n'));
    CHECK_THAT(first, Catch::StartsWith("posegraft-repair: "));
    for (const std::string& m : c.message) CHECK_THAT(first, Catch::Contains(m));
    if (c.exit_code == 1) CHECK(line_count(r.err) == 1);
  }
  // No temporary files are left behind either (io::AtomicOutputs names them .posegraft-*).
  for (const auto& e : fs::directory_iterator(w.dir)) {
    const std::string name = e.path().filename().string();
    CHECK(name.rfind(".posegraft-", 0) == std::string::npos);
    CHECK(name.find(".tmp") == std::string::npos);
  }
}

TEST_CASE("posegraft-repair --input-format kinect2-csv repairs a real Kinect v2 recording", "[cli]") {
  Workspace w;
  const fs::path csv = fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "Ges01_wavehand.csv";
  const fs::path out = w.dir / "kinect.bvh", labels = w.dir / "kinect_labels.csv";
  const Run r = w.run("--database \"" + w.db.string() + "\" --input \"" + csv.string() +
                      "\" --input-format kinect2-csv --output \"" + out.string() + "\" --labels \"" + labels.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(line_count(r.out) == 2);  // the summary, then the plausibility line of real sensor input
  CHECK_THAT(r.out, Catch::Contains("154 frames, 25 joints") && Catch::Contains("bone-length s.d."));
  const io::BvhFile rep = io::read_bvh(out.string());
  const Skeleton layout = layouts::kinect_v2();
  REQUIRE(rep.motion.skeleton.joint_count() == 25);
  for (int j = 0; j < 25; ++j) CHECK(rep.motion.skeleton.find(layout.joint_name(j)) >= 0);
  CHECK(rep.motion.skeleton.joint_name(0) == "SpineBase");
  CHECK(rep.motion.frame_count() == 154);
  CHECK(rep.motion.frame_time_s == Approx(1.0 / 30.0).epsilon(0.05));
  const std::string text = slurp(labels);
  CHECK_THAT(text, Catch::StartsWith("frame,joint,label\n0,SpineBase,"));
  CHECK(line_count(text) == 1 + 154 * 25);
  // A bad format word is a usage error.
  const Run bad = w.run(w.base() + " --output \"" + out.string() + "\" --input-format kinect3");
  CHECK(bad.exit_code == 2);
  CHECK_THAT(bad.err, Catch::Contains("--input-format"));
}

TEST_CASE("posegraft-repair refuses outputs that are inputs or each other, as a usage error", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh", labels = w.dir / "labels.csv", states = w.dir / "states.csv";
  w.write(states, "frame,joint,state\n3,lShin,missing\n");
  const fs::path link = w.dir / "link-to-input.bvh", hard = w.dir / "hard-link-to-input.bvh";
  fs::create_symlink(w.input, link);
  fs::create_hard_link(w.input, hard);
  const std::string input_text = slurp(w.input), db_text = slurp(w.db / "09_01.bvh"), states_text = slurp(states);
  const std::string q = "\"";
  struct Case {
    const char* what;
    std::string args;
    std::vector<std::string> message;
  };
  const std::vector<Case> cases = {
      {"--output is --input", w.base() + " --output " + q + w.input.string() + q, {"--output", "is --input"}},
      {"--output is --input, spelt otherwise", w.base() + " --output " + q + (w.dir / "." / "db" / ".." / "input.bvh").string() + q,
       {"--output", "is --input"}},
      {"--output is a symlink to --input", w.base() + " --output " + q + link.string() + q, {"--output", "is --input"}},
      {"--output is a hard link of --input", w.base() + " --output " + q + hard.string() + q, {"--output", "is --input"}},
      {"--labels is --output", w.base() + " --output " + q + out.string() + q + " --labels " + q + out.string() + q,
       {"--labels", "--output", "name the same file"}},
      {"--html is --labels", w.base() + " --output " + q + out.string() + q + " --labels " + q + labels.string() + q + " --html " + q +
                                 labels.string() + q,
       {"--html", "--labels", "name the same file"}},
      {"--output is a database file", w.base() + " --output " + q + (w.db / "09_01.bvh").string() + q, {"--output", "database file"}},
      {"--labels is --states", w.base() + " --states " + q + states.string() + q + " --output " + q + out.string() + q + " --labels " +
                                   q + states.string() + q,
       {"--labels", "is --states"}},
  };
  for (const Case& c : cases) {
    INFO(c.what);
    const Run r = w.run(c.args);
    INFO(r.err);
    CHECK(r.exit_code == 2);
    CHECK(r.out.empty());
    const std::string first = r.err.substr(0, r.err.find('\n'));
    CHECK_THAT(first, Catch::StartsWith("posegraft-repair: "));
    for (const std::string& m : c.message) CHECK_THAT(first, Catch::Contains(m));
    CHECK_THAT(r.err, Catch::Contains("usage:"));
    CHECK_FALSE(fs::exists(out));
    CHECK_FALSE(fs::exists(labels));
  }
  CHECK(slurp(w.input) == input_text);
  CHECK(slurp(w.db / "09_01.bvh") == db_text);
  CHECK(slurp(states) == states_text);
  CHECK(fs::is_symlink(link));
}

namespace {

/// The names in `dir` (not recursive), sorted.
std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("posegraft-repair refuses to replace a device node and leaves the other outputs alone", "[cli]") {
  Workspace w;
  const fs::path device = w.dir / "device", labels = w.dir / "labels.csv";
  REQUIRE(::mknod(device.c_str(), S_IFCHR | 0666, makedev(1, 7)) == 0);  // what /dev/full is (we run as root)
  w.write(labels, "old labels\n");
  const Run r = w.run(w.base() + " --output \"" + device.string() + "\" --labels \"" + labels.string() + "\"");
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::StartsWith("posegraft-repair: " + device.string()) && Catch::Contains("refusing to replace a character device"));
  struct stat st;
  REQUIRE(::lstat(device.c_str(), &st) == 0);
  CHECK(S_ISCHR(st.st_mode));
  CHECK(slurp(labels) == "old labels\n");
}

TEST_CASE("posegraft-repair on a full disk (file-size limit): old outputs untouched, no temporary", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh", labels = w.dir / "labels.csv", html = w.dir / "player.html";
  w.write(out, "old out\n");
  w.write(labels, "old labels\n");
  w.write(html, "old html\n");
  const std::vector<std::string> before = names_in(w.dir);
  // 400 kB: LABELS.csv (~280 kB) and the page (~270 kB) fit, OUT.bvh (~530 kB) does not.
  Run r;
  w.wait(w.start(w.base() + " --output \"" + out.string() + "\" --labels \"" + labels.string() + "\" --html \"" + html.string() + "\"",
                 400000),
         r);
  INFO(r.err);
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.err, Catch::StartsWith("posegraft-repair: " + out.string()) && Catch::Contains("File too large"));
  CHECK(slurp(out) == "old out\n");
  CHECK(slurp(labels) == "old labels\n");
  CHECK(slurp(html) == "old html\n");
  std::vector<std::string> after = names_in(w.dir);
  after.erase(std::remove(after.begin(), after.end(), "stdout.txt"), after.end());
  after.erase(std::remove(after.begin(), after.end(), "stderr.txt"), after.end());
  CHECK(after == before);
}

TEST_CASE("posegraft-repair killed while writing: no temporary, old outputs or all new ones", "[cli]") {
  Workspace w;
  const fs::path out_dir = w.dir / "outputs";
  fs::create_directory(out_dir);
  const fs::path out = out_dir / "out.bvh", labels = out_dir / "labels.csv", html = out_dir / "player.html";
  const std::string args =
      w.base() + " --output \"" + out.string() + "\" --labels \"" + labels.string() + "\" --html \"" + html.string() + "\"";
  int killed_while_writing = 0;
  for (int attempt = 0; attempt < 10 && killed_while_writing < 3; ++attempt) {
    w.write(out, "old out\n");
    w.write(labels, "old labels\n");
    w.write(html, "old html\n");
    // The moment a file is created in the outputs' folder (a temporary: the run is
    // writing), the run gets SIGTERM or SIGINT.
    const int watch_fd = ::inotify_init1(IN_CLOEXEC);
    REQUIRE(watch_fd >= 0);
    REQUIRE(::inotify_add_watch(watch_fd, out_dir.c_str(), IN_CREATE) >= 0);
    const pid_t pid = w.start(args);
    alignas(inotify_event) char buffer[4096];
    const ssize_t got = ::read(watch_fd, buffer, sizeof buffer);
    const int signal_number = attempt % 2 ? SIGINT : SIGTERM;
    if (got > 0) ::kill(pid, signal_number);
    ::close(watch_fd);
    Run r;
    const int status = w.wait(pid, r);
    INFO("attempt " << attempt << ": " << r.err);
    // Old outputs, or (the signal came after the renames) every output this run's.
    const bool all_old = slurp(out) == "old out\n" && slurp(labels) == "old labels\n" && slurp(html) == "old html\n";
    const bool all_new = Catch::startsWith(slurp(out), "HIERARCHY") && Catch::startsWith(slurp(labels), "frame,joint,label\n") &&
                         Catch::startsWith(slurp(html), "<!DOCTYPE html>");
    CHECK((all_old || all_new));
    if (WIFSIGNALED(status)) {
      CHECK(WTERMSIG(status) == signal_number);  // still dies of the signal
      killed_while_writing += all_old;
    } else {
      CHECK(r.exit_code == 0);
      CHECK(all_new);
    }
    CHECK(names_in(out_dir) == std::vector<std::string>{"labels.csv", "out.bvh", "player.html"});  // no temporary
  }
  CHECK(killed_while_writing > 0);
}

TEST_CASE("posegraft-repair skips unusable database files with a warning naming each, and a count", "[cli]") {
  Workspace w;
  const fs::path out = w.dir / "out.bvh";
  const Run clean = w.run(w.base() + " --output \"" + out.string() + "\"");
  REQUIRE(clean.exit_code == 0);
  std::string truncated = slurp(w.db / "09_05.bvh");
  truncated.resize(truncated.size() / 2);
  w.write(w.db / "broken.bvh", truncated);
  w.write(w.db / "fast.bvh", "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1e-9\n0\n");
  fs::create_directory(w.db / "folder.bvh");
  const Run r = w.run(w.base() + " --output \"" + out.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  // the database of the four good files, as without the bad ones
  const auto samples = [](const std::string& summary) { return summary.substr(summary.find("database "), 30); };
  CHECK(samples(r.out) == samples(clean.out));
  CHECK_THAT(r.err, Catch::Contains("posegraft-repair: warning: database file skipped: " + (w.db / "broken.bvh").string() + ":") &&
                        Catch::Contains("truncated"));
  CHECK_THAT(r.err, Catch::Contains("database file skipped: " + (w.db / "fast.bvh").string() + ":9: frame time 1e-09 s"));
  CHECK_THAT(r.err, Catch::Contains("database file skipped: " + (w.db / "folder.bvh").string() + ": not a regular file (a directory)"));
  CHECK_THAT(r.err, Catch::Contains("posegraft-repair: warning: 3 of 7 database files skipped\n"));
  CHECK(line_count(r.err) == 4);
  CHECK(io::read_bvh(out.string()).motion.frame_count() == 317);
  // Nothing usable at all: an error naming the folder, and no output.
  for (const char* f : {"09_01.bvh", "09_05.bvh", "07_12.bvh", "13_11.bvh"}) fs::remove(w.db / f);
  fs::remove(out);
  const Run none = w.run(w.base() + " --output \"" + out.string() + "\"");
  CHECK(none.exit_code == 1);
  CHECK_THAT(none.err, Catch::Contains("posegraft-repair: " + w.db.string() + ": no usable .bvh file in the database folder (all 3 skipped)"));
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("posegraft-repair accepts the Kinect v2 BVH it wrote for a Kinect recording", "[cli][rig_map]") {
  // It used to refuse it: "cmu_joint_map: no built-in map for layout 'bvh'".
  Workspace w;
  const fs::path csv = fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "kinect" / "Ges01_wavehand.csv";
  const fs::path first = w.dir / "kinect.bvh", again = w.dir / "again.bvh";
  const Run a = w.run("--database \"" + w.db.string() + "\" --input \"" + csv.string() + "\" --input-format kinect2-csv --output \"" +
                      first.string() + "\"");
  REQUIRE(a.exit_code == 0);
  const Run b = w.run("--database \"" + w.db.string() + "\" --input \"" + first.string() + "\" --output \"" + again.string() + "\"");
  INFO(b.err);
  REQUIRE(b.exit_code == 0);
  CHECK_THAT(b.out, Catch::Contains("154 frames, 25 joints"));
  const Motion in = io::read_bvh(first.string()).motion, out = io::read_bvh(again.string()).motion;
  REQUIRE(out.skeleton.joint_count() == 25);
  for (int j = 0; j < 25; ++j) CHECK(out.skeleton.joint_name(j) == in.skeleton.joint_name(j));
  CHECK(out.frame_count() == 154);
}

TEST_CASE("posegraft-repair repairs a clip of another rig (Mixamo names) in its own rig", "[cli][rig_map]") {
  // A CMU clip under Mixamo's joint names (the project has no Mixamo data), its left
  // forearm and hand turned away and marked missing for 0.5 s: the tool recognises the
  // rig, repairs on the Kinect v2 layout with the CMU database and writes the Mixamo rig.
  Workspace w;
  const io::BvhFile cmu = io::read_bvh(w.input.string());
  const Motion named = rig_test_support::renamed(cmu.motion, rig_test_support::mixamo_names(), "", "LeftToeBase", "RightToeBase");
  const fs::path truth_file = w.dir / "truth.bvh";  // read back: the joints in the file's (depth-first) order
  io::write_bvh(truth_file.string(), named, io::default_bvh_layout(named.skeleton));
  const Motion truth = io::read_bvh(truth_file.string()).motion;
  Motion broken = truth;
  const Skeleton& s = truth.skeleton;
  const int forearm = s.index_of("LeftForeArm"), hand = s.index_of("LeftHand");
  const int first = 200, count = 60;
  std::string states = "frame,joint,state\n";
  for (int f = first; f < first + count; ++f) {
    for (const int j : {forearm, hand}) {
      broken.frames[static_cast<std::size_t>(f)].local_rotations[static_cast<std::size_t>(j)] =
          math::from_axis_angle(glm::normalize(glm::vec3(0.3f, 1.f, 0.5f)), 2.f);
      states += std::to_string(f) + "," + s.joint_name(j) + ",missing\n";
    }
  }
  const fs::path in = w.dir / "mixamo.bvh", st = w.dir / "states.csv", out = w.dir / "out.bvh", labels = w.dir / "labels.csv";
  io::write_bvh(in.string(), broken, io::default_bvh_layout(s));
  w.write(st, states);
  const Run r = w.run("--database \"" + w.db.string() + "\" --input \"" + in.string() + "\" --states \"" + st.string() + "\" --output \"" +
                      out.string() + "\" --labels \"" + labels.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK_THAT(r.out, Catch::Contains("input rig 'mixamo' mapped onto kinect_v2 and back"));
  const Motion rep = io::read_bvh(out.string()).motion;
  REQUIRE(rep.skeleton.joint_count() == s.joint_count());
  for (int j = 0; j < s.joint_count(); ++j) CHECK(rep.skeleton.joint_name(j) == s.joint_name(j));
  const double err_in = mean_error_mm(s, broken, truth, first, first + count), err_out = mean_error_mm(s, rep, truth, first, first + count);
  const double clean = mean_error_mm(s, rep, truth, 20, first - 20);
  INFO("mean joint error, mm: input " << err_in << ", repaired " << err_out << "; clean frames change by " << clean);
  CHECK(err_out < 0.5 * err_in);
  CHECK(clean < 10.0);
  // The labels are the rig's: the forearm missing in the faulty frames.
  const std::string text = slurp(labels);
  CHECK_THAT(text, Catch::StartsWith("frame,joint,label\n0,Hips,"));
  CHECK_THAT(text, Catch::Contains("\n" + std::to_string(first + 5) + ",LeftForeArm,missing\n"));
  // And what it wrote goes back in.
  const fs::path again = w.dir / "again.bvh";
  const Run b = w.run("--database \"" + w.db.string() + "\" --input \"" + out.string() + "\" --output \"" + again.string() + "\"");
  INFO(b.err);
  CHECK(b.exit_code == 0);
}

TEST_CASE("posegraft-repair --rig-map reads a rig no shipped map fits; several --database folders", "[cli][rig_map]") {
  Workspace w;
  const io::BvhFile cmu = io::read_bvh(w.input.string());
  // The UE mannequin's names with an "x_" before each: no shipped map fits.
  const Motion m = rig_test_support::renamed(cmu.motion, rig_test_support::ue_names(), "x_", "ball_l", "ball_r");
  const fs::path in = w.dir / "custom.bvh", map = w.dir / "custom.txt", out = w.dir / "out.bvh";
  io::write_bvh(in.string(), m, io::default_bvh_layout(m.skeleton));
  std::string text(builtin_rig_map_text("ue_mannequin"));
  text.replace(text.find("rig ue_mannequin"), 16, "rig custom");
  std::string custom;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream words(line);
    std::string role, joint, rest;
    words >> role >> joint;
    std::getline(words, rest);
    if (role.empty() || role[0] == '#' || role == "rig" || role == "rest") custom += line + "\n";
    else {
      for (std::size_t p = rest.find(" tip "); p != std::string::npos; p = std::string::npos) rest.insert(p + 5, "x_");
      custom += role + " x_" + joint + rest + "\n";
    }
  }
  w.write(map, custom);
  const Run help = w.run("--help");
  CHECK(help.exit_code == 0);
  CHECK_THAT(help.out, Catch::Contains("[--rig-map FILE ...]") && Catch::Contains("[--database DIR ...]"));
  const std::string args = "--database \"" + w.db.string() + "\" --input \"" + in.string() + "\" --output \"" + out.string() + "\"";
  const Run without = w.run(args);
  CHECK(without.exit_code == 1);
  CHECK_THAT(without.err, Catch::Contains("custom.bvh") && Catch::Contains("--rig-map FILE"));
  const Run with = w.run(args + " --rig-map \"" + map.string() + "\"");
  INFO(with.err);
  REQUIRE(with.exit_code == 0);
  CHECK_THAT(with.out, Catch::Contains("input rig 'custom' mapped onto kinect_v2"));
  // A second folder of another rig joins the database.
  const fs::path db2 = w.dir / "db2";
  fs::create_directories(db2);
  const Motion other = rig_test_support::renamed(io::read_bvh((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu" / "10_04.bvh").string()).motion,
                                                 rig_test_support::mixamo_names(), "", "LeftToeBase", "RightToeBase");
  io::write_bvh((db2 / "mixamo_10_04.bvh").string(), other, io::default_bvh_layout(other.skeleton));
  const Run both = w.run(args + " --rig-map \"" + map.string() + "\" --database \"" + db2.string() + "\"");
  INFO(both.err);
  REQUIRE(both.exit_code == 0);
  auto samples = [](const std::string& summary) { return std::stoi(summary.substr(summary.find("database ") + 9)); };
  CHECK(samples(both.out) > samples(with.out));
  // A broken map file: its line and field, nothing written.
  fs::remove(out);
  w.write(map, "rig custom\npelvis x_pelvis offset 1 2\n");
  const Run bad = w.run(args + " --rig-map \"" + map.string() + "\"");
  CHECK(bad.exit_code == 1);
  CHECK_THAT(bad.err, Catch::Contains("custom.txt:2: field 'offset'"));
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("posegraft-repair: Bandai clips as input and, with CMU's, as the database", "[cli][rig_map][shared]") {
  const fs::path bandai = fs::path(POSEGRAFT_SHARED_DATA_DIR) / "mocap" / "bandai";
  if (!fs::is_regular_file(bandai / "dataset-1_walk_normal_002.bvh")) {
    WARN("../shared/data/mocap/bandai absent: skipped");
    return;
  }
  Workspace w;
  const fs::path db2 = w.dir / "bandai_db", out = w.dir / "out.bvh", again = w.dir / "again.bvh";
  fs::create_directories(db2);
  for (const char* f : {"dataset-1_walk_normal_001.bvh", "dataset-1_run_normal_001.bvh"}) fs::copy_file(bandai / f, db2 / f);
  const fs::path in = bandai / "dataset-1_walk_normal_002.bvh";
  const Run r = w.run("--database \"" + w.db.string() + "\" --database \"" + db2.string() + "\" --input \"" + in.string() +
                      "\" --output \"" + out.string() + "\"");
  INFO(r.err);
  REQUIRE(r.exit_code == 0);
  CHECK(r.err.empty());  // no database file skipped
  CHECK_THAT(r.out, Catch::Contains("input rig 'bandai'"));
  const io::BvhFile src = io::read_bvh(in.string()), rep = io::read_bvh(out.string());
  REQUIRE(rep.motion.skeleton.joint_count() == src.motion.skeleton.joint_count());  // the same hierarchy
  for (int j = 0; j < src.motion.skeleton.joint_count(); ++j) {
    CHECK(rep.motion.skeleton.joint_name(j) == src.motion.skeleton.joint_name(j));
    CHECK(glm::length(rep.motion.skeleton.offset(j) - src.motion.skeleton.offset(j)) < 1e-6f);
    CHECK(rep.layout.channels[static_cast<std::size_t>(j)] == src.layout.channels[static_cast<std::size_t>(j)]);
  }
  REQUIRE(rep.motion.frame_count() == src.motion.frame_count());
  const double clean = mean_error_mm(src.motion.skeleton, rep.motion, src.motion, 0, src.motion.frame_count());
  INFO("a clean Bandai walk changes by " << clean << " mm");
  CHECK(clean < 10.0);
  const Run b = w.run("--database \"" + w.db.string() + "\" --input \"" + out.string() + "\" --output \"" + again.string() + "\"");
  CHECK(b.exit_code == 0);
}
