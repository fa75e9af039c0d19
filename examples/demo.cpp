// posegraft-demo: the method end to end on the sample data the project carries.
//
//   posegraft-demo [--data DIR] [--out DIR] [--clip NAME] [--seed N]
//
// 1. Loads every CMU clip of --data (default examples/data/cmu), prints a summary
//    and draws six poses as stick figures (OUT/poses.svg).
// 2. Holds one clip out (--clip, default 09_12), builds the pose database from the
//    others (CMU skeleton, 30 fps, mirrored), injects sensor-like faults into the
//    held-out clip at 30 fps (tools/fault_injector.hpp, seeded), repairs it frame by
//    frame with posegraft::Pipeline and writes
//      OUT/repaired.bvh   the repaired motion
//      OUT/figure2.svg    a figure like the paper's Figure 2 for a few faulty frames:
//                         (i) input, (ii) labels (red low, blue confident, yellow
//                         missing), (iii) replaced/completed joints in green, (iv) output
//      OUT/player.html    the self-contained player (input and output side by side)
//      OUT/summary.txt    error before and after (also printed)
// Paths are relative to the current directory; the README runs it from the project root.
#include <posegraft/posegraft.hpp>
#include <posegraft/tools/fault_injector.hpp>
#include <posegraft/tools/metrics.hpp>
#include <posegraft/runtime/pipeline.hpp>

#include "support/database_setup.hpp"
#include "support/run_record.hpp"
#include "support/svg.hpp"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace posegraft;

namespace {

bool is_data_joint(const std::string& name) { return !is_dataless_joint_name(name); }

std::vector<bool> data_mask(const Skeleton& s) {
  std::vector<bool> draw(static_cast<std::size_t>(s.joint_count()));
  for (int j = 0; j < s.joint_count(); ++j) draw[static_cast<std::size_t>(j)] = is_data_joint(s.joint_name(j));
  return draw;
}

void draw_poses(const std::vector<io::BvhFile>& clips, const std::string& out) {
  const int shown = static_cast<int>(std::min<std::size_t>(6, clips.size()));
  const double cell = 190.0, scale = 95.0;
  posegraft_examples::Svg svg(cell * shown, 2 * cell + 30);
  for (int k = 0; k < shown; ++k) {
    const std::size_t c = static_cast<std::size_t>(k) * clips.size() / static_cast<std::size_t>(shown);
    const Motion& m = clips[c].motion;
    const Pose& pose = m.frames[static_cast<std::size_t>(m.frame_count() / 2)];
    GlobalPose g;
    forward_kinematics(m.skeleton, pose, g);
    posegraft_examples::face_viewer(g);
    glm::vec3 centre = g.positions_m[0];
    float lowest = centre.y;
    for (int j = 0; j < m.skeleton.joint_count(); ++j) lowest = std::min(lowest, g.end_positions_m[static_cast<std::size_t>(j)].y);
    centre.y = lowest;
    for (int view = 0; view < 2; ++view)
      posegraft_examples::draw_stick_figure(svg, m.skeleton, g, view, cell * (k + 0.5), cell * (view + 1) - 10, scale,
                                            centre, {}, data_mask(m.skeleton));
    svg.text(cell * (k + 0.5), 2 * cell + 20,
             fs::path(m.source).filename().string() + " @" + std::to_string(m.frame_count() / 2), 12);
  }
  svg.text(8, 16, "front", 12, "start");
  svg.text(8, cell + 16, "side", 12, "start");
  svg.save(out);
}

/// Figure 2 of the paper for `frames` of a run: four rows per frame.
void draw_figure2(const Skeleton& s, const posegraft_examples::RunRecord& run, const std::vector<int>& frames,
                  const std::string& out) {
  const double cell_w = 170.0, cell_h = 200.0, scale = 100.0, top = 40.0;
  posegraft_examples::Svg svg(std::max(760.0, cell_w * static_cast<double>(frames.size()) + 150), top + 4 * cell_h + 40);
  const char* rows[] = {"(i) input", "(ii) confidence", "(iii) replaced", "(iv) output"};
  for (int r = 0; r < 4; ++r) svg.text(8, top + cell_h * r + 20, rows[r], 13, "start");
  const std::vector<bool> data = data_mask(s);
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const auto f = static_cast<std::size_t>(frames[k]);
    const double cx = 150 + cell_w * (static_cast<double>(k) + 0.5);
    svg.text(cx, top - 12, "frame " + std::to_string(frames[k]), 12);
    for (int r = 0; r < 4; ++r) {
      GlobalPose g;
      forward_kinematics(s, r == 3 || r == 2 ? run.output[f] : run.input[f].pose, g);
      posegraft_examples::face_viewer(g);
      glm::vec3 centre = g.positions_m[0];
      centre.y -= 0.9f;
      std::vector<std::string> colour(static_cast<std::size_t>(s.joint_count()), "#9aa0a6");
      std::vector<bool> draw = data;
      for (int j = 0; j < s.joint_count(); ++j) {
        const auto ju = static_cast<std::size_t>(j);
        const Label l = run.labels[f].label[ju];
        if (r == 0 && run.input[f].state[ju] == JointState::missing) draw[ju] = false;
        if (r == 1) colour[ju] = l == Label::confident ? "#1f6fd1" : (l == Label::low ? "#d62728" : "#f2c200");
        if (r == 2) colour[ju] = run.replaced[f][ju] ? "#2ca02c" : "#1f6fd1";
      }
      posegraft_examples::draw_stick_figure(svg, s, g, 0, cx, top + cell_h * (r + 1) - 12, scale, centre,
                                            r == 0 || r == 3 ? std::vector<std::string>{} : colour, draw);
    }
  }
  const double ly = top + 4 * cell_h + 20;
  const std::pair<const char*, const char*> legend[] = {
      {"#1f6fd1", "confident"}, {"#d62728", "low confidence"}, {"#f2c200", "missing"}, {"#2ca02c", "replaced / completed"}};
  double lx = 150;
  for (const auto& [c, name] : legend) {
    svg.circle(lx, ly - 4, 5, c, "#222");
    svg.text(lx + 10, ly, name, 12, "start");
    lx += 150;
  }
  svg.save(out);
}

