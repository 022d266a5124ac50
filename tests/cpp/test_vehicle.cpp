// Vehicle model: constraints, actuators, kinematic switch, integrators, FIFO delay, validation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include "supsafe/detail/model_sincos.hpp"
#include "supsafe/vehicle.hpp"

namespace supsafe {
namespace {

const VehicleParams kP{};
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

State make_state(double steer, double v, double yaw = 0.0, double r = 0.0, double beta = 0.0) {
  State x;
  x << 1.0, 2.0, steer, v, yaw, r, beta;
  return x;
}

TEST(VehicleConstraints, SteerRateZeroAtLimitsMovingOutward) {
  EXPECT_EQ(constrain_steer_rate(kP.s_max, 1.0, kP), 0.0);
  EXPECT_EQ(constrain_steer_rate(kP.s_max + 0.1, 0.0, kP), 0.0);
  EXPECT_EQ(constrain_steer_rate(kP.s_min, -1.0, kP), 0.0);
  // Moving back inside is allowed, clipped to the rate limits.
  EXPECT_EQ(constrain_steer_rate(kP.s_max, -1.0, kP), -1.0);
  EXPECT_EQ(constrain_steer_rate(kP.s_max, -10.0, kP), kP.sv_min);
  EXPECT_EQ(constrain_steer_rate(kP.s_min, 10.0, kP), kP.sv_max);
  EXPECT_EQ(constrain_steer_rate(0.0, 1.5, kP), 1.5);
}

TEST(VehicleConstraints, AccelLimits) {
  EXPECT_EQ(constrain_accel(1.0, 100.0, kP), kP.a_max);
  EXPECT_EQ(constrain_accel(1.0, -100.0, kP), -kP.a_max);
  EXPECT_EQ(constrain_accel(1.0, 3.0, kP), 3.0);
  // Power limit above v_switch.
  const double v = 2.0 * kP.v_switch;
  EXPECT_DOUBLE_EQ(constrain_accel(v, 100.0, kP), kP.a_max * kP.v_switch / v);
  EXPECT_EQ(constrain_accel(v, -100.0, kP), -kP.a_max);
  // Zero at the speed limits when pushing outward; braking/accelerating back is allowed.
  EXPECT_EQ(constrain_accel(kP.v_max, 1.0, kP), 0.0);
  EXPECT_EQ(constrain_accel(kP.v_max, 0.0, kP), 0.0);
  EXPECT_EQ(constrain_accel(kP.v_min, -1.0, kP), 0.0);
  EXPECT_EQ(constrain_accel(kP.v_max, -1.0, kP), -1.0);
  EXPECT_EQ(constrain_accel(kP.v_min, 1.0, kP), 1.0);
}

TEST(VehicleActuator, BangBangSteeringWithDeadband) {
  const State x = make_state(0.1, 1.0);
  EXPECT_EQ(actuator_input(0.3, 1.0, x, kP).steer_rate, kP.sv_max);
  EXPECT_EQ(actuator_input(-0.3, 1.0, x, kP).steer_rate, -kP.sv_max);
  EXPECT_EQ(actuator_input(0.1 + 0.5e-4, 1.0, x, kP).steer_rate, 0.0);
  EXPECT_EQ(actuator_input(0.1 + 2e-4, 1.0, x, kP).steer_rate, kP.sv_max);
}

TEST(VehicleActuator, SpeedGainsDependOnDirection) {
  // Forward: 10 a_max / v_max accelerating, 10 a_max / -v_min braking.
  EXPECT_DOUBLE_EQ(actuator_input(0.0, 2.0, make_state(0, 1.0), kP).accel, 10 * kP.a_max / kP.v_max);
  EXPECT_DOUBLE_EQ(actuator_input(0.0, 0.0, make_state(0, 1.0), kP).accel, -10 * kP.a_max / 5.0);
  // Standstill / reverse: gain 2.
  EXPECT_DOUBLE_EQ(actuator_input(0.0, 2.0, make_state(0, 0.0), kP).accel, 2 * 2 * kP.a_max / kP.v_max);
  EXPECT_DOUBLE_EQ(actuator_input(0.0, -2.0, make_state(0, -1.0), kP).accel, -2 * kP.a_max / 5.0);
}

TEST(VehicleActuator, FirstStepFromRestMatchesGym) {
  // f1tenth_gym: from rest with a 2 m/s command the speed after 0.01 s is 0.01902.
  Vehicle car;
  car.reset(State::Zero());
  car.step(0.0, 2.0);
  EXPECT_NEAR(car.state()[kSpeed], 0.01902, 1e-12);
  EXPECT_NEAR(car.state()[kX], 0.5 * 1.902 * 1e-4, 1e-12);  // RK4 is exact for constant accel
}

TEST(VehicleDynamics, KinematicBelowSwitchSpeed) {
  const double lwb = kP.lf + kP.lr;
  const State x = make_state(0.2, 0.49, 0.3, 5.0, 0.7);  // r and β are ignored by the kinematic model
  const State f = dynamics(x, 1.0, 2.0, kP);
  EXPECT_DOUBLE_EQ(f[kX], 0.49 * std::cos(0.3));
  EXPECT_DOUBLE_EQ(f[kY], 0.49 * std::sin(0.3));
  EXPECT_DOUBLE_EQ(f[kSteer], 1.0);
  EXPECT_DOUBLE_EQ(f[kSpeed], 2.0);
  EXPECT_DOUBLE_EQ(f[kYaw], 0.49 / lwb * std::tan(0.2));
  EXPECT_DOUBLE_EQ(f[kYawRate],
                   2.0 / lwb * std::tan(0.2) + 0.49 / (lwb * std::cos(0.2) * std::cos(0.2)) * 1.0);
  EXPECT_EQ(f[kSlip], 0.0);
}

TEST(VehicleDynamics, DynamicAtSwitchSpeed) {
  const State x = make_state(0.2, 0.5, 0.3, 0.4, 0.1);
  const State f = dynamics(x, 0.0, 0.0, kP);
  // Dynamic model: position follows the velocity direction ψ + β and ψ' = r.
  EXPECT_DOUBLE_EQ(f[kX], 0.5 * std::cos(0.4));
  EXPECT_DOUBLE_EQ(f[kYaw], 0.4);
  EXPECT_NE(f[kSlip], 0.0);
  // Reverse below the switch speed is kinematic too (|v| < 0.5).
  const State fr = dynamics(make_state(0.2, -0.3, 0.0, 0.4, 0.1), 0.0, 0.0, kP);
  EXPECT_EQ(fr[kSlip], 0.0);
  EXPECT_DOUBLE_EQ(fr[kYaw], -0.3 / (kP.lf + kP.lr) * std::tan(0.2));
}

// The model's derivative against the CommonRoad single-track formula written out plainly (libm's
// sin/cos, every division as written): the precomputed terms, the one 1/v and model_sincos change
// rounding only.
TEST(VehicleDynamics, DynamicModelIsThePlainFormula) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double lwb = kP.lf + kP.lr;
  for (int i = 0; i < 20000; ++i) {
    const double delta = 0.4 * u(rng), v = 0.5 + 9.0 * (u(rng) + 1.0), psi = 4.0 * u(rng) + 3.0;
    const double r = 3.0 * u(rng), beta = 0.3 * u(rng), asked = 8.0 * u(rng);
    const State f = dynamics(make_state(delta, v, psi, r, beta), 0.0, asked, kP);
    const double a = constrain_accel(v, asked, kP);
    const double front = kP.C_Sf * (kGravity * kP.lr - a * kP.h), rear = kP.C_Sr * (kGravity * kP.lf + a * kP.h);
    const double k = kP.mu * kP.m / (kP.I * lwb);
    const double r_dot = -k / v * (kP.lf * kP.lf * front + kP.lr * kP.lr * rear) * r +
                         k * (kP.lr * rear - kP.lf * front) * beta + k * kP.lf * front * delta;
    const double q = kP.mu / (v * lwb);
    const double beta_dot =
        (q / v * (rear * kP.lr - front * kP.lf) - 1.0) * r - q * (rear + front) * beta + q * front * delta;
    const double scale_r = 1.0 + std::abs(k / v * (kP.lf * kP.lf * front + kP.lr * kP.lr * rear) * r) +
                           std::abs(k * kP.lf * front) + std::abs(k * (kP.lr * rear - kP.lf * front));
    ASSERT_NEAR(f[kX], v * std::cos(beta + psi), 1e-14 * v);
    ASSERT_NEAR(f[kY], v * std::sin(beta + psi), 1e-14 * v);
    ASSERT_EQ(f[kSpeed], a);
    ASSERT_EQ(f[kYaw], r);
    ASSERT_NEAR(f[kYawRate], r_dot, 1e-13 * scale_r);
    ASSERT_NEAR(f[kSlip], beta_dot, 1e-13 * scale_r);
  }
}

// The sine and cosine the model uses are libm's to 2 ulp: over the angles a rollout meets, near
// every multiple of π/4 (where the reduction cancels), far out, and non-finite (libm's answer).
TEST(ModelSincos, WithinTwoUlpOfLibm) {
  auto ulps = [](double got, double want) {
    if (got == want) return 0.0;
    const double ulp = std::nextafter(std::abs(want), std::numeric_limits<double>::infinity()) - std::abs(want);
    return std::abs(got - want) / ulp;
  };
  auto check = [&](double x) {
    double s = 0.0, c = 0.0;
    detail::model_sincos(x, s, c);
    ASSERT_LE(ulps(s, std::sin(x)), 2.0) << "sin " << x;
    ASSERT_LE(ulps(c, std::cos(x)), 2.0) << "cos " << x;
  };
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> near(-10.0, 10.0), far(-1e5, 1e5);
  for (int i = 0; i < 400000; ++i) check(near(rng));
  for (int i = 0; i < 100000; ++i) check(far(rng));
  for (int k = -40; k <= 40; ++k)
    for (int j = -200; j <= 200; ++j) check(k * 0.78539816339744830962 + j * 1e-13);
  check(0.0);
  check(-0.0);
  check(1e-300);
  check(1e6);  // beyond 2^19: libm itself
  double s = 0.0, c = 0.0;
  detail::model_sincos(std::numeric_limits<double>::quiet_NaN(), s, c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
  detail::model_sincos(std::numeric_limits<double>::infinity(), s, c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
}

TEST(VehicleDynamics, ConstraintsAppliedInsideDynamics) {
  const State f = dynamics(make_state(kP.s_max, 1.0), 5.0, 100.0, kP);
  EXPECT_EQ(f[kSteer], 0.0);
  EXPECT_EQ(f[kSpeed], kP.a_max);
}

TEST(VehicleDynamics, SteadyCorneringSlipAndYawRateAreConsistent) {
  // Hold a constant steering angle at 3 m/s: the dynamic model settles to a finite yaw rate with
  // r ≈ v/lwb·tan(δ) for small slip (understeer makes it a little smaller).
  State x = make_state(0.1, 3.0);
  for (int i = 0; i < 500; ++i) x = integrate(x, {0.0, 0.0}, 0.01, Integrator::RK4, kP);
  const double r_kin = 3.0 / (kP.lf + kP.lr) * std::tan(0.1);
  EXPECT_GT(x[kYawRate], 0.5 * r_kin);
  EXPECT_LT(x[kYawRate], 1.05 * r_kin);
}

TEST(VehicleIntegrate, YawWrapsLikeGym) {
  // Spin at high yaw rate through 2π and through 0.
  const State up = make_state(0.0, 1.0, 2 * M_PI - 1e-3, 1.0);
  const State a = integrate(up, {0.0, 0.0}, 0.01, Integrator::Euler, kP);
  EXPECT_NEAR(a[kYaw], -1e-3 + 0.01 * 1.0, 1e-12);
  const State down = make_state(0.0, 1.0, 1e-3, -1.0);
  const State b = integrate(down, {0.0, 0.0}, 0.01, Integrator::Euler, kP);
  EXPECT_NEAR(b[kYaw], 2 * M_PI + 1e-3 - 0.01, 1e-12);
  // Exactly 0 and exactly 2π stay put (gym uses strict comparisons).
  const State zero = integrate(make_state(0.0, 0.0, 0.0), {0.0, 0.0}, 0.01, Integrator::Euler, kP);
  EXPECT_EQ(zero[kYaw], 0.0);
}

TEST(VehicleIntegrate, EulerAndRK4Differ) {
  const State x = make_state(0.0, 0.0);
  const State e = integrate(x, {0.0, 1.0}, 0.01, Integrator::Euler, kP);
  const State r = integrate(x, {0.0, 1.0}, 0.01, Integrator::RK4, kP);
  EXPECT_EQ(e[kX], 1.0);  // Euler moves with the old speed (0)
  EXPECT_DOUBLE_EQ(r[kX], 1.0 + 0.5 * 1e-4);
  EXPECT_DOUBLE_EQ(e[kSpeed], 0.01);
  EXPECT_DOUBLE_EQ(r[kSpeed], 0.01);
}

// Steering angle after each of 4 steps of a +0.3 command from rest.
std::array<double, 4> steer_trace(int delay) {
  Vehicle car(kP, Integrator::RK4, 0.01, delay);
  car.reset(State::Zero());
  std::array<double, 4> out{};
  for (int i = 0; i < 4; ++i) {
    car.step(0.3, 0.0);
    out[i] = car.state()[kSteer];
  }
  return out;
}

TEST(VehicleFifo, DelayOfTwoStepsVsZero) {
  const double d = kP.sv_max * 0.01;
  const auto s0 = steer_trace(0);
  EXPECT_NEAR(s0[0], d, 1e-12);
  EXPECT_NEAR(s0[1], 2 * d, 1e-12);
  const auto s2 = steer_trace(2);
  EXPECT_EQ(s2[0], 0.0);
  EXPECT_EQ(s2[1], 0.0);
  EXPECT_NEAR(s2[2], d, 1e-12);
  EXPECT_NEAR(s2[3], 2 * d, 1e-12);
}

TEST(VehicleFifo, PendingCommandsAreAppliedOldestFirst) {
  Vehicle car(kP, Integrator::Euler, 0.01, 2);
  std::array<double, Vehicle::kMaxSteerDelay> pending{};
  pending[0] = 0.2;
  pending[1] = -0.2;
  car.reset(State::Zero(), pending);
  car.step(0.0, 0.0);
  EXPECT_NEAR(car.state()[kSteer], 0.032, 1e-12);  // tracks 0.2
  EXPECT_EQ(car.pending_steer()[0], -0.2);
  EXPECT_EQ(car.pending_steer()[1], 0.0);
  car.step(0.0, 0.0);
  EXPECT_NEAR(car.state()[kSteer], 0.0, 1e-12);  // tracks -0.2
  car.reset(State::Zero(), 0.1);
  EXPECT_EQ(car.pending_steer()[0], 0.1);
  EXPECT_EQ(car.pending_steer()[1], 0.1);
  EXPECT_EQ(car.pending_steer()[2], 0.0);  // beyond the delay: unused, kept zero
}

void expect_invalid(const VehicleParams& p, const std::string& name) {
  try {
    p.validate();
    FAIL() << "validate() accepted a bad " << name;
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("supsafe: ", 0), 0u) << msg;
    EXPECT_NE(msg.find("VehicleParams." + name + " "), std::string::npos) << msg;
  }
}

TEST(VehicleValidation, ThrowsNamingTheParameter) {
  EXPECT_NO_THROW(kP.validate());
  VehicleParams p;
  p.mu = 0.0;
  expect_invalid(p, "mu");
  p = {};
  p.m = kNaN;
  expect_invalid(p, "m");
  p = {};
  p.v_min = 1.0;
  expect_invalid(p, "v_min");
  p = {};
  p.s_max = 2.0;
  expect_invalid(p, "s_max");
  p = {};
  p.s_min = 0.5;
  expect_invalid(p, "s_min");
  p = {};
  p.sv_max = -1.0;
  expect_invalid(p, "sv_max");
  p = {};
  p.h = -0.1;
  expect_invalid(p, "h");
  p = {};
  p.length = std::numeric_limits<double>::infinity();
  expect_invalid(p, "length");
  p = {};
  p.a_max = 0.0;
  EXPECT_THROW(Vehicle{p}, std::invalid_argument);
}

TEST(VehicleValidation, ConstructorRejectsBadDtAndDelay) {
  EXPECT_THROW(Vehicle(kP, Integrator::RK4, 0.0), std::invalid_argument);
  EXPECT_THROW(Vehicle(kP, Integrator::RK4, kNaN), std::invalid_argument);
  EXPECT_THROW(Vehicle(kP, Integrator::RK4, 0.01, -1), std::invalid_argument);
  EXPECT_THROW(Vehicle(kP, Integrator::RK4, 0.01, Vehicle::kMaxSteerDelay + 1), std::invalid_argument);
  EXPECT_NO_THROW(Vehicle(kP, Integrator::RK4, 0.01, Vehicle::kMaxSteerDelay));
}

TEST(VehicleNonFinite, NaNSpeedCommandGivesNaNStateWithoutThrowing) {
  Vehicle car;
  car.reset(make_state(0.0, 1.0));
  car.step(0.0, kNaN);
  EXPECT_TRUE(std::isnan(car.state()[kSpeed]));
  EXPECT_TRUE(std::isnan(car.state()[kX]));
}

TEST(VehicleNonFinite, NaNSteerCommandSurfacesAfterTheDelay) {
  Vehicle car;
  car.reset(make_state(0.0, 1.0));
  car.step(kNaN, 1.0);
  car.step(0.0, 1.0);
  EXPECT_FALSE(std::isnan(car.state()[kSteer]));  // still in the FIFO
  car.step(0.0, 1.0);
  EXPECT_TRUE(std::isnan(car.state()[kSteer]));
}

TEST(VehicleNonFinite, InfiniteCommandIsNaNNotSaturation) {
  const ActuatorInput u = actuator_input(std::numeric_limits<double>::infinity(),
                                         -std::numeric_limits<double>::infinity(), make_state(0, 1), kP);
  EXPECT_TRUE(std::isnan(u.steer_rate));
  EXPECT_TRUE(std::isnan(u.accel));
  Vehicle car;
  car.reset(make_state(0.0, kNaN));
  EXPECT_NO_THROW(car.step(0.0, 1.0));
  EXPECT_TRUE(std::isnan(car.state()[kX]));
}

}  // namespace
}  // namespace supsafe
