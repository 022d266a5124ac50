// Kernel files. Little-endian, fixed layout, version 3 (2 added the speed modes' fields; 3 hashes
// the successor table's runs, not its single cells):
//
//   "SUPSAFEK"                     8 bytes magic
//   u32 version                    = 3
//   u32 header_bytes               size of the header that follows
//   header                         every KernelParams field, the map (hash, size, resolution,
//                                  origin), the kernel grid and bounding box, the build stats, and
//                                  the byte sizes of the three payload sections
//   payload                        K⁰ bits; footprint-check bits; kernel bits — each run-length
//                                  coded per row (alternating 0/1 runs, LEB128 varints)
//   u64 checksum                   FNV-1a 64 of every byte before it
//
// Runs make a file small: the kernel is a thick band along the track, a few runs per row. The
// successor table (tens of MB for the robust profile, hundreds for a speed kernel) is not stored: it
// is a pure function of the parameters, regenerated on load (or read from the table cache, which
// holds only what this build generates: table_cache.cpp) and compared with the FNV-1a hash the
// header records, so a kernel is never used with a table other than the one it was built with.
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "kernel_codec.hpp"
#include "table_cache.hpp"
#include "supsafe/detail/bits.hpp"
#include "supsafe/detail/fnv1a.hpp"
#include "supsafe/kernel.hpp"

namespace supsafe {
namespace {

using detail::encode_table;
using detail::fnv1a;
using detail::read_params;
using detail::Reader;
using detail::write_params;
using detail::Writer;

constexpr char kMagic[8] = {'S', 'U', 'P', 'S', 'A', 'F', 'E', 'K'};
constexpr std::uint32_t kVersion = 3;

std::string hex(std::uint64_t v) {
  std::ostringstream s;
  s << "0x" << std::hex << v;
  return s.str();
}

std::string num(double x) {
  std::ostringstream s;
  s.precision(17);
  s << x;
  return s.str();
}

/// Run-length codes every content row of `bits` (layout L, `classes` classes).
std::vector<std::uint8_t> encode_bits(const std::vector<std::uint64_t>& bits, const detail::KernelLayout& L, int classes) {
  Writer w;
  for (int c = 0; c < classes; ++c)
    for (int j = 0; j < L.bh; ++j) {
      const std::uint64_t* row = bits.data() + L.word_index(c, j, 0);
      int pos = 0;
      bool value = false;
      while (pos < L.bw) {
        // Next position whose bit differs from `value`.
        int q = pos;
        while (q < L.bw) {
          std::uint64_t word = row[q >> 6];
          if (value) word = ~word;  // the differing bits are now the set ones
          word >>= (q & 63);
          if (word) {
            q += detail::lowest_bit(word);
            break;
          }
          q = (q | 63) + 1;
        }
        if (q > L.bw) q = L.bw;
        w.varint(static_cast<std::uint64_t>(q - pos));
        pos = q;
        value = !value;
      }
    }
  return std::move(w.buf);
}

void decode_bits(Reader& r, std::vector<std::uint64_t>& bits, const detail::KernelLayout& L, int classes) {
  bits.assign(static_cast<std::size_t>(classes) * L.class_words(), 0);
  for (int c = 0; c < classes; ++c)
    for (int j = 0; j < L.bh; ++j) {
      std::uint64_t* row = bits.data() + L.word_index(c, j, 0);
      std::uint64_t pos = 0;
      bool value = false;
      while (pos < static_cast<std::uint64_t>(L.bw)) {
        const std::uint64_t run = r.varint();
        if (run > static_cast<std::uint64_t>(L.bw) - pos) r.corrupt("a bit run overflows its row");
        if (run == 0 && pos != 0) r.corrupt("an empty bit run inside a row");
        if (value)
          for (std::uint64_t b = pos; b < pos + run; ++b) row[b >> 6] |= std::uint64_t{1} << (b & 63);
        pos += run;
        value = !value;
      }
    }
}

}  // namespace

struct KernelFile {
  static void save(const ViabilityKernel& k, const std::string& path) {
    const detail::KernelLayout& L = k.layout_;
    const auto table = encode_table(k.table_);
    const std::uint64_t table_hash = fnv1a(table.data(), table.size());
    const auto drivable = encode_bits(k.drivable_, L, k.params_.headings);
    // Empty when the check bins are the kernel's (the footprint set is K⁰ then).
    const auto footprint = k.footprint_.empty() ? std::vector<std::uint8_t>{} : encode_bits(k.footprint_, L, k.params_.check_headings());
    const auto safe = encode_bits(k.safe_, L, k.params_.headings * k.bins_);

    Writer h;
    write_params(h, k.params_);
    h.u64(k.map_hash_);
    h.i32(k.map_nx_);
    h.i32(k.map_ny_);
    h.f64(k.map_resolution_);
    h.f64(k.origin_.x);
    h.f64(k.origin_.y);
    h.f64(k.origin_.yaw);
    for (int v : {L.nx, L.ny, L.i0, L.j0, L.bw, L.bh, k.bins_}) h.i32(v);
    const KernelStats& s = k.stats_;
    h.i32(s.iterations);
    for (std::uint64_t v : {s.states, s.drivable_states, s.free_states, s.safe_states}) h.u64(v);
    for (double v : {s.table_seconds, s.drivable_seconds, s.fixed_point_seconds, s.build_seconds}) h.f64(v);
    h.u64(table_hash);
    h.u64(drivable.size());
    h.u64(footprint.size());
    h.u64(safe.size());

    Writer f;
    for (char c : kMagic) f.u8(static_cast<std::uint8_t>(c));
    f.u32(kVersion);
    f.u32(static_cast<std::uint32_t>(h.buf.size()));
    f.bytes(h.buf);
    f.bytes(drivable);
    f.bytes(footprint);
    f.bytes(safe);
    f.u64(fnv1a(f.buf.data(), f.buf.size()));

    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("supsafe: cannot write kernel file " + path);
    out.write(reinterpret_cast<const char*>(f.buf.data()), static_cast<std::streamsize>(f.buf.size()));
    out.close();
    if (!out) throw std::runtime_error("supsafe: failed writing kernel file " + path);
  }

