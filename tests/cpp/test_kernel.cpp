// Viability kernel: parameters, successor table, construction, lookups, files, audit.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "supsafe/kernel.hpp"
#include "supsafe/kernel_audit.hpp"
// White-box checks of the storage and the successor table.
#include "supsafe/detail/kernel_storage.hpp"

namespace supsafe {
namespace {

using detail::KernelLayout;
using detail::KernelStorage;
using detail::KernelSuccessor;
using detail::KernelFootprintCheck;
using detail::SuccessorTable;

constexpr double kRes = 0.05;

/// A square ring track: outer square `outer` metres with a wall frame, inner block leaving a
/// corridor of `width` metres.
OccupancyGrid ring(double outer, double width) {
  const int n = static_cast<int>(std::lround(outer / kRes));
  const int wall = 2, w = static_cast<int>(std::lround(width / kRes));
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 0);
  for (int j = wall; j < n - wall; ++j)
    for (int i = wall; i < n - wall; ++i) {
      const bool inner = i >= wall + w && i < n - wall - w && j >= wall + w && j < n - wall - w;
      free[static_cast<std::size_t>(j) * n + i] = inner ? 0 : 1;
    }
  return OccupancyGrid(n, n, kRes, GridOrigin{-1.0, 2.0, 0.0}, free);
}

OccupancyGrid all_occupied() {
  return OccupancyGrid(40, 30, kRes, GridOrigin{}, std::vector<std::uint8_t>(40 * 30, 0));
}

/// Coarse parameters so the tests stay fast; the structure is the same as the defaults.
KernelParams small_robust() {
  KernelParams p = KernelParams::robust();
  p.cells_per_metre = 20;
  p.headings = 41;
  p.modes = 5;
  p.heading_splits = 2;
  p.transition_time = 0.3;
  p.intermediate_points = 29;
  return p;
}

KernelParams small_paper() {
  KernelParams p = KernelParams::paper();
  p.cells_per_metre = 20;
  return p;
}

/// A file name of the running test's own: ctest runs each test of this file as its own process, in
/// parallel, so two tests must never share a path.
std::string temp_path(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? std::string(info->test_suite_name()) + "_" + info->name() + "_" : "";
  return ::testing::TempDir() + "supsafe_kernel_" + test + name;
}

std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_bytes(const std::string& path, const std::vector<std::uint8_t>& b) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

std::string load_error(const std::string& path, const OccupancyGrid& map, const KernelParams* params = nullptr) {
  try {
    if (params) ViabilityKernel::load(path, map, *params);
    else ViabilityKernel::load(path, map);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// ---- parameters -------------------------------------------------------------------------------------

TEST(KernelParamsTest, ProfilesAreValidAndDiffer) {
  const KernelParams r = KernelParams::robust(), p = KernelParams::paper();
  EXPECT_NO_THROW(r.validate());
  EXPECT_NO_THROW(p.validate());
  EXPECT_EQ(r.profile, KernelProfile::Robust);
  EXPECT_EQ(p.profile, KernelProfile::Paper);
  EXPECT_EQ(p.cells_per_metre, 40.0);
  EXPECT_EQ(p.headings, 41);
  EXPECT_EQ(p.modes, 9);
  EXPECT_DOUBLE_EQ(p.transition_time, 0.4);
  EXPECT_DOUBLE_EQ(p.margin, 0.2);
  EXPECT_EQ(p.intermediate_points, 0);
  EXPECT_EQ(p.steer_bins(), 1);
  EXPECT_EQ(r.steer_bins(), r.modes);
  EXPECT_EQ(r.intermediate_points, r.steps_per_transition() - 1);  // every physics step
  EXPECT_NEAR(r.mode_steer(0), -0.4, 1e-12);
  EXPECT_NEAR(r.mode_steer(4), 0.0, 1e-12);
  EXPECT_NEAR(r.mode_steer(8), 0.4, 1e-12);
  EXPECT_TRUE(r.first_difference(r).empty());
  EXPECT_NE(r.first_difference(p).find("profile"), std::string::npos);
}

TEST(KernelParamsTest, ValidateNamesTheField) {
  auto expect_field = [](KernelParams p, const char* field) {
    try {
      p.validate();
      ADD_FAILURE() << "no exception for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind("supsafe: ", 0), 0u) << e.what();
    }
  };
  KernelParams p = KernelParams::robust();
  p.cells_per_metre = 0;
  expect_field(p, "cells_per_metre");
  p = KernelParams::robust();
  p.cells_per_metre = std::numeric_limits<double>::quiet_NaN();
  expect_field(p, "cells_per_metre");
  p = KernelParams::robust();
  p.headings = 2;
  expect_field(p, "headings");
  p = KernelParams::robust();
  p.modes = 0;
  expect_field(p, "modes");
  p = KernelParams::robust();
  p.max_steer = 0.5;  // beyond the vehicle's 0.4189
  expect_field(p, "max_steer");
  p = KernelParams::robust();
  p.speed = -1;
  expect_field(p, "speed");
  p = KernelParams::robust();
  p.transition_time = 0.105;  // not a whole number of 0.01 s steps
  expect_field(p, "transition_time");
  p = KernelParams::robust();
  p.intermediate_points = 30;  // a 0.3 s transition has 29 inner steps
  expect_field(p, "intermediate_points");
  p = KernelParams::robust();
  p.check_heading_factor = 2;
  expect_field(p, "check_heading_factor");
  p = KernelParams::robust();
  p.margin = -0.1;
  expect_field(p, "margin");
  p = KernelParams::robust();
  p.vehicle.mu = -1;
  expect_field(p, "mu");
}

// heading_bin's integer remainder and over_friction_limit's bounds are shortcuts: each answer must be
// the plain formula's (fmod of the rounded bin index; v² |tan δ| against the limit).
TEST(KernelParamsTest, ShortcutsAnswerAsThePlainFormulas) {
  const KernelParams p = KernelParams::robust();
  const double bw = p.heading_bin_width();
  auto plain_bin = [&](double heading) {
    double r = std::fmod(std::floor(heading / bw + 0.5), static_cast<double>(p.headings));
    if (r < 0.0) r += p.headings;
    const int h = static_cast<int>(r);
    return h >= p.headings ? 0 : h;
  };
  for (double heading : {0.0, -0.0, 1e-300, -1e-300, 0.5 * bw, -0.5 * bw, 3.14159, -3.14159, 6.283185307179586,
                         -6.283185307179586, 1e3, -1e3, 1e8 + 0.3, -1e8 - 0.3, 1.3e10, -1.3e10, 1e300, -1e300})
    EXPECT_EQ(p.heading_bin(heading), plain_bin(heading)) << heading;
  for (int k = -4000; k <= 4000; ++k) {
    const double heading = k * (bw / 8.0) + 1e-3 * std::sin(k);
    EXPECT_EQ(p.heading_bin(heading), plain_bin(heading)) << heading;
  }
  const double wheelbase = p.vehicle.lf + p.vehicle.lr;
  const double limit = wheelbase * p.vehicle.mu * kGravity * (1.0 + 1e-9);
  int over = 0, under = 0;
  for (int i = 0; i <= 400; ++i) {
    for (int j = -300; j <= 300; ++j) {
      const double v = 0.02 * i, steer = 0.0035 * j;  // 0..8 m/s, ±1.05 rad (beyond π/4 too)
      const bool plain = v * v * std::abs(std::tan(steer)) > limit;
      ASSERT_EQ(p.over_friction_limit(v, steer), plain) << v << " " << steer;
      (plain ? over : under) += 1;
    }
    // right at the limit, from both sides
    const double v = 1.0 + 0.01 * i, edge = std::atan(limit / (v * v));
    for (double steer : {std::nextafter(edge, 0.0), edge, std::nextafter(edge, 1.0), -edge})
      EXPECT_EQ(p.over_friction_limit(v, steer), v * v * std::abs(std::tan(steer)) > limit) << v << " " << steer;
  }
  EXPECT_GT(over, 1000);
  EXPECT_GT(under, 1000);
  EXPECT_FALSE(p.over_friction_limit(std::numeric_limits<double>::quiet_NaN(), 0.3));
  EXPECT_FALSE(p.over_friction_limit(3.0, std::numeric_limits<double>::quiet_NaN()));
}

TEST(KernelParamsTest, BinsOfHeadingAndSteering) {
  const KernelParams p = KernelParams::robust();
  const double bw = p.heading_bin_width();
  EXPECT_EQ(p.heading_bin(0.0), 0);
  EXPECT_EQ(p.heading_bin(0.49 * bw), 0);
  EXPECT_EQ(p.heading_bin(0.51 * bw), 1);
  EXPECT_EQ(p.heading_bin(-0.51 * bw), p.headings - 1);
  EXPECT_EQ(p.heading_bin(2.0 * M_PI + 3.0 * bw), 3);
  EXPECT_EQ(p.heading_bin(std::numeric_limits<double>::quiet_NaN()), -1);
  EXPECT_EQ(p.steer_bin(0.0), 4);
  EXPECT_EQ(p.steer_bin(0.049), 4);
  EXPECT_EQ(p.steer_bin(0.051), 5);
  EXPECT_EQ(p.steer_bin(p.vehicle.s_max), 8);
  EXPECT_EQ(p.steer_bin(p.vehicle.s_max + 1e-6), -1);
  EXPECT_EQ(p.steer_bin(std::numeric_limits<double>::quiet_NaN()), -1);
  double lo, hi;
  p.steer_bin_bounds(0, lo, hi);
  EXPECT_DOUBLE_EQ(lo, p.vehicle.s_min);
  EXPECT_NEAR(hi, -0.35, 1e-12);
  // Sub-cells split the heading bin in order.
  EXPECT_EQ(p.sub_cell(-0.49 * bw, 0, 0.0, 4), 0);
  EXPECT_EQ(p.sub_cell(0.49 * bw, 0, 0.0, 4), p.heading_splits - 1);
  EXPECT_EQ(KernelParams::paper().steer_bin(1.0), 0);  // the paper kernel ignores the steering
}

// ---- successor table --------------------------------------------------------------------------------

TEST(SuccessorTableTest, PaperIsTheKinematicCellCentreEndpoint) {
  const KernelParams p = KernelParams::paper();
  const SuccessorTable t = SuccessorTable::generate(p, 1);
  EXPECT_EQ(t.entries(), p.headings * p.modes);
  // Straight ahead at heading 0: 0.8 m along +x from the cell centre.
  const int e = t.entry(0, 0, 0, p.modes / 2);
  std::vector<KernelSuccessor> ends;
  std::vector<KernelFootprintCheck> checks;
  t.expand(e, ends, checks);
  ASSERT_EQ(ends.size(), 1u);
  const KernelSuccessor& s = ends[0];
  EXPECT_EQ(s.di, static_cast<int>(std::floor(0.5 + 0.8 * p.cells_per_metre)));
  EXPECT_EQ(s.dj, 0);
  EXPECT_EQ(s.h, 0);
  EXPECT_TRUE(checks.empty());
  // Full left lock turns left: positive dj and heading.
  ends.clear();
  t.expand(t.entry(0, 0, 0, p.modes - 1), ends, checks);
  ASSERT_EQ(ends.size(), 1u);
  const KernelSuccessor& l = ends[0];
  EXPECT_GT(l.dj, 0);
  EXPECT_GT(l.h, 0);
  EXPECT_LT(l.h, p.headings / 2);
}

TEST(SuccessorTableTest, RobustCoversTheNominalSuccessorAndIsTranslationFree) {
  const KernelParams p = small_robust();
  const SuccessorTable t = SuccessorTable::generate(p, 2);
  EXPECT_EQ(t.entries(), p.headings * p.steer_bins() * p.sub_cells() * p.modes);
  const double cs = p.cell_size(), reach = p.speed * p.transition_time;
  for (int u = 0; u < p.sub_cells(); ++u) {
    // Straight from straight: the nominal end cell (0.6 m ahead of the cell) is required.
    const int e = t.entry(0, p.modes / 2, u, p.modes / 2);
    bool nominal = false;
    int hmin = 1 << 20, hmax = -(1 << 20);
    std::vector<KernelSuccessor> ends;
    std::vector<KernelFootprintCheck> checks;
    t.expand(e, ends, checks);
    for (const KernelSuccessor& it : ends) {
      nominal |= it.di == static_cast<int>(std::floor(0.5 + reach / cs)) && it.dj == 0 && it.h == 0 &&
                 it.s == p.modes / 2;
      const int dh = it.h > p.headings / 2 ? it.h - p.headings : it.h;
      hmin = std::min(hmin, dh);
      hmax = std::max(hmax, dh);
      EXPECT_GT(it.di, 0);
    }
    EXPECT_TRUE(nominal) << "sub-cell " << u;
    EXPECT_GE(hmin, -1);
    EXPECT_LE(hmax, 1);
    EXPECT_FALSE(checks.empty());  // the path in between is checked
    // Runs: each lies in one row, and no two neighbouring runs of a row could have been one.
    for (auto it = t.endpoints_begin(e); it != t.endpoints_end(e); ++it) {
      EXPECT_GE(it->n, 1);
      if (it + 1 != t.endpoints_end(e) && it[1].h == it->h && it[1].dj == it->dj)
        EXPECT_GT(it[1].di, it->di + it->n);
    }
  }
  EXPECT_EQ(t, SuccessorTable::generate(p, 1));  // threads do not change the table
}

// The fast projection (bit rows) against the obvious one (every item, sorted), run for run: the
// constant-speed robust profile, finer footprint-check bins, and speed kernels live and parking.
TEST(SuccessorTableTest, RowProjectionEqualsTheCellByCellReference) {
  std::vector<KernelParams> cases;
  cases.push_back(small_robust());
  KernelParams fine = small_robust();
  fine.check_heading_factor = 3;
  fine.steer_splits = 2;
  cases.push_back(fine);
  KernelParams speed = small_robust();
  speed.speeds = 3;
  speed.speed = 3.0;
  speed.modes = 3;
  speed.headings = 21;  // the reference is slow on speed kernels
  speed.intermediate_points = 9;
  cases.push_back(speed);
  KernelParams parking = speed;
  parking.live = 0;
  cases.push_back(parking);
  for (const KernelParams& p : cases) {
    const SuccessorTable fast = SuccessorTable::generate(p, 2), ref = SuccessorTable::generate_reference(p);
    EXPECT_GT(fast.endpoint_runs().size(), 0u);
    EXPECT_TRUE(fast == ref) << "speeds " << p.speeds << " live " << p.live << " check factor "
                             << p.check_heading_factor;
  }
}

// ---- construction ------------------------------------------------------------------------------------

TEST(ViabilityKernelTest, PaperRingIsNonTrivialAndThreadIndependent) {
  const OccupancyGrid map = ring(6.0, 1.8);
  const ViabilityKernel a = ViabilityKernel::build(map, small_paper(), 1);
  const ViabilityKernel b = ViabilityKernel::build(map, small_paper(), 2);
  EXPECT_GT(a.stats().safe_states, 0u);
  EXPECT_LT(a.stats().safe_states, a.stats().drivable_states);
  EXPECT_EQ(KernelStorage::safe_bits(a), KernelStorage::safe_bits(b));
  EXPECT_EQ(KernelStorage::drivable_bits(a), KernelStorage::drivable_bits(b));
  EXPECT_GE(a.stats().iterations, 2);
}

TEST(ViabilityKernelTest, RobustRingIsNonTrivialAndThreadIndependent) {
  const OccupancyGrid map = ring(8.0, 2.5);
  const ViabilityKernel a = ViabilityKernel::build(map, small_robust(), 1);
  const ViabilityKernel b = ViabilityKernel::build(map, small_robust(), 2);
  EXPECT_GT(a.stats().safe_states, 0u);
  EXPECT_LT(a.stats().safe_states, a.stats().drivable_states);
  EXPECT_EQ(KernelStorage::safe_bits(a), KernelStorage::safe_bits(b));
}

/// Every safe state has, for each of its sub-cells, a mode whose successors are all safe.
void expect_recursively_feasible(const ViabilityKernel& k) {
  const KernelLayout& L = KernelStorage::layout(k);
  std::uint64_t checked = 0;
  for (int h = 0; h < k.headings(); ++h)
    for (int s = 0; s < k.steer_bins(); ++s)
      for (int j = L.j0; j < L.j0 + L.bh; ++j)
        for (int i = L.i0; i < L.i0 + L.bw; ++i) {
          if (!k.is_safe_cell(i, j, h, s)) continue;
          ++checked;
          for (int u = 0; u < KernelStorage::successors(k).sub_cells(); ++u)
            ASSERT_NE(k.safe_modes_cell(KernelCell{i, j, h, s, u}), 0u) << i << " " << j << " " << h << " " << s;
        }
  EXPECT_EQ(checked, k.stats().safe_states);
}

TEST(ViabilityKernelTest, RecursiveFeasibility) {
  expect_recursively_feasible(ViabilityKernel::build(ring(6.0, 1.8), small_paper(), 2));
  expect_recursively_feasible(ViabilityKernel::build(ring(8.0, 2.5), small_robust(), 2));
}

TEST(ViabilityKernelTest, KernelInsideDrivableAndDrivableOnFreeSpace) {
  const OccupancyGrid map = ring(8.0, 2.5);
  const ViabilityKernel k = ViabilityKernel::build(map, small_robust(), 2);
  const KernelLayout& L = KernelStorage::layout(k);
  const double cs = k.cell_size();
  for (int h = 0; h < k.headings(); ++h)
    for (int j = L.j0; j < L.j0 + L.bh; ++j)
      for (int i = L.i0; i < L.i0 + L.bw; ++i) {
        if (!k.drivable_cell(i, j, h)) {
          for (int s = 0; s < k.steer_bins(); ++s) ASSERT_FALSE(k.is_safe_cell(i, j, h, s));
          continue;
        }
        // Drivable cells keep the car's half-width (and more) from every wall.
        const double x = map.origin().x + (i + 0.5) * cs, y = map.origin().y + (j + 0.5) * cs;
        ASSERT_GT(map.distance(x, y), 0.5 * k.params().vehicle.width);
      }
}

TEST(ViabilityKernelTest, LookupsOffGridNanAndSteering) {
  const OccupancyGrid map = ring(8.0, 2.5);
  const ViabilityKernel k = ViabilityKernel::build(map, small_robust(), 2);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  // Find a safe state and look it up through the world pose.
  const KernelLayout& L = KernelStorage::layout(k);
  bool found = false;
  for (int j = L.j0; j < L.j0 + L.bh && !found; ++j)
    for (int i = L.i0; i < L.i0 + L.bw && !found; ++i)
      if (k.is_safe_cell(i, j, 0, k.steer_bins() / 2)) {
        const double x = map.origin().x + (i + 0.5) * k.cell_size(), y = map.origin().y + (j + 0.5) * k.cell_size();
        EXPECT_TRUE(k.is_safe(x, y, 0.0, 0.0));
        KernelCell c;
        ASSERT_TRUE(k.locate(x, y, 0.0, 0.0, c));
        EXPECT_EQ(c.i, i);
        EXPECT_EQ(c.j, j);
        EXPECT_EQ(c.h, 0);
        EXPECT_NE(k.safe_modes(x, y, 0.0, 0.0), 0u);
        EXPECT_TRUE(k.drivable(x, y, 0.0));
        EXPECT_FALSE(k.is_safe(x, y, 0.0, 1.0));   // steering beyond the vehicle's limits
        EXPECT_FALSE(k.is_safe(x, y, 0.0, nan));
        EXPECT_FALSE(k.is_safe(x, y, nan, 0.0));
        EXPECT_FALSE(k.is_safe(nan, y, 0.0, 0.0));
        EXPECT_FALSE(k.is_safe(x, inf, 0.0, 0.0));
        EXPECT_EQ(k.safe_modes(x, y, 0.0, nan), 0u);
        found = true;
      }
  ASSERT_TRUE(found);
  EXPECT_FALSE(k.is_safe(-100.0, 0.0, 0.0, 0.0));
  EXPECT_FALSE(k.is_safe(1e300, 1e300, 0.0));
  EXPECT_FALSE(k.drivable(-100.0, 0.0, 0.0));
  EXPECT_FALSE(k.is_safe_cell(-1, 0, 0, 0));
  EXPECT_FALSE(k.is_safe_cell(0, 0, k.headings(), 0));
  EXPECT_FALSE(k.is_safe_cell(0, 0, 0, k.steer_bins()));
}

TEST(ViabilityKernelTest, AllOccupiedMapGivesAnEmptyKernel) {
  const OccupancyGrid map = all_occupied();
  for (const KernelParams& p : {small_robust(), small_paper()}) {
    const ViabilityKernel k = ViabilityKernel::build(map, p, 2);
    EXPECT_TRUE(k.empty());
    EXPECT_EQ(k.stats().drivable_states, 0u);
    EXPECT_EQ(k.stats().safe_states, 0u);
    EXPECT_FALSE(k.is_safe(0.5, 0.5, 0.0, 0.0));
    EXPECT_EQ(k.safe_modes(0.5, 0.5, 0.0), 0u);
    const std::string path = temp_path("empty.bin");
    k.save(path);
    EXPECT_TRUE(ViabilityKernel::load(path, map).empty());
    const KernelAuditResult r = audit_kernel(k, map, KernelAuditOptions{1000, 1, 2, 5});
    EXPECT_EQ(r.samples, 0);
    EXPECT_EQ(r.violations, 0);
    std::remove(path.c_str());
  }
}

TEST(ViabilityKernelTest, ProgressIsCalledAndCanAbort) {
  const OccupancyGrid map = ring(6.0, 1.8);
  int calls = 0, last = 0;
  std::int64_t removed = 0;
  const ViabilityKernel k = ViabilityKernel::build(map, small_paper(), 1, [&](int it, std::int64_t r) {
    ++calls;
    EXPECT_GT(it, last);
    last = it;
    removed += r;
  });
  EXPECT_EQ(last, k.stats().iterations);
  EXPECT_EQ(calls, k.stats().iterations);
  EXPECT_EQ(static_cast<std::uint64_t>(removed), k.stats().drivable_states - k.stats().safe_states);
  EXPECT_THROW(ViabilityKernel::build(map, small_paper(), 1, [](int, std::int64_t) { throw std::runtime_error("stop"); }),
               std::runtime_error);
}

// ---- files --------------------------------------------------------------------------------------------

TEST(KernelFileTest, RoundTrip) {
  const OccupancyGrid map = ring(8.0, 2.5);
  const ViabilityKernel k = ViabilityKernel::build(map, small_robust(), 2);
  const std::string path = temp_path("roundtrip.bin");
  k.save(path);
  const ViabilityKernel l = ViabilityKernel::load(path, map, small_robust());
  EXPECT_EQ(KernelStorage::safe_bits(l), KernelStorage::safe_bits(k));
  EXPECT_EQ(KernelStorage::drivable_bits(l), KernelStorage::drivable_bits(k));
  EXPECT_EQ(KernelStorage::footprint_bits(l), KernelStorage::footprint_bits(k));
  EXPECT_EQ(KernelStorage::successors(l), KernelStorage::successors(k));
  EXPECT_EQ(l.stats().safe_states, k.stats().safe_states);
  EXPECT_EQ(l.stats().iterations, k.stats().iterations);
  EXPECT_TRUE(l.params().first_difference(k.params()).empty());
  EXPECT_EQ(l.map_hash(), map.hash());
  EXPECT_EQ(KernelStorage::safe_bits(ViabilityKernel::read(path)), KernelStorage::safe_bits(k));
  std::remove(path.c_str());
}

TEST(KernelFileTest, BadFilesAreRefusedNamingTheProblem) {
  const OccupancyGrid map = ring(6.0, 1.8);
  const ViabilityKernel k = ViabilityKernel::build(map, small_paper(), 2);
  const std::string path = temp_path("good.bin"), bad = temp_path("bad.bin");
  k.save(path);
  const std::vector<std::uint8_t> good = read_bytes(path);
  ASSERT_GT(good.size(), 100u);
  EXPECT_EQ(load_error(path, map), "");

  write_bytes(bad, std::vector<std::uint8_t>(good.begin(), good.begin() + static_cast<long>(good.size() / 2)));
  EXPECT_NE(load_error(bad, map).find("truncated"), std::string::npos) << load_error(bad, map);
  write_bytes(bad, std::vector<std::uint8_t>(good.begin(), good.begin() + 5));
  EXPECT_NE(load_error(bad, map).find("truncated"), std::string::npos) << load_error(bad, map);

  std::vector<std::uint8_t> corrupt = good;
  corrupt[good.size() - 20] ^= 0x40;  // a payload byte
  write_bytes(bad, corrupt);
  EXPECT_NE(load_error(bad, map).find("checksum"), std::string::npos) << load_error(bad, map);

  std::vector<std::uint8_t> version = good;
  version[8] = 99;  // the u32 after the magic
  write_bytes(bad, version);
  EXPECT_NE(load_error(bad, map).find("version 99"), std::string::npos) << load_error(bad, map);

  std::vector<std::uint8_t> magic = good;
  magic[0] = 'X';
  write_bytes(bad, magic);
  EXPECT_NE(load_error(bad, map).find("not a supsafe kernel file"), std::string::npos);

  EXPECT_NE(load_error(path, ring(6.0, 1.6)).find("another map"), std::string::npos) << load_error(path, ring(6.0, 1.6));
  KernelParams other = small_paper();
  other.headings = 37;
  const std::string msg = load_error(path, map, &other);
  EXPECT_NE(msg.find("other parameters"), std::string::npos) << msg;
  EXPECT_NE(msg.find("headings (41 vs 37)"), std::string::npos) << msg;
  EXPECT_NE(load_error(temp_path("does_not_exist.bin"), map).find("cannot open"), std::string::npos);
  std::remove(path.c_str());
  std::remove(bad.c_str());
}

// ---- audit ----------------------------------------------------------------------------------------------

TEST(KernelAuditTest, DeterministicAndThreadIndependent) {
  const OccupancyGrid map = ring(6.0, 1.8);
  const ViabilityKernel k = ViabilityKernel::build(map, small_paper(), 2);
  const KernelAuditResult a = audit_kernel(k, map, KernelAuditOptions{3000, 7, 1, 5});
  const KernelAuditResult b = audit_kernel(k, map, KernelAuditOptions{3000, 7, 2, 5});
  EXPECT_EQ(a.samples, 3000);
  EXPECT_EQ(a.violations, b.violations);
  EXPECT_EQ(a.examples, b.examples);
  EXPECT_THROW(audit_kernel(k, ring(6.0, 1.6)), std::invalid_argument);
}

TEST(KernelAuditTest, PaperProfileIsCaughtRobustProfileHolds) {
  // The paper's kernel ignores the footprint and the steering actuator: the audit must catch it.
  const OccupancyGrid map = ring(6.0, 1.8);
  const ViabilityKernel paper = ViabilityKernel::build(map, small_paper(), 2);
  const KernelAuditResult rp = audit_kernel(paper, map, KernelAuditOptions{20000, 3, 2, 5});
  EXPECT_GT(rp.violations, 0);
  EXPECT_FALSE(rp.examples.empty());
  const ViabilityKernel robust = ViabilityKernel::build(ring(8.0, 2.5), small_robust(), 2);
  const KernelAuditResult rr = audit_kernel(robust, ring(8.0, 2.5), KernelAuditOptions{20000, 3, 2, 5});
  EXPECT_EQ(rr.samples, 20000);
  EXPECT_EQ(rr.violations, 0);
}

}  // namespace
}  // namespace supsafe
