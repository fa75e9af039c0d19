// HTML player writer: the page carries the clip exactly (checked by parsing the
// embedded JSON with a strict little parser and decoding it as the page does),
// escaping is safe, validation names the problem, writes are atomic, limbs are
// grouped right on every built-in layout and on the CMU skeleton.
// (The page's script itself runs in a real browser in tests/browser/.)
#include <posegraft/core/layouts.hpp>
#include <posegraft/runtime/joint_confidence.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/tools/html_player.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace posegraft;
namespace fs = std::filesystem;

// The player's label and cue values are the confidence stage's, so that callers convert
// with a static_cast (and the page's cue names stay right).
static_assert(static_cast<int>(io::PlayerLabel::confident) == static_cast<int>(Label::confident) &&
              static_cast<int>(io::PlayerLabel::low) == static_cast<int>(Label::low) &&
              static_cast<int>(io::PlayerLabel::missing) == static_cast<int>(Label::missing));
static_assert(static_cast<int>(io::PlayerCue::none) == static_cast<int>(Cue::none) &&
              static_cast<int>(io::PlayerCue::sensor) == static_cast<int>(Cue::sensor) &&
              static_cast<int>(io::PlayerCue::continuity) == static_cast<int>(Cue::continuity) &&
              static_cast<int>(io::PlayerCue::range_of_motion) == static_cast<int>(Cue::range_of_motion) &&
              static_cast<int>(io::PlayerCue::interference) == static_cast<int>(Cue::interference) &&
              static_cast<int>(io::PlayerCue::hierarchy) == static_cast<int>(Cue::hierarchy));

namespace {

// --- a strict JSON parser (RFC 8259 grammar), enough to read the data block back ----
struct Json {
  enum Type { null_t, bool_t, number_t, string_t, array_t, object_t } type = null_t;
  bool boolean = false;
  double number = 0.0;
  std::string text;
  std::vector<Json> items;
  std::map<std::string, Json> members;

  const Json& operator[](const std::string& key) const {
    const auto it = members.find(key);
    if (it == members.end()) throw std::runtime_error("no member '" + key + "'");
    return it->second;
  }
  const Json& operator[](std::size_t i) const { return items.at(i); }
  std::size_t size() const { return type == array_t ? items.size() : members.size(); }
  long long integer() const {
    if (type != number_t || number != std::floor(number)) throw std::runtime_error("not an integer");
    return static_cast<long long>(number);
  }
};

class JsonParser {
 public:
  explicit JsonParser(const std::string& s) : s_(s) {}
  Json parse() {
    Json v = value();
    blank();
    if (i_ != s_.size()) fail("trailing characters");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error("JSON: " + what + " at offset " + std::to_string(i_));
  }
  void blank() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  bool eat(char c) {
    blank();
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!eat(c)) fail(std::string("expected '") + c + "'");
  }
  Json value() {
    blank();
    if (i_ >= s_.size()) fail("unexpected end");
    Json v;
    const char c = s_[i_];
    if (c == '{') {
      v.type = Json::object_t;
      ++i_;
      if (eat('}')) return v;
      do {
        blank();
        if (i_ >= s_.size() || s_[i_] != '"') fail("expected a key");
        const std::string key = string();
        expect(':');
        if (!v.members.emplace(key, value()).second) fail("duplicate key " + key);
      } while (eat(','));
      expect('}');
    } else if (c == '[') {
      v.type = Json::array_t;
      ++i_;
      if (eat(']')) return v;
      do v.items.push_back(value());
      while (eat(','));
      expect(']');
    } else if (c == '"') {
      v.type = Json::string_t;
      v.text = string();
    } else if (s_.compare(i_, 4, "null") == 0) {
      i_ += 4;
    } else if (s_.compare(i_, 4, "true") == 0 || s_.compare(i_, 5, "false") == 0) {
      v.type = Json::bool_t;
      v.boolean = s_[i_] == 't';
      i_ += v.boolean ? 4 : 5;
    } else {
      v.type = Json::number_t;
      v.number = number();
    }
    return v;
  }
  double number() {
    const std::size_t start = i_;
    if (i_ < s_.size() && s_[i_] == '-') ++i_;
    const auto digits = [&] {
      const std::size_t d = i_;
      while (i_ < s_.size() && s_[i_] >= '0' && s_[i_] <= '9') ++i_;
      return i_ - d;
    };
    const std::size_t int_start = i_;
    const std::size_t n = digits();
    if (n == 0 || (n > 1 && s_[int_start] == '0')) fail("bad number");
    if (i_ < s_.size() && s_[i_] == '.') {
      ++i_;
      if (digits() == 0) fail("bad fraction");
    }
    if (i_ < s_.size() && (s_[i_] == 'e' || s_[i_] == 'E')) {
      ++i_;
      if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) ++i_;
      if (digits() == 0) fail("bad exponent");
    }
    return std::stod(s_.substr(start, i_ - start));
  }
  static void put_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (cp >> 18));
      out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }
  unsigned hex4() {
    if (i_ + 4 > s_.size()) fail("short \\u escape");
    unsigned v = 0;
    for (int k = 0; k < 4; ++k) {
      const char h = s_[i_++];
      v <<= 4;
      if (h >= '0' && h <= '9') v |= static_cast<unsigned>(h - '0');
      else if (h >= 'a' && h <= 'f') v |= static_cast<unsigned>(h - 'a' + 10);
      else if (h >= 'A' && h <= 'F') v |= static_cast<unsigned>(h - 'A' + 10);
      else fail("bad hex digit");
    }
    return v;
  }
  std::string string() {
    ++i_;  // opening quote
    std::string out;
    for (;;) {
      if (i_ >= s_.size()) fail("unterminated string");
      const unsigned char c = static_cast<unsigned char>(s_[i_++]);
      if (c == '"') return out;
      if (c < 0x20) fail("raw control character in string");
      if (c != '\\') {
        out += static_cast<char>(c);
        continue;
      }
      if (i_ >= s_.size()) fail("unterminated escape");
      const char e = s_[i_++];
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          unsigned cp = hex4();
          if (cp >= 0xD800 && cp < 0xDC00) {
            if (s_.compare(i_, 2, "\\u") != 0) fail("lone surrogate");
            i_ += 2;
            const unsigned lo = hex4();
            cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
          }
          put_utf8(out, cp);
          break;
        }
        default: fail("bad escape");
      }
    }
  }

  const std::string& s_;
  std::size_t i_ = 0;
};

