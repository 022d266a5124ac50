// Kernel parameters: the two profiles and validation.
#include "supsafe/kernel_params.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace supsafe {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;
constexpr double kPi = 3.14159265358979323846264338327950288;
constexpr double kQuarterPi = 0.78539816339744830961566084581987572;

std::string num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

[[noreturn]] void fail(const char* field, const std::string& why) {
  throw std::invalid_argument(std::string("supsafe: KernelParams.") + field + " " + why);
}

void require_finite_positive(double v, const char* field) {
  if (!std::isfinite(v)) fail(field, "must be finite, got " + num(v));
  if (!(v > 0.0)) fail(field, "must be > 0, got " + num(v));
}

void require_range(int v, int lo, int hi, const char* field) {
  if (v < lo || v > hi)
    fail(field, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(v));
}

}  // namespace

const char* to_string(KernelProfile profile) noexcept {
  switch (profile) {
    case KernelProfile::Robust: return "robust";
    case KernelProfile::Paper: return "paper";
  }
  return "unknown";
}

KernelParams KernelParams::robust() { return KernelParams{}; }

KernelParams KernelParams::paper() {
  KernelParams p;
  p.profile = KernelProfile::Paper;
  p.headings = 41;
  p.transition_time = 0.4;  // 40 Euler substeps of 0.01 s in the authors' generator
  p.intermediate_points = 0;
  p.integrator = Integrator::Euler;
  p.margin = 0.2;  // 8 px of 0.025 m: the track shrink
  p.check_heading_factor = 1;
  return p;
}

double KernelParams::steer_level(int a) const noexcept {
  if (modes <= 1) return 0.0;
  return -max_steer + 2.0 * max_steer * static_cast<double>(a) / static_cast<double>(modes - 1);
}

double KernelParams::speed_level(int k) const noexcept {
  if (speeds <= 1) return speed;
  return k <= 0 ? 0.0 : speed * static_cast<double>(k) / static_cast<double>(speeds);
}

double KernelParams::max_steer_at(double v) const noexcept {
  const double wheelbase = vehicle.lf + vehicle.lr;
  if (!(std::abs(v) > 0.0)) return max_steer;
  return std::min(max_steer, std::atan(wheelbase * vehicle.mu * kGravity / (v * v)));
}

bool KernelParams::over_friction_limit(double v, double steer) const noexcept {
  const double wheelbase = vehicle.lf + vehicle.lr;
  const double limit = wheelbase * vehicle.mu * kGravity * (1.0 + 1e-9);
  // For |δ| <= π/4, |tan δ| lies between |δ| and |δ|·4/π (tan is convex there and tan(π/4) = 1):
  // most calls are decided by those bounds without the tangent (this runs at every rollout step).
  // Only the band between them, larger angles and NaN take the exact test, so every answer is the
  // exact test's (the 1e-12 covers the bounds' rounding).
  const double a = std::abs(steer), v2 = v * v;
  if (a <= kQuarterPi) {
    if (v2 * a > limit) return true;
    if (v2 * a * (4.0 / kPi) * (1.0 + 1e-12) <= limit) return false;
  }
  return v2 * std::abs(std::tan(steer)) > limit;
}

int KernelParams::mode_speed_level(int m, int b) const noexcept {
  if (speeds <= 1) return 1;
  const int action = m / modes;
  if (action <= 0) return 0;
  return std::min(std::max(b + kSpeedSteps[action - 1], 0), speeds);
}

int KernelParams::speed_bin(double v) const noexcept {
  if (!std::isfinite(v)) return -1;
  if (speeds <= 1) return 0;
  if (v < 0.0 || v > speed * (1.0 + 1e-12)) return -1;
  if (v <= stop_speed) return 0;
  const double step = speed / speeds;
  // Level k's bin is (v_k - step/2, v_k + step/2]; level 1's starts at stop_speed.
  const double f = std::floor(v / step + 0.5);
  return static_cast<int>(std::min(std::max(f, 1.0), static_cast<double>(speeds)));
}

void KernelParams::speed_bin_bounds(int b, double& lo, double& hi) const noexcept {
  if (speeds <= 1) {
    lo = hi = speed;
    return;
  }
  if (b <= 0) {
    lo = 0.0;
    hi = stop_speed;
    return;
  }
  const double step = speed / speeds;
  lo = b == 1 ? stop_speed : (b - 0.5) * step;
  hi = b == speeds ? speed : (b + 0.5) * step;
}

int KernelParams::steps_per_transition() const noexcept {
  return static_cast<int>(std::lround(transition_time / dt));
}

double KernelParams::heading_bin_width() const noexcept { return kTwoPi / headings; }

