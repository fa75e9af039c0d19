// Fuzz target: LimitTable::parse, against the CMU skeleton and the Kinect v2 layout.
//
// Accepted input: every joint limit is usable on the per-frame path (unit bone axis,
// unit reference perpendicular to it, semi-axes in [0, pi], twist_min <= twist_max in
// [-pi, pi]); violation_rad() and clamp() give finite values and unit rotations for a
// fixed set of probe rotations (a table read from a file drives the per-frame path);
// and format() -> parse() gives back the same table: kinds and sources exactly,
// axes within 1e-6, angles within 2e-6 rad (format() writes 7 significant digits).
// Source notes: format() turns a carriage return inside a note into a space (a
// record is one line); the comparison allows exactly that.
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/core/math.hpp>
#include <posegraft/runtime/limit_table.hpp>

#include <vector>

using namespace posegraft;

namespace {

const std::vector<glm::quat>& probes() {
  static const std::vector<glm::quat> p = [] {
    std::vector<glm::quat> v;
    v.push_back(math::identity());
    const glm::vec3 axes[] = {{1.f, 0.f, 0.f}, {0.f, 1.f, 0.f}, {0.f, 0.f, 1.f}, {0.577f, 0.577f, -0.577f}};
    for (const glm::vec3& a : axes)
      for (float deg : {-179.9f, -90.f, -30.f, 1.f, 45.f, 120.f, 180.f})
        v.push_back(math::from_axis_angle(glm::normalize(a), deg * math::kPi / 180.f));
    v.push_back(math::quat_wxyz(-1.f, 0.f, 0.f, 0.f));  // identity, other sign
    return v;
  }();
  return p;
}

void check_table(const LimitTable& t, const Skeleton& s, const std::string& what) {
  FUZZ_CHECK(t.joint_count() == s.joint_count(), what + ": joint count");
  for (int j = 0; j < t.joint_count(); ++j) {
    const JointLimit& l = t.limit(j);
    const std::string at = what + ": joint " + s.joint_name(j) + ": ";
    FUZZ_CHECK(std::fabs(glm::length(l.axis) - 1.f) <= 1e-5f, at + "axis not unit");
    FUZZ_CHECK(std::fabs(glm::length(l.reference) - 1.f) <= 1e-5f, at + "reference not unit");
    FUZZ_CHECK(std::fabs(glm::dot(l.axis, l.reference)) <= 1e-4f, at + "reference not perpendicular to the axis");
    for (float a : {l.swing_u_pos, l.swing_u_neg, l.swing_v_pos, l.swing_v_neg})
      FUZZ_CHECK(a >= 0.f && a <= math::kPi * 1.000001f, at + "semi-axis " + fuzz::str(a) + " outside [0, pi]");
    FUZZ_CHECK(l.twist_min >= -math::kPi * 1.000001f && l.twist_max <= math::kPi * 1.000001f && l.twist_min <= l.twist_max,
               at + "twist range [" + fuzz::str(l.twist_min) + ", " + fuzz::str(l.twist_max) + "]");
    for (const glm::quat& q : probes()) {
      const float v = t.violation_rad(j, q);
      FUZZ_CHECK(std::isfinite(v) && v >= 0.f, at + "violation_rad = " + fuzz::str(v));
      const glm::quat c = t.clamp(j, q);
      FUZZ_CHECK(fuzz::finite(c) && std::fabs(fuzz::norm(c) - 1.f) <= 1e-4f, at + "clamp() gave a non-unit rotation");
      const float after = t.violation_rad(j, c);
      FUZZ_CHECK(std::isfinite(after), at + "violation of the clamped rotation not finite");
    }
  }
}

std::string note_as_written(std::string s) {
  for (char& c : s)
    if (c == '\r') c = ' ';
  while (!s.empty() && io::detail::is_blank(s.back())) s.pop_back();
  return s;
}

void check_one(const Skeleton& s, const std::string& text) {
  const std::string name = "fuzz-limits-" + s.name() + ".txt";
  LimitTable first;
  try {
    first = LimitTable::parse(text, name, s);
  } catch (const Error& e) {
    fuzz::check_rejection(e, name);
    return;
  }
  check_table(first, s, "first read");
  LimitTable second;
  const std::string written = first.format();
  try {
    second = LimitTable::parse(written, "rewritten-limits.txt", s);
  } catch (const Error& e) {
    FUZZ_CHECK(false, std::string("LimitTable::parse rejects what format() wrote: ") + e.what());
  }
  check_table(second, s, "second read");
  for (int j = 0; j < s.joint_count(); ++j) {
    const JointLimit& a = first.limit(j);
    const JointLimit& b = second.limit(j);
    const std::string at = "round trip, joint " + s.joint_name(j) + ": ";
    FUZZ_CHECK(a.kind == b.kind, at + "kind changed");
    FUZZ_CHECK(glm::length(a.axis - b.axis) <= 1e-6f, at + "axis changed");
    FUZZ_CHECK(glm::length(a.reference - b.reference) <= 1e-6f, at + "reference changed");
    const float ea[6] = {a.swing_u_pos, a.swing_u_neg, a.swing_v_pos, a.swing_v_neg, a.twist_min, a.twist_max};
    const float eb[6] = {b.swing_u_pos, b.swing_u_neg, b.swing_v_pos, b.swing_v_neg, b.twist_min, b.twist_max};
    for (int i = 0; i < 6; ++i)
      FUZZ_CHECK(std::fabs(ea[i] - eb[i]) <= 2e-6f, at + "extent " + std::to_string(i) + " " + fuzz::str(ea[i]) + " -> " + fuzz::str(eb[i]));
    FUZZ_CHECK(note_as_written(a.source) == b.source, at + "source note '" + a.source + "' -> '" + b.source + "'");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(fuzz::as_text(data, size));
  check_one(fuzz::cmu_skeleton(), text);
  check_one(fuzz::kinect_v2_skeleton(), text);
  return 0;
}
