#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

#include "supsafe/grid.hpp"

namespace supsafe {
namespace {

std::vector<std::uint8_t> random_cells(int nx, int ny, double p_free, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution bern(p_free);
  std::vector<std::uint8_t> c(static_cast<std::size_t>(nx) * ny);
  for (auto& v : c) v = bern(rng) ? 1 : 0;
  return c;
}

// O(n^2) reference: squared distance to the nearest feature cell.
std::vector<double> brute_sq_edt(int nx, int ny, const std::vector<std::uint8_t>& feature) {
  std::vector<double> out(feature.size(), std::numeric_limits<double>::infinity());
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      for (int q = 0; q < ny; ++q)
        for (int p = 0; p < nx; ++p)
          if (feature[q * nx + p]) {
            const double d2 = double(i - p) * (i - p) + double(j - q) * (j - q);
            out[j * nx + i] = std::min(out[j * nx + i], d2);
          }
  return out;
}

TEST(GridEdt, SquaredTransformMatchesBruteForce) {
  const int sizes[][2] = {{1, 1}, {1, 7}, {9, 1}, {13, 8}, {21, 17}, {40, 3}};
  unsigned seed = 1;
  for (const auto& sz : sizes) {
    for (double p : {0.02, 0.3, 0.9}) {
      const int nx = sz[0], ny = sz[1];
      const auto feature = random_cells(nx, ny, p, seed++);
      const auto got = squared_distance_transform(nx, ny, feature);
      const auto want = brute_sq_edt(nx, ny, feature);
      for (std::size_t k = 0; k < got.size(); ++k) {
        if (std::isinf(want[k])) {
          EXPECT_TRUE(std::isinf(got[k]));
        } else {
          EXPECT_EQ(got[k], static_cast<float>(want[k])) << nx << "x" << ny << " cell " << k;
        }
      }
    }
  }
}

TEST(GridEdt, NoFeatureGivesInfinity) {
  const auto got = squared_distance_transform(5, 4, std::vector<std::uint8_t>(20, 0));
  for (float v : got) EXPECT_TRUE(std::isinf(v));
}

TEST(GridEdt, SquaredTransformRejectsBadSizes) {
  EXPECT_THROW(squared_distance_transform(0, 3, {}), std::invalid_argument);
  EXPECT_THROW(squared_distance_transform(2, 2, std::vector<std::uint8_t>(3, 0)), std::invalid_argument);
}

TEST(GridEdt, DistanceFieldIsResolutionTimesEdtToOccupied) {
  const int nx = 30, ny = 20;
  const double res = 0.05;
  const auto free_cells = random_cells(nx, ny, 0.8, 42);
  OccupancyGrid g(nx, ny, res, {}, free_cells);
  std::vector<std::uint8_t> occ(free_cells.size());
  for (std::size_t k = 0; k < occ.size(); ++k) occ[k] = free_cells[k] ? 0 : 1;
  const auto want = brute_sq_edt(nx, ny, occ);
  for (std::size_t k = 0; k < want.size(); ++k) {
    EXPECT_NEAR(g.distance_field()[k], res * std::sqrt(want[k]), 1e-6);
    if (!free_cells[k]) EXPECT_EQ(g.distance_field()[k], 0.0f);
  }
}

TEST(GridFrames, WorldCellRoundTripWithRotatedOrigin) {
  const int nx = 50, ny = 30;
  const double res = 0.1;
  const GridOrigin origin{-2.0, 3.5, 0.7};
  OccupancyGrid g(nx, ny, res, origin, std::vector<std::uint8_t>(nx * ny, 1));
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const Eigen::Vector2d c = g.cell_center(i, j);
      int ci = -1, cj = -1;
      ASSERT_TRUE(g.world_to_cell(c.x(), c.y(), ci, cj));
      EXPECT_EQ(ci, i);
      EXPECT_EQ(cj, j);
      const Eigen::Vector2d m = g.world_to_map(c.x(), c.y());
      EXPECT_NEAR(m.x(), (i + 0.5) * res, 1e-9);
      EXPECT_NEAR(m.y(), (j + 0.5) * res, 1e-9);
      const Eigen::Vector2d w = g.map_to_world(m.x(), m.y());
      EXPECT_NEAR(w.x(), c.x(), 1e-9);
      EXPECT_NEAR(w.y(), c.y(), 1e-9);
    }
  }
  // The map x axis points along the origin's yaw.
  const Eigen::Vector2d ax = g.map_to_world(1.0, 0.0);
  EXPECT_NEAR(ax.x(), origin.x + std::cos(origin.yaw), 1e-12);
  EXPECT_NEAR(ax.y(), origin.y + std::sin(origin.yaw), 1e-12);
}