int KernelParams::heading_bin(double heading) const noexcept {
  if (!std::isfinite(heading)) return -1;
  const double f = std::floor(heading / heading_bin_width() + 0.5);
  // f is a whole number. Within ±2^31 the integer remainder is fmod's, exactly, at a fraction of its
  // cost (this runs at every physics step of every supervisor rollout).
  if (std::abs(f) < 2147483648.0) {
    int r = static_cast<int>(static_cast<long long>(f) % headings);
    if (r < 0) r += headings;
    return r;
  }
  // fmod keeps huge angles exact enough and in range before the integer conversion.
  double r = std::fmod(f, static_cast<double>(headings));
  if (r < 0.0) r += headings;
  const int h = static_cast<int>(r);
  return h >= headings ? 0 : h;
}

int KernelParams::steer_bin(double steer) const noexcept {
  const int n = steer_bins();
  if (n == 1 && profile == KernelProfile::Paper) return 0;
  if (!(steer >= vehicle.s_min && steer <= vehicle.s_max)) return -1;  // also rejects NaN
  if (n == 1) return 0;
  const double spacing = 2.0 * max_steer / (modes - 1);
  const double f = std::floor((steer + max_steer) / spacing + 0.5);
  if (f < 0.0) return 0;
  if (f > n - 1) return n - 1;
  return static_cast<int>(f);
}

int KernelParams::sub_cell(double heading, int h, double steer, int s) const noexcept {
  if (profile != KernelProfile::Robust) return 0;
  const double bw = heading_bin_width();
  // Offset of the heading inside bin h, in [0, bw): wrap the difference to (-π, π] first.
  double d = std::remainder(heading - h * bw, kTwoPi) + 0.5 * bw;
  int kh = static_cast<int>(std::floor(d / bw * heading_splits));
  kh = std::min(std::max(kh, 0), heading_splits - 1);
  double lo, hi;
  steer_bin_bounds(s, lo, hi);
  int ks = hi > lo ? static_cast<int>(std::floor((steer - lo) / (hi - lo) * steer_splits)) : 0;
  ks = std::min(std::max(ks, 0), steer_splits - 1);
  return kh * steer_splits + ks;
}

void KernelParams::steer_bin_bounds(int s, double& lo, double& hi) const noexcept {
  const int n = steer_bins();
  lo = vehicle.s_min;
  hi = vehicle.s_max;
  if (n == 1) return;
  if (s > 0) lo = 0.5 * (steer_level(s - 1) + steer_level(s));
  if (s < n - 1) hi = 0.5 * (steer_level(s) + steer_level(s + 1));
}

void KernelParams::validate() const {
  if (profile != KernelProfile::Robust && profile != KernelProfile::Paper)
    fail("profile", "must be Robust or Paper");
  require_finite_positive(cells_per_metre, "cells_per_metre");
  if (cells_per_metre > 1000.0) fail("cells_per_metre", "must be <= 1000, got " + num(cells_per_metre));
  require_range(headings, 3, 4096, "headings");
  require_range(modes, 1, 64, "modes");  // safe_modes() returns a 64-bit mask
  if (!std::isfinite(max_steer) || max_steer < 0.0)
    fail("max_steer", "must be finite and >= 0, got " + num(max_steer));
  if (modes > 1 && max_steer <= 0.0) fail("max_steer", "must be > 0 with more than one mode");
  vehicle.validate();
  if (max_steer > vehicle.s_max || -max_steer < vehicle.s_min)
    fail("max_steer", "must lie within the vehicle's steering range [" + num(vehicle.s_min) + ", " +
                          num(vehicle.s_max) + "], got " + num(max_steer));
  require_finite_positive(speed, "speed");
  if (speed > vehicle.v_max) fail("speed", "must be <= vehicle.v_max, got " + num(speed));
  require_finite_positive(dt, "dt");
  require_finite_positive(transition_time, "transition_time");
  const double steps = transition_time / dt;
  if (std::abs(steps - std::round(steps)) > 1e-6 * std::max(1.0, steps))
    fail("transition_time", "must be a whole number of dt steps, got " + num(transition_time) + " with dt " +
                                num(dt));
  if (std::round(steps) > 10000.0) fail("transition_time", "is more than 10000 dt steps");
  const int n = steps_per_transition();
  require_range(intermediate_points, 0, n - 1, "intermediate_points");
  if (integrator != Integrator::RK4 && integrator != Integrator::Euler) fail("integrator", "must be RK4 or Euler");
  require_range(steer_delay_steps, 0, Vehicle::kMaxSteerDelay, "steer_delay_steps");
  // Robust successors enumerate the 3^delay sign patterns of the unknown FIFO commands.
  if (profile == KernelProfile::Robust && steer_delay_steps > 4)
    fail("steer_delay_steps", "must be <= 4 for the robust profile, got " + std::to_string(steer_delay_steps));
  if (profile == KernelProfile::Robust && steer_delay_steps >= n)
    fail("steer_delay_steps", "must be shorter than a transition (" + std::to_string(n) + " steps), got " +
                                  std::to_string(steer_delay_steps));
  if (!std::isfinite(margin) || margin < 0.0) fail("margin", "must be finite and >= 0, got " + num(margin));
  require_range(footprint_disks, 1, 64, "footprint_disks");
  require_range(check_heading_factor, 1, 15, "check_heading_factor");
  if (check_heading_factor % 2 == 0)
    fail("check_heading_factor", "must be odd (fine bins must tile the kernel's bins), got " +
                                     std::to_string(check_heading_factor));
  require_range(heading_splits, 1, 64, "heading_splits");
  require_range(steer_splits, 1, 64, "steer_splits");
  if (heading_splits * steer_splits > 256) fail("heading_splits", "times steer_splits must be <= 256");
  require_range(heading_samples, 1, 64, "heading_samples");
  require_range(steer_samples, 2, 64, "steer_samples");
  require_range(speeds, 1, 32, "speeds");
  if (speeds > 1) {
    if (profile != KernelProfile::Robust) fail("speeds", "must be 1 for the paper profile (it has no speed model)");
    if (!std::isfinite(stop_speed) || !(stop_speed > 0.0) || !(stop_speed < 0.5 * speed / speeds))
      fail("stop_speed", "must be in (0, half the lowest speed level " + num(0.5 * speed / speeds) + "), got " +
                             num(stop_speed));
    require_range(speed_samples, 2, 64, "speed_samples");
    require_range(live, 0, 1, "live");
    if (mode_count() > 64)
      fail("modes", "gives " + std::to_string(mode_count()) + " (steering, speed) modes with speed levels; at most 64 (" +
                        std::to_string(64 / kSpeedActions) + " steering levels)");
  }
  // A transition crossing thousands of cells makes a useless table; refuse it before allocating.
  if (speed * transition_time * cells_per_metre > 2000.0)
    fail("transition_time", "moves the car more than 2000 cells per transition (speed * time * cells_per_metre)");
}

