// Viability kernel lookups: world pose -> kernel state -> bit. No allocation, no exceptions.
#include "supsafe/kernel.hpp"

#include <algorithm>
#include <cmath>

namespace supsafe {

void detail::KernelLayout::pad_for(const SuccessorTable& t) noexcept {
  words = (bw + 63) / 64;
  // A shifted read for offset di touches words w + floor(di / 64) and the one after.
  const int lo = t.min_di() >= 0 ? 0 : (-t.min_di() + 63) / 64;
  pad_left = std::max(1, lo);
  pad_right = std::max(1, t.max_di() / 64 + 1);
  pad_rows = t.max_abs_dj();
  stride = words + pad_left + pad_right;
  rows = bh + 2 * pad_rows;
}

double ViabilityKernel::heading_center(int h) const noexcept {
  return h * params_.heading_bin_width() + origin_.yaw;
}

bool ViabilityKernel::bit(const std::vector<std::uint64_t>& bits, int c, int i, int j) const noexcept {
  int li, lj;
  if (!layout_.local(i, j, li, lj)) return false;
  return (bits[layout_.word_index(c, lj, li >> 6)] >> (li & 63)) & 1u;
}

bool ViabilityKernel::run_set(const std::vector<std::uint64_t>& bits, int c, int i, int j, int n) const noexcept {
  int li, lj;
  if (!layout_.local(i, j, li, lj) || li + n > layout_.bw) return false;
  const std::uint64_t* row = bits.data() + layout_.word_index(c, lj, 0);
  for (int b = li, end = li + n; b < end;) {
    const int off = b & 63, take = std::min(64 - off, end - b);
    const std::uint64_t mask = (take == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << take) - 1) << off;
    if ((row[b >> 6] & mask) != mask) return false;
    b += take;
  }
  return true;
}

bool ViabilityKernel::locate_pose(double x, double y, double yaw, int& i, int& j, int& h) const noexcept {
  const double dx = x - origin_.x, dy = y - origin_.y;
  const double mx = cos_o_ * dx + sin_o_ * dy;
  const double my = -sin_o_ * dx + cos_o_ * dy;
  const double fi = std::floor(mx * params_.cells_per_metre);
  const double fj = std::floor(my * params_.cells_per_metre);
  // Compared as doubles first: rejects NaN/inf and values beyond int range.
  if (!(fi >= 0.0 && fj >= 0.0 && fi < layout_.nx && fj < layout_.ny)) return false;
  const int hb = params_.heading_bin(yaw - origin_.yaw);
  if (hb < 0) return false;
  i = static_cast<int>(fi);
  j = static_cast<int>(fj);
  h = hb;
  return true;
}

bool ViabilityKernel::locate(double x, double y, double yaw, double steer, double speed,
                             KernelCell& out) const noexcept {
  int i, j, h;
  if (!locate_pose(x, y, yaw, i, j, h)) return false;
  const int s = params_.steer_bin(steer);
  const int b = params_.speed_bin(speed);
  if (s < 0 || b < 0) return false;
  out = KernelCell{i, j, h, params_.actuator_bin(s, b), params_.sub_cell(yaw - origin_.yaw, h, steer, s)};
  return true;
}

bool ViabilityKernel::locate(double x, double y, double yaw, double steer, KernelCell& out) const noexcept {
  return locate(x, y, yaw, steer, params_.speed, out);
}

bool ViabilityKernel::is_safe_cell(int i, int j, int h, int s) const noexcept {
  if (h < 0 || h >= params_.headings || s < 0 || s >= bins_) return false;
  return bit(safe_, h * bins_ + s, i, j);
}

bool ViabilityKernel::is_safe_cell(int i, int j, int h) const noexcept {
  const int top = params_.speed_bins() - 1;
  for (int s = 0; s < params_.steer_bins(); ++s)
    if (!is_safe_cell(i, j, h, params_.actuator_bin(s, top))) return false;
  return true;
}

bool ViabilityKernel::is_safe(double x, double y, double yaw, double steer, double speed) const noexcept {
  KernelCell c;
  return locate(x, y, yaw, steer, speed, c) && is_safe_cell(c.i, c.j, c.h, c.s);
}

bool ViabilityKernel::is_safe(double x, double y, double yaw, double steer) const noexcept {
  return is_safe(x, y, yaw, steer, params_.speed);
}

bool ViabilityKernel::is_safe(double x, double y, double yaw) const noexcept {
  int i, j, h;
  return locate_pose(x, y, yaw, i, j, h) && is_safe_cell(i, j, h);
}

bool ViabilityKernel::drivable_cell(int i, int j, int h) const noexcept {
  if (h < 0 || h >= params_.headings) return false;
  return bit(drivable_, h, i, j);
}

bool ViabilityKernel::drivable(double x, double y, double yaw) const noexcept {
  int i, j, h;
  return locate_pose(x, y, yaw, i, j, h) && drivable_cell(i, j, h);
}

bool ViabilityKernel::mode_safe_cell(const KernelCell& c, int m) const noexcept {
  if (m < 0 || m >= table_.modes() || !is_safe_cell(c.i, c.j, c.h, c.s) || c.u < 0 || c.u >= table_.sub_cells() ||
      !table_.usable(c.s, m))
    return false;
  const int e = table_.entry(c.h, c.s, c.u, m);
  const detail::ActuatorRange& a = table_.endpoint_bins(e);
  for (auto it = table_.endpoints_begin(e); it != table_.endpoints_end(e); ++it)
    for (int v = a.v_lo; v <= a.v_hi; ++v)
      for (int s = a.s_lo; s <= a.s_hi; ++s)
        if (!run_set(safe_, it->h * bins_ + table_.actuator_bin(s, v), c.i + it->di, c.j + it->dj, it->n))
          return false;
  const std::vector<std::uint64_t>& footprint = footprint_bits();
  for (auto it = table_.checks_begin(e); it != table_.checks_end(e); ++it)
    if (!run_set(footprint, it->h, c.i + it->di, c.j + it->dj, it->n)) return false;
  return true;
}

std::uint64_t ViabilityKernel::safe_modes_cell(const KernelCell& c) const noexcept {
  std::uint64_t mask = 0;
  for (int m = 0; m < table_.modes(); ++m)
    if (mode_safe_cell(c, m)) mask |= std::uint64_t{1} << m;
  return mask;
}

std::uint64_t ViabilityKernel::safe_modes(double x, double y, double yaw, double steer,
                                          double speed) const noexcept {
  KernelCell c;
  return locate(x, y, yaw, steer, speed, c) ? safe_modes_cell(c) : 0u;
}

std::uint64_t ViabilityKernel::safe_modes(double x, double y, double yaw, double steer) const noexcept {
  return safe_modes(x, y, yaw, steer, params_.speed);
}

std::uint64_t ViabilityKernel::safe_modes(double x, double y, double yaw) const noexcept {
  int i, j, h;
  if (!locate_pose(x, y, yaw, i, j, h)) return 0;
  // The heading split is known from the yaw; the steering bin and split are not.
  const int nsplit = params_.profile == KernelProfile::Robust ? params_.steer_splits : 1;
  const int kh = params_.sub_cell(yaw - origin_.yaw, h, 0.0, 0) / nsplit;
  const int top = params_.speed_bins() - 1;
  std::uint64_t mask = ~std::uint64_t{0};
  for (int s = 0; s < params_.steer_bins(); ++s)
    for (int ks = 0; ks < nsplit; ++ks)
      mask &= safe_modes_cell(KernelCell{i, j, h, params_.actuator_bin(s, top), kh * nsplit + ks});
  return mask;
}

}  // namespace supsafe
