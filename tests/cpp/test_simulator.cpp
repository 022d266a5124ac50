#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "alloc_counter.hpp"
#include "supsafe/simulator.hpp"

namespace supsafe {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A 14 m square arena (0.05 m cells, origin (-7, -7)) with a one-cell wall ring, and a circular
// centerline of radius 5 m driven counter-clockwise.
struct Track {
  OccupancyGrid grid;
  Centerline centerline;
};

Track circle_track() {
  const int n = 280;
  std::vector<std::uint8_t> free(n * n, 1);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      if (i == 0 || j == 0 || i == n - 1 || j == n - 1) free[j * n + i] = 0;
  Eigen::MatrixX2d pts(200, 2);
  for (int k = 0; k < 200; ++k) {
    const double a = 2 * kPi * k / 200;
    pts(k, 0) = 5.0 * std::cos(a);
    pts(k, 1) = 5.0 * std::sin(a);
  }
  return Track{OccupancyGrid(n, n, 0.05, GridOrigin{-7.0, -7.0, 0.0}, free), Centerline(pts)};
}

State pose_state(double x, double y, double yaw, double v = 0.0) {
  State s = State::Zero();
  s[kX] = x;
  s[kY] = y;
  s[kYaw] = yaw;
  s[kSpeed] = v;
  return s;
}

TEST(Simulator, LapsAndProgressFollowTheCenterline) {
  const Track t = circle_track();
  SimulatorConfig cfg;
  cfg.collision = CollisionRule::Off;
  Simulator sim(t.grid, &t.centerline, cfg, 1);
  sim.reset(0, pose_state(5.0, 0.0, kPi / 2));
  EXPECT_EQ(sim.status(0).laps, 0);
  // Move the car around the circle with set_state (the move counts as driving).
  const double length = t.centerline.length();
  Simulator::Pending pending{};
  for (int k = 1; k <= 410; ++k) {
    const double a = 2 * kPi * k / 400;
    sim.set_state(0, pose_state(5.0 * std::cos(a), 5.0 * std::sin(a), a + kPi / 2), pending);
  }
  EXPECT_EQ(sim.status(0).laps, 1);
  EXPECT_NEAR(sim.status(0).progress, length * 410 / 400, 0.05);
  // Backward over the start line: progress falls, no new lap, and forward again does not count twice.
  for (int k = 409; k >= 380; --k) {
    const double a = 2 * kPi * k / 400;
    sim.set_state(0, pose_state(5.0 * std::cos(a), 5.0 * std::sin(a), a + kPi / 2), pending);
  }
  EXPECT_EQ(sim.status(0).laps, 1);
  EXPECT_LT(sim.status(0).progress, length);
  for (int k = 381; k <= 420; ++k) {
    const double a = 2 * kPi * k / 400;
    sim.set_state(0, pose_state(5.0 * std::cos(a), 5.0 * std::sin(a), a + kPi / 2), pending);
  }
  EXPECT_EQ(sim.status(0).laps, 1);
}

TEST(Simulator, DrivingCountsLapsWithLapTimes) {
  // Steering held so the car circles inside the arena around the centerline's centre; the lap ends
  // at the step where progress passes the centerline's length, and its time is that step's.
  const Track t = circle_track();
  SimulatorConfig cfg;
  cfg.collision = CollisionRule::Off;
  Simulator sim(t.grid, &t.centerline, cfg, 1);
  sim.reset(0, pose_state(5.0, 0.0, kPi / 2, 1.5));
  const double steer = std::atan((cfg.vehicle.lf + cfg.vehicle.lr) / 5.0);
  const double act[2] = {steer, 1.5};
  int lap_step = -1;
  double progress_before = 0.0;
  for (int k = 1; k <= 2500; ++k) {
    progress_before = sim.status(0).progress;
    sim.step(act, 1);
    if (lap_step < 0 && sim.status(0).laps == 1) {
      lap_step = k;
      EXPECT_LT(progress_before, t.centerline.length());
      EXPECT_GE(sim.status(0).progress, t.centerline.length());
    }
  }
  const CarStatus& st = sim.status(0);
  ASSERT_GT(lap_step, 0);
  EXPECT_GE(st.laps, 1);
  EXPECT_NEAR(st.time, 25.0, 1e-9);
  EXPECT_EQ(st.steps, 2500);
  if (st.laps == 1) {
    EXPECT_NEAR(st.last_lap_time, lap_step * 0.01, 1e-9);
    EXPECT_DOUBLE_EQ(st.lap_start_time, st.last_lap_time);
  }
  EXPECT_GT(st.last_lap_time, 10.0);
  EXPECT_LT(st.last_lap_time, 25.0);
}

TEST(Simulator, CollisionFreezesOrZeroesTheCar) {
  const Track t = circle_track();
  const double act[2] = {0.0, 3.0};
  for (bool freeze : {true, false}) {
    SimulatorConfig cfg;
    cfg.freeze_on_collision = freeze;
    cfg.zero_state_on_collision = !freeze;
    Simulator sim(t.grid, &t.centerline, cfg, 1);
    sim.reset(0, pose_state(5.0, 0.0, 0.0, 3.0));  // heading for the wall at x = 6.95
    int first = -1;
    for (int k = 0; k < 200 && first < 0; ++k) {
      sim.step(act, 1);
      if (sim.status(0).collision) first = k;
    }
    ASSERT_GE(first, 0);
    EXPECT_TRUE(sim.status(0).collided);
    EXPECT_GT(sim.vehicle(0).state()[kX] + 0.29, 6.95);
    const State at = sim.vehicle(0).state();
    if (!freeze) {
      EXPECT_EQ(at[kSpeed], 0.0);
      EXPECT_EQ(at[kYaw], 0.0);
    }
    sim.step(act, 5);
    if (freeze) {
      EXPECT_EQ(sim.vehicle(0).state(), at);
      EXPECT_EQ(sim.status(0).steps, first + 1);
    } else {
      EXPECT_EQ(sim.status(0).steps, first + 6);
    }
    sim.reset(0, pose_state(0.0, 0.0, 0.0));
    EXPECT_FALSE(sim.status(0).collided);
    EXPECT_EQ(sim.status(0).steps, 0);
  }
}

TEST(Simulator, ThreadsAndSeedsAreDeterministic) {
  const Track t = circle_track();
  SimulatorConfig cfg;
  cfg.lidar.noise_std = 0.01;
  auto run = [&](int threads, std::uint64_t seed) {
    SimulatorConfig c = cfg;
    c.num_threads = threads;
    Simulator sim(t.grid, &t.centerline, c, 7, seed);
    std::vector<double> actions(14);
    for (int k = 0; k < 7; ++k) {
      const double a = 2 * kPi * k / 7;
      sim.reset(k, pose_state(5.0 * std::cos(a), 5.0 * std::sin(a), a + kPi / 2));
      actions[2 * k] = 0.05 * k - 0.1;
      actions[2 * k + 1] = 1.0 + 0.2 * k;
    }
    for (int k = 0; k < 20; ++k) sim.step(actions.data(), 10, k % 3 == 0);
    const int beams[] = {0, 100, 540, 1079};
    std::vector<float> obs(7 * 4);
    sim.observe(beams, 4, 10.0, true, obs.data());
    std::vector<double> out(obs.begin(), obs.end());
    for (int k = 0; k < 7; ++k)
      for (int i = 0; i < 7; ++i) out.push_back(sim.vehicle(k).state()[i]);
    out.insert(out.end(), sim.last_scan(3), sim.last_scan(3) + 1080);
    return out;
  };
  const auto a = run(1, 5), b = run(3, 5), c = run(1, 5), d = run(1, 6);
  EXPECT_EQ(a, b);
  EXPECT_EQ(a, c);
  EXPECT_NE(a, d);  // other seed, other noise
}

TEST(Simulator, BadInputChangesNothing) {
  const Track t = circle_track();
  Simulator sim(t.grid, &t.centerline, SimulatorConfig{}, 2);
  sim.reset(0, pose_state(5.0, 0.0, kPi / 2));
  sim.reset(1, pose_state(-5.0, 0.0, -kPi / 2));
  const State before = sim.vehicle(0).state();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double bad[4] = {0.0, 2.0, nan, 2.0};
  EXPECT_EQ(sim.step(bad, 10), StepStatus::InvalidAction);
  EXPECT_EQ(sim.vehicle(0).state(), before);
  EXPECT_EQ(sim.status(0).steps, 0);
  // The NaN car inactive: the other steps.
  const std::uint8_t active[2] = {1, 0};
  EXPECT_EQ(sim.step(bad, 10, false, active), StepStatus::Ok);
  EXPECT_EQ(sim.status(0).steps, 10);
  EXPECT_EQ(sim.status(1).steps, 0);
  EXPECT_EQ(sim.step(bad, -1), StepStatus::InvalidAction);
  EXPECT_EQ(sim.reset(2, before), StepStatus::InvalidCar);
  const int beams[] = {0, 1080};
  double out[2];
  EXPECT_EQ(sim.scan_beams(0, beams, 2, out), StepStatus::InvalidArgument);
  float obs[4];
  EXPECT_EQ(sim.observe(beams, 1, 0.0, true, obs), StepStatus::InvalidArgument);
  EXPECT_THROW(Simulator(t.grid, &t.centerline, SimulatorConfig{}, 0), std::invalid_argument);
  SimulatorConfig c;
  c.dt = 0.0;
  EXPECT_THROW(Simulator(t.grid, nullptr, c, 1), std::invalid_argument);
  c = SimulatorConfig{};
  c.vehicle.mu = -1.0;
  EXPECT_THROW(Simulator(t.grid, nullptr, c, 1), std::invalid_argument);
  c = SimulatorConfig{};
  c.lidar.num_beams = 0;
  EXPECT_THROW(Simulator(t.grid, nullptr, c, 1), std::invalid_argument);
  EXPECT_THROW(sim.set_rng_state(0, "not a state"), std::invalid_argument);
}

TEST(Simulator, SnapshotPiecesRoundTrip) {
  const Track t = circle_track();
  SimulatorConfig cfg;
  cfg.lidar.noise_std = 0.02;
  Simulator a(t.grid, &t.centerline, cfg, 1, 1), b(t.grid, &t.centerline, cfg, 1, 99);
  a.reset(0, pose_state(5.0, 0.0, kPi / 2, 1.0));
  const double act[2] = {0.05, 1.5};
  a.step(act, 37);
  b.reset(0, pose_state(0.0, 0.0, 0.0));
  b.set_state(0, a.vehicle(0).state(), a.vehicle(0).pending_steer());
  b.set_status(0, a.status(0));
  b.set_rng_state(0, a.rng_state(0));
  a.step(act, 25);
  b.step(act, 25);
  EXPECT_EQ(a.vehicle(0).state(), b.vehicle(0).state());
  EXPECT_EQ(a.status(0).progress, b.status(0).progress);
  std::vector<double> sa(1080), sb(1080);
  a.scan(0, sa.data());
  b.scan(0, sb.data());
  EXPECT_EQ(sa, sb);
}

TEST(Simulator, SteppingAndObservingAllocateNothing) {
  const Track t = circle_track();
  SimulatorConfig cfg;
  cfg.collision = CollisionRule::TTC;
  cfg.num_threads = 2;
  Simulator sim(t.grid, &t.centerline, cfg, 4);
  for (int k = 0; k < 4; ++k) sim.reset(k, pose_state(5.0 - k, 0.0, kPi / 2));
  const double actions[8] = {0.1, 2.0, 0.1, 2.0, 0.1, 2.0, 0.1, 2.0};
  const int beams[] = {0, 540, 1079};
  float obs[12];
  sim.step(actions, 1);  // wakes the worker threads once
  const auto before = supsafe_test::allocations();
  sim.step(actions, 10, true);
  sim.observe(beams, 3, 10.0, true, obs);
  EXPECT_EQ(supsafe_test::allocations(), before);
}

}  // namespace
}  // namespace supsafe
