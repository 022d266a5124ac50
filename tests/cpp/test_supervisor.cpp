#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "alloc_counter.hpp"
#include "supsafe/supervisor.hpp"

namespace {

using supsafe::Action;
using supsafe::Decision;
using supsafe::Fallback;
using supsafe::State;
using supsafe::Supervisor;
using supsafe::SupervisorStatus;

constexpr double kRes = 0.05;
constexpr double kInner = 2.6, kOuter = 4.4;  // ring corridor 1.8 m wide, centre radius 3.5 m
constexpr double kHalf = 5.0;                 // map spans [-5, 5]²

supsafe::OccupancyGrid ring_grid() {
  const int n = static_cast<int>(2 * kHalf / kRes);
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 0);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double x = -kHalf + (i + 0.5) * kRes, y = -kHalf + (j + 0.5) * kRes;
      const double r = std::hypot(x, y);
      free[static_cast<std::size_t>(j) * n + i] = (r > kInner && r < kOuter) ? 1 : 0;
    }
  return supsafe::OccupancyGrid(n, n, kRes, {-kHalf, -kHalf, 0.0}, free);
}

supsafe::Centerline circle(double radius, bool counter_clockwise = true) {
  const int n = 200;
  Eigen::MatrixX2d pts(n, 2);
  for (int k = 0; k < n; ++k) {
    const double a = (counter_clockwise ? 1 : -1) * 2.0 * M_PI * k / n;
    pts(k, 0) = radius * std::cos(a);
    pts(k, 1) = radius * std::sin(a);
  }
  return supsafe::Centerline(pts);
}

class SupervisorTest : public ::testing::Test {
 public:
  static void SetUpTestSuite() {
    grid_ = std::make_unique<supsafe::OccupancyGrid>(ring_grid());
    kernel_ = std::make_shared<supsafe::ViabilityKernel>(
        supsafe::ViabilityKernel::build(*grid_, supsafe::KernelParams::robust()));
  }
  static void TearDownTestSuite() {
    kernel_.reset();
    grid_.reset();
  }

  /// A car on the ring at angle a, radius r, driving counter-clockwise, settled at 2 m/s.
  static State on_ring(double a, double r, double yaw_offset = 0.0) {
    State s = State::Zero();
    s[supsafe::kX] = r * std::cos(a);
    s[supsafe::kY] = r * std::sin(a);
    s[supsafe::kYaw] = a + M_PI / 2 + yaw_offset;
    s[supsafe::kSpeed] = 2.0;
    return s;
  }

  /// Independent re-checks, written out here: `steer` held for `steps` physics steps, footprint
  /// drivable after each, kernel at the end. Agent check: one planner period; mode check: the
  /// kernel's transition.
  static bool rollout_is_safe(const State& s, double steer, double pending, int steps) {
    supsafe::Vehicle car(kernel_->params().vehicle, kernel_->params().integrator, kernel_->params().dt,
                         kernel_->params().steer_delay_steps);
    car.reset(s, pending);
    for (int k = 0; k < steps; ++k) {
      car.step(steer, kernel_->params().speed);
      const State& x = car.state();
      if (!kernel_->drivable(x[0], x[1], x[4])) return false;
    }
    const State& x = car.state();
    return kernel_->is_safe(x[0], x[1], x[4], x[2]);
  }
  static bool agent_check(const State& s, double steer, double pending) {
    return rollout_is_safe(s, steer, pending, 10);
  }
  static bool mode_check(const State& s, double steer, double pending) {
    return rollout_is_safe(s, steer, pending, kernel_->params().steps_per_transition());
  }

  static std::unique_ptr<supsafe::OccupancyGrid> grid_;
  static std::shared_ptr<supsafe::ViabilityKernel> kernel_;
};

std::unique_ptr<supsafe::OccupancyGrid> SupervisorTest::grid_;
std::shared_ptr<supsafe::ViabilityKernel> SupervisorTest::kernel_;

TEST_F(SupervisorTest, KernelIsUsable) {
  ASSERT_FALSE(kernel_->empty());
  EXPECT_TRUE(kernel_->is_safe(3.5, 0.0, M_PI / 2, 0.0));
}

