#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "alloc_counter.hpp"
#include "supsafe/collision.hpp"

namespace supsafe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// 60×40 cells of 0.1 m, free except a one-cell wall ring and a block at cells [30, 34]×[18, 22].
OccupancyGrid arena(GridOrigin origin = {}) {
  const int nx = 60, ny = 40;
  std::vector<std::uint8_t> free(nx * ny, 1);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (i == 0 || j == 0 || i == nx - 1 || j == ny - 1 || (i >= 30 && i <= 34 && j >= 18 && j <= 22))
        free[j * nx + i] = 0;
  return OccupancyGrid(nx, ny, 0.1, origin, free);
}

// Reference: does the rectangle (grown by `grow` on each side) contain a sample point of an
// occupied or off-grid cell? Sampled on a fine lattice of the rectangle's own frame.
bool sampled_overlap(const OccupancyGrid& g, double x, double y, double yaw, double hl, double hw, double grow) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const int n = 160;
  for (int a = 0; a <= n; ++a)
    for (int b = 0; b <= n / 2; ++b) {
      const double u = -(hl + grow) + 2 * (hl + grow) * a / n, v = -(hw + grow) + 2 * (hw + grow) * b / (n / 2);
      int i, j;
      if (!g.world_to_cell(x + c * u - s * v, y + s * u + c * v, i, j) || !g.is_free(i, j)) return true;
    }
  return false;
}

TEST(FootprintCollision, SimpleCases) {
  const OccupancyGrid g = arena();
  const FootprintCollision fp(g, 0.58, 0.31);
  EXPECT_FALSE(fp.collides(1.5, 1.0, 0.0));
  EXPECT_FALSE(fp.collides(1.5, 1.0, 1.0));
  // Nose 1 cm into the block (its left face is at x = 3.0).
  EXPECT_TRUE(fp.collides(3.0 - 0.29 + 0.01, 2.0, 0.0));
  EXPECT_FALSE(fp.collides(3.0 - 0.29 - 0.01, 2.0, 0.0));
  // Turned 90°, the same centre is clear: the car is only 0.155 m long that way.
  EXPECT_FALSE(fp.collides(3.0 - 0.29 + 0.01, 2.0, kPi / 2));
  // Touching exactly (zero overlap area) is not a collision.
  EXPECT_FALSE(fp.collides(3.0 - 0.29, 2.0, 0.0));
  // Inside the wall ring and off the grid.
  EXPECT_TRUE(fp.collides(0.2, 2.0, 0.0));
  EXPECT_TRUE(fp.collides(-1.0, 2.0, 0.0));
  EXPECT_TRUE(fp.collides(std::numeric_limits<double>::quiet_NaN(), 2.0, 0.0));
  // A margin grows the footprint.
  const FootprintCollision big(g, 0.58, 0.31, 0.05);
  EXPECT_TRUE(big.collides(3.0 - 0.29 - 0.03, 2.0, 0.0));
}

TEST(FootprintCollision, AgreesWithASampledReferenceOnRandomPoses) {
  // collides() must hold whenever a slightly shrunk rectangle already touches an occupied cell, and
  // must not hold when even a slightly grown one touches none.
  const OccupancyGrid grids[] = {arena(), arena(GridOrigin{-2.0, 1.0, 0.4})};
  for (const OccupancyGrid& g : grids) {
    const FootprintCollision fp(g, 0.58, 0.31);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(-3.0, 8.0), uy(-2.0, 6.0), uyaw(-kPi, kPi);
    int hits = 0;
    for (int k = 0; k < 3000; ++k) {
      const double x = ux(rng), y = uy(rng), yaw = uyaw(rng);
      const bool c = fp.collides(x, y, yaw);
      hits += c;
      if (sampled_overlap(g, x, y, yaw, 0.29, 0.155, -0.003)) EXPECT_TRUE(c) << x << " " << y << " " << yaw;
      if (!sampled_overlap(g, x, y, yaw, 0.29, 0.155, 0.003)) EXPECT_FALSE(c) << x << " " << y << " " << yaw;
    }
    EXPECT_GT(hits, 100);
    EXPECT_LT(hits, 2900);
  }
}

TEST(FootprintCollision, AllocatesNothingAndRejectsBadSizes) {
  const OccupancyGrid g = arena();
  const FootprintCollision fp(g, 0.58, 0.31);
  const auto before = supsafe_test::allocations();
  bool any = false;
  for (int k = 0; k < 100; ++k) any |= fp.collides(0.5 + 0.05 * k, 2.0, 0.1 * k);
  EXPECT_TRUE(any);
  EXPECT_EQ(supsafe_test::allocations(), before);
  EXPECT_THROW(FootprintCollision(g, 0.0, 0.31), std::invalid_argument);
  EXPECT_THROW(FootprintCollision(g, 0.58, -1.0), std::invalid_argument);
  EXPECT_THROW(FootprintCollision(g, 0.58, 0.31, std::nan("")), std::invalid_argument);
  EXPECT_THROW(FootprintCollision(g, 0.58, 0.31, -0.2), std::invalid_argument);
}

TEST(TtcCollision, BoxDistancesAndRule) {
  LidarParams p;
  p.num_beams = 5;
  p.fov = kPi;  // beams at -π/2, -π/4, 0, π/4, π/2
  const TtcCollision ttc(p, 0.155, 0.1651, 0.005);
  EXPECT_NEAR(ttc.box_distance(0), 0.155, 1e-12);
  EXPECT_NEAR(ttc.box_distance(2), 0.1651, 1e-12);
  EXPECT_NEAR(ttc.box_distance(4), 0.155, 1e-12);
  EXPECT_NEAR(ttc.box_distance(1), std::min(0.155, 0.1651) / std::sin(kPi / 4), 1e-12);

  std::vector<double> scan(5, 5.0);
  EXPECT_FALSE(ttc.collides(scan.data(), 2.0));
  scan[2] = 0.1651 + 0.005;  // 5 mm ahead of the bumper at 2 m/s: ttc 2.5 ms
  EXPECT_TRUE(ttc.collides(scan.data(), 2.0));
  EXPECT_FALSE(ttc.collides(scan.data(), 0.0));   // standing still never collides
  EXPECT_FALSE(ttc.collides(scan.data(), 0.5));   // 10 ms away at 0.5 m/s
  EXPECT_FALSE(ttc.collides(scan.data(), -2.0));  // reversing away: ttc < 0
  scan[2] = 0.16;  // 5 mm inside the box while reversing: ttc = 2.6 ms >= 0 counts in f1tenth_gym
  EXPECT_TRUE(ttc.collides(scan.data(), -2.0));
  EXPECT_THROW(TtcCollision(p, 0.0, 0.1, 0.005), std::invalid_argument);
  EXPECT_THROW(TtcCollision(p, 0.1, 0.1, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace supsafe
