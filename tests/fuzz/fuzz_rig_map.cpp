// Fuzz target: parse_rig_map, then a RigAdapter of the CMU skeleton onto the Kinect v2
// layout when the map fits it.
//
// Accepted input: every required landmark is there; when the map fits the CMU skeleton,
// the adapter is built or refused with posegraft::Error (a degenerate bone), and a built
// one maps a few CMU frames onto the layout (finite unit rotations, finite root) and back
// within 0.1 mm (the delta transfer gives an unchanged pose back whatever the map says).
// Rejected input: posegraft::Error naming the input.
#include "fuzz_support.hpp"

#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/rig_map.hpp>

using namespace posegraft;

namespace {

const Motion& cmu_motion() {
  static const Motion m = [] {
    Motion c = io::read_bvh(std::string(POSEGRAFT_SAMPLE_DATA_DIR) + "/cmu/07_12.bvh").motion;
    c.frames = {c.frames[10], c.frames[120], c.frames[250]};  // of 264
    return c;
  }();
  return m;
}

void check_adapter(const RigMap& map) {
  const Motion& m = cmu_motion();
  if (!rig_map_fits(map, m.skeleton)) return;
  std::unique_ptr<RigAdapter> a;
  try {
    a = std::make_unique<RigAdapter>(m.skeleton, map, fuzz::kinect_v2_skeleton());
  } catch (const Error& e) {
    fuzz::check_rejection(e, "fuzz-rig-map.txt");
    return;
  }
  for (const Pose& p : m.frames) {
    Pose layout, back;
    a->to_layout(p, layout);
    for (int j = 0; j < layout.joint_count; ++j) {
      const glm::quat& q = layout.local_rotations[static_cast<std::size_t>(j)];
      FUZZ_CHECK(fuzz::finite(q) && std::fabs(fuzz::norm(q) - 1.f) <= 1e-4f, "layout rotation not unit");
    }
    FUZZ_CHECK(math::is_finite(layout.root_translation_m), "layout root not finite");
    a->to_rig(p, layout, layout, back);
    GlobalPose ga, gb;
    forward_kinematics(m.skeleton, p, ga);
    forward_kinematics(m.skeleton, back, gb);
    for (int j = 0; j < m.skeleton.joint_count(); ++j) {
      const float d = glm::length(ga.positions_m[static_cast<std::size_t>(j)] - gb.positions_m[static_cast<std::size_t>(j)]);
      FUZZ_CHECK(d < 1e-4f, "round trip moved joint " + m.skeleton.joint_name(j) + " by " + fuzz::str(d) + " m");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(fuzz::as_text(data, size));
  RigMap map;
  try {
    map = parse_rig_map(text, "fuzz-rig-map.txt");
  } catch (const Error& e) {
    fuzz::check_rejection(e, "fuzz-rig-map.txt");
    return 0;
  }
  for (const std::string& role : rig_map_required_roles()) FUZZ_CHECK(map.find(role) != nullptr, "accepted without " + role);
  check_adapter(map);
  return 0;
}