TEST_F(SupervisorTest, SafeAgentActionPassesUnchanged) {
  Supervisor sup(kernel_, circle(3.5));
  const State s = on_ring(0.0, 3.5);
  const double follow = std::atan(0.33 / 3.5);  // the steering that follows the ring
  const Decision d = sup.supervise(s, {follow, 2.0});
  EXPECT_EQ(d.status, SupervisorStatus::Safe);
  EXPECT_EQ(d.fallback, Fallback::None);
  EXPECT_DOUBLE_EQ(d.applied.steer, follow);
  EXPECT_DOUBLE_EQ(d.applied.speed, 2.0);
  EXPECT_DOUBLE_EQ(sup.pending_steer(), follow);
}

/// Searches states on the ring (radius, heading error, steering) for one where `want` holds.
template <typename Pred>
bool find_state(Pred want, State& found) {
  for (double r = 2.9; r <= 4.1; r += 0.05)
    for (double yaw = -0.6; yaw <= 0.6; yaw += 0.05)
      for (double steer = -0.4; steer <= 0.4; steer += 0.2) {
        State s = SupervisorTest::on_ring(0.3, r, yaw);
        s[supsafe::kSteer] = steer;
        if (want(s)) {
          found = s;
          return true;
        }
      }
  return false;
}

TEST_F(SupervisorTest, UnsafeActionFallsBackToPurePursuit) {
  Supervisor sup(kernel_, circle(3.5));
  State s;
  // The agent steers hard right (toward the outer wall) where that fails and pure pursuit passes.
  ASSERT_TRUE(find_state(
      [&](const State& x) {
        const double pp = sup.pure_pursuit().steer(x[0], x[1], x[4]);
        return !sup.is_action_safe(x, {-0.4, 2.0}, 0.0) && sup.is_action_safe(x, {pp, 2.0}, 0.0);
      },
      s));
  sup.reset(0.0);
  const Decision d = sup.supervise(s, {-0.4, 2.0});
  ASSERT_EQ(d.status, SupervisorStatus::Intervened);
  EXPECT_EQ(d.fallback, Fallback::PurePursuit);
  EXPECT_TRUE(agent_check(s, d.applied.steer, 0.0));
  EXPECT_FALSE(agent_check(s, -0.4, 0.0));
}

TEST_F(SupervisorTest, BadPurePursuitFallsBackToNearestSafeMode) {
  // A centerline running the other way makes pure pursuit steer toward a U-turn into the wall.
  Supervisor sup(kernel_, circle(3.5, /*counter_clockwise=*/false));
  State s;
  ASSERT_TRUE(find_state(
      [&](const State& x) {
        const double pp = sup.pure_pursuit().steer(x[0], x[1], x[4]);
        if (sup.is_action_safe(x, {-0.4, 2.0}, 0.0) || sup.is_action_safe(x, {pp, 2.0}, 0.0)) return false;
        // A mode other than the agent's own action (-0.4 at the kernel speed, which failed its check).
        for (int m = 0; m < kernel_->modes(); ++m)
          if (kernel_->mode_steer(m) != -0.4 && sup.is_mode_safe(x, kernel_->mode_steer(m), 0.0)) return true;
        return false;
      },
      s));
  sup.reset(0.0);
  const Decision d = sup.supervise(s, {-0.4, 2.0});
  ASSERT_EQ(d.status, SupervisorStatus::Intervened);
  EXPECT_EQ(d.fallback, Fallback::NearestMode);
  ASSERT_GE(d.mode, 0);
  EXPECT_DOUBLE_EQ(d.applied.steer, kernel_->mode_steer(d.mode));
  EXPECT_TRUE(mode_check(s, d.applied.steer, 0.0));
  EXPECT_NE(d.applied.steer, -0.4);  // an intervention never applies the action it rejected
  // Every mode closer to the agent's steering than the chosen one, among those the kernel vouches
  // for (or among all when it vouched for none that passed), failed the check — except the agent's
  // own action, which is skipped.
  const std::uint64_t vouched = kernel_->safe_modes(s[0], s[1], s[4], s[2]);
  const bool chosen_vouched = vouched & (std::uint64_t{1} << d.mode);
  for (int m = 0; m < kernel_->modes(); ++m) {
    if (chosen_vouched && !(vouched & (std::uint64_t{1} << m))) continue;
    if (kernel_->mode_steer(m) == -0.4) continue;
    if (std::abs(kernel_->mode_steer(m) + 0.4) < std::abs(d.applied.steer + 0.4) - 1e-12)
      EXPECT_FALSE(mode_check(s, kernel_->mode_steer(m), 0.0)) << "mode " << m;
  }
}

