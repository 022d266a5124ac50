#pragma once
/// Implementation detail (not part of the API): the bit tricks of the kernel's storage, each with
/// its compiler builtin in one place.

#include <cstdint>

namespace supsafe::detail {

/// Index of the lowest set bit (x != 0).
inline int lowest_bit(std::uint32_t x) noexcept { return __builtin_ctz(x); }
inline int lowest_bit(std::uint64_t x) noexcept { return __builtin_ctzll(x); }
inline int count_bits(std::uint64_t x) noexcept { return __builtin_popcountll(x); }

/// Bits sh .. sh + 63 of the 128-bit pair (hi:lo), sh in [0, 63]: the word of a row shifted down by
/// sh bits, its upper bits from the next word.
inline std::uint64_t shift_pair(std::uint64_t lo, std::uint64_t hi, unsigned sh) noexcept {
#if defined(__SIZEOF_INT128__)
  // One double-width shift (x86: shrd), a tenth off the whole kernel build: its hottest line.
  __extension__ using Pair = unsigned __int128;
  return static_cast<std::uint64_t>(((static_cast<Pair>(hi) << 64) | lo) >> (sh & 63));
#else
  // (hi << 1) << (63 - sh) is hi << (64 - sh) without the undefined shift by 64 when sh == 0.
  return (lo >> sh) | ((hi << 1) << (63 - sh));
#endif
}

// Word access shared between the threads of a kernel build (words only shrink; see kernel_build/).
inline std::uint64_t load_relaxed(const std::uint64_t* p) noexcept { return __atomic_load_n(p, __ATOMIC_RELAXED); }
inline std::uint64_t load_seq_cst(const std::uint64_t* p) noexcept { return __atomic_load_n(p, __ATOMIC_SEQ_CST); }
inline void store_seq_cst(std::uint64_t* p, std::uint64_t v) noexcept { __atomic_store_n(p, v, __ATOMIC_SEQ_CST); }
/// *p &= v atomically (sequentially consistent); returns the old value.
inline std::uint64_t fetch_and_seq_cst(std::uint64_t* p, std::uint64_t v) noexcept {
  return __atomic_fetch_and(p, v, __ATOMIC_SEQ_CST);
}
/// *p |= v atomically (relaxed: only the set of bits matters, read after the threads join).
inline void or_relaxed(std::uint64_t* p, std::uint64_t v) noexcept { __atomic_fetch_or(p, v, __ATOMIC_RELAXED); }

}  // namespace supsafe::detail
