#pragma once
/// The safety supervisor: checks each agent action against the viability kernel and substitutes a
/// safe one. Constructed once (all memory held from then on); `supervise` is noexcept and
/// allocation-free, and never calls an action safe that its own check rejected.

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
  Safe,          ///< the agent's action passed the check and is applied unchanged
  Intervened,    ///< the agent's action failed; a checked safe fallback is applied
  NoSafeAction,  ///< nothing passed (or the input was not finite): a stop is commanded
};

enum class Fallback : std::uint8_t {
  None,         ///< the agent's action was applied
  PurePursuit,  ///< pure pursuit on the centerline
  NearestMode,  ///< the kernel mode closest to the agent's steering that passes the check
  Stop,         ///< speed 0, steering held
};

struct Decision {
  Action applied;
  SupervisorStatus status = SupervisorStatus::NoSafeAction;
  Fallback fallback = Fallback::Stop;
  int mode = -1;  ///< kernel mode index when fallback == NearestMode, else -1
};

/// How an action is checked. An action is *safe* when, held from the current state through the
/// vehicle and actuator model for `horizon` seconds (speed command = the kernel's speed), the pose
/// is drivable (kernel K⁰: footprint on the track) after every physics step and inside the kernel
/// at each of `kernel_check_times`.
struct SupervisorParams {
  double horizon = 0.1;                          ///< rollout length [s]
  std::vector<double> kernel_check_times{0.1};   ///< times in (0, horizon] checked against the kernel [s]
  bool check_drivable_each_step = true;          ///< footprint test at every physics step
  Integrator integrator = Integrator::RK4;       ///< rollout integrator
  double dt = 0.01;                              ///< rollout physics step [s]
  int steer_delay_steps = 2;                     ///< actuator FIFO length assumed by the rollout
  PurePursuitParams pure_pursuit{};

  /// The check that matches a kernel profile: robust — one planner period (the kernel's transition
  /// time), footprint at every step, kernel at the end; paper — the authors' check (kernel at 0.25 s
  /// and 0.5 s, no footprint test).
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

  /// The check alone (no fallbacks, no state change): true when `action` is safe from `state`
  /// with `pending_steer` in the actuator FIFO.
  bool is_action_safe(const State& state, const Action& action, double pending_steer) const noexcept;

  /// Forget history: the actuator FIFO is assumed to hold `pending_steer` (f1tenth_gym: 0).
  void reset(double pending_steer = 0.0) noexcept { pending_steer_ = pending_steer; }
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
  double speed_;                  // the kernel's speed: the only speed the check certifies
  int rollout_steps_;
  std::array<int, kMaxChecks> check_steps_{};  // physics-step indices (1-based) of kernel checks
  int n_checks_ = 0;
  double pending_steer_ = 0.0;
};

const char* to_string(SupervisorStatus status) noexcept;
const char* to_string(Fallback fallback) noexcept;

}  // namespace supsafe
