#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "supsafe/pure_pursuit.hpp"
#include "supsafe/vehicle.hpp"

namespace {

supsafe::Centerline circle(double radius, int n) {
  Eigen::MatrixX2d pts(n, 2);
  for (int k = 0; k < n; ++k) {
    const double a = 2.0 * M_PI * k / n;  // counter-clockwise
    pts(k, 0) = radius * std::cos(a);
    pts(k, 1) = radius * std::sin(a);
  }
  return supsafe::Centerline(pts);
}

TEST(PurePursuit, StraightAheadOnTheLineGivesZeroSteer) {
  Eigen::MatrixX2d pts(4, 2);
  pts << 0, 0, 10, 0, 10, 10, 0, 10;
  supsafe::PurePursuit pp{supsafe::Centerline(pts)};
  EXPECT_NEAR(pp.steer(2.0, 0.0, 0.0), 0.0, 1e-12);
}

TEST(PurePursuit, SteersBackTowardTheLine) {
  Eigen::MatrixX2d pts(4, 2);
  pts << 0, 0, 10, 0, 10, 10, 0, 10;
  supsafe::PurePursuit pp{supsafe::Centerline(pts)};
  EXPECT_LT(pp.steer(2.0, 0.5, 0.0), 0.0);   // left of the line: steer right
  EXPECT_GT(pp.steer(2.0, -0.5, 0.0), 0.0);  // right of the line: steer left
}

TEST(PurePursuit, ClipsToMaxSteer) {
  supsafe::PurePursuit pp(circle(5.0, 200));
  // Facing exactly backwards: the target is behind, the command saturates.
  const double s = pp.steer(5.0, 0.0, -M_PI / 2);
  EXPECT_LE(std::abs(s), 0.4 + 1e-12);
}

TEST(PurePursuit, MatchesCircleGeometry) {
  // On a circle of radius R, pure pursuit with chord d gives δ = atan(2 L sin α / d), and for a
  // car on the circle tangent to it that equals the curvature command atan(L / R) only in the limit;
  // check it has the right sign and size for a left turn.
  const double R = 5.0;
  supsafe::PurePursuit pp(circle(R, 2000));
  const double s = pp.steer(R, 0.0, M_PI / 2);
  EXPECT_GT(s, 0.0);
  EXPECT_NEAR(s, std::atan(0.33 / R), 0.01);
}

TEST(PurePursuit, FollowsALoopWithTheVehicleModel) {
  const double R = 4.0;
  supsafe::PurePursuit pp(circle(R, 400));
  supsafe::Vehicle car;
  supsafe::State x = supsafe::State::Zero();
  x[supsafe::kX] = R;
  x[supsafe::kYaw] = M_PI / 2;
  car.reset(x);
  double worst = 0.0;
  for (int planner_step = 0; planner_step < 300; ++planner_step) {  // 30 s at 2 m/s: > 2 laps
    const supsafe::State& s = car.state();
    const double steer = pp.steer(s[supsafe::kX], s[supsafe::kY], s[supsafe::kYaw]);
    for (int physics_step = 0; physics_step < 10; ++physics_step) car.step(steer, 2.0);
    if (planner_step > 10) worst = std::max(worst, std::abs(car.state().head<2>().norm() - R));
  }
  EXPECT_LT(worst, 0.15);
}

TEST(PurePursuit, NonFinitePoseGivesZero) {
  supsafe::PurePursuit pp(circle(5.0, 100));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(pp.steer(nan, 0.0, 0.0), 0.0);
  EXPECT_EQ(pp.steer(0.0, 0.0, std::numeric_limits<double>::infinity()), 0.0);
}

TEST(PurePursuit, RejectsBadParams) {
  supsafe::PurePursuitParams p;
  p.lookahead = -1.0;
  EXPECT_THROW(supsafe::PurePursuit(circle(5.0, 100), p), std::invalid_argument);
  p = {};
  p.wheelbase = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(p.validate(), std::invalid_argument);
}

}  // namespace
