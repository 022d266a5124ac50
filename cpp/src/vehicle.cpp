// Single-track vehicle model and F1Tenth actuator model, written to reproduce f1tenth_gym
// (f110_gym 0.2.1) step for step: same constraint order, same kinematic switch, same integrators.
#include "supsafe/vehicle.hpp"

#include "supsafe/detail/model_sincos.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace supsafe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 6.283185307179586476925286766559;
constexpr double kHalfPi = 1.5707963267948966192313216916398;

void require(bool ok, const char* name, const std::string& why) {
  if (!ok) throw std::invalid_argument(std::string("supsafe: VehicleParams.") + name + " " + why);
}

void require_finite(double v, const char* name) {
  require(std::isfinite(v), name, "must be finite, got " + std::to_string(v));
}

void require_positive(double v, const char* name) {
  require_finite(v, name);
  require(v > 0.0, name, "must be > 0, got " + std::to_string(v));
}

}  // namespace

void VehicleParams::validate() const {
  require_positive(mu, "mu");
  require_positive(C_Sf, "C_Sf");
  require_positive(C_Sr, "C_Sr");
  require_positive(lf, "lf");
  require_positive(lr, "lr");
  require_finite(h, "h");
  require(h >= 0.0, "h", "must be >= 0, got " + std::to_string(h));
  require_positive(m, "m");
  require_positive(I, "I");
  require_finite(s_min, "s_min");
  require_finite(s_max, "s_max");
  // tan(δ) and 1/cos²(δ) in the kinematic model blow up at ±π/2.
  require(s_min > -kHalfPi, "s_min", "must be > -pi/2, got " + std::to_string(s_min));
  require(s_max < kHalfPi, "s_max", "must be < pi/2, got " + std::to_string(s_max));
  require(s_min < s_max, "s_min", "must be < s_max");
  require_finite(sv_min, "sv_min");
  require(sv_min < 0.0, "sv_min", "must be < 0, got " + std::to_string(sv_min));
  require_positive(sv_max, "sv_max");
  require_positive(v_switch, "v_switch");
  require_positive(a_max, "a_max");
  // The braking gains divide by -v_min, so reverse must be allowed.
  require_finite(v_min, "v_min");
  require(v_min < 0.0, "v_min", "must be < 0, got " + std::to_string(v_min));
  require_positive(v_max, "v_max");
  require_positive(width, "width");
  require_positive(length, "length");
}

// The if/else chains mirror f1tenth_gym exactly (including which side wins at equality) and let a
// NaN pass through untouched: every comparison with NaN is false.
double constrain_steer_rate(double steer, double steer_rate, const VehicleParams& p) noexcept {
  if ((steer <= p.s_min && steer_rate <= 0.0) || (steer >= p.s_max && steer_rate >= 0.0)) return 0.0;
  if (steer_rate <= p.sv_min) return p.sv_min;
  if (steer_rate >= p.sv_max) return p.sv_max;
  return steer_rate;
}

double constrain_accel(double speed, double accel, const VehicleParams& p) noexcept {
  const double pos_limit = speed > p.v_switch ? p.a_max * p.v_switch / speed : p.a_max;
  if ((speed <= p.v_min && accel <= 0.0) || (speed >= p.v_max && accel >= 0.0)) return 0.0;
  if (accel <= -p.a_max) return -p.a_max;
  if (accel >= pos_limit) return pos_limit;
  return accel;
}

ModelTerms::ModelTerms(const VehicleParams& p) noexcept
    : params(p),
      inv_wheelbase(1.0 / (p.lf + p.lr)),
      yaw_gain(p.mu * p.m / (p.I * (p.lf + p.lr))),
      slip_gain(p.mu / (p.lf + p.lr)),
      front_static(p.C_Sf * kGravity * p.lr),
      front_per_a(p.C_Sf * p.h),
      rear_static(p.C_Sr * kGravity * p.lf),
      rear_per_a(p.C_Sr * p.h) {}

State dynamics(const State& x, double steer_rate, double accel, const ModelTerms& model) noexcept {
  const VehicleParams& p = model.params;
  const double sv = constrain_steer_rate(x[kSteer], steer_rate, p);
  const double a = constrain_accel(x[kSpeed], accel, p);
  const double delta = x[kSteer], v = x[kSpeed], psi = x[kYaw], r = x[kYawRate], beta = x[kSlip];
  State f;
  double sin_heading, cos_heading;
  if (std::abs(v) < kKinematicSpeed) {
    // Kinematic single-track model; the yaw-rate derivative keeps r consistent with the kinematic
    // yaw rate so the hand-over to the dynamic model is smooth. Slip is frozen.
    double sin_delta, cos_delta;
    detail::model_sincos(psi, sin_heading, cos_heading);
    detail::model_sincos(delta, sin_delta, cos_delta);
    const double tan_delta = sin_delta / cos_delta;
    f << v * cos_heading, v * sin_heading, sv, a, v * model.inv_wheelbase * tan_delta,
        a * model.inv_wheelbase * tan_delta + v * model.inv_wheelbase * sv / (cos_delta * cos_delta), 0.0;
    return f;
  }
  // CommonRoad single-track model with load transfer through h; one division (1/v) per call.
  const double front = model.front_static - model.front_per_a * a;  // front axle force factor
  const double rear = model.rear_static + model.rear_per_a * a;     // rear axle force factor
  const double inv_v = 1.0 / v;
  const double k = model.yaw_gain;
  const double r_dot = -k * inv_v * (p.lf * p.lf * front + p.lr * p.lr * rear) * r +
                       k * (p.lr * rear - p.lf * front) * beta + k * p.lf * front * delta;
  const double q = model.slip_gain * inv_v;
  const double beta_dot = (q * inv_v * (rear * p.lr - front * p.lf) - 1.0) * r -
                          q * (rear + front) * beta + q * front * delta;
  detail::model_sincos(beta + psi, sin_heading, cos_heading);
  f << v * cos_heading, v * sin_heading, sv, a, r, r_dot, beta_dot;
  return f;
}

