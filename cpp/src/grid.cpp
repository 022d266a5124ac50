#include "supsafe/grid.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "supsafe/detail/fnv1a.hpp"

namespace supsafe {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// 1-D squared distance transform of a sampled function f (Felzenszwalb & Huttenlocher 2012):
/// d[q] = min_p (q - p)^2 + f[p], via the lower envelope of the parabolas rooted at each p.
/// f[p] = +inf marks "no feature". v (size n) and z (size n + 1) are caller-provided scratch.
void dt_1d(const double* f, double* d, int n, int* v, double* z) {
  int k = -1;  // index of the rightmost parabola in the envelope
  for (int q = 0; q < n; ++q) {
    if (f[q] == kInf) continue;  // an infinite parabola never joins the envelope
    double s = -kInf;
    while (k >= 0) {
      const int p = v[k];
      // Abscissa where parabola q overtakes parabola p.
      s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s > z[k]) break;
      --k;
    }
    ++k;
    v[k] = q;
    z[k] = (k == 0) ? -kInf : s;
    z[k + 1] = kInf;
  }
  if (k < 0) {  // no finite sample: everything stays at +inf
    for (int q = 0; q < n; ++q) d[q] = kInf;
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const double dq = double(q) - v[j];
    d[q] = dq * dq + f[v[j]];
  }
}

// FNV-1a 64-bit, fed explicit little-endian bytes so the hash is the same on every platform.
using detail::kFnvOffset;
using detail::kFnvPrime;

void fnv_byte(std::uint64_t& h, std::uint8_t b) noexcept {
  h ^= b;
  h *= kFnvPrime;
}
void fnv_u64(std::uint64_t& h, std::uint64_t v, int nbytes) noexcept {
  for (int b = 0; b < nbytes; ++b) fnv_byte(h, static_cast<std::uint8_t>(v >> (8 * b)));
}
void fnv_double(std::uint64_t& h, double x) noexcept {
  std::uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  fnv_u64(h, bits, 8);
}

std::string num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

}  // namespace

std::vector<float> squared_distance_transform(int nx, int ny, const std::vector<std::uint8_t>& feature) {
  if (nx <= 0 || ny <= 0) throw std::invalid_argument("supsafe: squared_distance_transform needs nx, ny > 0");
  const std::size_t n = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny);
  if (feature.size() != n) {
    throw std::invalid_argument("supsafe: squared_distance_transform: feature has " +
                                std::to_string(feature.size()) + " cells, expected nx*ny = " +
                                std::to_string(n));
  }
  // Work in double: squared distances are integers, exact in double for any realistic grid.
  std::vector<double> g(n);
  const int m = std::max(nx, ny);
  std::vector<double> f(m), d(m), z(m + 1);
  std::vector<int> v(m);

  // Pass 1: along i (x) inside each row j.
  for (int j = 0; j < ny; ++j) {
    const std::size_t row = static_cast<std::size_t>(j) * nx;
    for (int i = 0; i < nx; ++i) f[i] = feature[row + i] ? 0.0 : kInf;
    dt_1d(f.data(), d.data(), nx, v.data(), z.data());
    for (int i = 0; i < nx; ++i) g[row + i] = d[i];
  }
  // Pass 2: along j (y) in each column i, on the row results.
  std::vector<float> out(n);
  for (int i = 0; i < nx; ++i) {
    for (int j = 0; j < ny; ++j) f[j] = g[static_cast<std::size_t>(j) * nx + i];
    dt_1d(f.data(), d.data(), ny, v.data(), z.data());
    for (int j = 0; j < ny; ++j) out[static_cast<std::size_t>(j) * nx + i] = static_cast<float>(d[j]);
  }
  return out;
}