const std::string kDataOpen = "<script type=\"application/json\" id=\"posegraft-data\">";

std::string data_block(const std::string& page) {
  const std::size_t a = page.find(kDataOpen);
  REQUIRE(a != std::string::npos);
  const std::size_t b = page.find("</script>", a);
  REQUIRE(b != std::string::npos);
  return page.substr(a + kDataOpen.size(), b - a - kDataOpen.size());
}

Json page_data(const std::string& page) { return JsonParser(data_block(page)).parse(); }

std::size_t count(const std::string& hay, const std::string& needle) {
  std::size_t n = 0;
  for (std::size_t p = hay.find(needle); p != std::string::npos; p = hay.find(needle, p + 1)) ++n;
  return n;
}

// What the page decodes: integer millimetres per frame and point, NaN-free (absent
// points hold their previous coded value), plus absent flags.
struct Decoded {
  std::vector<long long> input, output;   // frames * points * 3
  std::vector<char> input_absent, output_absent;  // frames * points
};

// Reference decoder of the position streams, written from the codec's description
// in html_player.hpp: zigzag values as tokens 2z, zero runs as 2L+1, base64url digits
// of 5 bits, least significant first, bit 5 set on all but a token's last digit.
std::vector<long long> decode_stream(const std::string& s, std::size_t count) {
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  std::vector<long long> values;
  for (std::size_t i = 0; i < s.size();) {
    unsigned long long t = 0;
    int shift = 0;
    std::size_t c = 32;
    while (c & 32u) {
      REQUIRE(i < s.size());
      c = alphabet.find(s[i++]);
      REQUIRE(c != std::string::npos);
      t |= static_cast<unsigned long long>(c & 31u) << shift;
      shift += 5;
    }
    if (t & 1u) {
      values.insert(values.end(), static_cast<std::size_t>((t - 1u) / 2u), 0);
    } else {
      const unsigned long long z = t / 2u;
      values.push_back((z & 1u) ? -static_cast<long long>((z + 1u) / 2u) : static_cast<long long>(z / 2u));
    }
  }
  REQUIRE(values.size() == count);
  return values;
}

