// posegraft/core/math.hpp -- the single home of posegraft's rotation math.
//
// Every stage uses these helpers; no other header defines its own quaternion
// routine. All functions are pure, allocation-free, exception-free and safe to
// call concurrently.
//
// Conventions (used throughout posegraft):
//   * quaternions are glm::quat (float), unit length, Hamilton product, acting on
//     column vectors: v' = q * v.
//   * local rotation of joint j is relative to its parent; global = parent_global * local.
//   * body frame: +Y up, the character faces +Z, its left side is +X (as in the CMU
//     BVH files). Mirroring across the sagittal plane is x -> -x.
//
// GLM's four-scalar quaternion constructor changes its argument order with a user
// macro in newer GLM releases; posegraft never calls it and uses quat_wxyz() instead.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

#include <cmath>

namespace posegraft::math {

inline constexpr float kPi = 3.14159265358979323846f;
inline constexpr double kPiD = 3.14159265358979323846;

/// Builds a quaternion from named components, independent of GLM's constructor order.
inline glm::quat quat_wxyz(float w, float x, float y, float z) noexcept {
  glm::quat q;
  q.w = w;
  q.x = x;
  q.y = y;
  q.z = z;
  return q;
}

inline glm::quat identity() noexcept { return quat_wxyz(1.f, 0.f, 0.f, 0.f); }

/// Rotation of `angle_rad` about the unit vector `axis`.
inline glm::quat from_axis_angle(const glm::vec3& axis, float angle_rad) noexcept {
  const float s = std::sin(0.5f * angle_rad);
  return quat_wxyz(std::cos(0.5f * angle_rad), axis.x * s, axis.y * s, axis.z * s);
}

inline float dot(const glm::quat& a, const glm::quat& b) noexcept {
  return a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z;
}

inline bool is_finite(const glm::quat& q) noexcept {
  return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}

inline bool is_finite(const glm::vec3& v) noexcept {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

/// True when |q| is within `tolerance` of 1 (and q is finite).
inline bool is_unit(const glm::quat& q, float tolerance = 1e-3f) noexcept {
  if (!is_finite(q)) return false;
  return std::fabs(std::sqrt(dot(q, q)) - 1.f) <= tolerance;
}

/// Normalises q; returns identity for a zero, NaN or infinite quaternion so that
/// a broken input can never propagate NaN.
inline glm::quat normalize_or_identity(const glm::quat& q) noexcept {
  if (!is_finite(q)) return identity();
  const float n2 = dot(q, q);
  if (!(n2 > 1e-12f) || !std::isfinite(n2)) return identity();
  const float inv = 1.f / std::sqrt(n2);
  return quat_wxyz(q.w * inv, q.x * inv, q.y * inv, q.z * inv);
}

/// Representative with w >= 0 (q and -q are the same rotation).
inline glm::quat canonical(const glm::quat& q) noexcept {
  return q.w < 0.f ? quat_wxyz(-q.w, -q.x, -q.y, -q.z) : q;
}

/// Geodesic angle between two rotations in [0, pi], independent of quaternion sign.
/// Computed as 2 atan2(|v|, |w|) of conj(a) * b, which stays accurate for tiny
/// angles (acos of the dot product loses about 1e-3 rad in float there).
inline float geodesic_angle(const glm::quat& a, const glm::quat& b) noexcept {
  const glm::quat r = glm::conjugate(a) * b;
  const float v = std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z);
  return 2.f * std::atan2(v, std::fabs(r.w));
}

/// Rotation angle of q in [0, pi].
inline float angle(const glm::quat& q) noexcept { return geodesic_angle(q, identity()); }

/// Rotation vector (axis times angle in [0, pi], radians) of q: the logarithm map of the
/// representative with w >= 0.
inline glm::vec3 rotation_vector(const glm::quat& q_in) noexcept {
  const glm::quat q = canonical(q_in);
  const glm::vec3 v(q.x, q.y, q.z);
  const float s = std::sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
  if (s < 1e-9f) return 2.f * v;
  return v * (2.f * std::atan2(s, q.w) / s);
}

/// Sign-invariant chordal distance: min(|a - b|, |a + b|) for unit quaternions,
/// equal to 2 sin(theta / 4) where theta is the geodesic angle; it grows
/// monotonically with theta, so nearest neighbours agree with the geodesic metric.
inline float chordal_distance(const glm::quat& a, const glm::quat& b) noexcept {
  const float d = std::fabs(dot(a, b));
  const float c = 2.f - 2.f * (d > 1.f ? 1.f : d);
  return std::sqrt(c > 0.f ? c : 0.f);
}

/// Shortest-path spherical interpolation (t in [0,1]); handles the sign and the
/// near-parallel case. Never returns NaN for unit inputs.
inline glm::quat slerp(const glm::quat& a, glm::quat b, float t) noexcept {
  float d = dot(a, b);
  if (d < 0.f) {
    b = quat_wxyz(-b.w, -b.x, -b.y, -b.z);
    d = -d;
  }
  float wa, wb;
  if (d > 0.9995f) {  // nearly parallel: normalised lerp is accurate and stable
    wa = 1.f - t;
    wb = t;
  } else {
    const float theta = std::acos(d);
    const float s = std::sin(theta);
    wa = std::sin((1.f - t) * theta) / s;
    wb = std::sin(t * theta) / s;
  }
  return normalize_or_identity(quat_wxyz(wa * a.w + wb * b.w, wa * a.x + wb * b.x,
                                         wa * a.y + wb * b.y, wa * a.z + wb * b.z));
}

/// Shortest rotation taking unit vector `from` onto unit vector `to`.
inline glm::quat rotation_between(const glm::vec3& from, const glm::vec3& to) noexcept {
  const float d = glm::dot(from, to);
  if (d < -0.999999f) {  // opposite: any perpendicular axis
    glm::vec3 axis = glm::cross(glm::vec3(1.f, 0.f, 0.f), from);
    if (glm::dot(axis, axis) < 1e-12f) axis = glm::cross(glm::vec3(0.f, 1.f, 0.f), from);
    return from_axis_angle(glm::normalize(axis), kPi);
  }
  const glm::vec3 c = glm::cross(from, to);
  return normalize_or_identity(quat_wxyz(1.f + d, c.x, c.y, c.z));
}

/// Rotation taking the X and Y axes onto the right-handed orthonormal frame built
/// from two directions: e1 = normalize(primary) exactly, e2 = the part of `secondary`
/// perpendicular to e1, e3 = e1 x e2. The two-vector alignment of a bone (aim =
/// primary, a reference such as the hip line = secondary) is then
/// frame_from_two_axes(aim_now, ref_now) * conjugate(frame_from_two_axes(aim_rest, ref_rest)).
/// Returns identity for a zero, non-finite or parallel pair.
inline glm::quat frame_from_two_axes(const glm::vec3& primary, const glm::vec3& secondary) noexcept {
  const float lp = glm::length(primary);
  if (!(lp > 1e-12f) || !std::isfinite(lp)) return identity();
  const glm::vec3 e1 = primary / lp;
  const glm::vec3 s = secondary - glm::dot(secondary, e1) * e1;
  const float ls = glm::length(s);
  if (!(ls > 1e-12f) || !std::isfinite(ls)) return identity();
  const glm::vec3 e2 = s / ls;
  const glm::vec3 e3 = glm::cross(e1, e2);
  const glm::mat3 m(e1, e2, e3);  // columns
  return normalize_or_identity(glm::quat_cast(m));
}

/// Swing-twist decomposition about the unit axis `axis`: q = swing * twist, where
/// twist rotates about `axis` and swing rotates about an axis perpendicular to it.
struct SwingTwist {
  glm::quat swing;
  glm::quat twist;
};

inline SwingTwist swing_twist(const glm::quat& q, const glm::vec3& axis) noexcept {
  const glm::vec3 r(q.x, q.y, q.z);
  const glm::vec3 p = glm::dot(r, axis) * axis;
  glm::quat twist = quat_wxyz(q.w, p.x, p.y, p.z);
  const float n2 = dot(twist, twist);
  if (n2 < 1e-12f) {
    // q is a half-turn about an axis perpendicular to `axis`: no twist.
    twist = identity();
  } else {
    twist = normalize_or_identity(twist);
  }
  const glm::quat swing = normalize_or_identity(q * glm::conjugate(twist));
  return {swing, twist};
}

/// Signed twist angle (radians, in (-pi, pi]) of q about `axis`.
inline float twist_angle(const glm::quat& q, const glm::vec3& axis) noexcept {
  const SwingTwist st = swing_twist(q, axis);
  const glm::quat t = canonical(st.twist);
  const float s = glm::dot(glm::vec3(t.x, t.y, t.z), axis);
  return 2.f * std::atan2(s, t.w);
}

/// Mirror of a rotation across the sagittal plane (x -> -x): M R M with M = diag(-1,1,1).
inline glm::quat mirror_x(const glm::quat& q) noexcept { return quat_wxyz(q.w, q.x, -q.y, -q.z); }

inline glm::vec3 mirror_x(const glm::vec3& v) noexcept { return glm::vec3(-v.x, v.y, v.z); }

/// Rotation of `angle_deg` about a principal axis (0 = X, 1 = Y, 2 = Z), double precision.
inline glm::dquat axis_rotation_d(int axis, double angle_deg) noexcept {
  const double h = 0.5 * angle_deg * kPiD / 180.0;
  glm::dquat q;
  q.w = std::cos(h);
  q.x = axis == 0 ? std::sin(h) : 0.0;
  q.y = axis == 1 ? std::sin(h) : 0.0;
  q.z = axis == 2 ? std::sin(h) : 0.0;
  return q;
}

/// Euler (Tait-Bryan) angles in degrees of the rotation q for the axis order
/// (a0, a1, a2), a permutation of {0 = X, 1 = Y, 2 = Z}, any of the 6 orders:
/// q = R(a0, e[0]) * R(a1, e[1]) * R(a2, e[2]) (as BVH composes its channels).
/// e[0], e[2] in (-180, 180], e[1] in [-90, 90]. At gimbal lock (|e[1]| = 90) only
/// e[0] + e[2] (or their difference) is determined; e[2] ~ 0 is returned then.
/// Double precision; q need not be normalised (a zero q gives zeros).
inline glm::dvec3 euler_deg_from_quat_d(const glm::dquat& q_in, int a0, int a1, int a2) noexcept {
  const double n = std::sqrt(q_in.w * q_in.w + q_in.x * q_in.x + q_in.y * q_in.y + q_in.z * q_in.z);
  if (!(n > 0.0)) return glm::dvec3(0.0);
  const double w = q_in.w / n, x = q_in.x / n, y = q_in.y / n, z = q_in.z / n;
  // Rotation matrix, m[row][col], column-vector convention.
  const double m[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                          {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                          {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
  const int i = a0, j = a1, k = a2;
  // +1 for the cyclic orders XYZ, YZX, ZXY; -1 for XZY, YXZ, ZYX.
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const double c1 = std::sqrt(m[i][i] * m[i][i] + m[i][j] * m[i][j]);  // |cos e1|
  const double to_deg = 180.0 / kPiD;
  const double e1 = std::atan2(s * m[i][k], c1) * to_deg;
  const double e0 = (c1 > 1e-12 ? std::atan2(-s * m[j][k], m[k][k]) : std::atan2(s * m[k][j], m[j][j])) * to_deg;
  // e2 from the residual rotation R(a1, e1)^-1 R(a0, e0)^-1 q (a pure a2 rotation),
  // not from matrix entries: near gimbal lock the error of e0 is then absorbed by
  // e2 and the composition stays exact to rounding.
  glm::dquat qn;
  qn.w = w;
  qn.x = x;
  qn.y = y;
  qn.z = z;
  const glm::dquat r = glm::conjugate(axis_rotation_d(i, e0) * axis_rotation_d(j, e1)) * qn;
  const double rk = k == 0 ? r.x : (k == 1 ? r.y : r.z);
  double e2 = 2.0 * std::atan2(rk, r.w) * to_deg;
  if (e2 > 180.0) e2 -= 360.0;
  if (e2 <= -180.0) e2 += 360.0;
  return glm::dvec3(e0, e1, e2);
}

/// Angles in degrees (a, b), each in (-180, 180], of q = R(a0, a) * R(a1, b) for two
/// distinct axes a0, a1 (a BVH joint with two rotation channels). Unlike the
/// three-angle decomposition this has no gimbal lock: a is read from the column a1
/// of the matrix (R(a1, b) leaves axis a1 fixed) and b from the row a0, both unit
/// vectors in a plane. `residual_deg` (optional) receives the angle between q and
/// R(a0, a) * R(a1, b): 0 up to rounding when q is such a product.
inline glm::dvec2 two_axis_deg_from_quat_d(const glm::dquat& q_in, int a0, int a1, double* residual_deg = nullptr) noexcept {
  const double n = std::sqrt(q_in.w * q_in.w + q_in.x * q_in.x + q_in.y * q_in.y + q_in.z * q_in.z);
  if (!(n > 0.0)) {
    if (residual_deg) *residual_deg = 0.0;
    return glm::dvec2(0.0);
  }
  const double w = q_in.w / n, x = q_in.x / n, y = q_in.y / n, z = q_in.z / n;
  const double m[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
                          {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
                          {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}};
  const int i = a0, j = a1, k = 3 - a0 - a1;
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;  // e_i x e_j = s e_k
  const double to_deg = 180.0 / kPiD;
  // M e_j = R(i, a) e_j = cos a e_j + s sin a e_k;  e_i^T M = e_i^T R(j, b): M[i][i] = cos b, M[i][k] = s sin b.
  const double a = std::atan2(s * m[k][j], m[j][j]) * to_deg;
  const double b = std::atan2(s * m[i][k], m[i][i]) * to_deg;
  if (residual_deg) {
    glm::dquat qn;
    qn.w = w;
    qn.x = x;
    qn.y = y;
    qn.z = z;
    const glm::dquat r = glm::conjugate(axis_rotation_d(i, a) * axis_rotation_d(j, b)) * qn;
    *residual_deg = 2.0 * std::atan2(std::sqrt(r.x * r.x + r.y * r.y + r.z * r.z), std::fabs(r.w)) * to_deg;
  }
  return glm::dvec2(a, b);
}

}  // namespace posegraft::math
