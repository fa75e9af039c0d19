// The HTML player in a real browser: headless Chromium opens pages written by
// write_html_player from real CMU data and
//   - through the DOM (--dump-dom, after the page sets its ready marker) shows that
//     it parsed every frame and joint, decoded the positions exactly (sums of the last
//     frame), counted the labels, and drew pixels for both figures;
//   - through screenshots (decoded with png_reader.hpp) shows the figures on screen
//     in the paper's colours: red low and yellow missing joints on the input, green
//     replaced joints on the output, blue everywhere else, and none of those colours
//     in a frame without faults.
// Without a Chromium on PATH (or in POSEGRAFT_CHROMIUM) the test exits with code 77,
// which ctest reports as skipped.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include <posegraft/core/motion.hpp>
#include <posegraft/setup/io/bvh.hpp>
#include <posegraft/tools/html_player.hpp>

#include "png_reader.hpp"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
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

namespace {

constexpr int kSkip = 77;
constexpr int kWidth = 1280, kHeight = 800;
std::string g_chromium;

std::string find_chromium() {
  if (const char* env = std::getenv("POSEGRAFT_CHROMIUM")) return fs::exists(env) ? env : "";
  const char* path = std::getenv("PATH");
  if (!path) return "";
  std::stringstream dirs(path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    for (const char* name : {"chromium", "chromium-browser", "google-chrome", "google-chrome-stable"}) {
      const fs::path p = fs::path(dir) / name;
      std::error_code ec;
      if (fs::is_regular_file(p, ec) && (fs::status(p, ec).permissions() & fs::perms::owner_exec) != fs::perms::none)
        return p.string();
    }
  }
  return "";
}

bool on_path(const char* name) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path ? path : "");
  std::string dir;
  while (std::getline(dirs, dir, ':'))
    if (fs::exists(fs::path(dir) / name)) return true;
  return false;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string file_url(const fs::path& p, const std::string& hash) {
  std::string url = "file://";
  for (const char c : fs::absolute(p).string()) {
    const auto u = static_cast<unsigned char>(c);
    if (std::isalnum(u) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
      url += c;
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", u);
      url += buf;
    }
  }
  return hash.empty() ? url : url + "#" + hash;
}

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

const fs::path& out_dir() {
  static const fs::path dir = fs::path(POSEGRAFT_BROWSER_OUT_DIR);
  return dir;
}

/// Runs headless Chromium on `url` with a fresh profile. `mode` is "--dump-dom" (the
/// DOM goes to the returned string) or "--screenshot=FILE". `budget_ms`: the virtual
/// time the page gets before the dump.
std::string run_chromium(const std::string& url, const std::string& mode, int budget_ms = 3000) {
  static int run = 0;
  const fs::path profile = out_dir() / ("chromium-profile-" + std::to_string(run++));
  fs::remove_all(profile);
  fs::create_directories(profile);
  const fs::path dom = out_dir() / "chromium-stdout.txt", err = out_dir() / "chromium-stderr.txt";
  std::string cmd = on_path("timeout") ? "timeout 120 " : "";
  cmd += shell_quote(g_chromium) +
         " --headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update"
         " --disable-sync --no-first-run --hide-scrollbars --user-data-dir=" + shell_quote(profile.string()) +
         " --window-size=" + std::to_string(kWidth) + "," + std::to_string(kHeight) +
         " --virtual-time-budget=" + std::to_string(budget_ms) + " " + mode + " " + shell_quote(url) + " > " + shell_quote(dom.string()) + " 2> " +
         shell_quote(err.string());
  const int rc = std::system(cmd.c_str());
  fs::remove_all(profile);
  INFO("command: " << cmd << "\nstderr tail: " << read_file(err).substr(read_file(err).size() > 2000 ? read_file(err).size() - 2000 : 0));
  REQUIRE(rc == 0);
  return read_file(dom);
}

std::string html_unescape(std::string s) {
  const std::pair<const char*, const char*> entities[] = {{"&quot;", "\""}, {"&lt;", "<"}, {"&gt;", ">"}, {"&#39;", "'"}, {"&amp;", "&"}};
  for (const auto& [from, to] : entities)
    for (std::size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + 1)) s.replace(p, std::strlen(from), to);
  return s;
}

