#pragma once
/// The safety supervisor: checks each agent action against the viability kernel and substitutes a
/// safe one. Constructed once (all memory held from then on); `supervise` is noexcept and
/// allocation-free, never calls an action safe that its own check rejected, and never reports an
/// action as the agent's own when it applies something else (a clamped steering angle, the kernel's
/// speed in place of another) — every changed action is an intervention.
///
/// With a constant-speed kernel every action is checked (and applied) at the kernel's speed. With
/// a speed kernel (KernelParams::speeds >= 2) the agent's speed is checked as given (clamped to
/// [0, top speed]); pure pursuit is tried at the speed levels from the top down; the modes are
/// (steering, speed) pairs, nearest to the agent's action first by |Δsteer| / max_steer +
/// |Δspeed| / top speed, the modes the kernel vouches for first, and for an agent asking to move
/// those that keep moving before those that brake to a stop; braking to a standstill is a mode
/// too, and a live kernel keeps a standstill only where the car can move off, so from a stop the
/// car moves off again as soon as a moving mode is certified.

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "supsafe/kernel.hpp"
#include "supsafe/pure_pursuit.hpp"
#include "supsafe/vehicle.hpp"

namespace supsafe {

/// A drive command: steering angle [rad] and speed [m/s].
struct Action {
  double steer = 0.0;
  double speed = 0.0;
};

enum class SupervisorStatus : std::uint8_t {
  Safe,          ///< the agent's action passed the check and is applied exactly as given
  Intervened,    ///< something else is applied: the agent's action changed (Fallback::Clamped) or a
                 ///< checked safe fallback in place of an action that failed the check
  NoSafeAction,  ///< nothing passed the check: a stop is commanded
  InvalidInput,  ///< the state, steer or speed was NaN or infinite: a stop is commanded (the estimator
                 ///< or the policy is broken, which is not the same as an unsafe state)
};

enum class Fallback : std::uint8_t {
  None,         ///< the agent's action was applied
  PurePursuit,  ///< pure pursuit on the centerline
  NearestMode,  ///< the mode nearest the agent's steering that passes (the kernel's safe_modes first)
  Continue,     ///< the last certified action again, re-checked over what is left of its certificate
  Stop,         ///< speed 0; steering held, or the mode nearest it whose braking path is drivable
  Clamped,      ///< the agent's action, changed to what the check certifies: steering clamped to
                ///< ±max_steer, and the kernel's speed in place of the agent's (constant-speed
                ///< kernels) or the speed clamped to [0, top speed] (speed kernels)
};

struct Decision {
  Action applied;
  SupervisorStatus status = SupervisorStatus::NoSafeAction;
  Fallback fallback = Fallback::Stop;
  int mode = -1;  ///< kernel mode index when fallback == NearestMode, else -1 (see mode_steer/mode_speed)
};

/// How actions are checked. A decision is applied for one planner `period`.
///
/// *Agent check* (the agent's action, then pure pursuit): held from the current state through the
/// vehicle and actuator model for `horizon` seconds at the kernel's speed, the pose must be drivable
/// (kernel K⁰: footprint on the track) after every physics step and inside the kernel at each of
/// `kernel_check_times`.
/// *Mode check* (the kernel's modes, nearest to the agent's steering first): the same, held for
/// `mode_horizon` (the kernel's transition time) with the kernel checked at its end — exactly the
/// transition the kernel's guarantee is stated for, so from a state in the kernel one mode passes.
///
/// Every passing action certifies `certified time − period` more seconds of itself; when nothing
/// passes, the same action re-checked from the actual state over that remainder (end in the
/// kernel) is used (Fallback::Continue) before stopping. Together this keeps the
/// supervisor recursively feasible when the kernel's transition is longer than the planner period.
struct SupervisorParams {
  double period = 0.1;                           ///< how long one decision is applied [s]
  double horizon = 0.1;                          ///< agent-check rollout length [s]
  std::vector<double> kernel_check_times{0.1};   ///< agent check: times in (0, horizon] checked in the kernel [s]
  double mode_horizon = 0.3;                     ///< mode-check rollout length, kernel checked at its end [s]
  bool check_drivable_each_step = true;          ///< footprint test at every physics step
  Integrator integrator = Integrator::RK4;       ///< rollout integrator
  double dt = 0.01;                              ///< rollout physics step [s]
  int steer_delay_steps = 2;                     ///< actuator FIFO length assumed by the rollout
  PurePursuitParams pure_pursuit{};

