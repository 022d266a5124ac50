#pragma once
/// Parameters of a viability kernel: discretisation, control modes, transition model, footprint.
/// See kernel.hpp for what a kernel built with them guarantees.

#include <string>

#include "supsafe/vehicle.hpp"

namespace supsafe {

/// How transitions are modelled and checked. The two profiles are the two ends of the comparison
/// the project makes: the authors' choices, and a kernel that is sound under discretisation.
enum class KernelProfile : int {
  /// The default. Successors of a cell's whole extent (x, y over the cell, heading over the bin,
  /// steering over the steering bin, any actuator FIFO contents); the real single-track model with
  /// the steering actuator (delay, rate limit) at the kernel speed; every intermediate physics step
  /// checked; the car's rectangle (+ margin) must be collision-free. States carry a steering bin.
  Robust = 0,
  /// Evans et al.'s choices: successor of the cell centre only, kinematic bicycle at fixed speed
  /// with the steering equal to the mode (no actuator), Euler steps, endpoint only, the track shrunk
  /// by `margin` (their 0.2 m) and no footprint. Off-grid is unsafe (their edge clamp was a bug).
  Paper = 1,
};

const char* to_string(KernelProfile profile) noexcept;

/// All fields in SI units. Construct with paper() or robust() (the default), then override.
struct KernelParams {
  KernelProfile profile = KernelProfile::Robust;
  double cells_per_metre = 40.0;  ///< x/y cells per metre in the map frame [1/m]
  /// Heading bins over 2π; bin h is centred on h·2π/headings (map frame). Paper: 41. Robust: 61 —
  /// with 41 the kernel loses up to one 0.153 rad bin of turning per transition and empties on tight
  /// hairpins.
  int headings = 61;
  int modes = 9;                  ///< steering levels evenly spaced over [-max_steer, max_steer]
  double max_steer = 0.4;         ///< steering of the outermost levels [rad]
  /// The top speed [m/s]: with speeds == 1 every transition is driven at it (the constant-speed
  /// kernel, the paper's setting); with speeds >= 2 it is the highest of the speed levels.
  double speed = 2.0;
  /// Speed levels (robust only). 1: constant speed, a mode is a steering level. >= 2: the levels
  /// are speed·k/speeds (k = 1..speeds), a state also carries a speed bin (speed_bin), and a mode is
  /// (steering level, speed action): brake to a stop (command 0), or command the level of the
  /// state's speed bin shifted by -1, 0, +1 or +2 (kSpeedSteps) — relative, so that every bin has
  /// the same few modes. A mode that would exceed the friction limit from a bin (the steering at
  /// its speed, checked along every sampled path) is never used from that bin.
  int speeds = 1;
  /// Speeds >= 2: the top of the *stopped* speed bin [0, stop_speed] [m/s]. A stopped car braking
  /// (command 0) creeps at most stop_speed / (braking gain) further: that creep is checked once,
  /// and the stopped state needs no successor — a standstill is safe for ever where its footprint is.
  double stop_speed = 0.05;
  /// Speeds >= 2: samples across each speed bin when generating successors.
  int speed_samples = 5;
  /// Speeds >= 2: 1 (the default) — a *live* kernel: a standstill is not an end, a stopped state is
  /// in the kernel only when the car can move off again from it, so every state keeps a way to drive
  /// on (the supervisor never parks the car where it cannot leave, e.g. nose to a wall: the car has
  /// no reverse mode). 0 — braking to a standstill is safe for ever wherever the footprint is free:
  /// the kernel is never empty where the car fits, but a stop may be final.
  int live = 1;
  /// How long a mode is held per transition [s]. Robust: 0.3 (three planner periods; shorter
  /// transitions turn less than a heading bin and the kernel erodes away); paper: 0.4.
  double transition_time = 0.3;
  /// Instants inside a transition whose footprint is checked (robust: 29 = every physics step of a
  /// 0.3 s transition; the endpoint is always checked, against the kernel). Paper: 0.
  int intermediate_points = 29;
  double dt = 0.01;                          ///< physics step of the transition model [s]
  Integrator integrator = Integrator::RK4;   ///< robust: RK4 (f1tenth_gym's default); paper: Euler
  int steer_delay_steps = 2;                 ///< robust: actuator FIFO length (f1tenth_gym: 2)
  /// Robust: clearance kept around the car's rectangle [m] (the footprint test is already
  /// conservative by a few cm; a margin costs kernel quickly on 1.5 m corridors). Paper: the
  /// distance by which the track is shrunk (the authors' 8 px = 0.2 m), with no footprint model.
  double margin = 0.0;
  /// Robust: disks covering the rectangle in the footprint test (more: less conservative).
  int footprint_disks = 6;
  /// Robust: the intermediate footprint checks use heading bins this many times finer (odd, so
  /// they tile the kernel's bins): a check then covers the headings the car can really have at that
  /// instant, not whole kernel bins.
  int check_heading_factor = 1;
  /// Robust: each heading bin and steering bin is split into sub-cells, each with its own successor
  /// sets. A state is safe when *every* sub-cell has *some* mode whose successors are all safe (the
  /// supervisor knows the true state, so it can pick the mode per sub-cell): splitting removes most
  /// of the conservatism of one mode for the whole bin.
  int heading_splits = 2;
  int steer_splits = 1;
  /// Robust: samples across each heading split and each steering split when generating successors
  /// (the cell's x/y extent is exact; these are the sampled dimensions).
  int heading_samples = 3;
  int steer_samples = 3;
  VehicleParams vehicle{};  ///< model parameters (lf + lr is the paper model's wheelbase)

