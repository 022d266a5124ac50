#pragma once
/// Pure pursuit on a closed centerline: the supervisor's first fallback.

#include "supsafe/centerline.hpp"

namespace supsafe {

struct PurePursuitParams {
  double lookahead = 1.5;   ///< distance along the centerline to the target point [m]
  double wheelbase = 0.33;  ///< [m]
  double max_steer = 0.4;   ///< steering is clipped to ±max_steer [rad]
  /// Segments searched either side of the last foot point before a global search [-].
  int search_window = 20;

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Steering toward the centerline point `lookahead` metres ahead of the car's foot point:
/// δ = atan(2 L sin α / d), α the bearing of the target in the car frame, d its distance.
/// `steer` is noexcept and allocation-free; it caches the last foot point to search locally, so
/// one instance serves one car (copy it for another).
class PurePursuit {
 public:
  PurePursuit(Centerline centerline, const PurePursuitParams& params = {});

  /// Steering command [rad] for pose (x, y, yaw); 0 for a non-finite pose.
  double steer(double x, double y, double yaw) const noexcept;
  /// Forget the cached foot point: the next call searches the whole centerline (after a jump).
  void reset() noexcept { hint_segment_ = -1; }

  const Centerline& centerline() const noexcept { return centerline_; }
  const PurePursuitParams& params() const noexcept { return params_; }

 private:
  Centerline centerline_;
  PurePursuitParams params_;
  mutable int hint_segment_ = -1;
};

}  // namespace supsafe