  static ViabilityKernel load(const std::string& path, const OccupancyGrid* map, const KernelParams* expected,
                              const std::string& table_cache) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("supsafe: cannot open kernel file " + path);
    std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw std::runtime_error("supsafe: failed reading kernel file " + path);
    const auto truncated = [&](std::size_t want) {
      return std::runtime_error("supsafe: kernel file " + path + " is truncated: " + std::to_string(data.size()) +
                                " bytes, expected " + std::to_string(want));
    };
    if (data.size() < 8 || std::memcmp(data.data(), kMagic, 8) != 0) {
      // (memcmp of an empty vector's null data() is undefined even for 0 bytes.)
      if (data.size() < 8 && (data.empty() || std::memcmp(data.data(), kMagic, data.size()) == 0))
        throw truncated(16);
      throw std::runtime_error("supsafe: " + path + " is not a supsafe kernel file (bad magic)");
    }
    if (data.size() < 16) throw truncated(16);
    Reader pre(data.data(), data.size(), path);
    for (int i = 0; i < 8; ++i) pre.u8();
    const std::uint32_t version = pre.u32();
    if (version != kVersion)
      throw std::runtime_error("supsafe: kernel file " + path + " has format version " + std::to_string(version) +
                               ", this build reads version " + std::to_string(kVersion));
    const std::uint32_t header_bytes = pre.u32();
    const std::size_t header_end = 16 + static_cast<std::size_t>(header_bytes);
    if (data.size() < header_end + 8) throw truncated(header_end + 8);
    // Payload sizes are the header's last four fields.
    if (header_bytes < 32) throw std::runtime_error("supsafe: kernel file " + path + " is corrupt: header too short");
    Reader sizes(data.data() + header_end - 32, 32, path);
    const std::uint64_t table_hash = sizes.u64(), db = sizes.u64(), fb = sizes.u64(), sb = sizes.u64();
    // A section larger than any real kernel (1 TB) means a corrupt header, not a short file.
    constexpr std::uint64_t kMaxSection = std::uint64_t{1} << 40;
    if (db > kMaxSection || fb > kMaxSection || sb > kMaxSection)
      throw std::runtime_error("supsafe: kernel file " + path + " is corrupt: impossible section sizes");
    const std::size_t total = header_end + db + fb + sb + 8;
    if (data.size() < total) throw truncated(total);
    if (data.size() > total)
      throw std::runtime_error("supsafe: kernel file " + path + " is corrupt: " + std::to_string(data.size() - total) +
                               " unexpected trailing bytes");
    Reader tail(data.data() + total - 8, 8, path);
    const std::uint64_t stored = tail.u64();
    const std::uint64_t actual = fnv1a(data.data(), total - 8);
    if (stored != actual)
      throw std::runtime_error("supsafe: kernel file " + path + " is corrupt: checksum " + hex(actual) +
                               " does not match the stored " + hex(stored));

