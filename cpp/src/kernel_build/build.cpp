// ViabilityKernel::build: the successor table, K⁰ and the fixed point, in that order, timed. The
// parts and their tricks are listed in kernel_build.hpp.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

#include "kernel_build.hpp"
#include "../table_cache.hpp"

namespace supsafe {
namespace {

using kernel_build::Clock;
using kernel_build::seconds_since;

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  const unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(hc);
}

/// Kernel grid size covering `extent` metres at `cpm` cells per metre.
int cells_covering(double extent, double cpm) {
  const double n = std::ceil(extent * cpm - 1e-9);
  if (!(n >= 1.0) || n > 1e6) throw std::invalid_argument("supsafe: kernel grid would have " +
                                                          std::to_string(n) + " cells along an axis");
  return static_cast<int>(n);
}

}  // namespace

void KernelBuilder::run(const KernelProgress& progress, const std::string& table_cache) {
  const auto t0 = Clock::now();
  p.validate();
  k.params_ = p;
  k.cache_modes();
  k.origin_ = map.origin();
  k.cos_o_ = std::cos(k.origin_.yaw);
  k.sin_o_ = std::sin(k.origin_.yaw);
  k.map_hash_ = map.hash();
  k.map_nx_ = map.nx();
  k.map_ny_ = map.ny();
  k.map_resolution_ = map.resolution();
  k.layout_.nx = cells_covering(map.nx() * map.resolution(), p.cells_per_metre);
  k.layout_.ny = cells_covering(map.ny() * map.resolution(), p.cells_per_metre);

  k.table_ = detail::cached_table(p, threads, table_cache, false).table;
  k.stats_.table_seconds = seconds_since(t0);
  const auto t1 = Clock::now();
  kernel_build::compute_drivable(map, p, k.table_, threads, k.layout_, k.drivable_, k.footprint_);
  k.stats_.drivable_seconds = seconds_since(t1);
  const auto t2 = Clock::now();
  kernel_build::FixedPoint fp(p, k.layout_, k.table_, k.safe_, k.drivable_, k.footprint_bits(), threads);
  k.stats_.iterations = fp.run(progress);
  k.stats_.fixed_point_seconds = seconds_since(t2);
  k.stats_.build_seconds = seconds_since(t0);
  count();
}

void KernelBuilder::count() {
  const detail::KernelLayout& L = k.layout_;
  KernelStats& s = k.stats_;
  s.states = static_cast<std::uint64_t>(L.nx) * L.ny * p.headings * k.bins_;
  std::uint64_t d = 0, safe = 0;
  for (auto w : k.drivable_) d += static_cast<std::uint64_t>(detail::count_bits(w));
  for (auto w : k.safe_) safe += static_cast<std::uint64_t>(detail::count_bits(w));
  s.drivable_states = d * k.bins_;
  s.safe_states = safe;
  std::uint64_t free_cells = 0;
  for (int j = 0; j < L.ny; ++j)
    for (int i = 0; i < L.nx; ++i) {
      const int pi = static_cast<int>(std::floor((i + 0.5) * p.cell_size() / map.resolution()));
      const int pj = static_cast<int>(std::floor((j + 0.5) * p.cell_size() / map.resolution()));
      if (map.is_free(pi, pj)) ++free_cells;
    }
  s.free_states = free_cells * p.headings * k.bins_;
}

ViabilityKernel ViabilityKernel::build(const OccupancyGrid& map, const KernelParams& params, int threads,
                                       const KernelProgress& progress, const std::string& table_cache) {
  params.validate();
  ViabilityKernel k;
  KernelBuilder b(map, params, std::max(1, resolve_threads(threads)), k);
  b.run(progress, table_cache);
  return k;
}

}  // namespace supsafe
