#include "supsafe/supervisor.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace supsafe {
namespace {

[[noreturn]] void bad(const std::string& field, const std::string& why) {
  throw std::invalid_argument("supsafe: SupervisorParams." + field + " " + why);
}

int steps_of(double seconds, double dt) { return static_cast<int>(std::lround(seconds / dt)); }

constexpr double kCreepDone = 2e-5;  // [m/s]: 19 1/s braking leaves ~1 µm of creep

}  // namespace

SupervisorParams SupervisorParams::for_kernel(const KernelParams& kernel) {
  SupervisorParams p;
  if (kernel.profile == KernelProfile::Paper) {
    // The authors' run-time check: the action held to 0.25 s and 0.5 s, both poses in the kernel.
    p.horizon = 0.5;
    p.kernel_check_times = {0.25, 0.5};
    p.mode_horizon = 0.5;
    p.check_drivable_each_step = false;
  } else {
    // The transition the robust guarantee is stated for (kernel.hpp), with its model.
    p.horizon = p.period;
    p.kernel_check_times = {p.period};
    p.mode_horizon = kernel.transition_time;
    p.check_drivable_each_step = true;
    p.integrator = kernel.integrator;
    p.dt = kernel.dt;
    p.steer_delay_steps = kernel.steer_delay_steps;
  }
  return p;
}

void SupervisorParams::validate() const {
  if (!(std::isfinite(dt) && dt > 0.0)) bad("dt", "must be finite and > 0");
  if (!(std::isfinite(period) && period >= dt)) bad("period", "must be finite and >= dt");
  if (!(std::isfinite(horizon) && horizon >= dt)) bad("horizon", "must be finite and >= dt");
  if (!(std::isfinite(mode_horizon) && mode_horizon >= dt)) bad("mode_horizon", "must be finite and >= dt");
  if (steps_of(horizon, dt) > Supervisor::kMaxRolloutSteps || steps_of(mode_horizon, dt) > Supervisor::kMaxRolloutSteps)
    bad("horizon", "needs more than " + std::to_string(Supervisor::kMaxRolloutSteps) + " physics steps");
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
  speed_modes_ = kernel_->params().speeds > 1;
  friction_ = kernel_->params().profile == KernelProfile::Robust;
  rollout_steps_ = steps_of(params_.horizon, params_.dt);
  mode_steps_ = steps_of(params_.mode_horizon, params_.dt);
  creep_steps_ = std::min(kernel_->params().creep_steps(), kMaxRolloutSteps);
  n_checks_ = static_cast<int>(params_.kernel_check_times.size());
  for (int k = 0; k < n_checks_; ++k)
    check_steps_[k] = std::max(1, steps_of(params_.kernel_check_times[k], params_.dt));
  std::sort(check_steps_.begin(), check_steps_.begin() + n_checks_);
}

bool Supervisor::rollout_safe(const State& state, double steer, double speed, double pending_steer, int steps,
                              const int* checks, int n_checks) const noexcept {
  if (!state.allFinite() || !std::isfinite(steer) || !std::isfinite(speed) || !std::isfinite(pending_steer))
    return false;
  const KernelParams& kp = kernel_->params();
  Vehicle car = model_;  // fixed-size copy: no allocation
  car.reset(state, pending_steer);
  int next_check = 0;
  for (int step = 1; step <= steps; ++step) {
    car.step(steer, speed);
    const State& s = car.state();
    if (params_.check_drivable_each_step && !kernel_->drivable(s[kX], s[kY], s[kYaw])) return false;
    // The tyre model is linear: beyond the friction limit the real car slides where the model does not.
    if (friction_ && kp.over_friction_limit(s[kSpeed], s[kSteer])) return false;
    while (next_check < n_checks && checks[next_check] == step) {
      if (!kernel_->is_safe(s[kX], s[kY], s[kYaw], s[kSteer], s[kSpeed])) return false;
      ++next_check;
    }
    // A creep check (no kernel checks, braking) is done once what is left of the creep, at most
    // v / (braking gain 19 1/s), is below a micrometre: the pose no longer changes.
    if (n_checks == 0 && speed == 0.0 && s[kSpeed] >= 0.0 && s[kSpeed] < kCreepDone) return true;
  }
  return next_check == n_checks;
}

bool Supervisor::is_action_safe(const State& state, const Action& action, double pending_steer) const noexcept {
  const double speed = speed_modes_ ? action.speed : speed_;
  return rollout_safe(state, action.steer, speed, pending_steer, rollout_steps_, check_steps_.data(), n_checks_);
}

bool Supervisor::is_mode_safe(const State& state, double steer, double speed, double pending_steer) const noexcept {
  return rollout_safe(state, steer, speed, pending_steer, mode_steps_, &mode_steps_, 1);
}

bool Supervisor::is_mode_safe(const State& state, double steer, double pending_steer) const noexcept {
  return is_mode_safe(state, steer, speed_, pending_steer);
}

