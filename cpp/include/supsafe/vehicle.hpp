#pragma once
/// Single-track vehicle model (CommonRoad ST with the kinematic switch) and the F1Tenth actuator
/// model, matching f1tenth_gym (f110_gym 0.2.1). All functions here are noexcept and allocation-free.

#include <array>
#include <Eigen/Core>

namespace supsafe {

/// Vehicle parameters; defaults are f1tenth_gym's. SI units.
struct VehicleParams {
  double mu = 1.0489;       ///< surface friction coefficient [-]
  double C_Sf = 4.718;      ///< front cornering stiffness [1/rad]
  double C_Sr = 5.4562;     ///< rear cornering stiffness [1/rad]
  double lf = 0.15875;      ///< centre of gravity to front axle [m]
  double lr = 0.17145;      ///< centre of gravity to rear axle [m]
  double h = 0.074;         ///< height of the centre of gravity [m]
  double m = 3.74;          ///< mass [kg]
  double I = 0.04712;       ///< yaw moment of inertia [kg m^2]
  double s_min = -0.4189;   ///< minimum steering angle [rad]
  double s_max = 0.4189;    ///< maximum steering angle [rad]
  double sv_min = -3.2;     ///< minimum steering rate [rad/s]
  double sv_max = 3.2;      ///< maximum steering rate [rad/s]
  double v_switch = 7.319;  ///< speed above which acceleration is power-limited [m/s]
  double a_max = 9.51;      ///< maximum longitudinal acceleration [m/s^2]
  double v_min = -5.0;      ///< minimum speed [m/s]
  double v_max = 20.0;      ///< maximum speed [m/s]
  double width = 0.31;      ///< body width [m]
  double length = 0.58;     ///< body length [m]

  /// Throws std::invalid_argument naming the first parameter that is not finite or out of range.
  void validate() const;
};

/// Index of each entry of the state vector.
enum StateIndex : int { kX = 0, kY = 1, kSteer = 2, kSpeed = 3, kYaw = 4, kYawRate = 5, kSlip = 6 };

/// [x, y, steering angle δ, speed v, yaw ψ, yaw rate r, slip angle β] — metres, radians, seconds.
using State = Eigen::Matrix<double, 7, 1>;

enum class Integrator { RK4, Euler };

/// Gravity [m/s^2]: f1tenth_gym's value, not 9.80665 (parity matters more).
inline constexpr double kGravity = 9.81;

/// Below this |v| the kinematic model is used (as in f1tenth_gym) [m/s].
inline constexpr double kKinematicSpeed = 0.5;

/// The bang-bang steering holds still when the command is within this of the steering [rad].
inline constexpr double kSteerDeadband = 1e-4;

/// Steering-rate constraint: zero at the steering limits, clipped to [sv_min, sv_max].
double constrain_steer_rate(double steer, double steer_rate, const VehicleParams& p) noexcept;

/// Acceleration constraint: power-limited above v_switch, zero at v_min/v_max, clipped to ±a_max.
double constrain_accel(double speed, double accel, const VehicleParams& p) noexcept;

/// The parameter combinations the model's derivative uses, computed once from VehicleParams: the
/// derivative is the inner loop of every supervisor check and of the kernel's table sampling.
struct ModelTerms {
  explicit ModelTerms(const VehicleParams& params = {}) noexcept;
  VehicleParams params;
  double inv_wheelbase;  ///< 1 / (lf + lr)
  double yaw_gain;       ///< μ m / (I (lf + lr))
  double slip_gain;      ///< μ / (lf + lr)
  double front_static;   ///< C_Sf g lr: the front axle's force factor at a = 0
  double front_per_a;    ///< C_Sf h: its load transfer per unit acceleration
  double rear_static;    ///< C_Sr g lf
  double rear_per_a;     ///< C_Sr h
};

/// State derivative of the single-track model under (steering rate, acceleration); constraints applied.
State dynamics(const State& x, double steer_rate, double accel, const ModelTerms& model) noexcept;
State dynamics(const State& x, double steer_rate, double accel, const VehicleParams& p) noexcept;

/// Actuator inputs for a (steering, speed) command. A non-finite command (NaN, ±inf) gives a NaN
/// input and so a NaN state, where f1tenth_gym would silently hold or saturate: a caller bug shows.
struct ActuatorInput {
  double steer_rate;  ///< bang-bang ±sv_max toward the commanded steering (deadband kSteerDeadband) [rad/s]
  double accel;       ///< proportional speed control [m/s^2]
};
ActuatorInput actuator_input(double steer_cmd, double speed_cmd, const State& x,
                             const VehicleParams& p) noexcept;

/// One integration step of dt under constant actuator inputs (constraints re-applied in each RK4
/// stage). Yaw is wrapped into [0, 2π) the way f1tenth_gym does it.
State integrate(const State& x, const ActuatorInput& u, double dt, Integrator integrator,
                const ModelTerms& model) noexcept;
State integrate(const State& x, const ActuatorInput& u, double dt, Integrator integrator,
                const VehicleParams& p) noexcept;

/// A car: state plus the steering-command FIFO delay. Fixed-size storage, no allocation.
class Vehicle {
 public:
  static constexpr int kMaxSteerDelay = 8;

  /// Throws std::invalid_argument for bad parameters, dt <= 0 or a delay outside [0, kMaxSteerDelay].
  explicit Vehicle(const VehicleParams& params = {}, Integrator integrator = Integrator::RK4,
                   double dt = 0.01, int steer_delay_steps = 2);

  /// Sets the state and fills the steering FIFO with `pending_steer` (f1tenth_gym: zeros).
  void reset(const State& state, double pending_steer = 0.0) noexcept;

  /// Sets the state and the FIFO contents: `pending[0]` is applied next; the first
  /// `steer_delay_steps()` entries are used (to resume a recorded run mid-way).
  void reset(const State& state, const std::array<double, kMaxSteerDelay>& pending) noexcept;

  /// One physics step of dt: the steering command enters the FIFO, the command leaving it drives
  /// the bang-bang steering; the speed command drives the P controller.
  void step(double steer_cmd, double speed_cmd) noexcept;

  const State& state() const noexcept { return state_; }
  const VehicleParams& params() const noexcept { return model_.params; }
  Integrator integrator() const noexcept { return integrator_; }
  double dt() const noexcept { return dt_; }
  int steer_delay_steps() const noexcept { return delay_; }
  /// Commands still in the FIFO, oldest (next to be applied) first; `delay` entries are valid.
  const std::array<double, kMaxSteerDelay>& pending_steer() const noexcept { return fifo_; }

 private:
  ModelTerms model_;
  Integrator integrator_;
  double dt_;
  int delay_;
  State state_ = State::Zero();
  std::array<double, kMaxSteerDelay> fifo_{};
};

}  // namespace supsafe