std::string KernelParams::first_difference(const KernelParams& o) const {
  std::ostringstream s;
  s.precision(17);
  auto d = [&s](const char* name, auto a, auto b) {
    if (a == b) return false;
    s << name << " (" << a << " vs " << b << ")";
    return true;
  };
  if (profile != o.profile) return std::string("profile (") + to_string(profile) + " vs " + to_string(o.profile) + ")";
  if (d("cells_per_metre", cells_per_metre, o.cells_per_metre) || d("headings", headings, o.headings) ||
      d("modes", modes, o.modes) || d("max_steer", max_steer, o.max_steer) || d("speed", speed, o.speed) ||
      d("speeds", speeds, o.speeds) || d("stop_speed", stop_speed, o.stop_speed) ||
      d("speed_samples", speed_samples, o.speed_samples) || d("live", live, o.live) ||
      d("transition_time", transition_time, o.transition_time) ||
      d("intermediate_points", intermediate_points, o.intermediate_points) || d("dt", dt, o.dt) ||
      d("integrator", static_cast<int>(integrator), static_cast<int>(o.integrator)) ||
      d("steer_delay_steps", steer_delay_steps, o.steer_delay_steps) || d("margin", margin, o.margin) ||
      d("footprint_disks", footprint_disks, o.footprint_disks) ||
      d("check_heading_factor", check_heading_factor, o.check_heading_factor) ||
      d("heading_splits", heading_splits, o.heading_splits) || d("steer_splits", steer_splits, o.steer_splits) ||
      d("heading_samples", heading_samples, o.heading_samples) ||
      d("steer_samples", steer_samples, o.steer_samples))
    return s.str();
  const VehicleParams &a = vehicle, &b = o.vehicle;
  if (d("vehicle.mu", a.mu, b.mu) || d("vehicle.C_Sf", a.C_Sf, b.C_Sf) || d("vehicle.C_Sr", a.C_Sr, b.C_Sr) ||
      d("vehicle.lf", a.lf, b.lf) || d("vehicle.lr", a.lr, b.lr) || d("vehicle.h", a.h, b.h) ||
      d("vehicle.m", a.m, b.m) || d("vehicle.I", a.I, b.I) || d("vehicle.s_min", a.s_min, b.s_min) ||
      d("vehicle.s_max", a.s_max, b.s_max) || d("vehicle.sv_min", a.sv_min, b.sv_min) ||
      d("vehicle.sv_max", a.sv_max, b.sv_max) || d("vehicle.v_switch", a.v_switch, b.v_switch) ||
      d("vehicle.a_max", a.a_max, b.a_max) || d("vehicle.v_min", a.v_min, b.v_min) ||
      d("vehicle.v_max", a.v_max, b.v_max) || d("vehicle.width", a.width, b.width) ||
      d("vehicle.length", a.length, b.length))
    return s.str();
  return {};
}

}  // namespace supsafe