/// The attributes of the first start tag that contains `marker`.
std::map<std::string, std::string> tag_attributes(const std::string& dom, const std::string& marker) {
  std::map<std::string, std::string> attrs;
  const std::size_t m = dom.find(marker);
  if (m == std::string::npos) return attrs;
  const std::size_t open = dom.rfind('<', m), close = dom.find('>', m);
  const std::string tag = dom.substr(open, close - open);
  for (std::size_t p = tag.find('='); p != std::string::npos; p = tag.find('=', p + 1)) {
    std::size_t k = p;
    while (k > 0 && tag[k - 1] != ' ') --k;
    if (p + 1 >= tag.size() || tag[p + 1] != '"') continue;
    const std::size_t end = tag.find('"', p + 2);
    attrs[tag.substr(k, p - k)] = html_unescape(tag.substr(p + 2, end - p - 2));
    p = end;
  }
  return attrs;
}

struct PageState {
  std::string ready;
  std::string joint_info;  // the inspection panel's HTML
  std::map<std::string, std::string> status;
  long long get(const std::string& key) const {
    const auto it = status.find("data-" + key);
    if (it == status.end()) FAIL("the page did not report data-" << key);
    return std::atoll(it->second.c_str());
  }
  std::string text(const std::string& key) const {
    const auto it = status.find("data-" + key);
    return it == status.end() ? std::string() : it->second;
  }
};

PageState load(const fs::path& page, const std::string& hash) {
  std::string dom = run_chromium(file_url(page, hash), "--dump-dom");
  // On a loaded machine Chromium can dump the DOM before the page's script has run (the
  // body has no data-ready at all; seen under a parallel sanitizer build). One retry with a
  // longer budget; a page that never gets ready still fails the checks below.
  if (tag_attributes(dom, "<body").count("data-ready") == 0) {
    WARN("page not ready after 3 s of virtual time; retried with 15 s");
    dom = run_chromium(file_url(page, hash), "--dump-dom", 15000);
  }
  PageState s;
  s.ready = tag_attributes(dom, "<body")["data-ready"];
  s.status = tag_attributes(dom, "id=\"pg-status\"");
  const std::size_t a = dom.find("id=\"joint-info\""), b = dom.find("<h2>View</h2>");
  if (a != std::string::npos && b != std::string::npos && b > a) s.joint_info = dom.substr(a, b - a);
  return s;
}

// Colour classes of the paper's Figure 2 as the page draws them (shaded spheres:
// the test accepts the lit body of each sphere, not its dark rim or white highlight).
enum Colour { blue, red, yellow, green, other };
Colour classify(const std::uint8_t* p) {
  const int r = p[0], g = p[1], b = p[2];
  if (b > 180 && b > r + 70 && b > g + 40) return blue;
  if (r > 180 && g < 110 && b < 110) return red;
  if (r > 180 && g > 160 && b < 90) return yellow;
  if (g > 150 && r < 120 && b < 120) return green;
  return other;
}

struct Counts {
  long long n[5] = {0, 0, 0, 0, 0};
};

/// Colour counts in the left and right halves of the scene rectangle "x,y,w,h".
std::pair<Counts, Counts> screenshot_colours(const fs::path& png, const std::string& rect) {
  const std::string bytes = read_file(png);
  const png_reader::Image img = png_reader::decode(std::vector<std::uint8_t>(bytes.begin(), bytes.end()));
  REQUIRE(img.width == kWidth);
  REQUIRE(img.height == kHeight);
  int x0 = 0, y0 = 0, w = 0, h = 0;
  REQUIRE(std::sscanf(rect.c_str(), "%d,%d,%d,%d", &x0, &y0, &w, &h) == 4);
  REQUIRE(w > 200);
  REQUIRE(h > 200);
  REQUIRE(x0 + w <= img.width);
  REQUIRE(y0 + h <= img.height);
  std::pair<Counts, Counts> out;
  for (int y = y0; y < y0 + h; ++y)
    for (int x = x0; x < x0 + w; ++x) (x < x0 + w / 2 ? out.first : out.second).n[classify(img.at(x, y))]++;
  return out;
}

