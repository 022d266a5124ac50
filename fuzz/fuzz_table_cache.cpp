// libFuzzer target: the successor-table cache reader (read_table_cache, cpp/src/table_cache.cpp)
// for the fixed speed parameters of fuzz_support.hpp. The table's hash and the header checksum are
// patched in and the build identity is taken from the input, so the fuzzer explores decode_table's
// checks rather than stopping at a checksum. Reading must return true or false (never throw or
// crash), and a table it accepts must be walkable entry by entry.
#include <cstring>
#include <vector>

#include "fuzz_support.hpp"
#include "table_cache.hpp"

namespace {

void put_u64(std::vector<std::uint8_t>& b, std::size_t at, std::uint64_t v) {
  for (int k = 0; k < 8; ++k) b[at + k] = static_cast<std::uint8_t>(v >> (8 * k));
}

std::uint64_t get_u64(const std::vector<std::uint8_t>& b, std::size_t at) {
  std::uint64_t v = 0;
  for (int k = 0; k < 8; ++k) v |= static_cast<std::uint64_t>(b[at + k]) << (8 * k);
  return v;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static supsafe::fuzz::ScratchDir dir;
  static const supsafe::KernelParams params = supsafe::fuzz::fuzz_speed_params();
  std::vector<std::uint8_t> bytes(data, data + size);
  std::uint64_t build = 1;
  if (bytes.size() >= 24) {
    build = get_u64(bytes, 12);
    const std::uint32_t np = static_cast<std::uint32_t>(bytes[20]) | static_cast<std::uint32_t>(bytes[21]) << 8 |
                             static_cast<std::uint32_t>(bytes[22]) << 16 | static_cast<std::uint32_t>(bytes[23]) << 24;
    const std::size_t header = 24 + static_cast<std::size_t>(np) + 16;  // through the table's size and hash
    if (np < bytes.size() && header + 8 <= bytes.size()) {
      put_u64(bytes, header - 8, supsafe::fuzz::fnv1a(bytes.data() + header + 8, bytes.size() - header - 8));
      put_u64(bytes, header, supsafe::fuzz::fnv1a(bytes.data(), header));
    }
  }
  const std::string path = dir.write("table.bin", bytes.data(), bytes.size());
  supsafe::detail::HashedTable t;
  if (supsafe::detail::read_table_cache(path, params, build, t)) {
    std::vector<supsafe::detail::KernelSuccessor> ends;
    std::vector<supsafe::detail::KernelFootprintCheck> checks;
    for (int e = 0; e < t.table.entries(); ++e) {
      ends.clear();
      checks.clear();
      t.table.expand(e, ends, checks);
    }
  }
  return 0;
}