Decoded decode(const Json& d) {
  const int frames = static_cast<int>(d["frames"].integer());
  const int points = static_cast<int>(d["joints"].size() + d["tips"].size());
  const std::size_t stride = static_cast<std::size_t>(points) * 3u;
  const std::size_t count = static_cast<std::size_t>(frames) * stride;
  REQUIRE(d["input"].type == Json::string_t);
  REQUIRE(d["output"].type == Json::string_t);
  Decoded out;
  out.input = decode_stream(d["input"].text, count);
  std::vector<long long> diff = decode_stream(d["output"].text, count);
  for (std::size_t k = stride; k < count; ++k) {
    out.input[k] += out.input[k - stride];
    diff[k] += diff[k - stride];
  }
  out.output.resize(count);
  for (std::size_t k = 0; k < count; ++k) out.output[k] = out.input[k] + diff[k];
  out.input_absent.assign(static_cast<std::size_t>(frames) * static_cast<std::size_t>(points), 0);
  out.output_absent = out.input_absent;
  for (int side = 0; side < 2; ++side) {
    for (const Json& rec : d[side == 0 ? "input_absent" : "output_absent"].items) {
      const long long f = rec[0].integer();
      for (std::size_t i = 1; i < rec.size(); ++i)
        (side == 0 ? out.input_absent : out.output_absent)[static_cast<std::size_t>(f) * static_cast<std::size_t>(points) +
                                                           static_cast<std::size_t>(rec[i].integer())] = 1;
    }
  }
  return out;
}

long long mm(float v) { return std::llround(static_cast<double>(v) * 1000.0); }

glm::quat random_rotation(std::mt19937& rng, float max_angle_rad) {
  std::normal_distribution<float> n(0.f, 1.f);
  std::uniform_real_distribution<float> u(0.f, max_angle_rad);
  const glm::vec3 axis = glm::normalize(glm::vec3(n(rng), n(rng), n(rng)) + glm::vec3(1e-3f));
  const float a = u(rng);
  return math::quat_wxyz(std::cos(a / 2), axis.x * std::sin(a / 2), axis.y * std::sin(a / 2), axis.z * std::sin(a / 2));
}

// A constructed clip on the Kinect v2 layout: random walk of rotations, an output
// that differs on some joints, labels, cues, scores and faults.
io::PlayerClip constructed_clip(int frames = 40) {
  const Skeleton sk = layouts::kinect_v2();
  std::mt19937 rng(7);
  std::vector<Pose> in, out;
  Pose p(sk.joint_count());
  for (int f = 0; f < frames; ++f) {
    for (int j = 0; j < sk.joint_count(); ++j)
      p.local_rotations[static_cast<std::size_t>(j)] =
          glm::normalize(p.local_rotations[static_cast<std::size_t>(j)] * random_rotation(rng, 0.05f));
    p.root_translation_m = glm::vec3(0.01f * static_cast<float>(f), 0.f, -0.02f * static_cast<float>(f));
    in.push_back(p);
    Pose q = p;
    if (f % 3 == 0) q.local_rotations[5] = random_rotation(rng, 1.0f);  // ElbowLeft replaced
    out.push_back(q);
  }
  io::PlayerClip clip = io::make_player_clip(sk, in, out, 30.0, "constructed");
  clip.score_names = {"continuity", "range_of_motion", "interference"};
  for (int f = 0; f < frames; ++f) {
    io::PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    const int n = sk.joint_count();
    fr.label.assign(static_cast<std::size_t>(n), io::PlayerLabel::confident);
    fr.replaced.assign(static_cast<std::size_t>(n), 0);
    fr.cue.assign(static_cast<std::size_t>(n), 0);
    fr.scores.resize(static_cast<std::size_t>(n) * 3u);
    for (std::size_t k = 0; k < fr.scores.size(); ++k) fr.scores[k] = 0.001f * static_cast<float>((k * 7919u + static_cast<std::size_t>(f) * 104729u) % 100000u);
    if (f % 3 == 0) {
      fr.label[5] = io::PlayerLabel::low;
      fr.replaced[5] = 1;
      fr.cue[5] = static_cast<std::uint8_t>(io::PlayerCue::range_of_motion);
    }
    if (f >= 10 && f < 15) {
      fr.label[7] = io::PlayerLabel::missing;  // HandLeft not reported
      fr.cue[7] = static_cast<std::uint8_t>(io::PlayerCue::sensor);
      fr.input_m[7] = glm::vec3(std::numeric_limits<float>::quiet_NaN());
    }
    fr.scores[0] = std::numeric_limits<float>::infinity();  // not finite -> null
  }
  if (frames >= 15) {
    clip.faults.push_back({5, 0, 12, "flip"});
    clip.faults.push_back({7, 10, 14, "occlusion"});
  }
  return clip;
}

}  // namespace

