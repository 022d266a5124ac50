#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "supsafe/centerline.hpp"

namespace supsafe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Counter-clockwise 4 x 2 rectangle starting at the origin: left of the driving direction is inside.
Eigen::MatrixX2d rectangle() {
  Eigen::MatrixX2d p(4, 2);
  p << 0, 0, 4, 0, 4, 2, 0, 2;
  return p;
}

Eigen::MatrixX2d wobbly_circle(int n, double r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  Eigen::MatrixX2d p(n, 2);
  for (int k = 0; k < n; ++k) {
    const double a = 2 * kPi * k / n;
    const double rr = r * (1.0 + u(rng));
    p(k, 0) = rr * std::cos(a);
    p(k, 1) = rr * std::sin(a);
  }
  return p;
}

TEST(Centerline, ArcLengthsAndLength) {
  const Centerline c(rectangle());
  EXPECT_EQ(c.size(), 4);
  EXPECT_DOUBLE_EQ(c.length(), 12.0);
  ASSERT_EQ(c.arc_lengths().size(), 4);
  EXPECT_DOUBLE_EQ(c.arc_lengths()[0], 0.0);
  EXPECT_DOUBLE_EQ(c.arc_lengths()[1], 4.0);
  EXPECT_DOUBLE_EQ(c.arc_lengths()[2], 6.0);
  EXPECT_DOUBLE_EQ(c.arc_lengths()[3], 10.0);
}

TEST(Centerline, ProjectionAndLateralSign) {
  const Centerline c(rectangle());
  auto pr = c.project({1.0, 0.3});  // inside = left of the CCW direction
  EXPECT_NEAR(pr.s, 1.0, 1e-12);
  EXPECT_NEAR(pr.lateral, 0.3, 1e-12);
  EXPECT_EQ(pr.segment, 0);
  pr = c.project({1.0, -0.5});
  EXPECT_NEAR(pr.lateral, -0.5, 1e-12);
  pr = c.project({4.2, 1.0});  // right side of segment 1 (outside)
  EXPECT_NEAR(pr.s, 5.0, 1e-12);
  EXPECT_NEAR(pr.lateral, -0.2, 1e-12);
  EXPECT_EQ(pr.segment, 1);
  pr = c.project({-0.5, 1.0});  // closing segment 3 runs (0,2)->(0,0); x<0 is its right
  EXPECT_NEAR(pr.s, 11.0, 1e-12);
  EXPECT_NEAR(pr.lateral, -0.5, 1e-12);
  EXPECT_EQ(pr.segment, 3);
  // Beyond a corner the foot is the vertex; outside the loop must still be "right".
  pr = c.project({5.0, -1.0});
  EXPECT_NEAR(pr.s, 4.0, 1e-12);
  EXPECT_NEAR(pr.lateral, -std::sqrt(2.0), 1e-12);
  pr = c.project({-1.0, -1.0});  // the start vertex: s wraps to 0, not 12
  EXPECT_NEAR(pr.s, 0.0, 1e-12);
  EXPECT_LT(pr.lateral, 0.0);
}

TEST(Centerline, ClockwiseLoopFlipsSign) {
  Eigen::MatrixX2d p = rectangle().colwise().reverse();
  const Centerline c(p);
  EXPECT_LT(c.project({2.0, 0.3}).lateral, 0.0);  // inside is right of a clockwise loop
  EXPECT_GT(c.project({2.0, -0.3}).lateral, 0.0);
}

TEST(Centerline, ProjectMatchesBruteForce) {
  const Eigen::MatrixX2d pts = wobbly_circle(60, 5.0, 7);
  const Centerline c(pts);
  const int n = c.size();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-7.0, 7.0);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector2d p(u(rng), u(rng));
    double best = std::numeric_limits<double>::infinity();
    for (int k = 0; k < n; ++k) {
      const Eigen::Vector2d a = pts.row(k), b = pts.row((k + 1) % n);
      for (int m = 0; m <= 2000; ++m) {  // dense sampling of each segment
        const Eigen::Vector2d q = a + (b - a) * (m / 2000.0);
        best = std::min(best, (p - q).norm());
      }
    }
    const auto pr = c.project(p);
    EXPECT_NEAR(std::abs(pr.lateral), best, 2e-3);
    EXPECT_LE(std::abs(pr.lateral), best + 1e-12);
    EXPECT_GE(pr.s, 0.0);
    EXPECT_LT(pr.s, c.length());
    EXPECT_NEAR((c.point_at(pr.s) - p).norm(), std::abs(pr.lateral), 1e-9);
  }
}

