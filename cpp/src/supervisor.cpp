#include "supsafe/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace supsafe {
namespace {

bool finite_state(const State& s) noexcept { return s.allFinite(); }

[[noreturn]] void bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("supsafe: SupervisorParams." + field + " " + why);
}

}  // namespace

SupervisorParams SupervisorParams::for_kernel(const KernelParams& kernel) {
  SupervisorParams p;
  if (kernel.profile == KernelProfile::Paper) {
    p.horizon = 0.5;
    p.kernel_check_times = {0.25, 0.5};
    p.check_drivable_each_step = false;
  } else {
    // Exactly the transition the robust guarantee is stated for (kernel.hpp).
    p.horizon = kernel.transition_time;
    p.kernel_check_times = {kernel.transition_time};
    p.check_drivable_each_step = true;
    p.integrator = kernel.integrator;
    p.dt = kernel.dt;
    p.steer_delay_steps = kernel.steer_delay_steps;
  }
  return p;
}

void SupervisorParams::validate() const {
  if (!(std::isfinite(dt) && dt > 0.0)) bad("dt", "must be finite and > 0");
  if (!(std::isfinite(horizon) && horizon >= dt)) bad("horizon", "must be finite and >= dt");
  if (kernel_check_times.empty()) bad("kernel_check_times", "must not be empty");
  if (static_cast<int>(kernel_check_times.size()) > Supervisor::kMaxChecks)
    bad("kernel_check_times", "has more than " + std::to_string(Supervisor::kMaxChecks) + " entries");
  for (double t : kernel_check_times)
    if (!(std::isfinite(t) && t > 0.0 && t <= horizon + 1e-9)) bad("kernel_check_times", "must lie in (0, horizon]");
  if (steer_delay_steps < 0 || steer_delay_steps > Vehicle::kMaxSteerDelay)
    bad("steer_delay_steps", "must be in [0, " + std::to_string(Vehicle::kMaxSteerDelay) + "]");
  pure_pursuit.validate();
}

Supervisor::Supervisor(std::shared_ptr<const ViabilityKernel> kernel, Centerline centerline)
    : Supervisor(kernel, std::move(centerline),
                 kernel ? SupervisorParams::for_kernel(kernel->params()) : SupervisorParams{}) {}

Supervisor::Supervisor(std::shared_ptr<const ViabilityKernel> kernel, Centerline centerline,
                       const SupervisorParams& params)
    : kernel_(std::move(kernel)),
      params_(params),
      pure_pursuit_(std::move(centerline), params.pure_pursuit),
      model_(kernel_ ? kernel_->params().vehicle : VehicleParams{}, params.integrator, params.dt,
             params.steer_delay_steps) {
  if (!kernel_) throw std::invalid_argument("supsafe: Supervisor needs a kernel");
  params_.validate();
  speed_ = kernel_->params().speed;
  rollout_steps_ = static_cast<int>(std::lround(params_.horizon / params_.dt));
  if (rollout_steps_ > kMaxRolloutSteps)
    bad("horizon", "needs more than " + std::to_string(kMaxRolloutSteps) + " physics steps");
  n_checks_ = static_cast<int>(params_.kernel_check_times.size());
  for (int k = 0; k < n_checks_; ++k)
    check_steps_[k] = std::max(1, static_cast<int>(std::lround(params_.kernel_check_times[k] / params_.dt)));
  std::sort(check_steps_.begin(), check_steps_.begin() + n_checks_);
}

bool Supervisor::is_action_safe(const State& state, const Action& action,
                                double pending_steer) const noexcept {
  if (!finite_state(state) || !std::isfinite(action.steer) || !std::isfinite(pending_steer)) return false;
  Vehicle car = model_;  // fixed-size copy: no allocation
  car.reset(state, pending_steer);
  int next_check = 0;
  for (int step = 1; step <= rollout_steps_; ++step) {
    car.step(action.steer, speed_);
    const State& s = car.state();
    if (params_.check_drivable_each_step && !kernel_->drivable(s[kX], s[kY], s[kYaw])) return false;
    while (next_check < n_checks_ && check_steps_[next_check] == step) {
      if (!kernel_->is_safe(s[kX], s[kY], s[kYaw], s[kSteer])) return false;
      ++next_check;
    }
  }
  return next_check == n_checks_;
}

Decision Supervisor::supervise(const State& state, const Action& agent) noexcept {
  Decision d;
  const double hold_steer = std::isfinite(pending_steer_) ? pending_steer_ : 0.0;
  auto apply = [&](double steer, SupervisorStatus status, Fallback fallback, int mode) {
    d.applied = {steer, speed_};
    d.status = status;
    d.fallback = fallback;
    d.mode = mode;
    pending_steer_ = steer;
    return d;
  };
  // A non-finite state or action means the estimator or the policy is broken: stop, say so.
  if (!finite_state(state) || !std::isfinite(agent.steer) || !std::isfinite(agent.speed)) {
    d.applied = {hold_steer, 0.0};
    d.status = SupervisorStatus::NoSafeAction;
    d.fallback = Fallback::Stop;
    return d;
  }
  const double max_steer = params_.pure_pursuit.max_steer;
  const double agent_steer = std::clamp(agent.steer, -max_steer, max_steer);
  if (is_action_safe(state, {agent_steer, speed_}, pending_steer_))
    return apply(agent_steer, SupervisorStatus::Safe, Fallback::None, -1);

  const double pp = pure_pursuit_.steer(state[kX], state[kY], state[kYaw]);
  if (is_action_safe(state, {pp, speed_}, pending_steer_))
    return apply(pp, SupervisorStatus::Intervened, Fallback::PurePursuit, -1);

  // Modes in order of distance to the agent's steering, each checked the same way.
  const int n_modes = kernel_->params().modes;
  std::uint64_t tried = 0;
  for (int k = 0; k < n_modes; ++k) {
    int best = -1;
    double best_gap = 0.0;
    for (int m = 0; m < n_modes; ++m) {
      if (tried & (std::uint64_t{1} << m)) continue;
      const double gap = std::abs(kernel_->mode_steer(m) - agent_steer);
      if (best < 0 || gap < best_gap) { best = m; best_gap = gap; }
    }
    tried |= std::uint64_t{1} << best;
    const double steer = kernel_->mode_steer(best);
    if (is_action_safe(state, {steer, speed_}, pending_steer_))
      return apply(steer, SupervisorStatus::Intervened, Fallback::NearestMode, best);
  }

  d.applied = {hold_steer, 0.0};
  d.status = SupervisorStatus::NoSafeAction;
  d.fallback = Fallback::Stop;
  pending_steer_ = hold_steer;
  return d;
}

const char* to_string(SupervisorStatus status) noexcept {
  switch (status) {
    case SupervisorStatus::Safe: return "safe";
    case SupervisorStatus::Intervened: return "intervened";
    case SupervisorStatus::NoSafeAction: return "no_safe_action";
  }
  return "unknown";
}

const char* to_string(Fallback fallback) noexcept {
  switch (fallback) {
    case Fallback::None: return "none";
    case Fallback::PurePursuit: return "pure_pursuit";
    case Fallback::NearestMode: return "nearest_mode";
    case Fallback::Stop: return "stop";
  }
  return "unknown";
}

}  // namespace supsafe