TEST_CASE("The page's cue names are the confidence stage's", "[html_player]") {
  const std::vector<std::string> names = io::default_player_cue_names();
  REQUIRE(names.size() == 6);
  for (int c = 0; c < 6; ++c) CHECK(names[static_cast<std::size_t>(c)] == to_string(static_cast<Cue>(c)));
  for (int l = 0; l < 3; ++l) CHECK(std::string(to_string(static_cast<Label>(l))) == (l == 0 ? "confident" : l == 1 ? "low" : "missing"));
}

TEST_CASE("The JSON checker itself accepts valid and rejects invalid JSON", "[html_player]") {
  CHECK(JsonParser(R"({"a":[1,-2.5e3,true,null,"x\u003cy\ud83d\ude00"]})").parse()["a"][4].text == "x<y\xF0\x9F\x98\x80");
  for (const char* bad : {"[1,]", "{\"a\":1,}", "[01]", "[1.]", "\"a\nb\"", "[1] x", "{\"a\":1,\"a\":2}", "[\"\\x\"]", "[-]"})
    CHECK_THROWS(JsonParser(bad).parse());
}

TEST_CASE("The page carries every frame, joint, label, cue, score and fault exactly", "[html_player]") {
  const io::PlayerClip clip = constructed_clip();
  const std::string page = io::format_html_player(clip);
  const Json d = page_data(page);
  CHECK(d["format"].text == "posegraft-player");
  CHECK(d["version"].integer() == 1);
  CHECK(d["title"].text == "constructed");
  CHECK(d["fps"].number == 30.0);
  const int n = static_cast<int>(clip.joint_names.size());
  const int tips = static_cast<int>(clip.tip_joints.size());
  const int frames = static_cast<int>(clip.frames.size());
  REQUIRE(d["frames"].integer() == frames);
  REQUIRE(d["joints"].size() == static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    CHECK(d["joints"][static_cast<std::size_t>(j)].text == clip.joint_names[static_cast<std::size_t>(j)]);
    CHECK(d["parents"][static_cast<std::size_t>(j)].integer() == clip.parents[static_cast<std::size_t>(j)]);
    CHECK(d["limbs"][static_cast<std::size_t>(j)].integer() == static_cast<int>(clip.limbs[static_cast<std::size_t>(j)]));
  }
  REQUIRE(d["tips"].size() == static_cast<std::size_t>(tips));
  CHECK(d["cue_names"].size() == 6);
  CHECK(d["cue_names"][3].text == "range_of_motion");
  CHECK(d["score_names"][2].text == "interference");

  // Positions: decoded millimetres equal the rounded inputs and outputs, absent
  // points are flagged, and the output differences are sparse (only where they differ).
  const Decoded dec = decode(d);
  const int points = n + tips;
  std::size_t differing = 0;
  for (int f = 0; f < frames; ++f) {
    const io::PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    for (int q = 0; q < points; ++q) {
      const glm::vec3 in = q < n ? fr.input_m[static_cast<std::size_t>(q)] : fr.input_tips_m[static_cast<std::size_t>(q - n)];
      const glm::vec3 out = q < n ? fr.output_m[static_cast<std::size_t>(q)] : fr.output_tips_m[static_cast<std::size_t>(q - n)];
      const std::size_t k = static_cast<std::size_t>(f) * static_cast<std::size_t>(points) + static_cast<std::size_t>(q);
      const bool in_ok = std::isfinite(in.x);
      CHECK(dec.input_absent[k] == (in_ok ? 0 : 1));
      CHECK(dec.output_absent[k] == 0);
      bool differs = false;
      for (int c = 0; c < 3; ++c) {
        if (in_ok) CHECK(dec.input[k * 3 + static_cast<std::size_t>(c)] == mm(in[c]));
        CHECK(dec.output[k * 3 + static_cast<std::size_t>(c)] == mm(out[c]));
        differs = differs || (in_ok && mm(in[c]) != mm(out[c]));
      }
      differing += differs ? 1 : 0;
    }
  }
  CHECK(differing > 0);

  // States: code = label | replaced << 2 | cue << 3, listed only when not all zero.
  std::map<std::pair<long long, long long>, long long> codes;
  for (const Json& rec : d["states"].items)
    for (std::size_t i = 1; i < rec.size(); i += 2) codes[{rec[0].integer(), rec[i].integer()}] = rec[i + 1].integer();
  std::size_t expected_codes = 0;
  for (int f = 0; f < frames; ++f) {
    const io::PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    for (int j = 0; j < n; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const long long code = static_cast<long long>(fr.label[ju]) | (fr.replaced[ju] << 2) | (fr.cue[ju] << 3);
      if (code == 0) continue;
      ++expected_codes;
      CHECK(codes[{f, j}] == code);
    }
  }
  CHECK(codes.size() == expected_codes);
  CHECK(codes[{0, 5}] == (1 | 4 | (3 << 3)));
  CHECK(codes[{11, 7}] == (2 | (1 << 3)));

  // Scores: frames * joints * 3, four significant digits, null where not finite.
  REQUIRE(d["scores"].size() == static_cast<std::size_t>(frames) * static_cast<std::size_t>(n) * 3u);
  for (int f = 0; f < frames; ++f) {
    const io::PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    for (std::size_t k = 0; k < fr.scores.size(); ++k) {
      const Json& s = d["scores"][static_cast<std::size_t>(f) * fr.scores.size() + k];
      if (!std::isfinite(fr.scores[k])) {
        CHECK(s.type == Json::null_t);
      } else {
        REQUIRE(s.type == Json::number_t);
        CHECK(s.number == Approx(fr.scores[k]).epsilon(6e-4).margin(1e-9));
      }
    }
  }
  REQUIRE(d["faults"].size() == 2);
  CHECK(d["faults"][1][0].integer() == 7);
  CHECK(d["faults"][1][1].integer() == 10);
  CHECK(d["faults"][1][2].integer() == 14);
  CHECK(d["faults"][1][3].text == "occlusion");
}

