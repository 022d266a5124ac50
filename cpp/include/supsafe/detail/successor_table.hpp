#pragma once
/// Implementation detail of the kernel (not part of the API; the kernel's file format and the
/// numpy reference test read it).
///
/// Successor table of a viability kernel. The dynamics are translation-invariant, so what a mode
/// does from a cell depends only on the heading bin and the actuator bin (steering bin and speed
/// bin, KernelParams::actuator_bin): the table lists, for each (heading bin h, actuator bin a,
/// sub-cell u, mode m), the cell offsets and bins that must be safe, as runs of cells along rows.
/// Sub-cells split the heading and steering bins (KernelParams::sub_cell); the paper profile has one.

#include <cstdint>
#include <vector>

#include "supsafe/kernel_params.hpp"

namespace supsafe::detail {

/// An endpoint successor: cell (i + di, j + dj), heading bin h, actuator bin s must be in the kernel.
struct KernelSuccessor {
  std::int16_t di, dj, h, s;
  bool operator==(const KernelSuccessor& o) const noexcept {
    return di == o.di && dj == o.dj && h == o.h && s == o.s;
  }
};

/// An intermediate footprint check: cell (i + di, j + dj) at *check* heading bin h must be in the
/// footprint set K⁰_f (robust: heading bins check_heading_factor times finer than the kernel's).
struct KernelFootprintCheck {
  std::int16_t di, dj, h;
  bool operator==(const KernelFootprintCheck& o) const noexcept { return di == o.di && dj == o.dj && h == o.h; }
};

/// Cells (i + di .. i + di + n - 1, j + dj) in heading bin h: a run of neighbouring cells along a
/// row, which the kernel stores as neighbouring bits (one word test). Endpoint runs are in kernel
/// heading bins, footprint-check runs in check heading bins.
struct CellRun {
  std::int16_t dj, h, di, n;
  bool operator==(const CellRun& o) const noexcept { return dj == o.dj && h == o.h && di == o.di && n == o.n; }
};

/// The actuator bins an entry's endpoint cells must be safe in: steering bins [s_lo, s_hi] of speed
/// bins [v_lo, v_hi] (every cell in every one of them: the successor's steering and speed ranges do
/// not depend on where in the cell it lands).
struct ActuatorRange {
  std::int16_t s_lo, s_hi, v_lo, v_hi;
  bool operator==(const ActuatorRange& o) const noexcept {
    return s_lo == o.s_lo && s_hi == o.s_hi && v_lo == o.v_lo && v_hi == o.v_hi;
  }
};

class SuccessorTable {
 public:
  SuccessorTable() = default;

  /// Rolls the transition model forward for every (h, s, m). Robust: over-approximates the set the
  /// whole cell extent can reach (see supsafe/kernel.hpp for the assumptions); paper: the cell centre only.
  /// `threads` <= 0 uses the hardware concurrency. Throws std::invalid_argument for bad params.
  static SuccessorTable generate(const KernelParams& params, int threads = 0);
  /// The same table by the obvious projection (every item one by one, sorted): the reference the
  /// tests hold generate() to, entry for entry. Slow on speed kernels; one thread.
  static SuccessorTable generate_reference(const KernelParams& params);

  int headings() const noexcept { return headings_; }
  /// Actuator bins per heading (steering bins × speed bins).
  int bins() const noexcept { return bins_; }
  int sub_cells() const noexcept { return sub_cells_; }
  int modes() const noexcept { return modes_; }
  int check_headings() const noexcept { return check_headings_; }
  int entries() const noexcept { return headings_ * bins_ * sub_cells_ * modes_; }
  /// Index of entry (h, a, u, m): the modes of one (state, sub-cell) are contiguous.
  int entry(int h, int a, int u, int m) const noexcept {
    return ((h * bins_ + a) * sub_cells_ + u) * modes_ + m;
  }
  /// Whether mode m may be used from actuator bin a: false when it would exceed the friction limit
  /// (such an entry has no items and must never count as passing).
  bool usable(int a, int m) const noexcept { return usable_[static_cast<std::size_t>(a) * modes_ + m] != 0; }
  const std::vector<std::uint8_t>& usable_flags() const noexcept { return usable_; }

  /// Entry e's items as runs along rows: [begin, end). Endpoint runs, sorted by (h, dj, di), must
  /// be safe in every actuator bin of endpoint_bins(e); check runs are sorted by (h, dj, di). Each
  /// cell occurs once, and footprint checks implied by an endpoint (the kernel lies inside K⁰, and
  /// K⁰_f contains K⁰ on the fine bins of each kernel bin) are left out. Runs and a range of
  /// actuator bins, not single items, because a speed kernel's entry has hundreds to thousands of
  /// items: a 6 m/s kernel's endpoints span a dozen actuator bins with the same cells in each.
  const CellRun* endpoints_begin(int e) const noexcept { return endpoints_.data() + endpoint_start_[e]; }
  const CellRun* endpoints_end(int e) const noexcept { return endpoints_.data() + endpoint_start_[e + 1]; }
  const ActuatorRange& endpoint_bins(int e) const noexcept { return endpoint_bins_[e]; }
  const CellRun* checks_begin(int e) const noexcept { return checks_.data() + check_start_[e]; }
  const CellRun* checks_end(int e) const noexcept { return checks_.data() + check_start_[e + 1]; }
  /// Actuator bin of steering bin s and speed bin v (KernelParams::actuator_bin).
  int actuator_bin(int s, int v) const noexcept { return v * steer_bins_ + s; }

  /// Entry e's items, one by one in the order (h, actuator bin, dj, di) for the endpoints and
  /// (h, dj, di) for the checks, appended to the vectors.
  void expand(int e, std::vector<KernelSuccessor>& endpoints, std::vector<KernelFootprintCheck>& checks) const;

  /// Flat storage: entry e's runs are [start[e], start[e + 1]).
  const std::vector<CellRun>& endpoint_runs() const noexcept { return endpoints_; }
  const std::vector<ActuatorRange>& endpoint_bin_ranges() const noexcept { return endpoint_bins_; }
  const std::vector<std::uint32_t>& endpoint_start() const noexcept { return endpoint_start_; }
  const std::vector<CellRun>& check_runs() const noexcept { return checks_; }
  const std::vector<std::uint32_t>& check_start() const noexcept { return check_start_; }

  /// Largest |di| and |dj| over all items (sizes the zero padding of the bit rows).
  int max_abs_di() const noexcept { return max_di_; }
  int max_abs_dj() const noexcept { return max_dj_; }
  int min_di() const noexcept { return min_di_; }
  int max_di() const noexcept { return max_di_pos_; }

  bool operator==(const SuccessorTable& o) const noexcept;

 private:
  friend struct TableCodec;  // decoding a cached table (kernel_codec.cpp)
  enum class Projection { Rows, Cells };
  static SuccessorTable generate(const KernelParams& params, int threads, Projection projection);
  void finish();  // computes the extents

  int headings_ = 0, bins_ = 0, steer_bins_ = 1, sub_cells_ = 0, modes_ = 0, check_headings_ = 0;
  std::vector<std::uint8_t> usable_;  // [a * modes + m]
  std::vector<std::uint32_t> endpoint_start_{0};
  std::vector<CellRun> endpoints_;
  std::vector<ActuatorRange> endpoint_bins_;  // [e]
  std::vector<std::uint32_t> check_start_{0};
  std::vector<CellRun> checks_;
  int max_di_ = 0, max_dj_ = 0, min_di_ = 0, max_di_pos_ = 0;
};

}  // namespace supsafe::detail
