#pragma once
/// Viability kernel of a track (after Liniger & Lygeros 2017): the set of discretised states from
/// which the car can be kept collision-free forever by choosing one of a few steering modes.
///
/// ## State space
/// A kernel state is (i, j, h, s): cell (i, j) of a grid at `cells_per_metre` in the *map frame*
/// (cell (0, 0)'s lower-left corner at the map origin, i along the map's x axis), heading bin h
/// (centred on h·2π/headings in the map frame, i.e. world yaw − origin yaw), and — robust profile
/// only — steering bin s (bins centred on the modes, edges halfway between them, outer edges at the
/// vehicle's steering limits; see KernelParams::steer_bin). The paper profile has one steering bin.
///
/// ## Construction
/// K⁰ = drivable states; K^{i+1} = {x ∈ K^i : for every sub-cell u of x there is a mode m such that
/// every endpoint successor of (x, u, m) is in K^i and every intermediate footprint check of
/// (x, u, m) is in the footprint set (K⁰ itself unless check_heading_factor > 1)}, iterated to the greatest fixed point (unique: any sweep order gives the same
/// set, bit for bit). Off the grid is unsafe. Sub-cells (robust) split the heading and steering bins:
/// the supervisor knows the car's true state, so the mode may differ between parts of a bin — one
/// mode for a whole bin would make the kernel forget, every step, where in the bin the car is, and
/// that error accumulates into an empty kernel on these tracks.
///
/// ## The robust guarantee (what the supervisor's check and the audit both assume)
/// A continuous car state is *covered by* kernel state (i, j, h, s) when
///  1. its position lies in cell (i, j) and its yaw (minus the map origin's yaw) in heading bin h;
///  2. its steering angle δ lies in steering bin s;
///  3. its speed is exactly `speed`;
///  4. its yaw rate and slip are those of a car that has been driving at `speed` with its steering
///     moving within the actuator's rate limit (the table covers settled steering and steering that
///     ramped into δ at up to sv_max; the audit samples random ramp-and-hold histories);
///  5. the steering FIFO holds *any* commands (the next `steer_delay_steps` applied commands are
///     unknown — the supervisor need not know what it sent).
/// If (i, j, h, s) ∈ K then for every covered state there is a mode m — bit m of safe_modes() —
/// such that commanding (mode_steer(m), speed) for `transition_time` through the real vehicle
/// model (supsafe::integrate, `integrator`, `dt`, FIFO delay and bang-bang rate limit) keeps the
/// car's rectangle (length × width, centred on (x, y) like f1tenth_gym) plus `margin` free of
/// occupied map cells and inside the map at every checked physics step (all of them with the default
/// intermediate_points = steps − 1), and ends in a state covered by some kernel state in K. Items
/// 3–5 hold again at that end state, so the argument repeats forever.
///
/// So a sound run-time check of any action a (not only a mode) from the car's real state is: roll
/// a forward for one transition with the real model and FIFO, require drivable() (or an exact
/// footprint test) after every physics step, and is_safe(x, y, yaw, steer) at the end.
///
/// The robust transition (0.3 s) is longer than a 10 Hz planner period, so a state reached after
/// one period of a checked action is in general *not* in the kernel. A supervisor deciding every
/// period must therefore keep the continuation it verified — e.g. check "a for one period, then some
/// mode m for a full transition" (roll a for 0.1 s, then m for 0.3 s, footprint at every step, the
/// end in the kernel) and, when the next agent action fails, fall back to that stored m — rather
/// than re-checking from a mid-transition state, where nothing may pass and only a stop is left.
///
/// How it is established: a cell's x/y extent is handled exactly (translation invariance); the
/// FIFO is enumerated exactly (a bang-bang actuator only sees the sign of command − steering); the
/// heading bin, the steering bin and the histories are sampled and every reached box is inflated by
/// the distance between neighbouring samples; the steering bin also on both sides of each switch of
/// the bang-bang actuator's step pattern, where the outcome jumps (no inflation is taken across one).
/// The footprint test (K⁰) covers the rectangle by disks
/// and bounds the distance field conservatively over the cell and heading bin. This is a careful
/// over-approximation, not a proof: audit_kernel() measures it.
///
/// ## The paper profile
/// Covered means item 1 only: the authors assume the steering *is* the mode and the car a kinematic
/// bicycle, and check only the cell centre's endpoint. That is not a guarantee for the real car; the
/// audit reports how often it fails.
///
/// Lookups are noexcept, allocation-free and O(1) (safe_modes is O(modes × items per entry)).

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "supsafe/grid.hpp"
#include "supsafe/kernel_params.hpp"
#include "supsafe/detail/kernel_layout.hpp"
#include "supsafe/detail/successor_table.hpp"

