#pragma once
/// Occupancy grid of a track map with its world frame and Euclidean distance transform.

#include <cstdint>
#include <vector>
#include <Eigen/Core>

namespace supsafe {

/// Pose of cell (0, 0)'s lower-left corner in the world, as in a map_server yaml `origin`.
struct GridOrigin {
  double x = 0.0;    ///< [m]
  double y = 0.0;    ///< [m]
  double yaw = 0.0;  ///< [rad]
};

/// Cells are indexed (i, j): i along the map's x axis (image column), j along its y axis, j = 0 at
/// the origin (the *bottom* image row: loaders flip the image). Storage is j-major: index j*nx + i.
class OccupancyGrid {
 public:
  /// `free_cells[j*nx + i]` != 0 where drivable. Throws std::invalid_argument for empty sizes, a
  /// size mismatch, a resolution that is not finite and > 0, or a non-finite origin.
  OccupancyGrid(int nx, int ny, double resolution, GridOrigin origin,
                std::vector<std::uint8_t> free_cells);

  int nx() const noexcept { return nx_; }
  int ny() const noexcept { return ny_; }
  double resolution() const noexcept { return resolution_; }
  const GridOrigin& origin() const noexcept { return origin_; }

  /// False outside the grid.
  bool is_free(int i, int j) const noexcept;
  bool in_bounds(int i, int j) const noexcept { return i >= 0 && j >= 0 && i < nx_ && j < ny_; }

  /// World point -> map frame (rotated and translated by the origin), metres.
  Eigen::Vector2d world_to_map(double x, double y) const noexcept;
  Eigen::Vector2d map_to_world(double mx, double my) const noexcept;
  /// World point -> containing cell; false (i, j untouched) when off the grid or not finite.
  bool world_to_cell(double x, double y, int& i, int& j) const noexcept;
  /// Centre of cell (i, j) in the world frame.
  Eigen::Vector2d cell_center(int i, int j) const noexcept;

  /// Distance [m] from each cell centre to the nearest occupied cell centre (exact EDT; cells
  /// beyond the border are *not* treated as occupied, matching scipy/f1tenth_gym). Same layout.
  const std::vector<float>& distance_field() const noexcept { return edt_; }
  /// Distance-field value of the cell containing (x, y); 0 off the grid.
  double distance(double x, double y) const noexcept;

  /// 64-bit FNV-1a hash of sizes, resolution, origin and occupancy: identifies the map in files.
  std::uint64_t hash() const noexcept { return hash_; }
  const std::vector<std::uint8_t>& free_cells() const noexcept { return free_; }

 private:
  int nx_, ny_;
  double resolution_;
  GridOrigin origin_;
  double cos_yaw_, sin_yaw_;
  std::vector<std::uint8_t> free_;
  std::vector<float> edt_;
  std::uint64_t hash_;
};

/// Exact squared Euclidean distance transform (Felzenszwalb–Huttenlocher), in cells², of a j-major
/// nx×ny grid: for each cell, squared distance to the nearest cell where `feature` != 0. Cells with
/// no feature anywhere get +inf.
std::vector<float> squared_distance_transform(int nx, int ny, const std::vector<std::uint8_t>& feature);

}  // namespace supsafe
