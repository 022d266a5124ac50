#pragma once
/// Implementation detail (not part of the API): FNV-1a 64, the kernel file's checksum and table
/// hash. One definition, shared by the file reader and writer, the fuzzer that reseals mutated
/// files and the tests that craft them.

#include <cstddef>
#include <cstdint>

namespace supsafe::detail {

inline constexpr std::uint64_t kFnvOffset = 1469598103934665603ULL;
inline constexpr std::uint64_t kFnvPrime = 1099511628211ULL;

/// FNV-1a 64 of `n` bytes.
inline std::uint64_t fnv1a(const std::uint8_t* data, std::size_t n) noexcept {
  std::uint64_t h = kFnvOffset;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= kFnvPrime;
  }
  return h;
}

}  // namespace supsafe::detail