namespace supsafe {

namespace detail {
struct KernelStorage;
}  // namespace detail

/// A discrete kernel state: cell (i, j) of the full kernel grid, heading bin h, actuator bin s
/// (the steering bin, and with speed modes the speed bin: KernelParams::actuator_bin); u is the
/// sub-cell of the continuous state inside its bins (KernelParams::sub_cell).
struct KernelCell {
  int i = 0, j = 0, h = 0, s = 0, u = 0;
};

/// What a build measured.
struct KernelStats {
  /// Sweeps to the fixed point (the last one removes nothing). Sweeps update in place, so with
  /// several threads the count can vary by one between builds; the kernel itself never does.
  int iterations = 0;
  std::uint64_t states = 0;            ///< nx · ny · headings · actuator bins
  std::uint64_t drivable_states = 0;   ///< |K⁰| counted over actuator bins too
  std::uint64_t free_states = 0;       ///< states whose cell centre is on a free map cell (common denominator)
  std::uint64_t safe_states = 0;       ///< |K|
  double table_seconds = 0.0;          ///< successor table generation
  double drivable_seconds = 0.0;       ///< K⁰ (footprint test)
  double fixed_point_seconds = 0.0;    ///< the iteration
  double build_seconds = 0.0;          ///< all of it (wall clock)
  /// |K| / |K⁰| (0 for an empty K⁰).
  double safe_fraction() const noexcept {
    return drivable_states ? static_cast<double>(safe_states) / static_cast<double>(drivable_states) : 0.0;
  }
};

/// Called after each sweep with the sweep number (1-based) and the number of states it removed.
/// An exception thrown here abandons the build and propagates out of build().
using KernelProgress = std::function<void(int iteration, std::int64_t removed)>;

class ViabilityKernel {
 public:
  /// Builds the kernel of `map` (copies what it needs: the kernel does not keep the map).
  /// `threads` <= 0 uses the hardware concurrency. Throws std::invalid_argument for bad params.
  /// A map with no drivable state gives an empty kernel (stats().safe_states == 0), not an error.
  /// `table_cache`: a folder for the successor-table cache ("" : none). A speed kernel's table
  /// takes tens of seconds to generate and is the same for every map; with a cache folder it is
  /// generated once per parameter set and build of this library, then read back (in build, load
  /// and read). Only tables this very build wrote for exactly these parameters are read; a
  /// missing, damaged or unwritable cache just means generating the table.
  static ViabilityKernel build(const OccupancyGrid& map, const KernelParams& params, int threads = 0,
                               const KernelProgress& progress = {}, const std::string& table_cache = {});

  /// Loads a file written by save(). Throws std::runtime_error naming the problem: unreadable,
  /// not a kernel file, another format version, truncated, corrupt (checksum), built for another
  /// map (hash or size differs from `expected_map`), or — in the second form — other parameters.
  /// The successor table is regenerated (or read from `table_cache`, as in build) and must be the
  /// one the file was built with.
  static ViabilityKernel load(const std::string& path, const OccupancyGrid& expected_map,
                              const std::string& table_cache = {});
  static ViabilityKernel load(const std::string& path, const OccupancyGrid& expected_map,
                              const KernelParams& expected_params, const std::string& table_cache = {});
  /// Reads a kernel file with the same checks but without knowing its map: for inspection and
  /// export only (the map hash is in the file; a supervisor must use load() with its map).
  static ViabilityKernel read(const std::string& path, const std::string& table_cache = {});
  /// Writes the kernel (little-endian, fixed layout; see kernel_io.cpp). Throws std::runtime_error.
  void save(const std::string& path) const;

