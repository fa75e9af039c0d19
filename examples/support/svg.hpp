// examples/support/svg.hpp -- a tiny SVG writer shared by the example programs
// (stick figures, line plots). Not part of the library: examples only.
#pragma once

#include <posegraft/core/pose.hpp>
#include <posegraft/core/skeleton.hpp>
#include <posegraft/setup/io/text_file.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace posegraft_examples {

class Svg {
 public:
  Svg(double width, double height) : width_(width), height_(height) {}

  void line(double x1, double y1, double x2, double y2, const std::string& colour, double width = 2.0) {
    body_ << "<line x1='" << f(x1) << "' y1='" << f(y1) << "' x2='" << f(x2) << "' y2='" << f(y2)
          << "' stroke='" << colour << "' stroke-width='" << f(width) << "' stroke-linecap='round'/>\n";
  }
  void circle(double x, double y, double r, const std::string& fill, const std::string& stroke = "none") {
    body_ << "<circle cx='" << f(x) << "' cy='" << f(y) << "' r='" << f(r) << "' fill='" << fill << "' stroke='"
          << stroke << "'/>\n";
  }
  void rect(double x, double y, double w, double h, const std::string& fill, double opacity = 1.0) {
    body_ << "<rect x='" << f(x) << "' y='" << f(y) << "' width='" << f(w) << "' height='" << f(h) << "' fill='"
          << fill << "' fill-opacity='" << f(opacity) << "'/>\n";
  }
  void text(double x, double y, const std::string& s, double size = 12.0, const std::string& anchor = "middle",
            const std::string& colour = "#222") {
    body_ << "<text x='" << f(x) << "' y='" << f(y) << "' font-family='sans-serif' font-size='" << f(size)
          << "' text-anchor='" << anchor << "' fill='" << colour << "'>" << escape(s) << "</text>\n";
  }
  void polyline(const std::vector<std::pair<double, double>>& pts, const std::string& colour, double width = 1.5) {
    body_ << "<polyline fill='none' stroke='" << colour << "' stroke-width='" << f(width) << "' points='";
    for (const auto& p : pts) body_ << f(p.first) << ',' << f(p.second) << ' ';
    body_ << "'/>\n";
  }

  std::string str() const {
    std::ostringstream out;
    out << "<svg xmlns='http://www.w3.org/2000/svg' width='" << f(width_) << "' height='" << f(height_)
        << "' viewBox='0 0 " << f(width_) << ' ' << f(height_) << "'>\n"
        << "<rect width='100%' height='100%' fill='white'/>\n"
        << body_.str() << "</svg>\n";
    return out.str();
  }

  /// Writes to `path` atomically (io::write_text_file_atomic), so a reader never sees
  /// half a picture.
  void save(const std::string& path) const { posegraft::io::write_text_file_atomic(path, str()); }

 private:
  static std::string f(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    return buf;
  }
  static std::string escape(const std::string& s) {
    std::string out;
    for (char c : s) {
      if (c == '<') out += "&lt;";
      else if (c == '>') out += "&gt;";
      else if (c == '&') out += "&amp;";
      else out += c;
    }
    return out;
  }
  double width_, height_;
  std::ostringstream body_;
};

/// Turns a posed figure about the vertical axis through its root so that the root
/// faces +Z (the viewer of a front view), so every figure is drawn from its front.
inline void face_viewer(posegraft::GlobalPose& g) {
  const glm::vec3 forward = g.rotations[0] * glm::vec3(0.f, 0.f, 1.f);
  const float heading = std::atan2(forward.x, forward.z);
  const glm::quat undo = posegraft::math::from_axis_angle(glm::vec3(0.f, 1.f, 0.f), -heading);
  const glm::vec3 root = g.positions_m[0];
  for (int j = 0; j < g.joint_count; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    g.positions_m[ju] = root + undo * (g.positions_m[ju] - root);
    g.end_positions_m[ju] = root + undo * (g.end_positions_m[ju] - root);
    g.rotations[ju] = undo * g.rotations[ju];
  }
}

/// Draws one skeleton as a stick figure: `view` 0 = front (x right-to-left as seen
/// from the front, y up), 1 = side (z, y). `cx`,`base_y` place the root's foot
/// point, `scale` is pixels per metre. `joint_colour` may be empty (grey joints).
inline void draw_stick_figure(Svg& svg, const posegraft::Skeleton& skeleton, const posegraft::GlobalPose& g, int view,
                              double cx, double base_y, double scale, const glm::vec3& centre,
                              const std::vector<std::string>& joint_colour = {},
                              const std::vector<bool>& draw_joint = {}) {
  auto project = [&](const glm::vec3& p) {
    const glm::vec3 q = p - centre;
    // Front view: the figure faces the viewer (+Z), so its left (+X) appears on the viewer's right.
    const double u = view == 0 ? q.x : q.z;
    return std::make_pair(cx + u * scale, base_y - q.y * scale);
  };
  for (int j = 1; j < skeleton.joint_count(); ++j) {
    if (!draw_joint.empty() && (!draw_joint[static_cast<std::size_t>(j)] ||
                                !draw_joint[static_cast<std::size_t>(skeleton.parent(j))]))
      continue;
    const auto a = project(g.positions_m[static_cast<std::size_t>(skeleton.parent(j))]);
    const auto b = project(g.positions_m[static_cast<std::size_t>(j)]);
    svg.line(a.first, a.second, b.first, b.second, "#555", 2.5);
  }
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    if (!draw_joint.empty() && !draw_joint[static_cast<std::size_t>(j)]) continue;
    const auto& d = skeleton.joint(j);
    if (d.has_end_site) {
      const auto a = project(g.positions_m[static_cast<std::size_t>(j)]);
      const auto b = project(g.end_positions_m[static_cast<std::size_t>(j)]);
      svg.line(a.first, a.second, b.first, b.second, "#555", 2.5);
    }
    const auto p = project(g.positions_m[static_cast<std::size_t>(j)]);
    const std::string colour = joint_colour.empty() ? "#888" : joint_colour[static_cast<std::size_t>(j)];
    svg.circle(p.first, p.second, joint_colour.empty() ? 2.5 : 4.0, colour, "#222");
  }
}

}  // namespace posegraft_examples