    Reader r(data.data() + 16, header_bytes, path);
    ViabilityKernel k;
    k.params_ = read_params(r);
    try {
      k.params_.validate();
    } catch (const std::invalid_argument& e) {
      r.corrupt(std::string("invalid parameters: ") + e.what());
    }
    k.cache_modes();
    k.map_hash_ = r.u64();
    k.map_nx_ = r.i32();
    k.map_ny_ = r.i32();
    k.map_resolution_ = r.f64();
    k.origin_.x = r.f64();
    k.origin_.y = r.f64();
    k.origin_.yaw = r.f64();
    k.cos_o_ = std::cos(k.origin_.yaw);
    k.sin_o_ = std::sin(k.origin_.yaw);
    if (map && (k.map_hash_ != map->hash() || k.map_nx_ != map->nx() || k.map_ny_ != map->ny() ||
                k.map_resolution_ != map->resolution()))
      throw std::runtime_error("supsafe: kernel file " + path + " was built for another map: hash " +
                               hex(k.map_hash_) + " (" + std::to_string(k.map_nx_) + " x " +
                               std::to_string(k.map_ny_) + " cells at " + num(k.map_resolution_) +
                               " m), this map is " + hex(map->hash()) + " (" + std::to_string(map->nx()) + " x " +
                               std::to_string(map->ny()) + " cells at " + num(map->resolution()) + " m)");
    if (expected) {
      const std::string diff = k.params_.first_difference(*expected);
      if (!diff.empty())
        throw std::runtime_error("supsafe: kernel file " + path +
                                 " was built with other parameters: " + diff + " (file vs expected)");
    }
    detail::KernelLayout& L = k.layout_;
    L.nx = r.i32();
    L.ny = r.i32();
    L.i0 = r.i32();
    L.j0 = r.i32();
    L.bw = r.i32();
    L.bh = r.i32();
    if (r.i32() != k.bins_) r.corrupt("actuator bin count disagrees with the parameters");
    const double cpm = k.params_.cells_per_metre;
    if (!(k.map_nx_ > 0 && k.map_ny_ > 0 && std::isfinite(k.map_resolution_) && k.map_resolution_ > 0.0))
      r.corrupt("invalid map size or resolution");
    // Compared as doubles: a file's resolution can make the product too large for an int.
    if (static_cast<double>(L.nx) != std::ceil(k.map_nx_ * k.map_resolution_ * cpm - 1e-9) ||
        static_cast<double>(L.ny) != std::ceil(k.map_ny_ * k.map_resolution_ * cpm - 1e-9))
      r.corrupt("kernel grid size disagrees with the map");
    // Differences, not sums: i0 + bw can overflow an int for a crafted i0.
    if (L.bw < 0 || L.bh < 0 || L.i0 < 0 || L.j0 < 0 || L.bw > L.nx - L.i0 || L.bh > L.ny - L.j0)
      r.corrupt("bounding box outside the grid");
    KernelStats& s = k.stats_;
    s.iterations = r.i32();
    s.states = r.u64();
    s.drivable_states = r.u64();
    s.free_states = r.u64();
    s.safe_states = r.u64();
    s.table_seconds = r.f64();
    s.drivable_seconds = r.f64();
    s.fixed_point_seconds = r.f64();
    s.build_seconds = r.f64();
    if (r.left() != 32) r.corrupt("header size disagrees with its fields");

    detail::HashedTable regenerated = detail::cached_table(k.params_, 0, table_cache, true);
    k.table_ = std::move(regenerated.table);
    if (regenerated.hash != table_hash)
      throw std::runtime_error("supsafe: kernel file " + path +
                               " was built with a different successor table than this build generates for its "
                               "parameters (another supsafe version?): rebuild the kernel");
    const detail::SuccessorTable& t = k.table_;
    L.pad_for(t);
    Reader pd(data.data() + header_end, db, path);
    decode_bits(pd, k.drivable_, L, k.params_.headings);
    if (pd.left()) pd.corrupt("K0 section has trailing bytes");
    const bool separate = k.params_.profile == KernelProfile::Robust && k.params_.check_heading_factor > 1;
    if (!separate && fb > 0) r.corrupt("footprint section present for the wrong parameters");
    if (separate) {
      Reader pf(data.data() + header_end + db, fb, path);
      decode_bits(pf, k.footprint_, L, k.params_.check_headings());
      if (pf.left()) pf.corrupt("footprint section has trailing bytes");
    }
    Reader ps(data.data() + header_end + db + fb, sb, path);
    decode_bits(ps, k.safe_, L, k.params_.headings * k.bins_);
    if (ps.left()) ps.corrupt("kernel section has trailing bytes");
    std::uint64_t safe = 0;
    for (auto w : k.safe_) safe += static_cast<std::uint64_t>(detail::count_bits(w));
    if (safe != s.safe_states) r.corrupt("safe-state count disagrees with the bits");
    return k;
  }
};

void ViabilityKernel::save(const std::string& path) const { KernelFile::save(*this, path); }

ViabilityKernel ViabilityKernel::load(const std::string& path, const OccupancyGrid& expected_map,
                                      const std::string& table_cache) {
  return KernelFile::load(path, &expected_map, nullptr, table_cache);
}

ViabilityKernel ViabilityKernel::load(const std::string& path, const OccupancyGrid& expected_map,
                                      const KernelParams& expected_params, const std::string& table_cache) {
  return KernelFile::load(path, &expected_map, &expected_params, table_cache);
}

ViabilityKernel ViabilityKernel::read(const std::string& path, const std::string& table_cache) {
  return KernelFile::load(path, nullptr, nullptr, table_cache);
}

}  // namespace supsafe