State dynamics(const State& x, double steer_rate, double accel, const VehicleParams& p) noexcept {
  return dynamics(x, steer_rate, accel, ModelTerms(p));
}

ActuatorInput actuator_input(double steer_cmd, double speed_cmd, const State& x,
                             const VehicleParams& p) noexcept {
  ActuatorInput u{0.0, 0.0};
  // A non-finite command is a caller bug: make it visible as NaN (f1tenth_gym would silently hold
  // the steering for NaN and saturate for ±inf).
  if (!std::isfinite(steer_cmd)) {
    u.steer_rate = kNaN;
  } else {
    const double diff = steer_cmd - x[kSteer];
    if (std::abs(diff) > kSteerDeadband) u.steer_rate = diff > 0.0 ? p.sv_max : -p.sv_max;
    else if (std::isnan(diff)) u.steer_rate = kNaN;
  }
  if (!std::isfinite(speed_cmd)) {
    u.accel = kNaN;
  } else {
    const double v = x[kSpeed];
    const double vel_diff = speed_cmd - v;
    // Stronger gains while rolling forward; from standstill/reverse f1tenth_gym uses gain 2, not 10.
    const double scale = v > 0.0 ? 10.0 : 2.0;
    const double kp = vel_diff > 0.0 ? scale * p.a_max / p.v_max : scale * p.a_max / (-p.v_min);
    u.accel = kp * vel_diff;
  }
  return u;
}

State integrate(const State& x, const ActuatorInput& u, double dt, Integrator integrator,
                const ModelTerms& model) noexcept {
  State next;
  if (integrator == Integrator::Euler) {
    next = x + dt * dynamics(x, u.steer_rate, u.accel, model);
  } else {
    const State k1 = dynamics(x, u.steer_rate, u.accel, model);
    const State k2 = dynamics(x + dt * (k1 / 2.0), u.steer_rate, u.accel, model);
    const State k3 = dynamics(x + dt * (k2 / 2.0), u.steer_rate, u.accel, model);
    const State k4 = dynamics(x + dt * k3, u.steer_rate, u.accel, model);
    next = x + dt * (1.0 / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  // f1tenth_gym wraps once per step (a step never turns more than 2π).
  if (next[kYaw] > kTwoPi) next[kYaw] -= kTwoPi;
  else if (next[kYaw] < 0.0) next[kYaw] += kTwoPi;
  return next;
}

State integrate(const State& x, const ActuatorInput& u, double dt, Integrator integrator,
                const VehicleParams& p) noexcept {
  return integrate(x, u, dt, integrator, ModelTerms(p));
}

Vehicle::Vehicle(const VehicleParams& params, Integrator integrator, double dt, int steer_delay_steps)
    : model_(params), integrator_(integrator), dt_(dt), delay_(steer_delay_steps) {
  params.validate();
  if (!(std::isfinite(dt) && dt > 0.0))
    throw std::invalid_argument("supsafe: Vehicle dt must be finite and > 0, got " + std::to_string(dt));
  if (steer_delay_steps < 0 || steer_delay_steps > kMaxSteerDelay)
    throw std::invalid_argument("supsafe: Vehicle steer_delay_steps must be in [0, " +
                                std::to_string(kMaxSteerDelay) + "], got " +
                                std::to_string(steer_delay_steps));
  if (integrator != Integrator::RK4 && integrator != Integrator::Euler)
    throw std::invalid_argument("supsafe: Vehicle integrator is not RK4 or Euler");
}

void Vehicle::reset(const State& state, double pending_steer) noexcept {
  state_ = state;
  fifo_.fill(0.0);
  for (int i = 0; i < delay_; ++i) fifo_[i] = pending_steer;
}

void Vehicle::reset(const State& state, const std::array<double, kMaxSteerDelay>& pending) noexcept {
  state_ = state;
  fifo_.fill(0.0);
  for (int i = 0; i < delay_; ++i) fifo_[i] = pending[i];
}

void Vehicle::step(double steer_cmd, double speed_cmd) noexcept {
  double applied = steer_cmd;
  if (delay_ > 0) {
    applied = fifo_[0];
    for (int i = 1; i < delay_; ++i) fifo_[i - 1] = fifo_[i];
    fifo_[delay_ - 1] = steer_cmd;
  }
  const ActuatorInput u = actuator_input(applied, speed_cmd, state_, model_.params);
  state_ = integrate(state_, u, dt_, integrator_, model_);
}

}  // namespace supsafe