  /// The check that matches a kernel profile: robust — agent check over one period, mode check over
  /// the kernel's transition, footprint every step (the kernel's integrator, dt and delay); paper —
  /// the authors' check (kernel at 0.25 s and 0.5 s, no footprint test), modes checked over 0.5 s.
  static SupervisorParams for_kernel(const KernelParams& kernel);

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

class Supervisor {
 public:
  static constexpr int kMaxChecks = 8;
  static constexpr int kMaxRolloutSteps = 200;

  /// Throws std::invalid_argument for bad parameters or a horizon longer than kMaxRolloutSteps.
  Supervisor(std::shared_ptr<const ViabilityKernel> kernel, Centerline centerline,
             const SupervisorParams& params);
  Supervisor(std::shared_ptr<const ViabilityKernel> kernel, Centerline centerline);

  /// Decide what to apply for the next planner period. `state` is the 7-D vehicle state; the
  /// steering commands still in the actuator FIFO are the last applied steering (tracked here:
  /// see reset / set_pending_steer). Updates that record with the applied steering.
  Decision supervise(const State& state, const Action& agent) noexcept;

  /// The agent check alone (no fallbacks, no state change): true when `action` is safe from
  /// `state` with `pending_steer` in the actuator FIFO.
  bool is_action_safe(const State& state, const Action& action, double pending_steer) const noexcept;
  /// The mode check alone: (steer, speed) held for mode_horizon, footprint every step, kernel at the
  /// end. Without `speed`: the kernel's (top) speed.
  bool is_mode_safe(const State& state, double steer, double speed, double pending_steer) const noexcept;
  bool is_mode_safe(const State& state, double steer, double pending_steer) const noexcept;

  /// Forget history: the actuator FIFO is assumed to hold `pending_steer` (f1tenth_gym: 0), and no
  /// earlier certificate is carried over.
  void reset(double pending_steer = 0.0) noexcept {
    pending_steer_ = pending_steer;
    committed_remaining_ = 0.0;
    pure_pursuit_.reset();  // a reset is a jump: the decisions are those of a fresh supervisor
  }
  void set_pending_steer(double pending_steer) noexcept { pending_steer_ = pending_steer; }
  double pending_steer() const noexcept { return pending_steer_; }

  const ViabilityKernel& kernel() const noexcept { return *kernel_; }
  const SupervisorParams& params() const noexcept { return params_; }
  const PurePursuit& pure_pursuit() const noexcept { return pure_pursuit_; }

 private:
  std::shared_ptr<const ViabilityKernel> kernel_;
  SupervisorParams params_;
  PurePursuit pure_pursuit_;
  Vehicle model_;                 // template for rollouts, copied per check (fixed size)
  double speed_;                  // the kernel's (top) speed
  bool speed_modes_ = false;      // a speed kernel: the agent's speed is checked as given
  bool friction_ = false;         // robust: actions beyond the friction limit fail the check
  int rollout_steps_;
  std::array<int, kMaxChecks> check_steps_{};  // physics-step indices (1-based) of kernel checks
  int n_checks_ = 0;
  int mode_steps_ = 0;
  int creep_steps_ = 0;  // speed kernels: how long a stop from standstill is checked
  double pending_steer_ = 0.0;
  double committed_steer_ = 0.0;      // the last certified action ...
  double committed_speed_ = 0.0;
  double committed_remaining_ = 0.0;  // ... and how much of its certificate is left [s]

  bool rollout_safe(const State& state, double steer, double speed, double pending_steer, int steps,
                    const int* checks, int n_checks) const noexcept;
  double braking_steer(const State& state, double hold_steer) const noexcept;
};

const char* to_string(SupervisorStatus status) noexcept;
const char* to_string(Fallback fallback) noexcept;

}  // namespace supsafe