std::vector<int> subtree(const Skeleton& sk, int root) {
  std::vector<int> out;
  std::vector<char> in(static_cast<std::size_t>(sk.joint_count()), 0);
  for (int j = root; j < sk.joint_count(); ++j) {
    if (j == root || (sk.parent(j) >= 0 && in[static_cast<std::size_t>(sk.parent(j))])) {
      in[static_cast<std::size_t>(j)] = 1;
      out.push_back(j);
    }
  }
  return out;
}

Motion cmu_clip(const std::string& name) {
  io::BvhFile file = io::read_bvh((fs::path(POSEGRAFT_SAMPLE_DATA_DIR) / "cmu" / name).string());
  file.motion.frames.erase(file.motion.frames.begin());  // frame 0: the converter's T-pose
  return resample(file.motion, 30.0);
}

/// A real CMU clip with constructed sensor faults and the labels a repair would give:
///  frames 60-90  the left elbow bent backwards in the input: lForeArm low (range of
///                motion), everything below it low (hierarchy), all replaced;
///  frames 150-170 the right hand not reported at all (no positions): missing, completed;
///  frames 200-215 the left foot reported frozen where it was last seen: missing, completed.
struct LabelledClip {
  io::PlayerClip clip;
  std::vector<int> elbow, hand, foot;  // the joints of each fault
  long long flagged = 0;
};

LabelledClip labelled_cmu_clip() {
  const Motion m = cmu_clip("09_12.bvh");
  const Skeleton& sk = m.skeleton;
  REQUIRE(m.frame_count() > 260);
  LabelledClip out;
  out.elbow = subtree(sk, sk.index_of("lForeArm"));
  out.hand = subtree(sk, sk.index_of("rHand"));
  out.foot = subtree(sk, sk.index_of("lFoot"));
  std::vector<Pose> input = m.frames;
  const glm::quat backwards = math::quat_wxyz(std::cos(1.2f), 0.f, std::sin(1.2f), 0.f);  // 137 degrees
  for (int f = 60; f <= 90; ++f)
    input[static_cast<std::size_t>(f)].local_rotations[static_cast<std::size_t>(out.elbow[0])] =
        m.frames[static_cast<std::size_t>(f)].local_rotations[static_cast<std::size_t>(out.elbow[0])] * backwards;
  out.clip = io::make_player_clip(sk, input, m.frames, 30.0, "09_12 with constructed faults");
  io::PlayerClip& clip = out.clip;
  clip.score_names = {"continuity_m_per_s", "range_of_motion_rad"};
  const int n = sk.joint_count();
  const auto tip_of = [&](int j) {
    for (std::size_t t = 0; t < clip.tip_joints.size(); ++t)
      if (clip.tip_joints[t] == j) return static_cast<int>(t);
    return -1;
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int f = 0; f < static_cast<int>(clip.frames.size()); ++f) {
    io::PlayerFrame& fr = clip.frames[static_cast<std::size_t>(f)];
    fr.label.assign(static_cast<std::size_t>(n), io::PlayerLabel::confident);
    fr.replaced.assign(static_cast<std::size_t>(n), 0);
    fr.cue.assign(static_cast<std::size_t>(n), 0);
    const auto mark = [&](const std::vector<int>& joints, io::PlayerLabel label, io::PlayerCue first_cue, io::PlayerCue rest_cue) {
      for (const int j : joints) {
        fr.label[static_cast<std::size_t>(j)] = label;
        fr.replaced[static_cast<std::size_t>(j)] = 1;
        fr.cue[static_cast<std::size_t>(j)] = static_cast<std::uint8_t>(j == joints.front() ? first_cue : rest_cue);
        ++out.flagged;
      }
    };
    if (f >= 60 && f <= 90) mark(out.elbow, io::PlayerLabel::low, io::PlayerCue::range_of_motion, io::PlayerCue::hierarchy);
    if (f >= 150 && f <= 170) {
      mark(out.hand, io::PlayerLabel::missing, io::PlayerCue::sensor, io::PlayerCue::sensor);
      for (const int j : out.hand) {
        fr.input_m[static_cast<std::size_t>(j)] = glm::vec3(nan);
        if (tip_of(j) >= 0) fr.input_tips_m[static_cast<std::size_t>(tip_of(j))] = glm::vec3(nan);
      }
    }
    if (f >= 200 && f <= 215) {
      mark(out.foot, io::PlayerLabel::missing, io::PlayerCue::sensor, io::PlayerCue::sensor);
      const io::PlayerFrame& seen = clip.frames[199];
      for (const int j : out.foot) {
        fr.input_m[static_cast<std::size_t>(j)] = seen.input_m[static_cast<std::size_t>(j)];
        if (tip_of(j) >= 0) fr.input_tips_m[static_cast<std::size_t>(tip_of(j))] = seen.input_tips_m[static_cast<std::size_t>(tip_of(j))];
      }
    }
    // Scores: the input joint's speed, and the elbow's excess bend where it was broken.
    fr.scores.assign(static_cast<std::size_t>(n) * 2u, 0.f);
    for (int j = 0; j < n; ++j) {
      const glm::vec3 now = fr.input_m[static_cast<std::size_t>(j)];
      const glm::vec3 before = clip.frames[static_cast<std::size_t>(f > 0 ? f - 1 : 0)].input_m[static_cast<std::size_t>(j)];
      fr.scores[static_cast<std::size_t>(j) * 2u] = glm::length(now - before) * 30.f;
    }
    if (f >= 60 && f <= 90) fr.scores[static_cast<std::size_t>(out.elbow[0]) * 2u + 1u] = 2.4f;
  }
  clip.faults = {{out.elbow[0], 60, 90, "elbow bent backwards"}, {out.hand[0], 150, 170, "not reported"},
                 {out.foot[0], 200, 215, "frozen"}};
  return out;
}