  // ---- lookups (noexcept, allocation-free, O(1)) ----------------------------------------------
  /// World pose + actual steering angle and speed -> kernel state; false off the grid, outside the
  /// steering range (robust), outside the speed bins (speed modes) or for non-finite input. The
  /// paper profile ignores `steer`; a constant-speed kernel ignores `speed` (the guarantee assumes
  /// the kernel speed). Without `speed`: the kernel's top speed.
  bool locate(double x, double y, double yaw, double steer, double speed, KernelCell& out) const noexcept;
  bool locate(double x, double y, double yaw, double steer, KernelCell& out) const noexcept;
  /// Is the state covering this car state in the kernel (see the guarantee above)?
  bool is_safe(double x, double y, double yaw, double steer, double speed) const noexcept;
  bool is_safe(double x, double y, double yaw, double steer) const noexcept;
  /// Without the steering: true only when the pose is safe for *every* steering bin (robust) at the
  /// top speed bin, so the answer holds whatever the steering; the paper profile has one bin.
  bool is_safe(double x, double y, double yaw) const noexcept;
  bool is_safe_cell(int i, int j, int h, int s) const noexcept;
  /// True when (i, j, h) is safe for every steering bin of the top speed bin.
  bool is_safe_cell(int i, int j, int h) const noexcept;
  /// Bit m set when mode m's endpoint successors of the covering state's sub-cell are all in the
  /// kernel and its footprint checks all drivable: modes the guarantee allows. 0 when not covered.
  std::uint64_t safe_modes(double x, double y, double yaw, double steer, double speed) const noexcept;
  std::uint64_t safe_modes(double x, double y, double yaw, double steer) const noexcept;
  /// Modes safe for every steering bin and steering split of the pose at the top speed bin
  /// (robust) — usable whatever the steering (often none: different steering may need different modes).
  std::uint64_t safe_modes(double x, double y, double yaw) const noexcept;
  std::uint64_t safe_modes_cell(const KernelCell& cell) const noexcept;
  /// Bit m of safe_modes_cell alone (stops at the first failing item: a failing mode is cheap).
  bool mode_safe_cell(const KernelCell& cell, int m) const noexcept;
  /// K⁰ membership of the pose: robust — the rectangle + margin is collision-free for every pose in
  /// its cell and heading bin; paper — the cell centre is at least `margin` from the walls.
  bool drivable(double x, double y, double yaw) const noexcept;
  bool drivable_cell(int i, int j, int h) const noexcept;

  /// Mode m's steering command, and its speed command from speed bin b (constant speed: the kernel's).
  double mode_steer(int m) const noexcept { return params_.mode_steer(m); }
  double mode_speed(int m, int b) const noexcept { return params_.mode_speed(m, b); }
  int steer_bin(double steer) const noexcept { return params_.steer_bin(steer); }
  int speed_bin(double speed) const noexcept { return params_.speed_bin(speed); }

  // ---- accessors -------------------------------------------------------------------------------
  const KernelParams& params() const noexcept { return params_; }
  int nx() const noexcept { return layout_.nx; }
  int ny() const noexcept { return layout_.ny; }
  int headings() const noexcept { return params_.headings; }
  int steer_bins() const noexcept { return params_.steer_bins(); }
  int speed_bins() const noexcept { return params_.speed_bins(); }
  /// Bins per heading (steering × speed): the kernel's classes are headings × actuator_bins.
  int actuator_bins() const noexcept { return bins_; }
  /// Number of modes (steering levels, or (steering, speed) pairs with speed modes).
  int modes() const noexcept { return params_.mode_count(); }
  double cell_size() const noexcept { return params_.cell_size(); }
  /// The map origin (the kernel grid's frame).
  const GridOrigin& origin() const noexcept { return origin_; }
  std::uint64_t map_hash() const noexcept { return map_hash_; }
  int map_nx() const noexcept { return map_nx_; }
  int map_ny() const noexcept { return map_ny_; }
  double map_resolution() const noexcept { return map_resolution_; }
  const KernelStats& stats() const noexcept { return stats_; }
  bool empty() const noexcept { return stats_.safe_states == 0; }
  /// World frame: centre of heading bin h [rad] (map-frame centre + origin yaw).
  double heading_center(int h) const noexcept;

 private:
  friend struct KernelBuilder;
  friend struct KernelFile;
  friend struct detail::KernelStorage;  // the storage, for the file format, audit, exports and tests
  ViabilityKernel() = default;

  /// The footprint-check set K⁰_f (stored separately only when its heading bins are finer).
  const std::vector<std::uint64_t>& footprint_bits() const noexcept {
    return footprint_.empty() ? drivable_ : footprint_;
  }

  bool bit(const std::vector<std::uint64_t>& bits, int c, int i, int j) const noexcept;
  /// Whether bits (i .. i + n - 1, j) of class c are all set (false where any is off the grid).
  bool run_set(const std::vector<std::uint64_t>& bits, int c, int i, int j, int n) const noexcept;
  bool locate_pose(double x, double y, double yaw, int& i, int& j, int& h) const noexcept;
  /// Sets what follows from params_ (build and load).
  void cache_modes() noexcept { bins_ = params_.actuator_bins(); }

  KernelParams params_{};
  int bins_ = 1;
  detail::KernelLayout layout_{};
  detail::SuccessorTable table_{};
  std::vector<std::uint64_t> safe_;      // classes = headings · actuator bins
  std::vector<std::uint64_t> drivable_;  // classes = headings
  std::vector<std::uint64_t> footprint_; // classes = check headings
  GridOrigin origin_{};
  double cos_o_ = 1.0, sin_o_ = 0.0;
  std::uint64_t map_hash_ = 0;
  int map_nx_ = 0, map_ny_ = 0;
  double map_resolution_ = 0.0;
  KernelStats stats_{};
};

}  // namespace supsafe
