#include <cmath>

#include "ooc/error.h"
#include "renderer/camera.h"
#include "tests/test_support.h"

namespace ooc::renderer {
namespace {

Box3 unit_box() {
  Box3 b;
  b.add(Vec3d{-1, -2, -0.5});
  b.add(Vec3d{3, 1, 2});
  return b;
}

TEST(Camera, ViewMatrixIsRigidAndPutsTheTargetAhead) {
  Camera c;
  c.eye = {3, 4, 5};
  c.target = {-1, 0.5, 2};
  c.up = {0, 0, 1};
  const Mat4 v = c.view();
  const Vec3d t = v.transform_point(c.target);
  EXPECT_NEAR(t.x, 0, 1e-12);
  EXPECT_NEAR(t.y, 0, 1e-12);
  EXPECT_NEAR(t.z, -length(c.target - c.eye), 1e-12);
  // Rows of the rotation are orthonormal.
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += v.at(i, k) * v.at(j, k);
      EXPECT_NEAR(d, i == j ? 1 : 0, 1e-12);
    }
}

TEST(Camera, FitFramesEveryCorner) {
  const Box3 box = unit_box();
  for (const Vec3d dir : {Vec3d{0, 0, -1}, Vec3d{1, 1, 1}, Vec3d{-1, 0.2, 0}}) {
    const Camera c = Camera::fit(box, dir, {0, 1, 0}, 40, 1920, 1080);
    c.validate();
    double zn, zf;
    c.clip_range(box, zn, zf);
    const Mat4 m = c.projection(zn, zf) * c.view();
    for (int k = 0; k < 8; ++k) {
      const Vec3d p{(k & 1) ? box.hi.x : box.lo.x, (k & 2) ? box.hi.y : box.lo.y, (k & 4) ? box.hi.z : box.lo.z};
      const Vec3d ndc = m.transform_point(p);
      EXPECT_LE(std::fabs(ndc.x), 1.0);
      EXPECT_LE(std::fabs(ndc.y), 1.0);
      EXPECT_LE(std::fabs(ndc.z), 1.0);
    }
    EXPECT_TRUE(c.frustum(zn, zf).intersects(box));
  }
}

TEST(Camera, FrustumCulling) {
  Camera c;
  c.eye = {0, 0, 10};
  c.target = {0, 0, 0};
  c.fov_y_degrees = 60;
  const Frustum f = c.frustum(0.1, 100);
  Box3 inside, behind, left, far_away;
  inside.add(Vec3d{-1, -1, -1});
  inside.add(Vec3d{1, 1, 1});
  behind.add(Vec3d{-1, -1, 11});
  behind.add(Vec3d{1, 1, 12});
  left.add(Vec3d{-100, -1, -1});
  left.add(Vec3d{-90, 1, 1});
  far_away.add(Vec3d{-1, -1, -200});
  far_away.add(Vec3d{1, 1, -150});
  EXPECT_TRUE(f.intersects(inside));
  EXPECT_FALSE(f.intersects(behind));
  EXPECT_FALSE(f.intersects(left));
  EXPECT_FALSE(f.intersects(far_away));
}

TEST(Camera, ScreenSpaceErrorFollows3DTiles) {
  Camera c;
  c.height = 1080;
  c.fov_y_degrees = 60;
  // error * height / (distance * 2 tan(fov / 2))
  EXPECT_NEAR(c.screen_space_error(0.01, 10), 0.01 * 1080 / (10 * 2 * std::tan(3.14159265358979 / 6)), 1e-9);
  EXPECT_GT(c.screen_space_error(0.01, 1), c.screen_space_error(0.01, 10));
}

TEST(Camera, OrbitCirclesTheBoxAtTheSameDistance) {
  const Box3 box = unit_box();
  const Camera a = Camera::orbit(box, 0, 8, {0, 0, 1}, 45, 800, 600);
  const Camera b = Camera::orbit(box, 3, 8, {0, 0, 1}, 45, 800, 600);
  EXPECT_NEAR(length(a.eye - box.center()), length(b.eye - box.center()), 1e-9);
  EXPECT_GT(length(a.eye - b.eye), 0.1);
  a.validate();
  b.validate();
}

TEST(Camera, ValidationNamesTheParameter) {
  auto expect_bad = [](Camera c, const char* what) {
    try {
      c.validate();
      FAIL() << what;
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::invalid_argument);
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  Camera c;
  Camera bad = c;
  bad.eye.x = NAN;
  expect_bad(bad, "eye");
  bad = c;
  bad.fov_y_degrees = 179;
  expect_bad(bad, "fov");
  bad = c;
  bad.width = 0;
  expect_bad(bad, "width");
  bad = c;
  bad.height = 20000;
  expect_bad(bad, "height");
  bad = c;
  bad.up = {0, 0, -3};
  expect_bad(bad, "parallel");
  bad = c;
  bad.target = bad.eye;
  expect_bad(bad, "same point");
  // Finite, but their squares overflow (the direction came out as NaN and was called parallel to up).
  bad = c;
  bad.eye = {1e300, 0, 0};
  expect_bad(bad, "too far apart");
  bad = c;
  bad.up = {0, 1e300, 0};
  expect_bad(bad, "up: too long");
}

}  // namespace
}  // namespace ooc::renderer