long long last_frame_sum_mm(const io::PlayerClip& clip, bool output) {
  const io::PlayerFrame& fr = clip.frames.back();
  long long s = 0;
  for (const auto* list : {output ? &fr.output_m : &fr.input_m, output ? &fr.output_tips_m : &fr.input_tips_m})
    for (const glm::vec3& v : *list)
      for (int c = 0; c < 3; ++c) s += std::llround(static_cast<double>(v[c]) * 1000.0);
  return s;
}

std::string colours(std::initializer_list<std::pair<const char*, std::size_t>> counts) {
  // JSON.stringify of the page's {class: count} in insertion order (joint order), so
  // compare as a parsed map instead.
  std::string s;
  for (const auto& [k, v] : counts)
    if (v) s += std::string(k) + "=" + std::to_string(v) + ";";
  return s;
}

std::string normalise_colours(const std::string& json) {
  std::map<std::string, long long> m;
  for (std::size_t p = json.find('"'); p != std::string::npos; p = json.find('"', p + 1)) {
    const std::size_t e = json.find('"', p + 1);
    const std::string key = json.substr(p + 1, e - p - 1);
    m[key] = std::atoll(json.c_str() + json.find(':', e) + 1);
    p = json.find_first_of(",}", e);
    if (p == std::string::npos) break;
  }
  std::string s;
  for (const char* k : {"confident", "low", "missing", "replaced"})
    if (m.count(k)) s += std::string(k) + "=" + std::to_string(m[k]) + ";";
  return s;
}

}  // namespace

