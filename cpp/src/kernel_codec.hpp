#pragma once
// Private to the library (not installed): the little-endian byte codec of kernel files
// (kernel_io.cpp) and of the successor-table cache (table_cache.cpp) — the kernel parameters and the
// successor table as bytes, the same bytes in both, so a cached table's bytes hash to what a kernel
// file records of its table.
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "supsafe/detail/successor_table.hpp"
#include "supsafe/kernel_params.hpp"

namespace supsafe::detail {

/// Little-endian byte writer.
class Writer {
 public:
  std::vector<std::uint8_t> buf;
  void u8(std::uint8_t v) { buf.push_back(v); }
  void u32(std::uint32_t v) {
    for (int b = 0; b < 4; ++b) buf.push_back(static_cast<std::uint8_t>(v >> (8 * b)));
  }
  void u64(std::uint64_t v) {
    for (int b = 0; b < 8; ++b) buf.push_back(static_cast<std::uint8_t>(v >> (8 * b)));
  }
  void i32(int v) { u32(static_cast<std::uint32_t>(v)); }
  void i16(std::int16_t v) {
    const auto u = static_cast<std::uint16_t>(v);
    buf.push_back(static_cast<std::uint8_t>(u));
    buf.push_back(static_cast<std::uint8_t>(u >> 8));
  }
  void f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    u64(bits);
  }
  void varint(std::uint64_t v) {
    while (v >= 0x80) {
      buf.push_back(static_cast<std::uint8_t>(v | 0x80));
      v >>= 7;
    }
    buf.push_back(static_cast<std::uint8_t>(v));
  }
  void bytes(const std::vector<std::uint8_t>& b) { buf.insert(buf.end(), b.begin(), b.end()); }
};

/// Bounds-checked little-endian reader; errors name the file.
class Reader {
 public:
  /// `kind` names the file in errors ("kernel file", "table cache file").
  Reader(const std::uint8_t* data, std::size_t n, std::string path, const char* kind = "kernel file")
      : d_(data), n_(n), path_(std::move(path)), kind_(kind) {}
  std::size_t pos() const { return pos_; }
  std::size_t left() const { return n_ - pos_; }
  std::uint8_t u8() {
    need(1);
    return d_[pos_++];
  }
  std::uint32_t u32() {
    need(4);
    std::uint32_t v = 0;
    for (int b = 0; b < 4; ++b) v |= static_cast<std::uint32_t>(d_[pos_++]) << (8 * b);
    return v;
  }
  std::uint64_t u64() {
    need(8);
    std::uint64_t v = 0;
    for (int b = 0; b < 8; ++b) v |= static_cast<std::uint64_t>(d_[pos_++]) << (8 * b);
    return v;
  }
  int i32() { return static_cast<int>(u32()); }
  std::int16_t i16() {
    need(2);
    const auto v = static_cast<std::uint16_t>(d_[pos_] | (d_[pos_ + 1] << 8));
    pos_ += 2;
    return static_cast<std::int16_t>(v);
  }
  double f64() {
    const std::uint64_t bits = u64();
    double v;
    std::memcpy(&v, &bits, 8);
    return v;
  }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      const std::uint8_t b = u8();
      v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) return v;
    }
    corrupt("a run length is not a valid varint");
  }
  [[noreturn]] void corrupt(const std::string& why) const {
    throw std::runtime_error(std::string("supsafe: ") + kind_ + " " + path_ + " is corrupt: " + why);
  }

 private:
  void need(std::size_t k) const {
    if (k > n_ - pos_) corrupt("a section ends early");
  }
  const std::uint8_t* d_;
  std::size_t n_, pos_ = 0;
  std::string path_;
  const char* kind_;
};


/// Every KernelParams field, in a fixed order (a kernel file's header starts with it).
void write_params(Writer& w, const KernelParams& p);
KernelParams read_params(Reader& r);

/// The successor table as bytes: what a kernel file hashes (it stores the hash, not the table) and
/// what the table cache stores.
std::vector<std::uint8_t> encode_table(const SuccessorTable& t);
/// The inverse of encode_table for a table of parameters `p`, checked item by item (counts, offsets,
/// bins within the parameters' ranges): r.corrupt() names what does not fit. Consumes all of `r`.
SuccessorTable decode_table(Reader& r, const KernelParams& p);

}  // namespace supsafe::detail