TEST_F(SupervisorTest, StopsWhenNothingIsSafe) {
  Supervisor sup(kernel_, circle(3.5));
  State s = on_ring(0.0, 4.35, -1.2);  // nose into the outer wall
  const Decision d = sup.supervise(s, {0.0, 2.0});
  EXPECT_EQ(d.status, SupervisorStatus::NoSafeAction);
  EXPECT_EQ(d.fallback, Fallback::Stop);
  EXPECT_EQ(d.applied.speed, 0.0);
}

TEST_F(SupervisorTest, StopSteersAlongABrakingPathThatStaysOnTheTrack) {
  auto braking_clear = [](const State& s, double steer, double pending) {
    supsafe::Vehicle car(kernel_->params().vehicle, kernel_->params().integrator, kernel_->params().dt,
                         kernel_->params().steer_delay_steps);
    car.reset(s, pending);
    for (int k = 0; k < kernel_->params().steps_per_transition(); ++k) {
      car.step(steer, 0.0);
      if (!kernel_->drivable(car.state()[0], car.state()[1], car.state()[4])) return false;
    }
    return true;
  };
  Supervisor sup(kernel_, circle(3.5));
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), radius(2.7, 4.3), yaw(-1.2, 1.2),
      steer(-0.4, 0.4);
  int stops = 0, changed = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    const State s = on_ring(angle(rng), radius(rng), yaw(rng));
    const double pending = steer(rng);
    sup.reset(pending);
    const Decision d = sup.supervise(s, {steer(rng), 2.0});
    if (d.status != SupervisorStatus::NoSafeAction) continue;
    ++stops;
    EXPECT_EQ(d.applied.speed, 0.0);
    if (braking_clear(s, pending, pending)) {
      EXPECT_DOUBLE_EQ(d.applied.steer, pending);  // keep the steering when braking with it is clear
    } else if (d.applied.steer != pending) {
      ++changed;
      EXPECT_TRUE(braking_clear(s, d.applied.steer, pending));
    }
  }
  EXPECT_GT(stops, 10);
  RecordProperty("steering_changed", changed);
}

TEST_F(SupervisorTest, OffTheMapIsNeverSafe) {
  Supervisor sup(kernel_, circle(3.5));
  State s = on_ring(0.0, 3.5);
  s[supsafe::kX] = 50.0;
  EXPECT_EQ(sup.supervise(s, {0.0, 2.0}).status, SupervisorStatus::NoSafeAction);
}

TEST_F(SupervisorTest, NonFiniteInputStopsWithoutThrowing) {
  Supervisor sup(kernel_, circle(3.5));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  State s = on_ring(0.0, 3.5);
  for (double bad : {nan, inf, -inf}) {
    Decision d = sup.supervise(s, {bad, 2.0});
    EXPECT_EQ(d.status, SupervisorStatus::InvalidInput);  // not the same as an unsafe state
    EXPECT_EQ(d.fallback, Fallback::Stop);
    EXPECT_EQ(d.applied.speed, 0.0);
    EXPECT_TRUE(std::isfinite(d.applied.steer));
    d = sup.supervise(s, {0.0, bad});
    EXPECT_EQ(d.status, SupervisorStatus::InvalidInput);
    EXPECT_EQ(d.applied.speed, 0.0);
    State t = s;
    t[supsafe::kYaw] = bad;
    d = sup.supervise(t, {0.0, 2.0});
    EXPECT_EQ(d.status, SupervisorStatus::InvalidInput);
    EXPECT_EQ(d.applied.speed, 0.0);
    EXPECT_TRUE(std::isfinite(d.applied.steer));
  }
  EXPECT_STREQ(supsafe::to_string(SupervisorStatus::InvalidInput), "invalid_input");
}