TEST_CASE("A labelled CMU clip: every frame and joint parsed, labels counted, figures drawn", "[browser]") {
  const LabelledClip lc = labelled_cmu_clip();
  const io::PlayerClip& clip = lc.clip;
  const fs::path page = out_dir() / "browser_player.html";
  io::write_html_player(page.string(), clip);
  const std::size_t nj = clip.joint_names.size(), ne = lc.elbow.size(), nh = lc.hand.size(), nf = lc.foot.size();

  struct Expect {
    int frame;
    std::string input, output, extra;
  };
  // Frame 75 is also seen in overlay mode with the broken elbow pinned (as a click
  // pins it), frame 160 with the unreported hand pinned on the output figure.
  const Expect cases[] = {
      {5, colours({{"confident", nj}}), colours({{"confident", nj}}), ""},
      {75, colours({{"confident", nj - ne}, {"low", ne}}), colours({{"confident", nj - ne}, {"replaced", ne}}),
       "&overlay=1&select=lForeArm&side=0"},
      // The unreported hand has no position: not drawn on the input at all.
      {160, colours({{"confident", nj - nh}}), colours({{"confident", nj - nh}, {"replaced", nh}}), "&select=rHand"},
      {207, colours({{"confident", nj - nf}, {"missing", nf}}), colours({{"confident", nj - nf}, {"replaced", nf}}), ""},
  };
  std::string rect;
  for (const Expect& e : cases) {
    INFO("frame " << e.frame << e.extra);
    const PageState s = load(page, "frame=" + std::to_string(e.frame) + e.extra);
    INFO("error reported by the page: " << s.text("error"));
    REQUIRE(s.ready == "1");
    CHECK(s.get("frames") == static_cast<long long>(clip.frames.size()));
    CHECK(s.get("joints") == static_cast<long long>(nj));
    CHECK(s.get("tips") == static_cast<long long>(clip.tip_joints.size()));
    CHECK(s.get("frame") == e.frame);
    CHECK(s.get("flagged") == lc.flagged);
    CHECK(s.get("replaced") == lc.flagged);
    CHECK(s.get("faults") == 3);
    // Delta-decoded positions of the last frame, summed in integer millimetres.
    CHECK(s.get("last-input-sum-mm") == last_frame_sum_mm(clip, false));
    CHECK(s.get("last-output-sum-mm") == last_frame_sum_mm(clip, true));
    CHECK(normalise_colours(s.text("joint-colours-input")) == e.input);
    CHECK(normalise_colours(s.text("joint-colours-output")) == e.output);
    // Pixels read back from a canvas holding only one figure (no grid, no background).
    CHECK(s.get("figure-pixels-input") > 3000);
    CHECK(s.get("figure-pixels-output") > 3000);
    WARN("frame " << e.frame << e.extra << ": figure pixels input " << s.get("figure-pixels-input") << ", output "
                  << s.get("figure-pixels-output") << "; first frame drawn " << s.text("load-ms") << " ms after navigation");
    // The panel of a pinned joint: label, deciding cue, scores, injected fault.
    INFO("panel: " << s.joint_info);
    if (e.frame == 75) {
      for (const char* shown : {"<b>lForeArm</b>", "input figure", "frame 75", "left arm", "<td>low</td>", "<td>range_of_motion</td>",
                                "<td>continuity_m_per_s</td>", "<td>range_of_motion_rad</td><td>2.4</td>", "elbow bent backwards"})
        CHECK(s.joint_info.find(shown) != std::string::npos);
    } else if (e.frame == 160) {
      for (const char* shown : {"<b>rHand</b>", "output figure", "<td>missing</td>", "<td>sensor</td>", "<td>replaced</td><td>yes</td>", "not reported"})
        CHECK(s.joint_info.find(shown) != std::string::npos);
    } else {
      CHECK(s.joint_info.find("Hover or click a joint") != std::string::npos);
      rect = s.text("scene-rect");  // side by side (overlay has the same rectangle)
    }
  }

  // Screenshots: the colours on screen, per half of the scene (input left, output right).
  const auto shot = [&](int frame) {
    const fs::path png = out_dir() / ("browser_player_frame" + std::to_string(frame) + ".png");
    fs::remove(png);
    run_chromium(file_url(page, "frame=" + std::to_string(frame)), "--screenshot=" + shell_quote(png.string()));
    REQUIRE(fs::exists(png));
    return screenshot_colours(png, rect);
  };
  const auto clean = shot(5);
  for (const Counts* half : {&clean.first, &clean.second}) {
    CHECK(half->n[blue] > 400);
    CHECK(half->n[red] < 10);
    CHECK(half->n[yellow] < 10);
    CHECK(half->n[green] < 10);
  }
  const auto elbow = shot(75);
  CHECK(elbow.first.n[red] > 40);
  CHECK(elbow.first.n[green] < 10);
  CHECK(elbow.second.n[green] > 40);
  CHECK(elbow.second.n[red] < 10);
  CHECK(elbow.first.n[blue] > 300);
  CHECK(elbow.second.n[blue] > 300);
  const auto foot = shot(207);
  CHECK(foot.first.n[yellow] > 40);
  CHECK(foot.second.n[green] > 40);
  CHECK(foot.second.n[yellow] < 10);
  WARN("screenshots in " << out_dir().string() << ": frame 75 input red " << elbow.first.n[red] << " px, output green "
                         << elbow.second.n[green] << " px; frame 207 input yellow " << foot.first.n[yellow] << " px");
}