double Supervisor::braking_steer(const State& state, double hold_steer) const noexcept {
  // Nothing certified: brake. Keep the steering if braking with it stays on the track for the
  // mode horizon, else the mode nearest it that does; if none does, keep it anyway.
  auto clear = [&](double steer) {
    Vehicle car = model_;
    car.reset(state, pending_steer_);
    for (int step = 1; step <= mode_steps_; ++step) {
      car.step(steer, 0.0);
      const State& s = car.state();
      if (!kernel_->drivable(s[kX], s[kY], s[kYaw])) return false;
    }
    return true;
  };
  if (clear(hold_steer)) return hold_steer;
  const int n_modes = kernel_->params().modes;  // steering levels
  std::uint64_t tried = 0;
  for (int k = 0; k < n_modes; ++k) {
    int best = -1;
    double best_gap = 0.0;
    for (int m = 0; m < n_modes; ++m) {
      if (tried & (std::uint64_t{1} << m)) continue;
      const double gap = std::abs(kernel_->params().steer_level(m) - hold_steer);
      if (best < 0 || gap < best_gap) {
        best = m;
        best_gap = gap;
      }
    }
    tried |= std::uint64_t{1} << best;
    if (clear(kernel_->params().steer_level(best))) return kernel_->params().steer_level(best);
  }
  return hold_steer;
}

