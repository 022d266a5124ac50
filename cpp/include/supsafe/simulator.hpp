#pragma once
/// The simulator: N cars on one track map, stepped together. Each car has the single-track vehicle
/// model with its actuators, a collision test, a LiDAR whose scans are computed only when asked, and
/// progress/lap counting along the track's centerline. Construction validates and allocates
/// everything; step/scan/reset are noexcept and allocation-free.

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "supsafe/centerline.hpp"
#include "supsafe/collision.hpp"
#include "supsafe/grid.hpp"
#include "supsafe/lidar.hpp"
#include "supsafe/vehicle.hpp"

namespace supsafe {

/// Everything that fixes the simulator's behaviour besides the map and the seed.
struct SimulatorConfig {
  VehicleParams vehicle{};
  Integrator integrator = Integrator::RK4;
  double dt = 0.01;           ///< physics step [s]
  int steer_delay_steps = 2;  ///< steering-command FIFO length (f1tenth_gym: 2)
  LidarParams lidar{};        ///< full scan pattern; observations may use a subset of its beams
  CollisionRule collision = CollisionRule::Footprint;
  double footprint_margin = 0.0;  ///< grows the footprint on every side [m]
  double ttc_threshold = 0.005;   ///< [s]
  /// Half-length of the TTC box [m]; 0 means f1tenth_gym's (lf + lr) / 2.
  double ttc_half_length = 0.0;
  /// f1tenth_gym: on a collision set v, yaw, yaw rate and slip to 0 and keep stepping the car.
  bool zero_state_on_collision = false;
  /// Stop integrating a car once it has collided, until it is reset (an episode has ended).
  bool freeze_on_collision = true;
  /// Centerline segments searched either side of the previous one at every physics step.
  int progress_window = 8;
  /// Threads stepping cars in parallel (1: the calling thread only; 0: one per hardware thread).
  int num_threads = 1;

  /// Throws std::invalid_argument naming the first bad field (vehicle and lidar included).
  void validate() const;
};

/// Per-car bookkeeping, updated every physics step.
struct CarStatus {
  bool collision = false;  ///< the latest physics step ended in collision
  bool collided = false;   ///< some step since the last reset ended in collision (sticky)
  long long steps = 0;     ///< physics steps since the last reset
  double time = 0.0;       ///< simulated time since the last reset [s]
  double s = 0.0;          ///< arc length of the car's projection on the centerline [m]
  double lateral = 0.0;    ///< signed distance from the centerline, + to the left [m]
  int segment = 0;         ///< centerline segment of the projection (the next search's hint)
  /// Forward arc length travelled since the last reset, unwrapped [m]; driving backward lowers it.
  double progress = 0.0;
  int laps = 0;                 ///< completed laps: times progress passed a multiple of the length
  double lap_start_time = 0.0;  ///< time the current lap began [s]
  double last_lap_time = 0.0;   ///< duration of the latest completed lap [s]; 0 before the first
};

enum class StepStatus {
  Ok,             ///< stepped
  InvalidAction,  ///< some action was not finite; nothing was stepped
  InvalidCar,     ///< car index out of range; nothing changed
  InvalidArgument,  ///< a beam index outside [0, num_beams) or a bad scale; nothing was scanned
};

class Simulator {
 public:
  using Pending = std::array<double, Vehicle::kMaxSteerDelay>;

  /// Copies the grid and centerline (nullptr: no progress or lap counting). Cars start at the
  /// origin with zero state; reset them before stepping. Car k's noise generator is seeded from
  /// (seed, k). Throws std::invalid_argument for a bad config or num_cars < 1.
  Simulator(const OccupancyGrid& grid, const Centerline* centerline, const SimulatorConfig& config,
            int num_cars = 1, std::uint64_t seed = 0);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  int num_cars() const noexcept { return static_cast<int>(cars_.size()); }
  const SimulatorConfig& config() const noexcept { return config_; }
  const OccupancyGrid& grid() const noexcept { return grid_; }
  const Centerline* centerline() const noexcept { return centerline_ ? &*centerline_ : nullptr; }
  const Lidar& lidar() const noexcept { return lidar_; }
  const FootprintCollision& footprint() const noexcept { return footprint_; }

