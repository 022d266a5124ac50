#pragma once
/// Implementation detail of the kernel (not part of the API): how its bits are stored.

#include <cstddef>

#include "supsafe/detail/successor_table.hpp"

namespace supsafe::detail {

/// Bit-packed storage: one row of bits along i per (class c = h · steer_bins + s, j), restricted to
/// the bounding box of drivable cells and padded with zero words and rows, so that every shifted
/// read of the fixed-point sweep is in bounds and off-grid reads as unsafe.
struct KernelLayout {
  int nx = 0, ny = 0;          ///< full kernel grid [cells]
  int i0 = 0, j0 = 0;          ///< first cell of the bounding box
  int bw = 0, bh = 0;          ///< bounding-box size [cells] (0 when nothing is drivable)
  int words = 0;               ///< content words per row (ceil(bw / 64))
  int pad_left = 1, pad_right = 1, pad_rows = 0;
  int stride = 2;              ///< words per row including padding
  int rows = 0;                ///< bh + 2 · pad_rows

  /// Sets words, paddings, stride and rows for bw × bh and the table's offsets.
  void pad_for(const SuccessorTable& table) noexcept;

  std::size_t class_words() const noexcept { return static_cast<std::size_t>(rows) * stride; }
  /// Word holding local bit column 64·w of row j (local, 0-based) of class c.
  std::size_t word_index(int c, int j, int w) const noexcept {
    return (static_cast<std::size_t>(c) * rows + (j + pad_rows)) * stride + pad_left + w;
  }
  /// True and the local coordinates when full-grid cell (i, j) is inside the bounding box.
  bool local(int i, int j, int& li, int& lj) const noexcept {
    li = i - i0;
    lj = j - j0;
    return li >= 0 && lj >= 0 && li < bw && lj < bh;
  }
};

}  // namespace supsafe::detail