TEST_CASE("A 2-minute 30 fps CMU clip loads completely", "[browser]") {
  // Three sample clips joined and repeated to 3600 frames (as posegraft-player-demo --seconds 120 does).
  Motion all = cmu_clip("13_26.bvh");
  for (const char* name : {"13_30.bvh", "09_12.bvh"}) {
    const Motion m = cmu_clip(name);
    all.frames.insert(all.frames.end(), m.frames.begin(), m.frames.end());
  }
  const std::size_t have = all.frames.size();
  for (std::size_t k = have; k < 3600; ++k) all.frames.push_back(all.frames[k % have]);
  all.frames.resize(3600);
  const io::PlayerClip clip = io::make_player_clip(all.skeleton, all.frames, all.frames, 30.0, "2 minutes");
  const fs::path page = out_dir() / "browser_player_2min.html";
  io::write_html_player(page.string(), clip);
  const auto bytes = fs::file_size(page);
  CHECK(bytes < 1'300'000u);  // docs/viewer.md: about 0.96 MB
  const PageState s = load(page, "frame=1800");
  INFO("error reported by the page: " << s.text("error"));
  REQUIRE(s.ready == "1");
  CHECK(s.get("frames") == 3600);
  CHECK(s.get("joints") == 43);
  CHECK(s.get("last-output-sum-mm") == last_frame_sum_mm(clip, true));
  CHECK(s.get("figure-pixels-output") > 3000);
  WARN("2-minute page: " << bytes << " bytes; ready " << s.text("load-ms") << " ms after navigation (JSON.parse "
                         << s.text("parse-ms") << " ms, decode " << s.text("decode-ms") << " ms, first draw "
                         << s.text("draw-ms") << " ms)");
}

TEST_CASE("Hostile names are shown as text; a corrupted data block is reported, not drawn", "[browser]") {
  const Motion m = cmu_clip("09_05.bvh");
  io::PlayerClip clip = io::make_player_clip(m.skeleton, m.frames, m.frames, 30.0, "</title><script>document.body.dataset.ready='owned'</script>");
  const std::string evil = "</script><script>document.body.dataset.ready='owned'</script>";
  clip.joint_names[static_cast<std::size_t>(m.skeleton.index_of("lHand"))] = evil;
  const fs::path named = out_dir() / "browser_player_names.html";
  io::write_html_player(named.string(), clip);
  const PageState shown = load(named, "frame=3&select=" + evil);
  INFO("error reported by the page: " << shown.text("error"));
  CHECK(shown.ready == "1");
  CHECK(shown.get("joints") == 43);
  CHECK(shown.get("frames") == m.frame_count());
  INFO("panel: " << shown.joint_info);
  CHECK(shown.joint_info.find("&lt;/script&gt;&lt;script&gt;document.body.dataset.ready='owned'&lt;/script&gt;") != std::string::npos);

  std::string html = io::format_html_player(clip);
  const std::size_t p = html.find("\"input\":\"");
  REQUIRE(p != std::string::npos);
  html.erase(p + 9, 2);  // drop two characters of the input stream
  const fs::path page = out_dir() / "browser_player_corrupt.html";
  std::ofstream(page, std::ios::binary) << html;
  const PageState s = load(page, "");
  CHECK(s.ready == "error");
  CHECK_THAT(s.text("error"), Catch::Contains("position stream"));
}

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define POSEGRAFT_BROWSER_TEST_SANITIZED 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define POSEGRAFT_BROWSER_TEST_SANITIZED 1
#endif

int main(int argc, char** argv) {
#if defined(POSEGRAFT_BROWSER_TEST_SANITIZED)
  // The browser does the work here and is not instrumented; the writer's C++ runs
  // under the sanitizers in test_html_player. Spare the suite's time budget.
  std::printf("SKIPPED: the browser test runs in the build without sanitizers\n");
  return kSkip;
#endif
  g_chromium = find_chromium();
  if (g_chromium.empty()) {
    std::printf("SKIPPED: no Chromium found on PATH (chromium, chromium-browser, google-chrome) nor in "
                "POSEGRAFT_CHROMIUM; install it with: apt-get install -y chromium\n");
    return kSkip;
  }
  std::printf("browser: %s\n", g_chromium.c_str());
  fs::create_directories(out_dir());
  return Catch::Session().run(argc, argv);
}
