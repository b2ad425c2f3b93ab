#include "renderer/camera.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "ooc/error.h"

namespace ooc::renderer {

namespace {
constexpr double kPi = 3.14159265358979323846;
bool finite(const Vec3d& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
Vec3d any_perpendicular(const Vec3d& d) {
  const Vec3d a = std::fabs(d.x) < 0.9 ? Vec3d{1, 0, 0} : Vec3d{0, 1, 0};
  return normalized(cross(d, a));
}
}  // namespace

Mat4 Mat4::identity() {
  Mat4 r;
  for (int i = 0; i < 4; ++i) r.at(i, i) = 1;
  return r;
}

Mat4 Mat4::operator*(const Mat4& o) const {
  Mat4 r;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += at(row, k) * o.at(k, col);
      r.at(row, col) = s;
    }
  return r;
}

Vec3d Mat4::transform_point(const Vec3d& p, double* w_out) const {
  double out[4];
  for (int row = 0; row < 4; ++row) out[row] = at(row, 0) * p.x + at(row, 1) * p.y + at(row, 2) * p.z + at(row, 3);
  if (w_out) *w_out = out[3];
  const double w = out[3] != 0 ? out[3] : 1;
  return {out[0] / w, out[1] / w, out[2] / w};
}

std::array<float, 16> Mat4::to_float() const {
  std::array<float, 16> f{};
  for (size_t i = 0; i < 16; ++i) f[i] = static_cast<float>(m[i]);
  return f;
}

Mat4 look_at(const Vec3d& eye, const Vec3d& target, const Vec3d& up) {
  const Vec3d f = normalized(target - eye);
  const Vec3d s = normalized(cross(f, up));
  const Vec3d u = cross(s, f);
  Mat4 r = Mat4::identity();
  for (int i = 0; i < 3; ++i) {
    r.at(0, i) = s[i];
    r.at(1, i) = u[i];
    r.at(2, i) = -f[i];
  }
  r.at(0, 3) = -dot(s, eye);
  r.at(1, 3) = -dot(u, eye);
  r.at(2, 3) = dot(f, eye);
  return r;
}

Mat4 perspective(double fov_y_degrees, double aspect, double z_near, double z_far) {
  const double f = 1.0 / std::tan(fov_y_degrees * kPi / 360.0);
  Mat4 r;
  r.at(0, 0) = f / aspect;
  r.at(1, 1) = f;
  r.at(2, 2) = (z_far + z_near) / (z_near - z_far);
  r.at(2, 3) = 2 * z_far * z_near / (z_near - z_far);
  r.at(3, 2) = -1;
  return r;
}

bool Frustum::intersects(const Box3& box) const {
  if (box.empty()) return false;
  for (const Plane& p : planes) {
    // The box corner farthest along the plane normal.
    const Vec3d c{p.n.x >= 0 ? box.hi.x : box.lo.x, p.n.y >= 0 ? box.hi.y : box.lo.y, p.n.z >= 0 ? box.hi.z : box.lo.z};
    if (dot(p.n, c) + p.d < 0) return false;
  }
  return true;
}

void Camera::validate() const {
  auto bad = [](const std::string& what) { fail(ErrorKind::invalid_argument, what); };
  if (!finite(eye)) bad("eye: not finite");
  if (!finite(target)) bad("target: not finite");
  if (!finite(up)) bad("up: not finite");
  if (!std::isfinite(fov_y_degrees) || fov_y_degrees <= 1 || fov_y_degrees >= 179) bad("fov: must be in (1, 179) degrees");
  if (width < 1 || width > 16384) bad("width: must be 1..16384");
  if (height < 1 || height > 16384) bad("height: must be 1..16384");
  const Vec3d d = target - eye;
  if (!(length(d) > 0)) bad("eye and target are the same point");
  // Finite coordinates whose squares overflow: no direction can be computed from them.
  if (!std::isfinite(length(d))) bad("eye and target are too far apart (their distance overflows a double)");
  if (!(length(up) > 0)) bad("up: zero vector");
  if (!std::isfinite(length(up))) bad("up: too long (its length overflows a double)");
  const double s = length(cross(normalized(d), normalized(up)));
  if (!(s > 1e-6)) bad("up: parallel to the view direction");
}

Frustum Camera::frustum(double z_near, double z_far) const {
  // Planes from the rows of the clip matrix (Gribb and Hartmann).
  const Mat4 m = projection(z_near, z_far) * view();
  auto row = [&](int r) { return std::array<double, 4>{m.at(r, 0), m.at(r, 1), m.at(r, 2), m.at(r, 3)}; };
  const auto r0 = row(0), r1 = row(1), r2 = row(2), r3 = row(3);
  auto plane = [](const std::array<double, 4>& a, const std::array<double, 4>& b, double sign) {
    Plane p;
    p.n = {a[0] + sign * b[0], a[1] + sign * b[1], a[2] + sign * b[2]};
    p.d = a[3] + sign * b[3];
    const double len = length(p.n);
    if (len > 0) {
      p.n = p.n / len;
      p.d /= len;
    }
    return p;
  };
  Frustum f;
  f.planes = {plane(r3, r0, 1), plane(r3, r0, -1), plane(r3, r1, 1), plane(r3, r1, -1), plane(r3, r2, 1), plane(r3, r2, -1)};
  return f;
}

double Camera::screen_space_error(double error, double distance) const {
  const double d = std::max(distance, 1e-12);
  return error * height / (d * 2 * std::tan(fov_y_degrees * kPi / 360.0));
}

void Camera::clip_range(const Box3& box, double& z_near, double& z_far) const {
  const Vec3d f = forward();
  double lo = INFINITY, hi = -INFINITY;
  for (int c = 0; c < 8; ++c) {
    const Vec3d p{(c & 1) ? box.hi.x : box.lo.x, (c & 2) ? box.hi.y : box.lo.y, (c & 4) ? box.hi.z : box.lo.z};
    const double z = dot(p - eye, f);
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  z_far = std::max(hi * 1.01, 1e-6);
  z_near = std::max(lo * 0.99, z_far * 1e-4);
}

Camera Camera::fit(const Box3& box, const Vec3d& direction, const Vec3d& up, double fov_y_degrees, int width, int height) {
  Camera c;
  c.fov_y_degrees = fov_y_degrees;
  c.width = width;
  c.height = height;
  const Vec3d center = box.center();
  const double radius = std::max(0.5 * box.diagonal(), 1e-12);
  // The sphere fits the narrower of the two fields of view.
  const double half_v = fov_y_degrees * kPi / 360.0;
  const double half_h = std::atan(std::tan(half_v) * double(width) / double(height));
  const double distance = radius / std::sin(std::min(half_v, half_h));
  Vec3d d = normalized(direction);
  if (!(length(d) > 0)) d = {0, 0, -1};
  c.eye = center - d * distance;
  c.target = center;
  c.up = up;
  if (length(cross(d, normalized(up))) < 1e-6) c.up = any_perpendicular(d);
  return c;
}

Camera Camera::orbit(const Box3& box, int k, int n, const Vec3d& up, double fov_y_degrees, int width, int height) {
  const Vec3d u = normalized(up);
  const Vec3d a = any_perpendicular(u), b = cross(u, a);
  const double angle = 2 * kPi * double(k) / double(std::max(n, 1));
  // Towards the centre, from 20 degrees above the horizon.
  const Vec3d around = a * std::cos(angle) + b * std::sin(angle);
  const Vec3d dir = normalized(-(around * std::cos(0.35) + u * std::sin(0.35)));
  return fit(box, dir, u, fov_y_degrees, width, height);
}

}  // namespace ooc::renderer