TEST(GridFrames, WorldToCellUsesFloorAndRejectsOffGrid) {
  OccupancyGrid g(4, 3, 1.0, {10.0, 20.0, 0.0}, std::vector<std::uint8_t>(12, 1));
  int i = 7, j = 7;
  ASSERT_TRUE(g.world_to_cell(10.0, 20.0, i, j));
  EXPECT_EQ(i, 0);
  EXPECT_EQ(j, 0);
  ASSERT_TRUE(g.world_to_cell(13.999, 22.999, i, j));
  EXPECT_EQ(i, 3);
  EXPECT_EQ(j, 2);
  i = j = 7;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (auto xy : {std::pair<double, double>{9.999, 20.5}, {10.5, 19.999}, {14.0, 20.5}, {10.5, 23.0},
                  {nan, 20.5}, {10.5, nan}, {inf, 20.5}, {1e300, 20.5}, {-1e300, 20.5}}) {
    EXPECT_FALSE(g.world_to_cell(xy.first, xy.second, i, j)) << xy.first << ", " << xy.second;
    EXPECT_EQ(i, 7);  // untouched
    EXPECT_EQ(j, 7);
  }
  EXPECT_EQ(g.distance(9.0, 20.5), 0.0);
  EXPECT_FALSE(g.is_free(-1, 0));
  EXPECT_FALSE(g.is_free(4, 0));
  EXPECT_TRUE(g.is_free(3, 2));
}

TEST(GridFrames, DistanceLooksUpContainingCell) {
  std::vector<std::uint8_t> c(5 * 5, 1);
  c[0] = 0;  // occupied corner cell (0, 0)
  OccupancyGrid g(5, 5, 0.5, {}, c);
  EXPECT_NEAR(g.distance(2.2, 0.1), 0.5 * 4.0, 1e-6);  // cell (4, 0)
  EXPECT_NEAR(g.distance(1.2, 1.2), 0.5 * std::sqrt(8.0), 1e-6);  // cell (2, 2)
  EXPECT_EQ(g.distance(0.1, 0.1), 0.0);
}

TEST(GridHash, ChangesWithEveryField) {
  const std::vector<std::uint8_t> cells = random_cells(6, 5, 0.5, 3);
  const OccupancyGrid base(6, 5, 0.05, {1.0, 2.0, 0.1}, cells);
  EXPECT_EQ(base.hash(), OccupancyGrid(6, 5, 0.05, {1.0, 2.0, 0.1}, cells).hash());
  std::vector<std::uint8_t> flipped = cells;
  flipped[17] = !flipped[17];
  EXPECT_NE(base.hash(), OccupancyGrid(6, 5, 0.05, {1.0, 2.0, 0.1}, flipped).hash());
  EXPECT_NE(base.hash(), OccupancyGrid(5, 6, 0.05, {1.0, 2.0, 0.1}, cells).hash());
  EXPECT_NE(base.hash(), OccupancyGrid(6, 5, 0.051, {1.0, 2.0, 0.1}, cells).hash());
  EXPECT_NE(base.hash(), OccupancyGrid(6, 5, 0.05, {1.5, 2.0, 0.1}, cells).hash());
  EXPECT_NE(base.hash(), OccupancyGrid(6, 5, 0.05, {1.0, 2.5, 0.1}, cells).hash());
  EXPECT_NE(base.hash(), OccupancyGrid(6, 5, 0.05, {1.0, 2.0, 0.2}, cells).hash());
  // Any non-zero value means free: the hash sees the occupancy, not the byte used to mark it.
  std::vector<std::uint8_t> scaled = cells;
  for (auto& v : scaled) v = v ? 255 : 0;
  EXPECT_EQ(base.hash(), OccupancyGrid(6, 5, 0.05, {1.0, 2.0, 0.1}, scaled).hash());
}

TEST(GridValidation, ConstructorRejectsBadInput) {
  const std::vector<std::uint8_t> c(6, 1);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_THROW(OccupancyGrid(0, 6, 0.05, {}, {}), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, -2, 0.05, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 3, 0.05, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, 0.0, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, -0.05, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, nan, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, inf, {}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, 0.05, {nan, 0.0, 0.0}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, 0.05, {0.0, inf, 0.0}, c), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid(3, 2, 0.05, {0.0, 0.0, nan}, c), std::invalid_argument);
  try {
    OccupancyGrid(3, 3, 0.05, {}, c);
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("supsafe: ", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace supsafe