TEST_CASE("Position streams are exact for large, negative, repeated and absent values", "[html_player]") {
  io::PlayerClip clip;
  clip.title = "extremes";
  clip.joint_names = {"root", "a", "b"};
  clip.parents = {-1, 0, 1};
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<std::vector<glm::vec3>> in = {
      {{0.f, 0.f, 0.f}, {999999.f, -999999.f, 0.0004f}, {0.0005f, -0.0005f, 1.2345f}},
      {{0.f, 0.f, 0.f}, {-999999.f, 999999.f, 0.f}, {nan, nan, nan}},
      {{0.f, 0.f, 0.f}, {-999999.f, 999999.f, 0.f}, {3.f, -3.f, 0.016f}},
      {{0.001f, -0.001f, 0.f}, {0.f, 0.f, 0.f}, {3.f, -3.f, 0.016f}}};
  for (std::size_t f = 0; f < in.size(); ++f) {
    io::PlayerFrame fr;
    fr.input_m = in[f];
    fr.output_m = in[f];
    if (f == 1) fr.output_m[2] = glm::vec3(-5.f, 6.f, -7.f);  // completed where the input had nothing
    if (f == 2) fr.output_m[1] = glm::vec3(nan);
    clip.frames.push_back(fr);
  }
  const Json d = page_data(io::format_html_player(clip));
  const Decoded dec = decode(d);
  for (std::size_t f = 0; f < in.size(); ++f) {
    for (std::size_t q = 0; q < 3; ++q) {
      INFO("frame " << f << " point " << q);
      const std::size_t k = f * 3u + q;
      const glm::vec3 out = clip.frames[f].output_m[q];
      CHECK(dec.input_absent[k] == (std::isfinite(in[f][q].x) ? 0 : 1));
      CHECK(dec.output_absent[k] == (std::isfinite(out.x) ? 0 : 1));
      for (int c = 0; c < 3; ++c) {
        if (std::isfinite(in[f][q].x)) CHECK(dec.input[k * 3u + static_cast<std::size_t>(c)] == mm(in[f][q][c]));
        if (std::isfinite(out.x)) CHECK(dec.output[k * 3u + static_cast<std::size_t>(c)] == mm(out[c]));
      }
    }
  }
  // An absent input point repeats its last coded value (what the page decodes).
  CHECK(dec.input[(1u * 3u + 2u) * 3u] == mm(0.0005f));
  // 1e6 m is rejected, far inside the 32-bit range the page decodes into.
  clip.frames[0].input_m[1].x = 1e6f;
  CHECK_THROWS_WITH(io::format_html_player(clip), Catch::Contains("input position of point 1 in frame 0 is out of range"));
}

