#include "supsafe/collision.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace supsafe {
namespace {

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

}  // namespace

FootprintCollision::FootprintCollision(const OccupancyGrid& grid, double length, double width, double margin)
    : nx_(grid.nx()),
      ny_(grid.ny()),
      res_(grid.resolution()),
      ox_(grid.origin().x),
      oy_(grid.origin().y),
      cos_o_(std::cos(grid.origin().yaw)),
      sin_o_(std::sin(grid.origin().yaw)),
      origin_yaw_(grid.origin().yaw),
      free_(grid.free_cells()),
      edt_(grid.distance_field()) {
  if (!positive_finite(length) || !positive_finite(width) || !std::isfinite(margin)) {
    throw std::invalid_argument("supsafe: FootprintCollision: length and width must be finite and > 0, margin "
                                "finite; got length " + std::to_string(length) + ", width " +
                                std::to_string(width) + ", margin " + std::to_string(margin));
  }
  hl_ = 0.5 * length + margin;
  hw_ = 0.5 * width + margin;
  if (!(hl_ > 0.0 && hw_ > 0.0)) {
    throw std::invalid_argument("supsafe: FootprintCollision: margin " + std::to_string(margin) +
                                " leaves no footprint");
  }
  // The car's centre lies within res/√2 of its cell's centre, and every point of an occupied cell
  // within res/√2 of that cell's centre; the distance field is between centres. So a field value
  // above circumradius + res·√2 proves no occupied cell meets the rectangle.
  clear_ = std::hypot(hl_, hw_) + res_ * std::sqrt(2.0);
}

bool FootprintCollision::collides(double x, double y, double yaw) const noexcept {
  if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(yaw))) return true;
  // Map frame, cell units.
  const double dx = x - ox_, dy = y - oy_;
  const double cu = (dx * cos_o_ + dy * sin_o_) / res_, cv = (-dx * sin_o_ + dy * cos_o_) / res_;
  const double c = std::cos(yaw - origin_yaw_), s = std::sin(yaw - origin_yaw_);
  const double hl = hl_ / res_, hw = hw_ / res_;
  const double ex = hl * std::fabs(c) + hw * std::fabs(s);  // half extents of the bounding box
  const double ey = hl * std::fabs(s) + hw * std::fabs(c);
  // The rectangle is convex and the grid a rectangle: it leaves the grid iff its bounding box does.
  if (cu - ex < 0.0 || cv - ey < 0.0 || cu + ex > nx_ || cv + ey > ny_) return true;

  const int ci = std::min(static_cast<int>(cu), nx_ - 1), cj = std::min(static_cast<int>(cv), ny_ - 1);
  if (edt_[static_cast<std::size_t>(cj) * nx_ + ci] > clear_) return false;

  // Separating-axis test against each occupied cell of the bounding box. The box's own axes are
  // tested too so cells that only touch an edge (zero overlap area) do not count.
  const int i0 = static_cast<int>(std::floor(cu - ex)), i1 = std::min(static_cast<int>(std::floor(cu + ex)), nx_ - 1);
  const int j0 = static_cast<int>(std::floor(cv - ey)), j1 = std::min(static_cast<int>(std::floor(cv + ey)), ny_ - 1);
  const double half_cell_a = 0.5 * (std::fabs(c) + std::fabs(s));  // a unit cell's half-projection
  for (int j = std::max(j0, 0); j <= j1; ++j) {
    const double py = j + 0.5 - cv;
    if (!(std::fabs(py) < ey + 0.5)) continue;
    const std::uint8_t* row = free_.data() + static_cast<std::size_t>(j) * nx_;
    for (int i = std::max(i0, 0); i <= i1; ++i) {
      if (row[i]) continue;
      const double px = i + 0.5 - cu;
      if (!(std::fabs(px) < ex + 0.5)) continue;
      if (!(std::fabs(px * c + py * s) < hl + half_cell_a)) continue;   // along the car
      if (!(std::fabs(-px * s + py * c) < hw + half_cell_a)) continue;  // across the car
      return true;
    }
  }
  return false;
}

TtcCollision::TtcCollision(const LidarParams& lidar, double half_width, double half_length, double threshold)
    : threshold_(threshold) {
  lidar.validate();
  if (!positive_finite(half_width) || !positive_finite(half_length) || !positive_finite(threshold)) {
    throw std::invalid_argument("supsafe: TtcCollision: half_width, half_length and threshold must be finite and "
                                "> 0; got " + std::to_string(half_width) + ", " + std::to_string(half_length) +
                                ", " + std::to_string(threshold));
  }
  const int n = lidar.num_beams;
  cos_.resize(n);
  box_.resize(n);
  const double inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    // The beam angles of the TTC test are the nominal ones (f1tenth_gym does not use its angle
    // table here).
    const double a = n > 1 ? -0.5 * lidar.fov + i * (lidar.fov / (n - 1)) : 0.0;
    cos_[i] = std::cos(a);
    const double sa = std::fabs(std::sin(a)), ca = std::fabs(cos_[i]);
    box_[i] = std::min(sa > 0.0 ? half_width / sa : inf, ca > 0.0 ? half_length / ca : inf);
  }
}

bool TtcCollision::collides(const double* scan, double speed) const noexcept {
  if (speed == 0.0) return false;
  const int n = num_beams();
  for (int i = 0; i < n; ++i) {
    // Same expression and order as f1tenth_gym, including beams whose projected speed is negative:
    // a range inside the box seen while moving away also gives ttc >= 0.
    const double ttc = (scan[i] - box_[i]) / (speed * cos_[i]);
    if (ttc < threshold_ && ttc >= 0.0) return true;
  }
  return false;
}

}  // namespace supsafe