  /// The authors' kernel (cell-centre successors, kinematic, 0.4 s, endpoint only, 0.2 m shrink).
  static KernelParams paper();
  /// The sound kernel (the default).
  static KernelParams robust();

  /// Throws std::invalid_argument naming the first field that is not finite or out of range.
  void validate() const;

  /// Number of steering bins a kernel state carries: `modes` for robust, 1 for paper.
  int steer_bins() const noexcept { return profile == KernelProfile::Robust ? modes : 1; }
  /// Number of speed bins a kernel state carries: 1 (constant speed), or speeds + 1 (stopped, then
  /// one bin per speed level).
  int speed_bins() const noexcept { return speeds > 1 ? speeds + 1 : 1; }
  /// Actuator bins per heading: the steering bin and the speed bin of a state, flattened
  /// (actuator_bin). A kernel class is (heading bin, actuator bin).
  int actuator_bins() const noexcept { return steer_bins() * speed_bins(); }
  int actuator_bin(int steer_bin, int speed_bin) const noexcept { return speed_bin * steer_bins() + steer_bin; }
  /// Speed actions of a speed kernel, in mode order: stop, then level shifts.
  static constexpr int kSpeedActions = 5;
  static constexpr int kSpeedSteps[kSpeedActions - 1] = {-1, 0, 1, 2};
  /// Modes: steering levels (speeds == 1) or (speed action, steering level) pairs, m = action ·
  /// modes + steering level (speeds >= 2). At most 64.
  int mode_count() const noexcept { return speeds > 1 ? kSpeedActions * modes : modes; }
  /// Steering command of mode m [rad].
  double mode_steer(int m) const noexcept { return steer_level(speeds > 1 ? m % modes : m); }
  /// Speed level mode m commands from speed bin b (0 = stop); speeds == 1: always 1.
  int mode_speed_level(int m, int b) const noexcept;
  /// Speed command of mode m from speed bin b [m/s] (speeds == 1: the kernel speed).
  double mode_speed(int m, int b) const noexcept { return speed_level(mode_speed_level(m, b)); }
  /// Steering angle of steering level a (the centre of steering bin a) [rad].
  double steer_level(int a) const noexcept;
  /// Speed of speed level k: 0 for k = 0 (stop), speed·k/speeds for k >= 1 [m/s].
  double speed_level(int k) const noexcept;
  /// Largest steering angle whose steady cornering at speed v stays within the friction limit,
  /// v²·tan δ / wheelbase <= mu·g (and never more than max_steer) [rad].
  double max_steer_at(double v) const noexcept;
  /// True when the kinematic lateral acceleration v²·tan δ / wheelbase exceeds mu·g.
  bool over_friction_limit(double v, double steer) const noexcept;
  /// Heading bins of the footprint-check set K⁰_f: headings × check_heading_factor (robust).
  int check_headings() const noexcept {
    return profile == KernelProfile::Robust ? headings * check_heading_factor : headings;
  }
  /// Sub-cells per kernel state: heading_splits × steer_splits (robust), 1 (paper).
  int sub_cells() const noexcept {
    return profile == KernelProfile::Robust ? heading_splits * steer_splits : 1;
  }
  /// Sub-cell of a map-frame heading inside bin h and a steering angle inside bin s.
  int sub_cell(double heading, int h, double steer, int s) const noexcept;
  /// Physics steps per transition (transition_time / dt, rounded).
  int steps_per_transition() const noexcept;
  /// Speed kernels: physics steps over which a stopped car's creep under braking is checked (1 s:
  /// its speed decays by e^-19 a second, so what it moves after that is negligible).
  int creep_steps() const noexcept { return static_cast<int>(1.0 / dt + 0.5); }
  /// True for mode m from speed bin b when it is braking from the stopped bin: its certificate is
  /// "the footprint stays free over the creep" (the state is absorbing), not "the end is in the kernel".
  /// Only in kernels that are not live: a live kernel certifies a stop like any other mode.
  bool creeps(int m, int b) const noexcept { return live == 0 && holds_standstill(m, b); }
  /// True for mode m from speed bin b when it is braking from the stopped bin (speed kernels).
  bool holds_standstill(int m, int b) const noexcept {
    return speeds > 1 && b == 0 && mode_speed_level(m, b) == 0;
  }
  double cell_size() const noexcept { return 1.0 / cells_per_metre; }
  double heading_bin_width() const noexcept;
  /// Heading bin of a map-frame heading [rad] (any real value; wrapped); -1 for non-finite input.
  int heading_bin(double heading) const noexcept;
  /// Steering bin of an actual steering angle. Robust: bins are centred on the modes, their edges
  /// halfway between neighbouring modes and the outer edges at the vehicle's limits [s_min, s_max];
  /// -1 outside that range or for NaN. Paper: always 0 (its model ignores the steering state).
  int steer_bin(double steer) const noexcept;
  /// Bounds [lo, hi) of steering bin s (the last bin includes hi) [rad].
  void steer_bin_bounds(int s, double& lo, double& hi) const noexcept;
  /// Speed bin of an actual speed: speeds == 1 — 0 for any finite speed (the guarantee assumes
  /// exactly `speed`); speeds >= 2 — 0 for [0, stop_speed], then the bin of the nearest level
  /// (edges halfway between levels, the top edge at `speed`); -1 outside [0, speed] or for NaN.
  int speed_bin(double v) const noexcept;
  /// Bounds [lo, hi) of speed bin b (the last bin includes hi) [m/s]; speeds == 1: [speed, speed].
  void speed_bin_bounds(int b, double& lo, double& hi) const noexcept;

  /// First field that differs, as "name (this value vs other value)"; empty when equal.
  std::string first_difference(const KernelParams& other) const;
};

}  // namespace supsafe
