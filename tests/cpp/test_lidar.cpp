#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "alloc_counter.hpp"
#include "supsafe/lidar.hpp"

namespace supsafe {
namespace {

constexpr double kPi = 3.14159265358979323846;

/// A square room of n×n cells with a one-cell wall ring; cell (0, 0) at `origin`.
OccupancyGrid room(int n, double res, GridOrigin origin = {}) {
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (i == 0 || j == 0 || i == n - 1 || j == n - 1) free[j * n + i] = 0;
  return OccupancyGrid(n, n, res, origin, free);
}

TEST(Lidar, ForwardBeamEndsInsideTheFirstWallCell) {
  // 100 cells of 0.1 m; the wall ring's inner face is at 0.1 m and 9.9 m.
  const OccupancyGrid g = room(100, 0.1);
  LidarParams p;
  p.num_beams = 181;
  p.fov = kPi;  // beam 90 looks straight ahead
  const Lidar lidar(g, p);
  std::vector<double> scan(p.num_beams);
  lidar.scan(3.03, 5.05, 0.0, scan.data());
  // Marching stops at the first sample inside an occupied cell: between the face and one cell on.
  EXPECT_GE(scan[90], 9.9 - 3.03 - 1e-9);
  EXPECT_LE(scan[90], 10.0 - 3.03 + 1e-9);
  EXPECT_GE(scan[0], 5.05 - 0.1 - 1e-9);  // beam 0 points at -π/2 (down)
  EXPECT_LE(scan[0], 5.05 + 1e-9);
  EXPECT_GE(scan[180], 9.9 - 5.05 - 1e-9);
  EXPECT_LE(scan[180], 10.0 - 5.05 + 1e-9);
}

TEST(Lidar, ScanBeamsAndRangeAgreeWithTheFullScan) {
  const OccupancyGrid g = room(120, 0.05, GridOrigin{-3.0, -2.0, 0.0});
  for (int table : {0, 2000}) {
    LidarParams p;
    p.angle_table = table;
    const Lidar lidar(g, p);
    std::vector<double> full(p.num_beams);
    lidar.scan(0.37, 0.81, 0.6, full.data());
    const std::vector<int> beams = {0, 1, 7, 539, 540, 1000, 1079};
    std::vector<double> part(beams.size());
    lidar.scan_beams(0.37, 0.81, 0.6, beams.data(), static_cast<int>(beams.size()), part.data());
    for (std::size_t k = 0; k < beams.size(); ++k) {
      // A lone beam's table index is start + b·step, the full scan's a running sum; they may
      // disagree on the truncated index in the last bit, hence a cell's tolerance in table mode.
      EXPECT_NEAR(part[k], full[beams[k]], table ? 0.05 : 1e-12) << "beam " << beams[k] << " table " << table;
      if (!table) EXPECT_NEAR(lidar.range(0.37, 0.81, 0.6 + lidar.beam_angle(beams[k])), full[beams[k]], 1e-9);
    }
  }
}

TEST(Lidar, AngleTableQuantisesDirections) {
  // f1tenth_gym's table moves beams by up to 2π/2000 rad; exact mode hits where geometry says.
  const OccupancyGrid g = room(400, 0.05);
  LidarParams exact;
  exact.num_beams = 3;
  exact.fov = 2.0;
  LidarParams table = exact;
  table.angle_table = 2000;
  const Lidar a(g, exact), b(g, table);
  std::vector<double> ra(3), rb(3);
  a.scan(10.0, 10.0, 0.3, ra.data());
  b.scan(10.0, 10.0, 0.3, rb.data());
  EXPECT_NEAR(ra[1], 9.95 / std::cos(0.3), 0.1);
  EXPECT_GT(std::fabs(ra[0] - rb[0]) + std::fabs(ra[1] - rb[1]) + std::fabs(ra[2] - rb[2]), 0.0);
}

TEST(Lidar, OpenMapReadsMaxRangeAndWallPoseReadsZero) {
  std::vector<std::uint8_t> free(50 * 50, 1);
  free[0] = 0;  // one occupied cell in a corner
  const OccupancyGrid g(50, 50, 1.0, GridOrigin{}, free);
  LidarParams p;
  p.max_range = 10.0;
  const Lidar lidar(g, p);
  std::vector<double> scan(p.num_beams);
  lidar.scan(25.5, 25.5, 0.0, scan.data());
  for (double r : scan) {
    EXPECT_GT(r, 0.0);
    EXPECT_LE(r, 10.0);
  }
  EXPECT_DOUBLE_EQ(scan[540], 10.0);  // looking away from the corner: nothing within range

  const OccupancyGrid r = room(40, 0.1);
  const Lidar l2(r, LidarParams{});
  l2.scan(0.05, 2.0, 1.0, scan.data());  // inside the wall ring
  for (double v : scan) EXPECT_EQ(v, 0.0);
  l2.scan(-5.0, 2.0, 1.0, scan.data());  // off the map
  for (double v : scan) EXPECT_EQ(v, 0.0);
  l2.scan(std::numeric_limits<double>::quiet_NaN(), 2.0, 1.0, scan.data());
  for (double v : scan) EXPECT_TRUE(std::isnan(v));
}

TEST(Lidar, RotatedOriginGivesTheSameRangesInTheWorld) {
  // The same room placed with a rotated origin, and the pose rotated with it.
  const double yaw = 0.7, c = std::cos(yaw), s = std::sin(yaw);
  const OccupancyGrid g0 = room(80, 0.1), g1 = room(80, 0.1, GridOrigin{1.0, -2.0, yaw});
  LidarParams p;
  p.num_beams = 64;
  const Lidar a(g0, p), b(g1, p);
  std::vector<double> ra(64), rb(64);
  const double mx = 3.3, my = 4.1, h = 0.2;
  a.scan(mx, my, h, ra.data());
  b.scan(1.0 + c * mx - s * my, -2.0 + s * mx + c * my, h + yaw, rb.data());
  for (int k = 0; k < 64; ++k) EXPECT_NEAR(ra[k], rb[k], 0.1 + 1e-9) << k;  // within a cell
}

TEST(Lidar, SimdAndPortableKernelsAgreeBitForBit) {
  // A cluttered map with a rotated origin, so every branch of the arithmetic is exercised.
  const int n = 200;
  std::vector<std::uint8_t> free(n * n, 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if ((i * 7 + j * 13) % 97 == 0 || i == 0 || j == n - 1) free[j * n + i] = 0;
  for (double origin_yaw : {0.0, 0.3}) {
    const OccupancyGrid g(n, n, 0.05, GridOrigin{-4.0, -3.0, origin_yaw}, free);
    for (int table : {0, 2000}) {
      LidarParams p;
      p.angle_table = table;
      Lidar fast(g, p), slow(g, p);
      slow.use_simd(false);
      EXPECT_FALSE(slow.simd());
      std::vector<double> a(1080), b(1080);
      for (int k = 0; k < 20; ++k) {
        const double x = -3.5 + 0.37 * k, y = -2.0 + 0.29 * k, yaw = 0.7 * k;
        fast.scan(x, y, yaw, a.data());
        slow.scan(x, y, yaw, b.data());
        EXPECT_EQ(a, b) << "pose " << k << " table " << table << " origin yaw " << origin_yaw;
      }
    }
  }
}

TEST(Lidar, ScanningAllocatesNothing) {
  const OccupancyGrid g = room(100, 0.05);
  const Lidar lidar(g, LidarParams{});
  std::vector<double> scan(1080);
  const int beams[] = {3, 500, 900};
  const auto before = supsafe_test::allocations();
  lidar.scan(2.0, 2.5, 1.0, scan.data());
  lidar.scan_beams(2.0, 2.5, 1.0, beams, 3, scan.data());
  EXPECT_EQ(supsafe_test::allocations(), before);
}

TEST(Lidar, RejectsBadParams) {
  const OccupancyGrid g = room(10, 0.1);
  const auto bad = [&](auto edit) {
    LidarParams p;
    edit(p);
    EXPECT_THROW(Lidar(g, p), std::invalid_argument);
  };
  bad([](LidarParams& p) { p.num_beams = 0; });
  bad([](LidarParams& p) { p.fov = -1.0; });
  bad([](LidarParams& p) { p.fov = 7.0; });
  bad([](LidarParams& p) { p.max_range = 0.0; });
  bad([](LidarParams& p) { p.eps = std::numeric_limits<double>::quiet_NaN(); });
  bad([](LidarParams& p) { p.angle_table = 1; });
  bad([](LidarParams& p) { p.noise_std = -0.1; });
  try {
    LidarParams p;
    p.num_beams = -3;
    p.validate();
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("supsafe: LidarParams: num_beams"), std::string::npos);
  }
}

}  // namespace
}  // namespace supsafe