Decision Supervisor::supervise(const State& state, const Action& agent) noexcept {
  Decision d;
  // The steering a stop holds. The FIFO may hold more than the command limit (a measured
  // steering up to the actuator's s_max given to reset()); the command never exceeds it.
  const double max_command = params_.pure_pursuit.max_steer;
  const double hold_steer =
      std::isfinite(pending_steer_) ? std::clamp(pending_steer_, -max_command, max_command) : 0.0;
  auto apply = [&](double steer, double speed, SupervisorStatus status, Fallback fallback, int mode,
                   double certified) {
    d.applied = {steer, speed};
    d.status = status;
    d.fallback = fallback;
    d.mode = mode;
    pending_steer_ = steer;
    committed_steer_ = steer;
    committed_speed_ = speed;
    committed_remaining_ = certified - params_.period;
    return d;
  };
  auto stop = [&](SupervisorStatus status) {
    d.applied = {state.allFinite() ? braking_steer(state, hold_steer) : hold_steer, 0.0};
    d.status = status;
    d.fallback = Fallback::Stop;
    d.mode = -1;
    pending_steer_ = d.applied.steer;
    committed_remaining_ = 0.0;
    return d;
  };
  // A non-finite state or action means the estimator or the policy is broken: stop, say so.
  if (!state.allFinite() || !std::isfinite(agent.steer) || !std::isfinite(agent.speed))
    return stop(SupervisorStatus::InvalidInput);

  // The check certifies steering within ±max_steer, and the kernel's speed (constant-speed kernels)
  // or speeds in [0, top speed] (speed kernels): an action outside that is checked as clamped to
  // it, and what is applied is then not the agent's action.
  const double max_steer = params_.pure_pursuit.max_steer;
  const double agent_steer = std::clamp(agent.steer, -max_steer, max_steer);
  const double agent_speed = speed_modes_ ? std::clamp(agent.speed, 0.0, speed_) : speed_;
  const bool unchanged = agent_steer == agent.steer &&
                         std::abs(agent.speed - agent_speed) <= 1e-9 * std::max(1.0, speed_);
  if (is_action_safe(state, {agent_steer, agent_speed}, pending_steer_)) {
    if (unchanged) return apply(agent_steer, agent_speed, SupervisorStatus::Safe, Fallback::None, -1, params_.horizon);
    return apply(agent_steer, agent_speed, SupervisorStatus::Intervened, Fallback::Clamped, -1, params_.horizon);
  }

  // Pure pursuit at the highest speed level that passes (constant-speed kernels: the one speed), then
  // the modes nearest the agent's action: the paper's order, with speed kernels too. Tried the other
  // way round (the nearest vouched mode first), an unsafe request's nearest mode was often a stop:
  // 31-47 % of the quick speed study's interventions set a speed under 0.05 m/s (0.3-13 % this way),
  // and an adversarial agent's soak car stood (results.md).
  const double pp = pure_pursuit_.steer(state[kX], state[kY], state[kYaw]);
  const KernelParams& kp = kernel_->params();
  for (int level = kp.speeds; level >= 1; --level) {
    const double v = kp.speed_level(level);
    if (is_action_safe(state, {pp, v}, pending_steer_))
      return apply(pp, v, SupervisorStatus::Intervened, Fallback::PurePursuit, -1, params_.horizon);
  }

  // Modes in order of distance to the agent's action, each given the kernel's own transition.
  // Those the kernel vouches for at this state (safe_modes) go first: one of them normally passes
  // at once, which keeps the worst case of an intervention short. The rest are still tried.
  const int n_modes = kernel_->modes();
  // Whether the kernel vouches for a mode is asked lazily, nearest mode first: the nearest vouched
  // mode normally passes, and a mode the kernel does not vouch for fails its lookup in a few reads.
  KernelCell cell;
  const bool located = kernel_->locate(state[kX], state[kY], state[kYaw], state[kSteer], state[kSpeed], cell);
  const double steer_scale = max_steer > 0.0 ? 1.0 / max_steer : 1.0;
  // Speed modes command relative to the state's speed bin; above the top speed, the top bin's.
  int vbin = kp.speed_bin(state[kSpeed]);
  if (vbin < 0) vbin = kp.speed_bins() - 1;
  const double speed_scale = speed_ > 0.0 ? 1.0 / speed_ : 1.0;
  // Modes nearest first (ties: the lower index), the order both passes follow; for an agent asking
  // to move, within each pass the modes that keep moving before those that brake to a stop. By
  // distance alone a stop was often nearer than the moving mode that passed (the soak's random agent
  // was stopped 1.9 times a lap, results.md). A stop the kernel vouches for still comes before a
  // moving mode it does not: trying every unvouched moving mode first took the check's p99 from
  // 7-11 to 20-35 us for no stop fewer where it counts. At most 64 modes (KernelParams::mode_count).
  const bool keep_moving = speed_modes_ && agent_speed > 0.0;
  std::array<int, 64> order;
  std::array<double, 64> gap;
  std::array<bool, 64> brakes;  // the mode brakes to a stop (and the agent asked to move)
  for (int m = 0; m < n_modes; ++m) {
    const double mode_speed = kernel_->mode_speed(m, vbin);
    order[m] = m;
    gap[m] = std::abs(kernel_->mode_steer(m) - agent_steer) * steer_scale +
             std::abs(mode_speed - agent_speed) * speed_scale;
    brakes[m] = keep_moving && mode_speed == 0.0;
  }
  std::sort(order.begin(), order.begin() + n_modes, [&gap, &brakes](int a, int b) {
    if (brakes[a] != brakes[b]) return brakes[b];
    return gap[a] != gap[b] ? gap[a] < gap[b] : a < b;
  });
  std::uint64_t skipped = 0;  // modes the kernel did not vouch for: tried in the second pass
  for (int pass = 0; pass < 2; ++pass) {
    for (int q = 0; q < n_modes; ++q) {
      const int best = order[q];
      const std::uint64_t bit = std::uint64_t{1} << best;
      if (pass == 1 && !(skipped & bit)) continue;
      if (pass == 0 && !(located && kernel_->mode_safe_cell(cell, best))) {
        skipped |= bit;
        continue;
      }
      const double steer = kernel_->mode_steer(best), speed = kernel_->mode_speed(best, vbin);
      // The agent's own (clamped) action failed its check: an intervention applies something else,
      // even where the longer mode check would pass it.
      if (steer == agent_steer && speed == agent_speed) continue;
      // Braking from the stopped bin: certified when its creep keeps the footprint clear.
      const bool passes = kp.creeps(best, vbin)
                              ? rollout_safe(state, steer, speed, pending_steer_, creep_steps_, nullptr, 0)
                              : is_mode_safe(state, steer, speed, pending_steer_);
      if (passes)
        return apply(steer, speed, SupervisorStatus::Intervened, Fallback::NearestMode, best, params_.mode_horizon);
    }
  }

  // The previous certificate still covers this period: keep to the plan it certified, re-checked
  // from the actual state over what is left of it (its end was certified to be in the kernel).
  if (committed_remaining_ >= params_.period - 1e-9) {
    const int steps = steps_of(committed_remaining_, params_.dt);
    if (rollout_safe(state, committed_steer_, committed_speed_, pending_steer_, steps, &steps, 1))
      return apply(committed_steer_, committed_speed_, SupervisorStatus::Intervened, Fallback::Continue, -1,
                   committed_remaining_);
  }

  return stop(SupervisorStatus::NoSafeAction);
}

const char* to_string(SupervisorStatus status) noexcept {
  switch (status) {
    case SupervisorStatus::Safe: return "safe";
    case SupervisorStatus::Intervened: return "intervened";
    case SupervisorStatus::NoSafeAction: return "no_safe_action";
    case SupervisorStatus::InvalidInput: return "invalid_input";
  }
  return "unknown";
}

const char* to_string(Fallback fallback) noexcept {
  switch (fallback) {
    case Fallback::None: return "none";
    case Fallback::PurePursuit: return "pure_pursuit";
    case Fallback::NearestMode: return "nearest_mode";
    case Fallback::Continue: return "continue";
    case Fallback::Stop: return "stop";
    case Fallback::Clamped: return "clamped";
  }
  return "unknown";
}

}  // namespace supsafe
