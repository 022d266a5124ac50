// The eroded copies the block taps read, and the E upkeep. E = K eroded by a kE × kE square: bit
// (i, j) of E is set when the square of K anchored there is all set, so one tap of E stands for
// kE² endpoint cells. The footprint set's erosions are static (its checks never change); E must
// follow K as the sweeps remove states: store_change recomputes the E words over each changed word
// of K, at once, so readers later in the same sweep already see it.
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {
namespace {

/// Word of E at `at`: bit i set when bits i..i+kE-1 of rows j..j+kE-1 of K are all set (the
/// square anchored at its lower-left cell). `rows_left`: content rows from this one up (fewer
/// than kE: the square reaches above the bounding box, where nothing is safe). Sequentially
/// consistent loads, because other threads may be changing K while E is kept up to date.
std::uint64_t erode_e_word(const std::uint64_t* at, std::ptrdiff_t stride, int rows_left) noexcept {
  if (rows_left < kE) return 0;
  std::uint64_t r = ~std::uint64_t{0};
  for (int d = 0; d < kE && r; ++d) {
    const std::uint64_t* p = at + d * stride;
    const std::uint64_t x = detail::load_seq_cst(p), y = detail::load_seq_cst(p + 1);
    for (int di = 0; di < kE; ++di) r &= di == 0 ? x : (x >> di) | (y << (64 - di));
  }
  return r;
}

void mark(std::vector<std::uint64_t>& bits, std::size_t i) {
  detail::or_relaxed(&bits[i >> 6], std::uint64_t{1} << (i & 63));
}

}  // namespace

// Separable, a class at a time: its rows eroded along x into a buffer, then h buffer rows ANDed
// (w + h reads a word, not w · h).
void erode_rect(const std::vector<std::uint64_t>& src, std::vector<std::uint64_t>& dst, const KernelLayout& L,
                int classes, int w, int h, int threads) {
  dst.assign(src.size(), 0);
  parallel(threads, [&](int th) {
    std::vector<std::uint64_t> along_x(static_cast<std::size_t>(L.bh) * L.words);
    for (int c = th; c < classes; c += threads) {
      for (int j = 0; j < L.bh; ++j) {
        const std::uint64_t* row = src.data() + L.word_index(c, j, 0);
        for (int wd = 0; wd < L.words; ++wd) {
          const std::uint64_t x = row[wd], y = row[wd + 1];
          std::uint64_t r = x;
          for (int di = 1; di < w; ++di) r &= (x >> di) | (y << (64 - di));
          along_x[static_cast<std::size_t>(j) * L.words + wd] = r;
        }
      }
      // A rectangle reaching above the bounding box covers rows where nothing is set.
      for (int j = 0; j + h <= L.bh; ++j) {
        std::uint64_t* out = dst.data() + L.word_index(c, j, 0);
        const std::uint64_t* in = along_x.data() + static_cast<std::size_t>(j) * L.words;
        for (int wd = 0; wd < L.words; ++wd) {
          std::uint64_t r = in[wd];
          for (int dj = 1; dj < h; ++dj) r &= in[static_cast<std::size_t>(dj) * L.words + wd];
          out[wd] = r;
        }
      }
    }
  });
}

// Gauss–Seidel: a changed word is stored at once, so words evaluated later in the same sweep
// already see it. Other threads may read the old or the new value; both are sound (K only
// shrinks), and a change is re-examined by its readers in the next sweep, so a sweep that
// changes nothing has verified every word against the final K.
void FixedPoint::store_change(std::size_t idx, std::uint64_t nv) {
  // Sequentially consistent store and loads: of two threads changing neighbouring K words, at
  // least one sees both changes when it recomputes the E words between them.
  detail::store_seq_cst(&K[idx], nv);
  mark(changed_k_next, idx);
  if (!use_e) return;
  // The E words whose square covers a bit of this word: rows j - kE + 1 .. j, words w - 1, w.
  const std::size_t wpos = idx % L.stride, rpos = (idx / L.stride) % L.rows;
  for (int dj = -(kE - 1); dj <= 0; ++dj) {
    const long jr = static_cast<long>(rpos) - L.pad_rows + dj;
    if (jr < 0 || jr >= bh) continue;
    for (int dw = -1; dw <= 0; ++dw) {
      const long wr = static_cast<long>(wpos) - L.pad_left + dw;
      if (wr < 0 || wr >= words) continue;
      const std::size_t ei = idx + static_cast<std::ptrdiff_t>(dj) * L.stride + dw;
      // E only shrinks, so the word now lies inside any value read of it: when that already
      // lies inside ev (or is 0), the atomic AND would change nothing and is skipped.
      const std::uint64_t seen = detail::load_relaxed(&E[ei]);
      if (!seen) continue;
      const std::uint64_t ev = erode_e_word(K.data() + ei, L.stride, bh - static_cast<int>(jr));
      if ((seen & ev) == seen) continue;
      const std::uint64_t old = detail::fetch_and_seq_cst(&E[ei], ev);
      if ((old & ev) != old) mark(changed_e_next, ei);
    }
  }
}

}  // namespace supsafe::kernel_build
