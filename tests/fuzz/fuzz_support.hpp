// tests/fuzz/fuzz_support.hpp -- shared helpers of the reader fuzz targets.
//
// Every fuzz target is one translation unit defining LLVMFuzzerTestOneInput. It is
// linked either with libFuzzer (-fsanitize=fuzzer, clang only) or with
// corpus_main.cpp, which feeds every file of the seed corpus to the same function in
// the ordinary build. A broken invariant is reported by FUZZ_CHECK: message on
// stderr, then abort(), which libFuzzer records as a crash (with the input saved)
// and ctest as a failed test.
//
// The invariants checked by every target:
//   * accepted input: the data survives the writer (parse -> format -> parse gives
//     the same data, exactly where the format promises it, else within the stated
//     tolerance) and satisfies the reader's documented guarantees (finite values,
//     unit rotations, increasing times, ...);
//   * rejected input: a posegraft::Error (nothing else may escape) whose message is
//     not empty and names the input (the file name given to the reader).
#pragma once

#include <posegraft/core/layouts.hpp>
#include <posegraft/core/skeleton.hpp>
#include <posegraft/error.hpp>
#include <posegraft/setup/io/bvh.hpp>

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#define FUZZ_CHECK(cond, msg)                                                                       \
  do {                                                                                              \
    if (!(cond)) {                                                                                  \
      std::fprintf(stderr, "%s:%d: fuzz invariant broken: %s\n  %s\n", __FILE__, __LINE__, #cond, \
                   std::string(msg).c_str());                                                       \
      std::abort();                                                                                 \
    }                                                                                               \
  } while (0)

namespace fuzz {

inline std::string_view as_text(const std::uint8_t* data, std::size_t size) noexcept {
  return std::string_view(reinterpret_cast<const char*>(data), size);
}

/// A rejected input: the message is not empty and names the input.
inline void check_rejection(const posegraft::Error& e, const std::string& name) {
  const std::string what = e.what();
  FUZZ_CHECK(!what.empty(), "empty error message");
  FUZZ_CHECK(what.find(name) != std::string::npos, "error message does not name the input '" + name + "': " + what);
  FUZZ_CHECK(e.file() == name, "Error::file() is '" + e.file() + "', expected '" + name + "': " + what);
  FUZZ_CHECK(e.line() >= 0, "negative line number in: " + what);
}

/// Same bits (so -0 != +0 and NaN payloads count): "exactly the same data".
inline bool same_bits(float a, float b) noexcept { return std::memcmp(&a, &b, sizeof a) == 0; }
inline bool same_bits(double a, double b) noexcept { return std::memcmp(&a, &b, sizeof a) == 0; }
inline bool same_bits(const glm::vec3& a, const glm::vec3& b) noexcept {
  return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}
inline bool same_bits(const glm::quat& a, const glm::quat& b) noexcept {
  return same_bits(a.w, b.w) && same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z);
}

inline bool finite(const glm::quat& q) noexcept {
  return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}
inline bool finite(const glm::vec3& v) noexcept { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
inline float norm(const glm::quat& q) noexcept { return std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z); }

/// Rotation angle between two unit quaternions (sign-invariant), radians, in double.
/// atan2 of the relative rotation's vector and scalar parts: acos of the dot product
/// would turn float rounding (~6e-8) into ~1e-3 rad for nearly equal rotations.
inline double angle_between(const glm::quat& a, const glm::quat& b) noexcept {
  const double aw = a.w, ax = a.x, ay = a.y, az = a.z, bw = b.w, bx = b.x, by = b.y, bz = b.z;
  // conj(a) * b
  const double w = aw * bw + ax * bx + ay * by + az * bz;
  const double x = aw * bx - ax * bw - ay * bz + az * by;
  const double y = aw * by + ax * bz - ay * bw - az * bx;
  const double z = aw * bz - ax * by + ay * bx - az * bw;
  return 2.0 * std::atan2(std::sqrt(x * x + y * y + z * z), std::fabs(w));
}

/// |a - b| within `rel` of the larger magnitude (or `abs` near zero).
inline bool close(double a, double b, double rel, double abs = 0.0) noexcept {
  return std::fabs(a - b) <= std::fmax(abs, rel * std::fmax(std::fabs(a), std::fabs(b)));
}

inline std::string str(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.17g", v);
  return buffer;
}

/// Joint-for-joint equality of two skeletons (names, parents, offsets, mirrors, end sites).
inline void check_same_skeleton(const posegraft::Skeleton& a, const posegraft::Skeleton& b, const char* what) {
  FUZZ_CHECK(a.joint_count() == b.joint_count(), std::string(what) + ": joint count " + std::to_string(a.joint_count()) +
                                                     " vs " + std::to_string(b.joint_count()));
  for (int j = 0; j < a.joint_count(); ++j) {
    const posegraft::JointDesc& x = a.joint(j);
    const posegraft::JointDesc& y = b.joint(j);
    const std::string at = std::string(what) + ": joint " + std::to_string(j) + " '" + x.name + "'";
    FUZZ_CHECK(x.name == y.name, at + " renamed to '" + y.name + "'");
    FUZZ_CHECK(x.parent == y.parent, at + " parent changed");
    FUZZ_CHECK(same_bits(x.offset_m, y.offset_m), at + " offset changed");
    FUZZ_CHECK(a.mirror(j) == b.mirror(j), at + " mirror changed");
    FUZZ_CHECK(x.has_end_site == y.has_end_site, at + " end site appeared/disappeared");
    if (x.has_end_site) FUZZ_CHECK(same_bits(x.end_site_m, y.end_site_m), at + " end site changed");
  }
}

#ifndef POSEGRAFT_SAMPLE_DATA_DIR
#error "fuzz targets need POSEGRAFT_SAMPLE_DATA_DIR (the CMU sample clips give the CMU skeleton)"
#endif

/// The CMU skeleton (43 joints), read once from a sample clip.
inline const posegraft::Skeleton& cmu_skeleton() {
  static const posegraft::Skeleton s = posegraft::io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/07_12.bvh").motion.skeleton;
  return s;
}

inline const posegraft::Skeleton& kinect_v2_skeleton() {
  static const posegraft::Skeleton s = posegraft::layouts::kinect_v2();
  return s;
}

}  // namespace fuzz
