// examples/support/database_setup.hpp -- building a PoseDatabase from a folder of
// BVH files for a given pipeline skeleton (shared by posegraft-repair, the demo and
// the evaluation). Not part of the library: examples only.
#pragma once

#include <posegraft/posegraft.hpp>
#include <posegraft/setup/pose_database.hpp>
#include <posegraft/setup/retarget.hpp>
#include <posegraft/setup/rig_map.hpp>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace posegraft_examples {

/// Same joint names and parents in the same order.
inline bool same_skeleton(const posegraft::Skeleton& a, const posegraft::Skeleton& b) {
  if (a.joint_count() != b.joint_count()) return false;
  for (int j = 0; j < a.joint_count(); ++j)
    if (a.joint_name(j) != b.joint_name(j) || a.parent(j) != b.parent(j)) return false;
  return true;
}

/// Every *.bvh of `dir` (sorted by name), except the files in `exclude` (compared by
/// canonical path). Throws posegraft::Error when the folder cannot be read. With
/// `skipped`, an entry that is not a regular file (a folder named x.bvh) is left out and
/// described there ("DIR/x.bvh: not a regular file"); without, it is listed (and its
/// read fails).
inline std::vector<std::string> bvh_files(const std::string& dir, const std::vector<std::string>& exclude = {},
                                          std::vector<std::string>* skipped = nullptr) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw posegraft::Error(dir, 0, "not a directory");
  std::vector<fs::path> skip;
  for (const std::string& e : exclude) {
    const fs::path c = fs::weakly_canonical(e, ec);
    if (!ec) skip.push_back(c);
  }
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".bvh") continue;
    const fs::path c = fs::weakly_canonical(entry.path(), ec);
    if (std::find(skip.begin(), skip.end(), c) != skip.end()) continue;
    if (skipped && !fs::is_regular_file(entry.path(), ec)) {
      skipped->push_back(entry.path().string() + ": not a regular file" + (fs::is_directory(entry.path(), ec) ? " (a directory)" : ""));
      continue;
    }
    files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end());
  if (skipped) std::sort(skipped->begin(), skipped->end());
  return files;
}

/// The motions of `files` expressed on `target`, without their leading conversion frames
/// (posegraft::conversion_frames: a T-pose and its blend): a file of the same skeleton is used
/// as it is; another rig is mapped onto a built-in layout through the first rig map that fits
/// its joint names (`rig_maps`, then posegraft::builtin_rig_maps(): CMU, Bandai, Mixamo, UE
/// mannequin); onto another target (the CMU rig itself) only the same skeleton fits. Throws
/// posegraft::Error naming the file when a file cannot be read or mapped -- unless `skipped`
/// is given: then such a file is left out and its error message appended there (a folder of
/// many clips with one broken file still gives a database).
inline std::vector<posegraft::Motion> load_motions_for(const posegraft::Skeleton& target,
                                                       const std::vector<std::string>& files,
                                                       std::vector<std::string>* skipped = nullptr,
                                                       const std::vector<posegraft::RigMap>& rig_maps = {}) {
  std::vector<posegraft::Motion> motions;
  motions.reserve(files.size());
  const bool layout = !posegraft::builtin_layout_name(target).empty() &&
                      posegraft::builtin_layout_name(target) == target.name();
  for (const std::string& f : files) {
    try {
      posegraft::io::BvhFile clip = posegraft::io::read_bvh(f);
      posegraft::drop_conversion_frames(clip.motion);  // a converter's T-pose and blend: no motion anyone performed
      if (same_skeleton(clip.motion.skeleton, target)) {
        motions.push_back(std::move(clip.motion));
        continue;
      }
      if (!layout)
        throw posegraft::Error(f, 0, "skeleton differs from the input's ('" + target.name() +
                                         "'), and only a built-in layout takes other rigs");
      const posegraft::RigMap* map = posegraft::rig_map_for(clip.motion.skeleton, rig_maps);
      if (!map)
        throw posegraft::Error(f, 0, "skeleton differs from the input's and no rig map fits its joint names (built in: cmu, "
                                     "bandai, mixamo, ue_mannequin); pass --rig-map FILE (docs/formats.md, \"Rig maps\")");
      const posegraft::RigAdapter adapter(clip.motion.skeleton, *map, target);
      motions.push_back(adapter.to_layout(clip.motion));
    } catch (const posegraft::Error& e) {
      if (!skipped) throw;
      skipped->push_back(e.what());
    }
  }
  return motions;
}

/// The range-of-motion limits a pipeline over `motions` uses: the literature table of
/// `skeleton` widened by the extents learned from the motions (docs/confidence.md:
/// percentile 99.9 + 10 degrees, hinge screening; each motion's leading conversion frames,
/// a T-pose and its blend (posegraft::conversion_frames), are left out).
inline posegraft::LimitTable limits_for(const posegraft::Skeleton& skeleton, const std::vector<posegraft::Motion>& motions) {
  posegraft::LearnOptions options;
  options.widen_only = true;
  const posegraft::LimitTable defaults = posegraft::LimitTable::defaults_for(skeleton);
  // copies only when some motion still has them (load_motions_for's have not)
  bool any = false;
  for (const posegraft::Motion& m : motions) any = any || posegraft::conversion_frames(m) > 0;
  if (!any) return posegraft::LimitTable::learn(skeleton, motions, defaults, options);
  std::vector<posegraft::Motion> performed = motions;
  for (posegraft::Motion& m : performed) posegraft::drop_conversion_frames(m);
  return posegraft::LimitTable::learn(skeleton, performed, defaults, options);
}

}  // namespace posegraft_examples