TEST_F(SupervisorTest, AChangedActionIsReportedAsAnIntervention) {
  Supervisor sup(kernel_, circle(3.5));
  const State s = on_ring(0.0, 3.5);
  const double follow = std::atan(0.33 / 3.5);
  // A speed other than the kernel's: the kernel's speed is applied, and that is not the agent's action.
  sup.reset(follow);
  Decision d = sup.supervise(s, {follow, 3.0});
  EXPECT_EQ(d.status, SupervisorStatus::Intervened);
  EXPECT_EQ(d.fallback, Fallback::Clamped);
  EXPECT_DOUBLE_EQ(d.applied.steer, follow);
  EXPECT_DOUBLE_EQ(d.applied.speed, 2.0);
  // Steering beyond the limit, and both at once (the supervise(steer=5.0, speed=3.0)).
  for (const supsafe::Action a : {supsafe::Action{5.0, 2.0}, supsafe::Action{5.0, 3.0}}) {
    sup.reset(follow);
    d = sup.supervise(s, a);
    EXPECT_NE(d.status, SupervisorStatus::Safe);
    if (d.fallback == Fallback::Clamped) EXPECT_DOUBLE_EQ(d.applied.steer, 0.4);
  }
  // The agent's exact action at the kernel's speed is still Safe.
  sup.reset(follow);
  d = sup.supervise(s, {follow, 2.0});
  EXPECT_EQ(d.status, SupervisorStatus::Safe);
  EXPECT_STREQ(supsafe::to_string(Fallback::Clamped), "clamped");
}

TEST_F(SupervisorTest, NeverPassesAnActionItsRolloutRejects) {
  Supervisor sup(kernel_, circle(3.5));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), radius(2.8, 4.2), yaw(-0.6, 0.6),
      steer(-0.4, 0.4);
  int safe = 0, intervened = 0, stopped = 0;
  for (int k = 0; k < 3000; ++k) {
    State s = on_ring(angle(rng), radius(rng), yaw(rng));
    s[supsafe::kSteer] = steer(rng);
    const double pending = steer(rng);
    sup.reset(pending);
    const double agent = steer(rng);
    const Decision d = sup.supervise(s, {agent, 2.0});
    switch (d.status) {
      case SupervisorStatus::Safe:
        ++safe;
        EXPECT_TRUE(agent_check(s, d.applied.steer, pending));
        EXPECT_DOUBLE_EQ(d.applied.steer, agent);
        break;
      case SupervisorStatus::Intervened:
        ++intervened;
        EXPECT_FALSE(agent_check(s, agent, pending));
        if (d.fallback == Fallback::PurePursuit) {
          EXPECT_TRUE(agent_check(s, d.applied.steer, pending));
        } else {
          ASSERT_EQ(d.fallback, Fallback::NearestMode);  // no earlier certificate after reset()
          EXPECT_TRUE(mode_check(s, d.applied.steer, pending));
        }
        break;
      case SupervisorStatus::NoSafeAction:
        ++stopped;
        EXPECT_FALSE(agent_check(s, agent, pending));
        for (int m = 0; m < kernel_->modes(); ++m) EXPECT_FALSE(mode_check(s, kernel_->mode_steer(m), pending));
        break;
      case SupervisorStatus::InvalidInput:
        ADD_FAILURE() << "finite input reported as invalid";
        break;
    }
  }
  // The sample must exercise every branch for the test to mean something.
  EXPECT_GT(safe, 100);
  EXPECT_GT(intervened, 20);
  EXPECT_GT(stopped, 0);
}

TEST_F(SupervisorTest, SupervisedDrivingNeverLeavesTheTrack) {
  // A random agent, supervised, drives 60 s on the ring with the full model: no collision.
  Supervisor sup(kernel_, circle(3.5));
  supsafe::Vehicle car(kernel_->params().vehicle);
  car.reset(on_ring(0.0, 3.5));
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> steer(-0.4, 0.4);
  int interventions = 0;
  for (int k = 0; k < 600; ++k) {
    const Decision d = sup.supervise(car.state(), {steer(rng), 2.0});
    ASSERT_NE(d.status, SupervisorStatus::NoSafeAction) << "at planner step " << k;
    interventions += d.status == SupervisorStatus::Intervened;
    for (int p = 0; p < 10; ++p) {
      car.step(d.applied.steer, d.applied.speed);
      const double r = car.state().head<2>().norm();
      ASSERT_GT(r, kInner + 0.15) << "step " << k;
      ASSERT_LT(r, kOuter - 0.15) << "step " << k;
    }
  }
  EXPECT_GT(interventions, 0);
}