TEST(Centerline, ProjectLocalWrapsAroundTheStart) {
  const Centerline c(wobbly_circle(100, 5.0, 3));
  const Eigen::Vector2d p = c.points().row(98).transpose() * 1.05;  // near the last segments
  const auto global = c.project(p);
  for (int hint : {2, 0, 99, -1, 199}) {
    const auto local = c.project_local(p, hint, 5);
    EXPECT_EQ(local.segment, global.segment) << "hint " << hint;
    EXPECT_DOUBLE_EQ(local.s, global.s);
    EXPECT_DOUBLE_EQ(local.lateral, global.lateral);
  }
  // A window that does not reach the true foot finds a worse, in-window one.
  const auto far = c.project_local(p, 50, 3);
  EXPECT_GE(far.segment, 47);
  EXPECT_LE(far.segment, 53);
  EXPECT_GT(std::abs(far.lateral), std::abs(global.lateral));
  // Huge or negative windows are safe.
  EXPECT_EQ(c.project_local(p, 50, 1000000).segment, global.segment);
  EXPECT_EQ(c.project_local(p, 50, -4).segment, 50);  // window 0: the hint only
}

TEST(Centerline, PointAtHeadingAndForwardDistance) {
  const Centerline c(rectangle());
  EXPECT_TRUE(c.point_at(1.5).isApprox(Eigen::Vector2d(1.5, 0.0)));
  EXPECT_TRUE(c.point_at(5.0).isApprox(Eigen::Vector2d(4.0, 1.0)));
  EXPECT_TRUE(c.point_at(11.0).isApprox(Eigen::Vector2d(0.0, 1.0)));
  EXPECT_TRUE(c.point_at(13.5).isApprox(Eigen::Vector2d(1.5, 0.0)));   // wraps
  EXPECT_TRUE(c.point_at(-1.0).isApprox(Eigen::Vector2d(0.0, 1.0)));   // wraps backwards
  EXPECT_NEAR(c.heading_at(1.0), 0.0, 1e-12);
  EXPECT_NEAR(c.heading_at(5.0), kPi / 2, 1e-12);
  EXPECT_NEAR(std::abs(c.heading_at(7.0)), kPi, 1e-12);
  EXPECT_NEAR(c.heading_at(11.0), -kPi / 2, 1e-12);
  EXPECT_NEAR(c.forward_distance(1.0, 3.0), 2.0, 1e-12);
  EXPECT_NEAR(c.forward_distance(11.0, 1.0), 2.0, 1e-12);
  EXPECT_NEAR(c.forward_distance(3.0, 3.0), 0.0, 1e-12);
  const double d = c.forward_distance(0.0, 12.0 - 1e-17);
  EXPECT_GE(d, 0.0);
  EXPECT_LT(d, 12.0);
  EXPECT_TRUE(std::isnan(c.point_at(std::numeric_limits<double>::quiet_NaN()).x()));
}

TEST(Centerline, ConstructorRejectsBadInput) {
  Eigen::MatrixX2d two(2, 2);
  two << 0, 0, 1, 0;
  EXPECT_THROW(Centerline{two}, std::invalid_argument);
  Eigen::MatrixX2d nan_pts = rectangle();
  nan_pts(2, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(Centerline{nan_pts}, std::invalid_argument);
  Eigen::MatrixX2d dup(5, 2);
  dup << 0, 0, 4, 0, 4, 0, 4, 2, 0, 2;
  EXPECT_THROW(Centerline{dup}, std::invalid_argument);
  Eigen::MatrixX2d closed(5, 2);  // first point repeated at the end: zero-length closing segment
  closed << 0, 0, 4, 0, 4, 2, 0, 2, 0, 0;
  EXPECT_THROW(Centerline{closed}, std::invalid_argument);
  Eigen::MatrixX2d hw(3, 2);
  hw.setConstant(0.5);
  EXPECT_THROW(Centerline(rectangle(), hw), std::invalid_argument);
  Eigen::MatrixX2d neg(4, 2);
  neg.setConstant(0.5);
  neg(1, 0) = -0.1;
  EXPECT_THROW(Centerline(rectangle(), neg), std::invalid_argument);
  neg(1, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Centerline(rectangle(), neg), std::invalid_argument);
  neg(1, 0) = 0.5;
  EXPECT_NO_THROW(Centerline(rectangle(), neg));
  try {
    Centerline{closed};
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("supsafe: ", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace supsafe
