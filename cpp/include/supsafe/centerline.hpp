#pragma once
/// A closed centerline (track reference line): arc length, projection, and point lookup.

#include <vector>
#include <Eigen/Core>

namespace supsafe {

/// Projection of a point onto the centerline.
struct CenterlineProjection {
  double s = 0.0;         ///< arc length of the foot point, in [0, length) [m]
  double lateral = 0.0;   ///< signed distance, positive to the left of the driving direction [m]
  int segment = 0;        ///< index of the segment holding the foot point
};

/// Closed polyline through the points, driving direction = point order; the last point joins the
/// first. Construction throws std::invalid_argument for fewer than 3 points, non-finite values or
/// zero-length segments; queries are noexcept and allocation-free.
class Centerline {
 public:
  /// `points` is N×2 (x, y) [m]; optional per-point half-widths (right, left) [m], N×2 or empty.
  explicit Centerline(const Eigen::MatrixX2d& points, const Eigen::MatrixX2d& half_widths = {});

  int size() const noexcept { return static_cast<int>(points_.rows()); }
  double length() const noexcept { return length_; }
  const Eigen::MatrixX2d& points() const noexcept { return points_; }
  const Eigen::MatrixX2d& half_widths() const noexcept { return half_widths_; }
  /// Cumulative arc length at each point (0 at point 0), size N.
  const Eigen::VectorXd& arc_lengths() const noexcept { return s_; }

  /// Nearest point over all segments (global search).
  CenterlineProjection project(const Eigen::Vector2d& p) const noexcept;
  /// Nearest point searching only `window` segments either side of `hint_segment` (O(window)).
  CenterlineProjection project_local(const Eigen::Vector2d& p, int hint_segment, int window) const noexcept;
  /// Point at arc length s (wrapped into [0, length)).
  Eigen::Vector2d point_at(double s) const noexcept;
  /// Unit tangent angle (driving direction) at arc length s [rad].
  double heading_at(double s) const noexcept;
  /// Forward arc-length distance from s0 to s1 in [0, length).
  double forward_distance(double s0, double s1) const noexcept;

 private:
  Eigen::MatrixX2d points_;
  Eigen::MatrixX2d half_widths_;
  Eigen::VectorXd s_;
  double length_ = 0.0;
};

}  // namespace supsafe
