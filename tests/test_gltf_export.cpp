// The route to engines (docs/formats.md, "To glTF 2.0"): posegraft-repair's BVH output
// converted by Debian's assimp-utils (`assimp export out.bvh out.gltf`), read back here
// with a small JSON reader, and every joint of every frame compared with posegraft's own
// forward kinematics of the BVH. POSEGRAFT_ASSIMP is the assimp program CMake found
// (empty: the test fails and says which package to install).
#include <posegraft/core/layouts.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/setup/retarget.hpp>

#include "rig_test_support.hpp"

#include <catch2/catch.hpp>


#include <glm/gtc/quaternion.hpp>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace posegraft;

namespace {

// --- a JSON reader just large enough for glTF ------------------------------------------
struct Json {
  enum Kind { null, boolean, number, string, array, object } kind = null;
  double num = 0.0;
  std::string str;
  std::vector<Json> items;
  std::map<std::string, Json> members;
  const Json& operator[](const std::string& k) const {
    static const Json none;
    const auto it = members.find(k);
    return it == members.end() ? none : it->second;
  }
  const Json& operator[](std::size_t i) const { return items.at(i); }
  bool has(const std::string& k) const { return members.count(k) > 0; }
  int as_int() const { return static_cast<int>(num); }
};

struct JsonParser {
  const std::string& t;
  std::size_t p = 0;
  void ws() {
    while (p < t.size() && std::strchr(" \t\r\n", t[p])) ++p;
  }
  char peek() {
    ws();
    if (p >= t.size()) throw std::runtime_error("json: unexpected end");
    return t[p];
  }
  void expect(char c) {
    if (peek() != c) throw std::runtime_error(std::string("json: expected ") + c + " at " + std::to_string(p));
    ++p;
  }
  std::string text() {
    expect('"');
    std::string s;
    while (p < t.size() && t[p] != '"') {
      if (t[p] == '\\') ++p;  // glTF names here need no escapes beyond the next character
      s += t[p++];
    }
    ++p;
    return s;
  }
  Json value() {
    Json v;
    const char c = peek();
    if (c == '{') {
      v.kind = Json::object;
      ++p;
      if (peek() == '}') return ++p, v;
      for (;;) {
        const std::string k = text();
        expect(':');
        v.members[k] = value();
        if (peek() == ',') { ++p; continue; }
        expect('}');
        return v;
      }
    }
    if (c == '[') {
      v.kind = Json::array;
      ++p;
      if (peek() == ']') return ++p, v;
      for (;;) {
        v.items.push_back(value());
        if (peek() == ',') { ++p; continue; }
        expect(']');
        return v;
      }
    }
    if (c == '"') {
      v.kind = Json::string;
      v.str = text();
      return v;
    }
    for (const char* word : {"true", "false", "null"}) {
      if (t.compare(p, std::strlen(word), word) == 0) {
        p += std::strlen(word);
        v.kind = word[0] == 'n' ? Json::null : Json::boolean;
        v.num = word[0] == 't';
        return v;
      }
    }
    v.kind = Json::number;
    char* end = nullptr;
    v.num = std::strtod(t.c_str() + p, &end);
    if (end == t.c_str() + p) throw std::runtime_error("json: bad value at " + std::to_string(p));
    p = static_cast<std::size_t>(end - t.c_str());
    return v;
  }
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A glTF file's nodes and its first animation, sampled at its keyframes.
struct Gltf {
  Json doc;
  std::string bin;
  /// The floats of accessor `a` (SCALAR, VEC3 or VEC4 of FLOAT), tightly packed.
  std::vector<float> floats(int a) const {
    const Json& acc = doc["accessors"][static_cast<std::size_t>(a)];
    REQUIRE(acc["componentType"].as_int() == 5126);
    const std::string type = acc["type"].str;
    const int width = type == "SCALAR" ? 1 : type == "VEC3" ? 3 : type == "VEC4" ? 4 : 0;
    REQUIRE(width > 0);
    const Json& view = doc["bufferViews"][static_cast<std::size_t>(acc["bufferView"].as_int())];
    const int stride = view.has("byteStride") ? view["byteStride"].as_int() : 4 * width;
    const std::size_t start = static_cast<std::size_t>(view["byteOffset"].num + acc["byteOffset"].num);
    std::vector<float> out;
    for (int i = 0; i < acc["count"].as_int(); ++i)
      for (int k = 0; k < width; ++k) {
        float f = 0.f;
        const std::size_t at = start + static_cast<std::size_t>(i * stride + 4 * k);
        REQUIRE(at + 4 <= bin.size());
        std::memcpy(&f, bin.data() + at, 4);
        out.push_back(f);
      }
    return out;
  }
};

Gltf read_gltf(const fs::path& path) {
  Gltf g;
  const std::string text = slurp(path);
  JsonParser parser{text};
  g.doc = parser.value();
  REQUIRE(g.doc["asset"]["version"].str == "2.0");
  REQUIRE(g.doc["buffers"].items.size() == 1);
  g.bin = slurp(path.parent_path() / g.doc["buffers"][0]["uri"].str);
  return g;
}

/// Largest distance (in the BVH file's units) between the glTF joints and posegraft's FK of
/// `motion`, over every frame; also checks the keyframe count and times.
double max_joint_error(const Gltf& g, const Motion& motion, double unit_scale_m) {
  const Json& nodes = g.doc["nodes"];
  const Skeleton& s = motion.skeleton;
  std::map<std::string, int> node_of;
  std::vector<int> parent(nodes.items.size(), -1);
  for (std::size_t n = 0; n < nodes.items.size(); ++n) {
    node_of[nodes[n]["name"].str] = static_cast<int>(n);
    for (const Json& c : nodes[n]["children"].items) parent[static_cast<std::size_t>(c.as_int())] = static_cast<int>(n);
  }
  for (int j = 0; j < s.joint_count(); ++j) REQUIRE(node_of.count(s.joint_name(j)));
  // Rest TRS of every node (a matrix is taken as a translation: assimp writes the root's
  // rest that way, without rotation), then the animation's keyframes over it.
  const std::size_t n_nodes = nodes.items.size();
  std::vector<glm::vec3> rest_t(n_nodes, glm::vec3(0.f));
  std::vector<glm::quat> rest_r(n_nodes, glm::quat(1.f, 0.f, 0.f, 0.f));
  for (std::size_t n = 0; n < n_nodes; ++n) {
    const Json& nd = nodes[n];
    if (nd.has("translation")) rest_t[n] = glm::vec3(nd["translation"][0].num, nd["translation"][1].num, nd["translation"][2].num);
    if (nd.has("rotation"))
      rest_r[n] = glm::quat(static_cast<float>(nd["rotation"][3].num), static_cast<float>(nd["rotation"][0].num),
                            static_cast<float>(nd["rotation"][1].num), static_cast<float>(nd["rotation"][2].num));
    if (nd.has("matrix")) rest_t[n] = glm::vec3(nd["matrix"][12].num, nd["matrix"][13].num, nd["matrix"][14].num);
  }
  REQUIRE(g.doc["animations"].items.size() == 1);
  const Json& anim = g.doc["animations"][0];
  std::vector<std::vector<float>> t_keys(n_nodes), r_keys(n_nodes);
  for (const Json& ch : anim["channels"].items) {
    const Json& sampler = anim["samplers"][static_cast<std::size_t>(ch["sampler"].as_int())];
    const auto node = static_cast<std::size_t>(ch["target"]["node"].as_int());
    const std::string path = ch["target"]["path"].str;
    // glTF 2.0 (3.7.2.1): an animated node has no matrix (Assimp writes a root OFFSET as one)
    CHECK_FALSE(nodes[node].has("matrix"));
    const std::vector<float> times = g.floats(sampler["input"].as_int());
    std::vector<float> values = g.floats(sampler["output"].as_int());
    if (times.size() == 1) continue;  // a constant channel (assimp writes them for scale and offsets)
    REQUIRE(static_cast<int>(times.size()) == motion.frame_count());
    for (std::size_t f = 0; f < times.size(); ++f) CHECK(times[f] == Approx(f * motion.frame_time_s).margin(1e-4));
    if (path == "translation") t_keys[node] = values;
    if (path == "rotation") r_keys[node] = values;
  }
  double worst = 0.0;
  GlobalPose fk;
  std::vector<glm::vec3> pos(n_nodes);
  std::vector<glm::quat> rot(n_nodes);
  for (int f = 0; f < motion.frame_count(); ++f) {
    const auto fu = static_cast<std::size_t>(f);
    forward_kinematics(s, motion.frames[fu], fk);
    for (std::size_t n = 0; n < n_nodes; ++n) {  // assimp lists parents first
      glm::vec3 t = rest_t[n];
      glm::quat r = rest_r[n];
      if (!t_keys[n].empty()) t = glm::vec3(t_keys[n][3 * fu], t_keys[n][3 * fu + 1], t_keys[n][3 * fu + 2]);
      if (!r_keys[n].empty()) r = glm::quat(r_keys[n][4 * fu + 3], r_keys[n][4 * fu], r_keys[n][4 * fu + 1], r_keys[n][4 * fu + 2]);
      const int p = parent[n];
      REQUIRE(p < static_cast<int>(n));
      pos[n] = p < 0 ? t : pos[static_cast<std::size_t>(p)] + rot[static_cast<std::size_t>(p)] * t;
      rot[n] = p < 0 ? r : rot[static_cast<std::size_t>(p)] * r;
    }
    for (int j = 0; j < s.joint_count(); ++j) {
      const glm::vec3 expected = fk.positions_m[static_cast<std::size_t>(j)] / static_cast<float>(unit_scale_m);
      worst = std::max(worst, static_cast<double>(glm::length(pos[static_cast<std::size_t>(node_of[s.joint_name(j)])] - expected)));
    }
  }
  return worst;
}

}  // namespace

TEST_CASE("assimp converts posegraft-repair's BVH output to glTF 2.0 faithfully", "[gltf]") {
  const std::string assimp = POSEGRAFT_ASSIMP;
  if (assimp.empty()) FAIL("assimp not found at configure time: apt-get install assimp-utils, then re-run cmake");
  const fs::path dir = fs::temp_directory_path() / ("posegraft-gltf-" + std::to_string(std::rand()));
  const fs::path sample = fs::path(POSEGRAFT_SAMPLE_DATA_DIR);
  fs::create_directories(dir / "db");
  for (const char* f : {"09_01.bvh", "13_11.bvh"}) fs::copy_file(sample / "cmu" / f, dir / "db" / f);
  // What the tool writes for three kinds of input: the CMU rig as read (6 root + 3
  // channels, Z Y X root order), a Kinect v2 recording (the layout, its root above the
  // floor), and a rig with six channels on every joint (the Bandai habit; a renamed CMU clip).
  io::BvhFile cmu = io::read_bvh((sample / "cmu" / "07_01.bvh").string());
  cmu.motion.frames.resize(240);
  io::write_bvh((dir / "cmu.bvh").string(), cmu.motion, cmu.layout);
  const Motion mixamo = rig_test_support::renamed(cmu.motion, rig_test_support::mixamo_names(), "", "LeftToeBase", "RightToeBase");
  io::BvhLayout six = io::default_bvh_layout(mixamo.skeleton);
  for (auto& c : six.channels)
    c = {io::BvhChannel::x_position, io::BvhChannel::y_position, io::BvhChannel::z_position,
         io::BvhChannel::z_rotation, io::BvhChannel::x_rotation, io::BvhChannel::y_rotation};
  io::write_bvh((dir / "six.bvh").string(), mixamo, six);
  const std::string tool = std::string("\"") + POSEGRAFT_TOOLS_DIR + "/posegraft-repair\" --quiet --database \"" + (dir / "db").string() + "\"";
  struct Case {
    const char* name;
    std::string input;
  };
  for (const Case& c : {Case{"cmu", "\"" + (dir / "cmu.bvh").string() + "\""},
                        Case{"kinect_v2", "\"" + (sample / "kinect" / "Ges01_wavehand.csv").string() + "\" --input-format kinect2-csv"},
                        Case{"six_channels", "\"" + (dir / "six.bvh").string() + "\""}}) {
    INFO(c.name);
    const fs::path out = dir / (std::string(c.name) + "_out.bvh"), gltf = dir / (std::string(c.name) + ".gltf");
    const std::string repair = tool + " --input " + c.input + " --output \"" + out.string() + "\"";
    REQUIRE(std::system(repair.c_str()) == 0);
    const std::string cmd = "\"" + assimp + "\" export \"" + out.string() + "\" \"" + gltf.string() + "\" >/dev/null 2>&1";
    REQUIRE(std::system(cmd.c_str()) == 0);
    const Gltf g = read_gltf(gltf);
    // posegraft's own reading of the file the tool wrote is the reference
    const io::BvhFile back = io::read_bvh(out.string());
    const double err = max_joint_error(g, back.motion, back.layout.unit_scale_m);
    WARN(c.name << ": glTF joints within " << err * back.layout.unit_scale_m * 1000.0 << " mm of posegraft's FK over "
                << back.motion.frame_count() << " frames (glTF units: the BVH's, x " << back.layout.unit_scale_m << " m)");
    CHECK(err * back.layout.unit_scale_m < 1e-4);  // 0.1 mm
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
}
