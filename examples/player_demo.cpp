// posegraft-player-demo: writes the self-contained HTML player for CMU clips, with
// the clip as both input and output and no labels, so that the viewer can be seen
// (and its loading time measured) before any repair runs.
//
//   posegraft-player-demo --bvh FILE [--bvh FILE ...] --out OUT.html
//                         [--fps HZ] [--seconds S] [--title TEXT]
//
// Every clip loses its frame 0 (the converter's synthetic T-pose, see
// examples/data/cmu/SOURCES.md), is resampled to --fps (default 30, a depth sensor's
// rate) and appended to the previous ones; all clips must share one skeleton. With
// --seconds the sequence is cut, or repeated and then cut, to exactly that length
// (docs/viewer.md uses a 2-minute clip made that way to measure loading time).
#include <posegraft/core/motion.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/tools/html_player.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

using namespace posegraft;

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: posegraft-player-demo --bvh FILE [--bvh FILE ...] --out OUT.html [--fps HZ] [--seconds S] "
               "[--title TEXT]\n");
  return 2;
}

int run(int argc, char** argv) {
  std::vector<std::string> files;
  std::string out, title;
  double fps = 30.0, seconds = 0.0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return usage();
    const std::string v = argv[++i];
    if (a == "--bvh") files.push_back(v);
    else if (a == "--out") out = v;
    else if (a == "--title") title = v;
    else if (a == "--fps") fps = std::atof(v.c_str());
    else if (a == "--seconds") seconds = std::atof(v.c_str());
    else return usage();
  }
  if (files.empty() || out.empty() || !(fps > 0.0) || seconds < 0.0) return usage();

  Motion all;
  for (const std::string& file : files) {
    io::BvhFile clip = io::read_bvh(file);
    Motion& m = clip.motion;
    if (m.frames.size() < 3) throw Error(file, 0, "clip has fewer than 3 frames");
    m.frames.erase(m.frames.begin());  // frame 0: synthetic T-pose
    Motion r = resample(m, fps);
    if (all.frames.empty()) {
      all = std::move(r);
      continue;
    }
    bool same = r.skeleton.joint_count() == all.skeleton.joint_count();
    for (int j = 0; same && j < all.skeleton.joint_count(); ++j)
      same = r.skeleton.joint_name(j) == all.skeleton.joint_name(j) && r.skeleton.parent(j) == all.skeleton.parent(j);
    if (!same) throw Error(file, 0, "skeleton differs from the first clip's; clips can only be joined on one skeleton");
    all.frames.insert(all.frames.end(), r.frames.begin(), r.frames.end());
  }
  if (seconds > 0.0) {
    const auto want = static_cast<std::size_t>(std::llround(seconds * fps));
    const std::size_t have = all.frames.size();
    all.frames.reserve(want);
    for (std::size_t k = have; k < want; ++k) all.frames.push_back(all.frames[k % have]);
    all.frames.resize(want);
  }
  if (title.empty()) {
    title = files.size() == 1 ? files.front() : std::to_string(files.size()) + " CMU clips";
    title += " (input = output, no labels)";
  }
  const io::PlayerClip clip = io::make_player_clip(all.skeleton, all.frames, all.frames, fps, title);
  io::write_html_player(out, clip);
  std::printf("%s: %zu frames at %g fps (%.1f s), %d joints\n", out.c_str(), all.frames.size(), fps,
              static_cast<double>(all.frames.size()) / fps, all.skeleton.joint_count());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const Error& e) {
    std::fprintf(stderr, "posegraft-player-demo: %s\n", e.what());
    return 1;
  }
}
