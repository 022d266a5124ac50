// The memo: the footprint checks are static, so what the sweeps learn about them holds for good —
// per (word, sub-cell), the modes that are dead, the modes whose checks passed every bit, and what
// the checks of the others passed (MaskPool). Memo slots exist only where K⁰ has a bit.
#include <algorithm>
#include <new>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {

MaskPool::MaskPool(int threads) : blocks_(kMaxBlocks), threads_(threads) {
  const int share = kMaxBlocks / std::max(1, threads);
  for (int t = 0; t < threads; ++t) threads_[t] = Share{t * share, t * share, (t + 1) * share, kBlockSize};
}

bool MaskPool::next_block(Share& sh) noexcept {
  if (sh.next == sh.end) return false;
  Block* b = new (std::nothrow) Block;
  if (!b) return false;
  blocks_[sh.next++].reset(b);
  sh.used = 0;
  return true;
}

std::size_t MaskPool::nodes() const noexcept {
  std::size_t n = 0;
  for (const Share& sh : threads_)
    if (sh.next > sh.first) n += static_cast<std::size_t>(sh.next - sh.first - 1) * kBlockSize + sh.used;
  return n;
}

std::vector<std::int32_t> memo_slots(const KernelLayout& L, const std::vector<std::uint64_t>& drivable, int headings,
                                     std::size_t& count) {
  const int bh = L.bh, words = L.words;
  std::vector<std::int32_t> slot(static_cast<std::size_t>(headings) * bh * words, -1);
  count = 0;
  for (int h = 0; h < headings; ++h)
    for (int j = 0; j < bh; ++j)
      for (int w = 0; w < words; ++w)
        if (drivable[L.word_index(h, j, w)])
          slot[(static_cast<std::size_t>(h) * bh + j) * words + w] = static_cast<std::int32_t>(count++);
  return slot;
}

}  // namespace supsafe::kernel_build