OccupancyGrid::OccupancyGrid(int nx, int ny, double resolution, GridOrigin origin,
                             std::vector<std::uint8_t> free_cells)
    : nx_(nx), ny_(ny), resolution_(resolution), origin_(origin), free_(std::move(free_cells)) {
  if (nx <= 0 || ny <= 0) {
    throw std::invalid_argument("supsafe: OccupancyGrid needs nx > 0 and ny > 0, got " +
                                std::to_string(nx) + " x " + std::to_string(ny));
  }
  const std::size_t n = static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny);
  if (free_.size() != n) {
    throw std::invalid_argument("supsafe: OccupancyGrid: free_cells has " + std::to_string(free_.size()) +
                                " entries, expected nx*ny = " + std::to_string(n));
  }
  if (!std::isfinite(resolution) || resolution <= 0.0) {
    throw std::invalid_argument("supsafe: OccupancyGrid: resolution must be finite and > 0, got " +
                                num(resolution));
  }
  if (!std::isfinite(origin.x) || !std::isfinite(origin.y) || !std::isfinite(origin.yaw)) {
    throw std::invalid_argument("supsafe: OccupancyGrid: origin (x, y, yaw) must be finite");
  }
  // Normalise to 0/1 so equal maps hash equally whatever non-zero value marked "free".
  for (auto& c : free_) c = c ? 1 : 0;
  cos_yaw_ = std::cos(origin.yaw);
  sin_yaw_ = std::sin(origin.yaw);

  // Distance to the nearest occupied cell: the features are the occupied cells.
  std::vector<std::uint8_t> occupied(n);
  for (std::size_t k = 0; k < n; ++k) occupied[k] = free_[k] ? 0 : 1;
  edt_ = squared_distance_transform(nx, ny, occupied);
  for (auto& e : edt_) e = static_cast<float>(resolution * std::sqrt(static_cast<double>(e)));

  std::uint64_t h = kFnvOffset;
  fnv_u64(h, static_cast<std::uint32_t>(nx), 4);
  fnv_u64(h, static_cast<std::uint32_t>(ny), 4);
  fnv_double(h, resolution);
  fnv_double(h, origin.x);
  fnv_double(h, origin.y);
  fnv_double(h, origin.yaw);
  for (auto c : free_) fnv_byte(h, c);
  hash_ = h;
}

bool OccupancyGrid::is_free(int i, int j) const noexcept {
  return in_bounds(i, j) && free_[static_cast<std::size_t>(j) * nx_ + i] != 0;
}

Eigen::Vector2d OccupancyGrid::world_to_map(double x, double y) const noexcept {
  const double dx = x - origin_.x, dy = y - origin_.y;
  // Rotate the world offset by -yaw into the map frame.
  return {cos_yaw_ * dx + sin_yaw_ * dy, -sin_yaw_ * dx + cos_yaw_ * dy};
}

Eigen::Vector2d OccupancyGrid::map_to_world(double mx, double my) const noexcept {
  return {origin_.x + cos_yaw_ * mx - sin_yaw_ * my, origin_.y + sin_yaw_ * mx + cos_yaw_ * my};
}

bool OccupancyGrid::world_to_cell(double x, double y, int& i, int& j) const noexcept {
  const Eigen::Vector2d m = world_to_map(x, y);
  const double fi = std::floor(m.x() / resolution_);
  const double fj = std::floor(m.y() / resolution_);
  // Compare in double before converting: also rejects NaN/inf and values beyond int range.
  if (!(fi >= 0.0 && fi < nx_ && fj >= 0.0 && fj < ny_)) return false;
  i = static_cast<int>(fi);
  j = static_cast<int>(fj);
  return true;
}

Eigen::Vector2d OccupancyGrid::cell_center(int i, int j) const noexcept {
  return map_to_world((i + 0.5) * resolution_, (j + 0.5) * resolution_);
}

double OccupancyGrid::distance(double x, double y) const noexcept {
  int i, j;
  if (!world_to_cell(x, y, i, j)) return 0.0;
  return edt_[static_cast<std::size_t>(j) * nx_ + i];
}

}  // namespace supsafe