TEST_CASE("Names cannot break out of the data block or the title", "[html_player]") {
  io::PlayerClip clip = constructed_clip(3);
  const std::string evil = "</script><script>alert(1)</script><!-- \"q\" \\ & \x01 \xE2\x80\xA8 end";
  clip.joint_names[3] = evil;
  clip.title = "</title><script>alert(2)</script>";
  clip.cue_names.push_back("</SCRIPT >");
  clip.faults.push_back({2, 0, 1, "<b>bold</b>"});
  const std::string page = io::format_html_player(clip);
  // Exactly the two script elements the writer opens, closed where it closes them.
  CHECK(count(page, "</script") == 2);
  CHECK(count(page, "</SCRIPT") == 0);
  CHECK(count(page, "<script") == 2);
  CHECK(count(page, "<!--") == 0);
  CHECK(count(page, "</title>") == 1);
  CHECK(page.find("&lt;/title&gt;&lt;script&gt;alert(2)&lt;/script&gt; - posegraft player</title>") != std::string::npos);
  // The data block has no raw '<', '>' or '&' at all, nor a raw U+2028.
  const std::string block = data_block(page);
  CHECK(block.find_first_of("<>&") == std::string::npos);
  CHECK(block.find("\xE2\x80\xA8") == std::string::npos);
  // And it still reads back to the original strings.
  const Json d = JsonParser(block).parse();
  CHECK(d["joints"][3].text == evil);
  CHECK(d["title"].text == clip.title);
  CHECK(d["cue_names"][6].text == "</SCRIPT >");
  CHECK(d["faults"][0][3].text == "<b>bold</b>");
}

TEST_CASE("The page is self-contained: no network reference of any kind", "[html_player]") {
  const std::string page = io::format_html_player(constructed_clip(2));
  for (const char* ref : {"http:", "https:", "//cdn", "<link", " src=", "@import", "url(", "fetch(", "XMLHttpRequest", "import("})
    CHECK(page.find(ref) == std::string::npos);
  // The content security policy forbids every load the page does not make itself.
  CHECK(page.find("default-src 'none'") != std::string::npos);
}

TEST_CASE("Clips that do not add up are rejected with a message naming the problem", "[html_player]") {
  const io::PlayerClip good = constructed_clip(4);
  CHECK_NOTHROW(io::format_html_player(good));
  const auto fails = [&](auto edit, const std::string& message) {
    io::PlayerClip c = good;
    edit(c);
    INFO(message);
    CHECK_THROWS_WITH(io::format_html_player(c), Catch::Contains(message));
  };
  fails([](io::PlayerClip& c) { c.frames.clear(); }, "no frames");
  fails([](io::PlayerClip& c) { c.frame_rate_hz = 0.0; }, "frame rate must be positive");
  fails([](io::PlayerClip& c) { c.parents.pop_back(); }, "parents");
  fails([](io::PlayerClip& c) { c.parents[4] = 9; }, "parents come first");
  fails([](io::PlayerClip& c) { c.frames[2].output_m.pop_back(); }, "frame 2: input has");
  fails([](io::PlayerClip& c) { c.frames[1].label[3] = static_cast<io::PlayerLabel>(3); }, "frame 1: joint 3 has label 3");
  fails([](io::PlayerClip& c) { c.frames[1].replaced[0] = 2; }, "replaced flag 2");
  fails([](io::PlayerClip& c) { c.frames[3].cue[6] = 6; }, "frame 3: joint 6 has cue 6 but there are 6 cue names");
  fails([](io::PlayerClip& c) { c.frames[0].scores.pop_back(); }, "expected joints x score names");
  fails([](io::PlayerClip& c) { c.score_names.assign(5, "s"); }, "at most 4");
  fails([](io::PlayerClip& c) { c.faults.push_back({0, 2, 4, "late"}); }, "fault 'late'");
  fails([](io::PlayerClip& c) { c.tip_joints.push_back(99); }, "tip joint index 99");
  fails([](io::PlayerClip& c) { c.frames[0].input_tips_m.push_back(glm::vec3(0.f)); }, "tip positions");
  fails([](io::PlayerClip& c) { c.frames[2].output_m[1].x = 2e6f; }, "out of range");
  fails([](io::PlayerClip& c) { c.limbs.pop_back(); }, "limbs for");
  CHECK_THROWS_WITH(io::make_player_clip(layouts::nite2(), {Pose(15)}, {}, 30.0), Catch::Contains("1 input poses but 0 output"));
  CHECK_THROWS_WITH(io::make_player_clip(layouts::nite2(), {Pose(15)}, {Pose(14)}, 30.0), Catch::Contains("output pose 0 has 14 joints"));
}