int run(int argc, char** argv) {
  std::string data_dir = "examples/data/cmu", out_dir = "demo-output", held_out = "09_12";
  unsigned long long seed = 20261213;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 < argc && (a == "--data" || a == "--out" || a == "--clip" || a == "--seed")) {
      const std::string v = argv[++i];
      if (a == "--data") data_dir = v;
      else if (a == "--out") out_dir = v;
      else if (a == "--clip") held_out = v;
      else seed = std::stoull(v);
    } else {
      std::fprintf(stderr, "usage: posegraft-demo [--data DIR] [--out DIR] [--clip NAME] [--seed N]\n");
      return 2;
    }
  }
  const std::vector<std::string> files = posegraft_examples::bvh_files(data_dir);
  if (files.empty()) throw Error(data_dir, 0, "no .bvh files");

  // --- 1. summary and poses ---------------------------------------------------------
  std::vector<io::BvhFile> clips;
  long long total_frames = 0;
  double total_s = 0.0;
  std::printf("%-10s %8s %9s %7s %7s\n", "file", "frames", "duration", "fps", "joints");
  for (const std::string& f : files) {
    clips.push_back(io::read_bvh(f));
    const Motion& m = clips.back().motion;
    total_frames += m.frame_count();
    total_s += m.duration_s();
    std::printf("%-10s %8d %8.2fs %7.1f %7d\n", fs::path(f).filename().string().c_str(), m.frame_count(), m.duration_s(),
                m.frame_rate_hz(), m.skeleton.joint_count());
  }
  const Skeleton& skeleton = clips.front().motion.skeleton;
  const std::vector<bool> data = data_mask(skeleton);
  std::printf("%zu files, %lld frames, %.1f s of motion, %d joints (%d with captured data)\n", clips.size(),
              total_frames, total_s, skeleton.joint_count(),
              static_cast<int>(std::count(data.begin(), data.end(), true)));
  fs::create_directories(out_dir);
  draw_poses(clips, (fs::path(out_dir) / "poses.svg").string());

  // --- 2. repair a held-out clip --------------------------------------------------------
  std::vector<Motion> database_motions;
  const io::BvhFile* test = nullptr;
  for (const io::BvhFile& c : clips) {
    if (fs::path(c.motion.source).stem() == held_out) test = &c;
    else database_motions.push_back(c.motion);
  }
  if (!test) throw Error(data_dir, 0, "no clip named '" + held_out + "' (see --clip)");
  Motion truth = test->motion;
  if (truth.frames.size() < 8) throw Error(truth.source, 0, "clip too short for the demo (fewer than 8 frames)");
  truth.frames.erase(truth.frames.begin(), truth.frames.begin() + kCmuConversionFrames);
  truth = resample(truth, 30.0);
  const PoseDatabase database = PoseDatabase::build(skeleton, database_motions, DatabaseOptions{});

  eval::FaultConfig faults;
  faults.events_per_second = 2.5;  // a short clip: several faults to show
  const eval::FaultedSequence input = eval::inject_faults(truth, faults, seed);

  Pipeline<> pipeline(database, posegraft_examples::limits_for(skeleton, database_motions));
  posegraft_examples::RunRecord run;
  double raw_faulty = 0, ours_faulty = 0, ours_clean = 0;
  int faulty = 0, clean = 0;
  std::vector<int> faulty_frames;
  for (std::size_t f = 0; f < input.frames.size(); ++f) {
    const PipelineOutput& out = pipeline.process(input.frames[f]);
    run.add(input.frames[f], out);
    const Pose& t = truth.frames[static_cast<std::size_t>(input.truth_frame[f])];
    const bool bad = std::any_of(input.corrupted[f].begin(), input.corrupted[f].begin() + skeleton.joint_count(),
                                 [](bool b) { return b; });
    if (bad) {
      raw_faulty += eval::mean_joint_position_error_m(skeleton, input.frames[f].pose, t);
      ours_faulty += eval::mean_joint_position_error_m(skeleton, out.pose, t);
      ++faulty;
      faulty_frames.push_back(static_cast<int>(f));
    } else {
      ours_clean += eval::mean_joint_position_error_m(skeleton, out.pose, t);
      ++clean;
    }
  }

  Motion repaired = truth;
  repaired.source = (fs::path(out_dir) / "repaired.bvh").string();
  for (std::size_t f = 0; f < run.output.size(); ++f) {
    repaired.frames[f] = run.output[f];
    repaired.frames[f].root_translation_m = input.frames[f].pose.root_translation_m;
  }
  io::write_bvh(repaired.source, repaired, test->layout);

  // Four faulty frames spread over the clip (the middle of four fault events where possible).
  std::vector<int> shown;
  for (const eval::FaultEvent& e : input.events) {
    if (shown.size() == 4) break;
    shown.push_back(std::min(e.first_frame + e.frame_count / 2, static_cast<int>(input.frames.size()) - 1));
  }
  if (shown.empty() && !input.frames.empty()) shown.push_back(0);
  draw_figure2(skeleton, run, shown, (fs::path(out_dir) / "figure2.svg").string());
  io::write_html_player((fs::path(out_dir) / "player.html").string(),
                        posegraft_examples::to_player_clip(skeleton, run, 30.0, held_out + " repaired by posegraft"));

  char summary[1024];
  std::snprintf(summary, sizeof summary,
                "held-out clip %s: %zu frames at 30 fps, %zu fault events (seed %llu), database %d samples from %zu clips\n"
                "faulty frames: %d, mean joint position error %.1f mm as input, %.1f mm repaired (%.0f%%)\n"
                "clean frames:  %d, changed by %.1f mm on average\n",
                held_out.c_str(), input.frames.size(), input.events.size(), seed, database.sample_count(),
                database_motions.size(), faulty, faulty ? 1000 * raw_faulty / faulty : 0.0,
                faulty ? 1000 * ours_faulty / faulty : 0.0, raw_faulty > 0 ? 100 * ours_faulty / raw_faulty : 0.0, clean,
                clean ? 1000 * ours_clean / clean : 0.0);
  std::printf("%s", summary);
  io::write_text_file_atomic((fs::path(out_dir) / "summary.txt").string(), summary);
  std::printf("wrote %s/{poses.svg, repaired.bvh, figure2.svg, player.html, summary.txt}\n", out_dir.c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "posegraft-demo: %s\n", e.what());
    return 1;
  }
}
