#pragma once
// Private to the library: the on-disk cache of successor tables (table_cache.cpp).
#include <cstdint>
#include <string>

#include "supsafe/detail/successor_table.hpp"
#include "supsafe/kernel_params.hpp"

namespace supsafe::detail {

/// A successor table and, when asked for, the FNV-1a hash of its bytes (encode_table): what a
/// kernel file records of the table it was built with.
struct HashedTable {
  SuccessorTable table;
  std::uint64_t hash = 0;
  bool from_cache = false;
};

/// Whether tables of `p` go through the cache: speed kernels only. Their sampling takes tens of
/// seconds (a 6 m/s table: 27 s on 2 threads), a constant-speed table's well under a second —
/// less than reading its file back would save.
bool table_cached(const KernelParams& p) noexcept;

/// The successor table of `p`, `hash` filled when `want_hash`. With a non-empty `cache_dir` and
/// table_cached(p): read from `cache_dir/table-<params digest>.bin` if this very build (the FNV-1a
/// of its binary) wrote it for exactly these parameters and it is intact; else generated and
/// written there (one file per parameter set: another build's file is replaced, not added to).
/// The cache never fails a call: an unreadable, foreign or damaged file is regenerated, and an
/// unwritable folder leaves the table in memory only. Throws what generate() throws.
HashedTable cached_table(const KernelParams& p, int threads, const std::string& cache_dir, bool want_hash);

/// Where cached_table keeps the table of `p` in `cache_dir`.
std::string table_cache_path(const std::string& cache_dir, const KernelParams& p);

/// The table in the cache file `path`, if build `build` wrote it for exactly `p` and it is intact
/// (checksums, then decode_table's checks); false for anything else, never throws. cached_table's
/// reader, and the fuzz target's.
bool read_table_cache(const std::string& path, const KernelParams& p, std::uint64_t build, HashedTable& out);

/// FNV-1a 64 of the file this library is linked into (the Python module, a C++ driver), read once;
/// 0 where it cannot be read (the cache is then not used). Any change to the code or the compiler
/// flags that could change a table changes it.
std::uint64_t build_identity();

}  // namespace supsafe::detail
