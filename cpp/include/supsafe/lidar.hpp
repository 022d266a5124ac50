#pragma once
/// Planar LiDAR simulated by ray marching ("sphere tracing") over a map's distance field, the way
/// f1tenth_gym's ScanSimulator2D does it, so scans match f1tenth_gym to float precision.

#include <cstdint>
#include <vector>

#include "supsafe/grid.hpp"

// An AVX2 ray-marching kernel, chosen at run time, where GCC/Clang target x86-64. Define
// SUPSAFE_LIDAR_AVX2=0 to build the portable kernel only.
#if !defined(SUPSAFE_LIDAR_AVX2)
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define SUPSAFE_LIDAR_AVX2 1
#else
#define SUPSAFE_LIDAR_AVX2 0
#endif
#endif

namespace supsafe {

/// Scan pattern and ray-marching settings. Defaults are f1tenth_gym's (noise off).
struct LidarParams {
  int num_beams = 1080;     ///< beams, evenly spaced over the field of view (both ends included)
  double fov = 4.7;         ///< field of view, centred on the car's heading [rad]
  double max_range = 30.0;  ///< ranges are clipped to this [m]
  double eps = 1e-4;        ///< a march stops where the distance field is <= eps [m]
  /// 0: exact beam angles. > 0: f1tenth_gym's quirk — beam directions are looked up in a table of
  /// `angle_table` entries over [0, 2π] (np.linspace with the endpoint, indices truncated), which
  /// moves each beam by up to 2π/angle_table. f1tenth_gym uses 2000; scan parity needs it.
  int angle_table = 0;
  double noise_std = 0.0;   ///< σ of additive Gaussian range noise [m] (f1tenth_gym: 0.01)

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Casts rays from a pose over a copy of the grid's distance field. The scan origin is the pose
/// given — the car's (x, y, yaw), with no LiDAR offset, as in f1tenth_gym 0.2.1 (its recordings
/// match to float precision). Off-grid points count as
/// distance 0 (a ray ends where it leaves the map; f1tenth_gym reads one corner cell there, which is
/// occupied in every shipped map). Immutable after construction, so one Lidar serves many threads.
class Lidar {
 public:
  /// Throws std::invalid_argument for bad parameters.
  explicit Lidar(const OccupancyGrid& grid, const LidarParams& params = {});

  const LidarParams& params() const noexcept { return params_; }
  int num_beams() const noexcept { return params_.num_beams; }
  /// Nominal angle of beam `b` relative to the heading [rad] (-fov/2 for beam 0).
  double beam_angle(int b) const noexcept;

  /// Whether scans run the AVX2 kernel (chosen at construction when the CPU has AVX2). Both
  /// kernels give bit-identical ranges; use_simd(false) forces the portable one (for tests and
  /// comparisons; not while another thread scans).
  bool simd() const noexcept { return simd_; }
  void use_simd(bool on) noexcept;

  /// Range [m] from world point (x, y) along the world-frame direction `angle` (exact angle).
  double range(double x, double y, double angle) const noexcept;

  /// All beams from pose (x, y, yaw) into `out[num_beams]`, noise-free.
  void scan(double x, double y, double yaw, double* out) const noexcept;

  /// Only beams `beams[0..n)` (each in [0, num_beams), not checked) into `out[n]`, noise-free —
  /// the planner needs 20 of the 1080, so this is what keeps an env step cheap.
  void scan_beams(double x, double y, double yaw, const int* beams, int n, double* out) const noexcept;

 private:
  static constexpr int kLanes = 16;       // rays marched together by the AVX2 kernel
  static constexpr int kScalarLanes = 8;  // ... and by the portable one
  struct Heading {
    double c = 1.0, s = 0.0;       // exact mode: heading direction (world frame)
    double t0 = 0.0, tstep = 0.0;  // table mode: index of beam 0 and index step per beam
  };
  double field_at(double x, double y) const noexcept;
  Heading heading(double yaw) const noexcept;
  void table_direction(double ti, double& c, double& s) const noexcept;
  void direction(const Heading& h, int beam, double& c, double& s) const noexcept;
  void march(double x0, double y0, double yaw, const int* beams, int n, double* out) const noexcept;
  void march_lanes(double x0, double y0, double d0, const double* c, const double* s, double* tot) const noexcept;
#if SUPSAFE_LIDAR_AVX2
  void march_lanes_avx2(double x0, double y0, double d0, const double* c, const double* s, double* tot) const noexcept;
#endif

  LidarParams params_;
  int nx_, ny_;
  double res_, ox_, oy_, cos_o_, sin_o_;
  double width_m_, height_m_;  // grid extent [m], compared against as f1tenth_gym does
  bool rotated_;               // origin yaw != 0
  bool simd_ = false;          // the CPU runs the AVX2 kernel
  std::vector<double> field_;  // distance to the nearest occupied cell centre [m], j-major
  std::vector<double> beam_cos_, beam_sin_;    // exact mode: per-beam offsets from the heading
  std::vector<double> table_cos_, table_sin_;  // table mode: world-frame directions of the table
};

}  // namespace supsafe
