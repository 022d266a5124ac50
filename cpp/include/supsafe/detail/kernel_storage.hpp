#pragma once
/// Implementation detail of the kernel (not part of the API): read access to its storage, for the
/// file format, the audit, the numpy exports of the bindings and the tests.

#include <cstdint>
#include <vector>

#include "supsafe/detail/kernel_layout.hpp"
#include "supsafe/detail/successor_table.hpp"
#include "supsafe/kernel.hpp"

namespace supsafe::detail {

struct KernelStorage {
  static const KernelLayout& layout(const ViabilityKernel& k) noexcept { return k.layout_; }
  static const SuccessorTable& successors(const ViabilityKernel& k) noexcept { return k.table_; }
  /// Raw bit storage (layout()): the kernel, classes headings × steer bins; K⁰, classes headings.
  static const std::vector<std::uint64_t>& safe_bits(const ViabilityKernel& k) noexcept { return k.safe_; }
  static const std::vector<std::uint64_t>& drivable_bits(const ViabilityKernel& k) noexcept { return k.drivable_; }
  /// The footprint-check set K⁰_f, classes successors().check_headings() (= K⁰ for the paper).
  static const std::vector<std::uint64_t>& footprint_bits(const ViabilityKernel& k) noexcept {
    return k.footprint_bits();
  }
};

}  // namespace supsafe::detail