TEST_F(SupervisorTest, AModeCertificateCoversTheNextPeriods) {
  // Recursive feasibility: once a mode has been certified for the kernel's transition (0.3 s),
  // the supervisor never has to stop during it, whatever the agent asks, because it can keep to
  // the certified plan (Fallback::Continue) if nothing fresher passes.
  Supervisor sup(kernel_, circle(3.5, /*counter_clockwise=*/false));  // pure pursuit no help
  const int periods = kernel_->params().steps_per_transition() / 10;
  ASSERT_GE(periods, 2);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), radius(2.8, 4.2), yaw(-0.6, 0.6),
      steer(-0.4, 0.4);
  int certified = 0, continued = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    State s = on_ring(angle(rng), radius(rng), yaw(rng));
    s[supsafe::kSteer] = steer(rng);
    sup.reset(s[supsafe::kSteer]);
    Decision d = sup.supervise(s, {steer(rng), 2.0});
    if (d.fallback != Fallback::NearestMode) continue;
    ++certified;
    supsafe::Vehicle car(kernel_->params().vehicle, kernel_->params().integrator, kernel_->params().dt,
                         kernel_->params().steer_delay_steps);
    car.reset(s, s[supsafe::kSteer]);
    for (int period = 1; period < periods; ++period) {
      for (int k = 0; k < 10; ++k) car.step(d.applied.steer, d.applied.speed);
      d = sup.supervise(car.state(), {steer(rng), 2.0});
      ASSERT_NE(d.status, SupervisorStatus::NoSafeAction) << "trial " << trial << ", period " << period;
      continued += d.fallback == Fallback::Continue;
    }
  }
  EXPECT_GT(certified, 50);
  RecordProperty("continued", continued);
}

TEST_F(SupervisorTest, ContinueIsRecheckedFromTheActualState) {
  // A certificate is no licence to drive blind: off the plan (here: off the map) it stops.
  Supervisor sup(kernel_, circle(3.5, /*counter_clockwise=*/false));
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), radius(2.8, 4.2), yaw(-0.6, 0.6),
      steer(-0.4, 0.4);
  for (int trial = 0; trial < 4000; ++trial) {
    const State s = on_ring(angle(rng), radius(rng), yaw(rng));
    sup.reset(0.0);
    if (sup.supervise(s, {steer(rng), 2.0}).fallback != Fallback::NearestMode) continue;
    State off = s;
    off[supsafe::kX] += 100.0;
    const Decision d = sup.supervise(off, {0.0, 2.0});
    EXPECT_EQ(d.status, SupervisorStatus::NoSafeAction);
    EXPECT_EQ(d.fallback, Fallback::Stop);
    return;
  }
  FAIL() << "no state was certified by a mode";
}

TEST_F(SupervisorTest, HotPathsDoNotAllocate) {
  Supervisor sup(kernel_, circle(3.5));
  supsafe::Vehicle car(kernel_->params().vehicle);
  supsafe::PurePursuit pp(circle(3.5));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> angle(0, 2 * M_PI), radius(2.8, 4.2), yaw(-0.6, 0.6),
      steer(-0.4, 0.4);
  std::vector<State> states;
  for (int k = 0; k < 2000; ++k) states.push_back(on_ring(angle(rng), radius(rng), yaw(rng)));
  int not_safe = 0;
  const std::size_t before = supsafe_test::allocations();
  for (const State& s : states) {
    // every branch, fallbacks included; now and then a clamped action or a non-finite one
    const double agent = (&s - states.data()) % 7 == 0 ? 1.5 : steer(rng);
    const Decision d = sup.supervise(s, {agent, 2.0});
    (void)sup.supervise(s, {std::numeric_limits<double>::quiet_NaN(), 2.0});
    not_safe += d.status != SupervisorStatus::Safe;
    car.reset(s);
    car.step(d.applied.steer, d.applied.speed);
    (void)pp.steer(s[0], s[1], s[4]);
    (void)kernel_->safe_modes(s[0], s[1], s[4], s[2]);
  }
  const std::size_t after = supsafe_test::allocations();
  EXPECT_EQ(after - before, 0u) << "heap allocations on the hot path";
  EXPECT_GT(not_safe, 0);  // the fallbacks ran too
}

TEST(AllocationCounter, SeesAllocations) {  // so that a zero above means something
  const std::size_t before = supsafe_test::allocations();
  std::vector<double> v(100);
  EXPECT_GT(supsafe_test::allocations(), before);
}

TEST(SupervisorParams, Validation) {
  supsafe::SupervisorParams p;
  p.kernel_check_times = {};
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = {};
  p.kernel_check_times = {0.5};  // beyond the horizon
  EXPECT_THROW(p.validate(), std::invalid_argument);
  p = {};
  p.dt = -1;
  EXPECT_THROW(p.validate(), std::invalid_argument);
  EXPECT_THROW(Supervisor(nullptr, circle(3.5)), std::invalid_argument);
}

}  // namespace
