// Fuzz target: PoseDatabase::load (the binary cache), through a temporary file (load
// takes a path; the fuzz input is written to it first).
//
// A cache carries two checksums, which random damage never survives. So every input
// is tried twice: as it is (checks the checksum rejection), and with both checksums
// recomputed (checks everything behind them: counts, sections, metadata, skeleton,
// links, rotations, feature rows) -- a crafted file has valid checksums too.
//
// Accepted input: counts, links, provenance, rotations and feature rows satisfy the
// documented invariants (finite unit rotations, successors -1 or in range, clips in
// range, feature rows exactly the features of their rotations with zero padding,
// constant joints constant); a ReplacementSolver can be built on
// the database and answers a query with in-range samples, finite costs and unit
// rotations; save() -> load() gives back exactly the same database.
// Rejected input: posegraft::Error naming the file.
#include "fuzz_support.hpp"

#include <posegraft/runtime/replacement_solver.hpp>
#include <posegraft/setup/pose_database.hpp>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

using namespace posegraft;

namespace {

std::string temp_path(const char* tag) {
  return (std::filesystem::temp_directory_path() /
          ("posegraft-fuzz-" + std::string(tag) + "-" + std::to_string(static_cast<long>(::getpid())) + ".pgdb"))
      .string();
}

void write_file(const std::string& path, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  FUZZ_CHECK(f != nullptr, "cannot create " + path);
  FUZZ_CHECK(size == 0 || std::fwrite(data, 1, size, f) == size, "cannot write " + path);
  FUZZ_CHECK(std::fclose(f) == 0, "cannot close " + path);
}

void check_database(const PoseDatabase& db, const std::string& what) {
  const int n = db.joint_count();
  const int count = db.sample_count();
  FUZZ_CHECK(n >= 1 && n <= kMaxJoints, what + ": joint count " + std::to_string(n));
  FUZZ_CHECK(count >= 0, what + ": sample count");
  const int stride = db.feature_stride();
  FUZZ_CHECK(stride % 8 == 0 && stride >= db.feature_dimension() && stride >= 8, what + ": stride " + std::to_string(stride));
  for (int b = 0; b < db.feature_joint_count(); ++b) {
    const int j = db.feature_joint(b);
    FUZZ_CHECK(j >= 0 && j < n && db.feature_block(j) == b, what + ": feature block " + std::to_string(b));
  }
  int blocks = 0;
  for (int j = 0; j < n; ++j) blocks += db.feature_block(j) >= 0 ? 1 : 0;
  FUZZ_CHECK(blocks == db.feature_joint_count(), what + ": feature blocks and joints disagree");
  for (int s = 0; s < count; ++s) {
    const std::string at = what + ": sample " + std::to_string(s);
    const int next = db.successor(s);
    FUZZ_CHECK(next >= -1 && next < count, at + " successor " + std::to_string(next));
    const SampleSource src = db.source(s);
    FUZZ_CHECK(src.clip >= 0 && src.clip < db.clip_count(), at + " clip " + std::to_string(src.clip));
    const glm::quat* q = db.sample_rotations(s);
    for (int j = 0; j < n; ++j)
      FUZZ_CHECK(fuzz::finite(q[j]) && std::fabs(fuzz::norm(q[j]) - 1.f) <= 1.01e-3f, at + " joint " + std::to_string(j) + " rotation not unit");
    const float* row = db.feature_row(s);
    for (int d = 0; d < stride; ++d) {
      FUZZ_CHECK(std::isfinite(row[d]), at + " feature " + std::to_string(d) + " not finite: " + fuzz::str(row[d]));
      if (d >= db.feature_dimension()) FUZZ_CHECK(row[d] == 0.f, at + " feature padding " + std::to_string(d) + " not zero");
    }
    for (int b = 0; b < db.feature_joint_count(); ++b) {
      float f[PoseDatabase::kFeatureFloatsPerJoint];
      PoseDatabase::rotation_feature(q[db.feature_joint(b)], f);
      FUZZ_CHECK(std::memcmp(f, row + PoseDatabase::kFeatureFloatsPerJoint * b, sizeof f) == 0,
                 at + " feature block " + std::to_string(b) + " is not the feature of its rotation");
    }
    for (int j = 0; j < n; ++j)
      if (db.feature_block(j) < 0)
        FUZZ_CHECK(fuzz::same_bits(q[j], db.constant_rotation(j)), at + " constant joint " + std::to_string(j) + " differs");
  }
}

void check_solver(const PoseDatabase& db) {
  if (db.sample_count() == 0 || db.sample_count() > 5000) return;
  ReplacementSolver<> solver(db);
  Pose input(db.joint_count());
  const glm::quat* q = db.sample_rotations(db.sample_count() / 2);
  for (int j = 0; j < db.joint_count(); ++j) input.local_rotations[static_cast<std::size_t>(j)] = q[j];
  ReplacementQuery query;
  query.input = &input;
  for (int j = 0; j < db.joint_count(); ++j) query.confident[static_cast<std::size_t>(j)] = (j % 3) != 1;
  query.top_k = 4;
  ReplacementResult result;
  Pose previous;
  for (int round = 0; round < 2; ++round) {
    // Round 0: first frame (no r_{t-1}); round 1: the first answer as r_{t-1}.
    if (round == 1) previous = result.composed;
    query.previous_output = round == 0 ? nullptr : &previous;
    solver.solve(query, result);
    FUZZ_CHECK(result.match_count >= 1 && result.match_count <= 4, "solver: " + std::to_string(result.match_count) + " matches");
    for (int i = 0; i < result.match_count; ++i) {
      const Match& m = result.matches[static_cast<std::size_t>(i)];
      FUZZ_CHECK(m.sample >= 0 && m.sample < db.sample_count(), "solver: match sample " + std::to_string(m.sample));
      FUZZ_CHECK(std::isfinite(m.cost) && m.cost >= 0.f, "solver: match cost " + fuzz::str(m.cost));
      if (i > 0) FUZZ_CHECK(m.cost >= result.matches[static_cast<std::size_t>(i) - 1].cost, "solver: costs not ascending");
    }
    for (int j = 0; j < db.joint_count(); ++j) {
      const glm::quat& r = result.composed.local_rotations[static_cast<std::size_t>(j)];
      FUZZ_CHECK(fuzz::finite(r) && std::fabs(fuzz::norm(r) - 1.f) <= 2e-3f, "solver: composed joint " + std::to_string(j) + " not unit");
    }
  }
}

void check_same(const PoseDatabase& a, const PoseDatabase& b) {
  FUZZ_CHECK(a.skeleton().name() == b.skeleton().name(), "round trip changed the skeleton name");
  fuzz::check_same_skeleton(a.skeleton(), b.skeleton(), "round trip");
  for (int j = 0; j < a.joint_count(); ++j)
    FUZZ_CHECK(a.skeleton().joint(j).source_index == b.skeleton().joint(j).source_index, "round trip changed a source index");
  const DatabaseOptions& oa = a.options();
  const DatabaseOptions& ob = b.options();
  FUZZ_CHECK(fuzz::same_bits(oa.frame_rate_hz, ob.frame_rate_hz) && oa.mirror == ob.mirror && oa.root == ob.root &&
                 oa.skip_leading_frames == ob.skip_leading_frames &&
                 fuzz::same_bits(oa.constant_joint_tolerance_rad, ob.constant_joint_tolerance_rad),
             "round trip changed the options");
  FUZZ_CHECK(a.clip_count() == b.clip_count(), "round trip changed the clip count");
  for (int c = 0; c < a.clip_count(); ++c) FUZZ_CHECK(a.clip_name(c) == b.clip_name(c), "round trip changed a clip name");
  FUZZ_CHECK(a.sample_count() == b.sample_count(), "round trip changed the sample count");
  FUZZ_CHECK(a.feature_stride() == b.feature_stride() && a.feature_joint_count() == b.feature_joint_count(),
             "round trip changed the feature layout");
  for (int j = 0; j < a.joint_count(); ++j) {
    FUZZ_CHECK(a.feature_block(j) == b.feature_block(j), "round trip changed the feature block of joint " + std::to_string(j));
    FUZZ_CHECK(fuzz::same_bits(a.constant_rotation(j), b.constant_rotation(j)), "round trip changed a constant rotation");
  }
  for (int s = 0; s < a.sample_count(); ++s) {
    const std::string at = "round trip, sample " + std::to_string(s) + ": ";
    FUZZ_CHECK(a.successor(s) == b.successor(s), at + "successor changed");
    const SampleSource sa = a.source(s), sb = b.source(s);
    FUZZ_CHECK(sa.clip == sb.clip && sa.frame == sb.frame && sa.mirrored == sb.mirrored, at + "provenance changed");
    for (int j = 0; j < a.joint_count(); ++j)
      FUZZ_CHECK(fuzz::same_bits(a.sample_rotations(s)[j], b.sample_rotations(s)[j]), at + "rotation changed");
    for (int d = 0; d < a.feature_stride(); ++d)
      FUZZ_CHECK(fuzz::same_bits(a.feature_row(s)[d], b.feature_row(s)[d]), at + "feature row changed");
  }
}

void check_file(const std::string& path) {
  PoseDatabase db;
  try {
    db = PoseDatabase::load(path);
  } catch (const Error& e) {
    fuzz::check_rejection(e, path);
    return;
  }
  check_database(db, "loaded");
  check_solver(db);
  const std::string again = temp_path("resaved");
  try {
    db.save(again);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("save() fails on a loaded database: ") + e.what());
  }
  PoseDatabase back;
  try {
    back = PoseDatabase::load(again);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("load() rejects what save() wrote: ") + e.what());
  }
  std::remove(again.c_str());
  check_same(db, back);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string path = temp_path("input");
  write_file(path, data, size);
  check_file(path);
  if (size >= detail::kCacheHeaderBytes) {
    // The same bytes with both checksums made valid.
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint64_t payload = detail::checksum64(fixed.data() + detail::kCacheHeaderBytes, size - detail::kCacheHeaderBytes, 1);
    std::memcpy(fixed.data() + 112, &payload, 8);
    const std::uint64_t header = detail::checksum64(fixed.data(), 120, 0);
    std::memcpy(fixed.data() + 120, &header, 8);
    if (std::memcmp(fixed.data(), data, size) != 0) {
      write_file(path, fixed.data(), size);
      check_file(path);
    }
  }
  std::remove(path.c_str());
  return 0;
}