TEST_CASE("write_html_player is atomic: a failed write leaves nothing behind", "[html_player]") {
  const fs::path dir = fs::temp_directory_path() / ("posegraft_html_player_test_" + std::to_string(std::random_device{}()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto listing = [&] {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  };
  const io::PlayerClip clip = constructed_clip(5);
  const std::string path = (dir / "player.html").string();
  const auto read = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  };

  // Success: exactly the formatted page, no temporary left.
  io::write_html_player(path, clip);
  CHECK(read(path) == io::format_html_player(clip));
  CHECK(listing() == std::vector<std::string>{"player.html"});

  // Invalid clip: the existing file is untouched, nothing else appears.
  io::PlayerClip bad = clip;
  bad.frames[1].label.resize(2);
  const std::string before = read(path);
  CHECK_THROWS_AS(io::write_html_player(path, bad), Error);
  CHECK(read(path) == before);
  CHECK(listing() == std::vector<std::string>{"player.html"});

  // The destination is a directory: the rename fails, the temporary is removed.
  fs::create_directory(dir / "taken.html");
  CHECK_THROWS_AS(io::write_html_player((dir / "taken.html").string(), clip), Error);
  CHECK(listing() == (std::vector<std::string>{"player.html", "taken.html"}));
  CHECK(fs::is_empty(dir / "taken.html"));

  // A folder that does not exist: nothing is created.
  CHECK_THROWS_AS(io::write_html_player((dir / "no" / "such" / "x.html").string(), clip), Error);
  CHECK(!fs::exists(dir / "no"));
  fs::remove_all(dir);
}

TEST_CASE("Limbs follow the hierarchy on every built-in layout", "[html_player]") {
  using L = io::PlayerLimb;
  const auto check = [](const Skeleton& sk, const std::map<std::string, L>& expect) {
    const std::vector<L> limbs = io::player_limbs(sk);
    REQUIRE(static_cast<int>(limbs.size()) == sk.joint_count());
    for (const auto& [name, limb] : expect) {
      INFO(sk.name() << " " << name);
      CHECK(limbs[static_cast<std::size_t>(sk.index_of(name))] == limb);
    }
    // A child is in its parent's limb unless the parent is torso/head.
    for (int j = 1; j < sk.joint_count(); ++j) {
      const L parent = limbs[static_cast<std::size_t>(sk.parent(j))];
      if (parent != L::torso_head) CHECK(limbs[static_cast<std::size_t>(j)] == parent);
    }
  };
  check(layouts::nite2(), {{"TORSO", L::torso_head}, {"NECK", L::torso_head}, {"HEAD", L::torso_head},
                           {"LEFT_SHOULDER", L::left_arm}, {"LEFT_HAND", L::left_arm}, {"RIGHT_ELBOW", L::right_arm},
                           {"LEFT_HIP", L::left_leg}, {"LEFT_FOOT", L::left_leg}, {"RIGHT_KNEE", L::right_leg}});
  check(layouts::kinect_v2(), {{"SpineBase", L::torso_head}, {"SpineShoulder", L::torso_head}, {"Head", L::torso_head},
                               {"ShoulderLeft", L::left_arm}, {"ThumbLeft", L::left_arm}, {"HandTipRight", L::right_arm},
                               {"HipLeft", L::left_leg}, {"FootRight", L::right_leg}});
  check(layouts::azure_kinect(), {{"PELVIS", L::torso_head}, {"NOSE", L::torso_head}, {"EAR_LEFT", L::torso_head},
                                  {"EYE_RIGHT", L::torso_head}, {"CLAVICLE_LEFT", L::left_arm}, {"HANDTIP_RIGHT", L::right_arm},
                                  {"HIP_LEFT", L::left_leg}, {"FOOT_RIGHT", L::right_leg}});
}

TEST_CASE("A real CMU clip: FK positions, end-site tips, limbs and a compact page", "[html_player]") {
  io::BvhFile file = io::read_bvh((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu" / "07_01.bvh").string());
  Motion& m = file.motion;
  m.frames.erase(m.frames.begin());  // frame 0 is the converter's T-pose
  const Motion r = resample(m, 30.0);
  const Skeleton& sk = r.skeleton;
  REQUIRE(sk.joint_count() == 43);
  const io::PlayerClip clip = io::make_player_clip(sk, r.frames, r.frames, 30.0, "07_01");
  REQUIRE(clip.frames.size() == r.frames.size());

  using L = io::PlayerLimb;
  const std::map<std::string, L> expect = {{"hip", L::torso_head},     {"chest", L::torso_head},   {"head", L::torso_head},
                                           {"leftEye", L::torso_head}, {"lCollar", L::left_arm},  {"lHand", L::left_arm},
                                           {"lThumb2", L::left_arm},   {"rShldr", L::right_arm},  {"rPinky2", L::right_arm},
                                           {"lButtock", L::left_leg},  {"lFoot", L::left_leg},    {"rShin", L::right_leg}};
  for (const auto& [name, limb] : expect) {
    INFO(name);
    CHECK(clip.limbs[static_cast<std::size_t>(sk.index_of(name))] == limb);
  }
  int end_sites = 0;
  for (int j = 0; j < sk.joint_count(); ++j) end_sites += sk.joint(j).has_end_site ? 1 : 0;
  CHECK(static_cast<int>(clip.tip_joints.size()) == end_sites);
  CHECK(end_sites >= 4);

  GlobalPose g;
  const std::size_t f = clip.frames.size() / 2;
  forward_kinematics(sk, r.frames[f], g);
  for (int j = 0; j < sk.joint_count(); ++j) {
    CHECK(glm::length(clip.frames[f].input_m[static_cast<std::size_t>(j)] - g.positions_m[static_cast<std::size_t>(j)]) < 1e-6f);
    CHECK(glm::length(clip.frames[f].output_m[static_cast<std::size_t>(j)] - g.positions_m[static_cast<std::size_t>(j)]) < 1e-6f);
  }
  const int foot = sk.index_of("lFoot");
  const auto t = static_cast<std::size_t>(std::find(clip.tip_joints.begin(), clip.tip_joints.end(), foot) - clip.tip_joints.begin());
  REQUIRE(t < clip.tip_joints.size());
  CHECK(glm::length(clip.frames[f].input_tips_m[t] - g.end_positions_m[static_cast<std::size_t>(foot)]) < 1e-6f);

  // Identical input and output: no output differences at all, and a page whose data
  // stays compact (docs/viewer.md: about 0.29 kB per frame for the 43-joint skeleton).
  const std::string page = io::format_html_player(clip);
  const Json d = page_data(page);
  CHECK(d["output"].text.size() <= 8);  // one run of zeros
  CHECK(d["states"].size() == 0);
  const Decoded dec = decode(d);
  for (int j = 0; j < sk.joint_count(); ++j)
    for (int c = 0; c < 3; ++c)
      CHECK(dec.input[(f * static_cast<std::size_t>(43 + end_sites) + static_cast<std::size_t>(j)) * 3u + static_cast<std::size_t>(c)] ==
            mm(g.positions_m[static_cast<std::size_t>(j)][c]));
  const double bytes_per_frame = static_cast<double>(data_block(page).size()) / static_cast<double>(clip.frames.size());
  INFO("data bytes per frame: " << bytes_per_frame);
  CHECK(bytes_per_frame < 400.0);
}
