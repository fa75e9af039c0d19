// The engine's own interface to posegraft: plain functions, no exceptions across it.
#pragma once

namespace avatar {
struct Repair;
/// Setup: a pipeline over the database of one BVH clip; nullptr when setup failed.
Repair* make_repair(const char* bvh_path) noexcept;
/// Runs the clip's first `frames` frames through the pipeline; the number processed.
int run_frames(Repair& repair, int frames) noexcept;
void destroy(Repair* repair) noexcept;
}  // namespace avatar
