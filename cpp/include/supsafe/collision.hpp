#pragma once
/// Collision tests of a car against a track map: the car's rectangular footprint against the
/// occupancy grid (the honest default) and f1tenth_gym's time-to-collision rule on a scan (parity).

#include <cstdint>
#include <vector>

#include "supsafe/grid.hpp"
#include "supsafe/lidar.hpp"

namespace supsafe {

/// Which test the simulator applies after every physics step.
enum class CollisionRule {
  Footprint,  ///< the car's rectangle overlaps an occupied or off-grid cell
  TTC,        ///< f1tenth_gym: some beam's time to collision with the car's box is in [0, threshold)
  Off,        ///< never collide (free driving, debugging)
};

/// Exact rectangle-versus-cells overlap test. The rectangle is centred on (x, y) and oriented by
/// yaw; it collides when it overlaps (with positive area) any occupied cell, or leaves the grid.
/// A distance-field early-out makes the common far-from-walls case O(1).
class FootprintCollision {
 public:
  /// `length`, `width` of the body [m], grown by `margin` on every side. Throws
  /// std::invalid_argument for non-finite or non-positive sizes or a margin making them so.
  FootprintCollision(const OccupancyGrid& grid, double length, double width, double margin = 0.0);

  /// True when the footprint at (x, y, yaw) touches an occupied cell or leaves the grid; true for
  /// non-finite poses.
  bool collides(double x, double y, double yaw) const noexcept;

  double length() const noexcept { return 2.0 * hl_; }
  double width() const noexcept { return 2.0 * hw_; }

 private:
  int nx_, ny_;
  double res_, ox_, oy_, cos_o_, sin_o_, origin_yaw_;
  double hl_, hw_, clear_;  // half sizes [m]; distance-field value above which nothing can touch
  std::vector<std::uint8_t> free_;
  std::vector<float> edt_;
};

/// f1tenth_gym's instantaneous time-to-collision test: for beam i at angle a_i (relative to the
/// heading), ttc_i = (range_i - d_i) / (v cos a_i), where d_i is the distance from the car's centre to
/// its box along the beam; a collision is any 0 <= ttc_i < threshold (v != 0). f1tenth_gym's box has
/// half-width width/2 and half-length (lf + lr)/2 — shorter than the body — which the recordings
/// need (with length/2 the aut_const_RK4 flag comes 6 steps early).
class TtcCollision {
 public:
  /// Throws std::invalid_argument for non-finite or non-positive sizes or threshold.
  TtcCollision(const LidarParams& lidar, double half_width, double half_length, double threshold = 0.005);

  /// `scan` holds `num_beams()` ranges in the lidar's beam order; `speed` is the car's v [m/s].
  bool collides(const double* scan, double speed) const noexcept;

  int num_beams() const noexcept { return static_cast<int>(cos_.size()); }
  /// Distance from the centre to the box edge along beam i [m].
  double box_distance(int i) const noexcept { return box_[i]; }

 private:
  double threshold_;
  std::vector<double> cos_, box_;
};

}  // namespace supsafe