  /// Starts a new episode for `car`: sets the state and the FIFO, clears its status, projects the
  /// pose on the centerline (global search) and checks collision at the start pose.
  StepStatus reset(int car, const State& state, const Pending& pending) noexcept;
  StepStatus reset(int car, const State& state, double pending_steer = 0.0) noexcept;

  /// Overwrites the state and FIFO without starting a new episode (a hardware loop feeding the
  /// measured state back): time, laps and progress continue, the move counts as driving.
  StepStatus set_state(int car, const State& state, const Pending& pending) noexcept;

  /// Re-seeds car k's noise generator.
  StepStatus seed(int car, std::uint64_t seed) noexcept;

  /// Overwrites car k's bookkeeping (restoring a snapshot; the segment is re-found by a global
  /// projection when it is out of range).
  StepStatus set_status(int car, const CarStatus& status) noexcept;

  /// Car k's noise-generator state as text (std::mt19937_64 stream format), and back; restoring
  /// throws std::invalid_argument for text that is not such a state. Not for the hot path.
  std::string rng_state(int car) const;
  void set_rng_state(int car, const std::string& state);

  /// Advances every car by `substeps` physics steps holding its action: `actions` is num_cars×2
  /// row-major (steering [rad], speed [m/s]). After each physics step the collision rule runs and
  /// progress updates. With `full_scan_each_step` (or the TTC rule) the full scan is computed after
  /// every physics step and kept (see last_scan). Frozen cars (collided, freeze_on_collision) do
  /// not move. Cars are split over the worker threads. With `active` (num_cars flags), only cars
  /// whose flag is non-zero step (the others' actions are not read).
  StepStatus step(const double* actions, int substeps = 1, bool full_scan_each_step = false,
                  const std::uint8_t* active = nullptr) noexcept;

  /// Full scan of car k now, with its noise, into out[lidar().num_beams()].
  StepStatus scan(int car, double* out) noexcept;
  /// Beams `beams[0..n)` of car k now (indices into the full pattern), with noise, into out[n].
  StepStatus scan_beams(int car, const int* beams, int n, double* out) noexcept;
  /// Observation of every car: beams `beams[0..n)`, range / range_scale, clipped to [0, 1] when
  /// `clip`, into out[num_cars × n] (a row per car). Cars are scanned in parallel.
  StepStatus observe(const int* beams, int n, double range_scale, bool clip, float* out) noexcept;

  /// The full scan kept by the latest step (noise included); valid after a step that scanned.
  const double* last_scan(int car) const noexcept {
    return scans_.data() + static_cast<std::size_t>(car) * lidar_.num_beams();
  }
  const Vehicle& vehicle(int car) const noexcept { return cars_[car].vehicle; }
  const CarStatus& status(int car) const noexcept { return cars_[car].status; }

 private:
  struct Car {
    Vehicle vehicle;
    CarStatus status;
    std::mt19937_64 rng;
    std::normal_distribution<double> noise{0.0, 1.0};
  };
  class Workers;

  void step_cars(int begin, int end, const double* actions, int substeps, bool scan, const std::uint8_t* active) noexcept;
  void observe_cars(int begin, int end, const int* beams, int n, double range_scale, bool clip, float* out) noexcept;
  void physics_step(int car, double steer, double speed, bool scan) noexcept;
  bool check_collision(int car) noexcept;
  void project(int car, bool global) noexcept;
  void add_noise(Car& c, double* r, int n) noexcept;

  SimulatorConfig config_;
  OccupancyGrid grid_;
  std::optional<Centerline> centerline_;
  Lidar lidar_;
  FootprintCollision footprint_;
  TtcCollision ttc_;
  std::vector<Car> cars_;
  std::vector<double> scans_;  // num_cars × num_beams
  std::unique_ptr<Workers> workers_;
};

}  // namespace supsafe
