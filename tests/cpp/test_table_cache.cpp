// The successor-table cache (cpp/src/table_cache.cpp): a speed kernel's table is written once and
// read back; a damaged, foreign-build or other-parameter file is regenerated, an unwritable folder
// costs only the time; the byte codec round-trips; kernels built and loaded through it are the same.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "kernel_codec.hpp"
#include "table_cache.hpp"
#include "supsafe/detail/fnv1a.hpp"
#include "supsafe/detail/kernel_storage.hpp"
#include "supsafe/kernel.hpp"

namespace supsafe {
namespace {

namespace fs = std::filesystem;
using detail::cached_table;
using detail::HashedTable;
using detail::SuccessorTable;

/// A small live speed kernel's parameters (the cache holds speed kernels' tables only).
KernelParams small_speed() {
  KernelParams p = KernelParams::robust();
  p.cells_per_metre = 20;
  p.headings = 21;
  p.modes = 3;
  p.heading_splits = 2;
  p.speeds = 2;
  p.speed = 1.5;
  p.speed_samples = 2;
  p.intermediate_points = 9;
  return p;
}

/// A folder of the running test's own (ctest runs the tests of a file in parallel processes).
fs::path fresh_dir() {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(::testing::TempDir()) /
                       ("supsafe_tables_" + std::string(info->test_suite_name()) + "_" + info->name());
  fs::remove_all(dir);
  return dir;
}

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> out;
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path());
  return out;
}

std::vector<std::uint8_t> read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_bytes(const fs::path& path, const std::vector<std::uint8_t>& b) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

std::uint64_t hash_of(const SuccessorTable& t) {
  const auto bytes = detail::encode_table(t);
  return detail::fnv1a(bytes.data(), bytes.size());
}

TEST(TableCacheTest, BuildIdentityIsKnown) { EXPECT_NE(detail::build_identity(), 0u); }

TEST(TableCacheTest, CodecRoundTripsATable) {
  for (const KernelParams& p : {small_speed(), KernelParams::robust()}) {
    const SuccessorTable t = SuccessorTable::generate(p, 2);
    const auto bytes = detail::encode_table(t);
    detail::Reader r(bytes.data(), bytes.size(), "memory");
    EXPECT_TRUE(detail::decode_table(r, p) == t);
    EXPECT_EQ(r.left(), 0u);
  }
}

TEST(TableCacheTest, DecodeRefusesATableOfOtherParameters) {
  const KernelParams p = small_speed();
  const auto bytes = detail::encode_table(SuccessorTable::generate(p, 2));
  KernelParams other = p;
  other.headings = 23;
  detail::Reader r(bytes.data(), bytes.size(), "memory");
  EXPECT_THROW(detail::decode_table(r, other), std::runtime_error);
}

TEST(TableCacheTest, SpeedTableIsWrittenOnceThenRead) {
  const fs::path dir = fresh_dir();
  const KernelParams p = small_speed();
  const HashedTable first = cached_table(p, 2, dir.string(), true);
  EXPECT_FALSE(first.from_cache);
  ASSERT_EQ(files_in(dir).size(), 1u);
  EXPECT_EQ(first.hash, hash_of(first.table));
  const HashedTable second = cached_table(p, 2, dir.string(), true);
  EXPECT_TRUE(second.from_cache);
  EXPECT_TRUE(second.table == first.table);
  EXPECT_EQ(second.hash, first.hash);
  EXPECT_TRUE(second.table == SuccessorTable::generate(p, 1));
  EXPECT_EQ(files_in(dir).size(), 1u);  // no temporary left behind
}

TEST(TableCacheTest, ConstantSpeedTablesAndNoFolderAreNotCached) {
  const fs::path dir = fresh_dir();
  const HashedTable t = cached_table(KernelParams::robust(), 2, dir.string(), true);
  EXPECT_FALSE(t.from_cache);
  EXPECT_TRUE(files_in(dir).empty());
  EXPECT_EQ(t.hash, hash_of(t.table));
  EXPECT_FALSE(cached_table(small_speed(), 2, "", false).from_cache);
}

TEST(TableCacheTest, DamagedFileIsRegeneratedAndReplaced) {
  const fs::path dir = fresh_dir();
  const KernelParams p = small_speed();
  const HashedTable good = cached_table(p, 2, dir.string(), true);
  const fs::path file = files_in(dir).at(0);
  const std::vector<std::uint8_t> original = read_bytes(file);
  // A flipped byte in the table, in the header, and a truncated file: each regenerated.
  for (const std::size_t at : {original.size() - 5, std::size_t{13}, std::size_t{0}}) {
    std::vector<std::uint8_t> bad = original;
    if (at == 0) bad.resize(original.size() / 2);
    else bad[at] ^= 0x40;
    write_bytes(file, bad);
    const HashedTable t = cached_table(p, 2, dir.string(), true);
    EXPECT_FALSE(t.from_cache) << "damage at " << at;
    EXPECT_TRUE(t.table == good.table);
    EXPECT_EQ(read_bytes(file), original);  // rewritten
    EXPECT_TRUE(cached_table(p, 2, dir.string(), true).from_cache);
  }
}

TEST(TableCacheTest, AnotherBuildsOrAnotherParametersFileIsNotRead) {
  const fs::path dir = fresh_dir();
  const KernelParams p = small_speed();
  (void)cached_table(p, 2, dir.string(), false);
  const fs::path file = files_in(dir).at(0);
  std::vector<std::uint8_t> bytes = read_bytes(file);
  // Another build: the identity (bytes 12..19) changed and the header checksum resealed, so only
  // the identity tells the file apart.
  bytes[12] ^= 1;
  const std::size_t header = 12 + 8 + 4 + (bytes[20] | bytes[21] << 8 | bytes[22] << 16) + 16;
  const std::uint64_t sum = detail::fnv1a(bytes.data(), header);
  for (int b = 0; b < 8; ++b) bytes[header + b] = static_cast<std::uint8_t>(sum >> (8 * b));
  write_bytes(file, bytes);
  EXPECT_FALSE(cached_table(p, 2, dir.string(), false).from_cache);
  EXPECT_TRUE(cached_table(p, 2, dir.string(), false).from_cache);
  // Another parameter set's file under this one's name: its parameters differ, so not read.
  KernelParams q = p;
  q.headings = 23;
  (void)cached_table(q, 2, dir.string(), false);
  ASSERT_EQ(files_in(dir).size(), 2u);
  const auto paths = files_in(dir);
  const fs::path file_q = paths[0] == file ? paths[1] : paths[0];
  fs::copy_file(file_q, file, fs::copy_options::overwrite_existing);
  const HashedTable t = cached_table(p, 2, dir.string(), false);
  EXPECT_FALSE(t.from_cache);
  EXPECT_TRUE(t.table == SuccessorTable::generate(p, 2));
}

TEST(TableCacheTest, UnwritableFolderOnlyCostsTheTime) {
  const fs::path dir = fresh_dir();
  fs::create_directories(dir);
  const fs::path blocker = dir / "a_file";
  write_bytes(blocker, {1, 2, 3});
  const KernelParams p = small_speed();
  const HashedTable t = cached_table(p, 2, (blocker / "tables").string(), true);  // a folder under a file
  EXPECT_FALSE(t.from_cache);
  EXPECT_TRUE(t.table == SuccessorTable::generate(p, 2));
  EXPECT_EQ(files_in(dir).size(), 1u);
}

// Through the public API: a kernel built and loaded with the cache is the one built without it, and
// a kernel file whose recorded table differs from this build's is refused with the cache too.
TEST(TableCacheTest, KernelsThroughTheCacheAreTheSame) {
  const fs::path dir = fresh_dir();
  const double res = 0.05;
  const int n = 120, wall = 2, w = 36;
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 0);
  for (int j = wall; j < n - wall; ++j)
    for (int i = wall; i < n - wall; ++i)
      free[static_cast<std::size_t>(j) * n + i] =
          (i >= wall + w && i < n - wall - w && j >= wall + w && j < n - wall - w) ? 0 : 1;
  const OccupancyGrid map(n, n, res, GridOrigin{0.0, 0.0, 0.0}, free);
  KernelParams p = small_speed();
  p.live = 0;  // a parking kernel: non-empty on this coarse grid (a live one needs a finer grid)
  const ViabilityKernel plain = ViabilityKernel::build(map, p, 2);
  const ViabilityKernel first = ViabilityKernel::build(map, p, 2, {}, dir.string());   // writes the table
  const ViabilityKernel second = ViabilityKernel::build(map, p, 2, {}, dir.string());  // reads it
  ASSERT_EQ(files_in(dir).size(), 1u);
  for (const ViabilityKernel* k : {&first, &second}) {
    EXPECT_TRUE(detail::KernelStorage::safe_bits(*k) == detail::KernelStorage::safe_bits(plain));
    EXPECT_TRUE(detail::KernelStorage::successors(*k) == detail::KernelStorage::successors(plain));
  }
  EXPECT_GT(plain.stats().safe_states, 0u);
  const std::string path = (dir / "k.kernel").string();
  plain.save(path);
  const ViabilityKernel loaded = ViabilityKernel::load(path, map, p, dir.string());
  EXPECT_TRUE(detail::KernelStorage::safe_bits(loaded) == detail::KernelStorage::safe_bits(plain));
  EXPECT_TRUE(detail::KernelStorage::successors(loaded) == detail::KernelStorage::successors(plain));
  EXPECT_TRUE(detail::KernelStorage::successors(ViabilityKernel::read(path, dir.string())) ==
              detail::KernelStorage::successors(plain));
  // The kernel file's recorded table hash (the header's fourth-last field) changed and resealed.
  std::vector<std::uint8_t> bytes = read_bytes(path);
  const std::size_t header_end = 16 + (bytes[12] | bytes[13] << 8 | bytes[14] << 16);
  bytes[header_end - 32] ^= 1;
  const std::uint64_t sum = detail::fnv1a(bytes.data(), bytes.size() - 8);
  for (int b = 0; b < 8; ++b) bytes[bytes.size() - 8 + b] = static_cast<std::uint8_t>(sum >> (8 * b));
  write_bytes(path, bytes);
  EXPECT_THROW(ViabilityKernel::load(path, map, p, dir.string()), std::runtime_error);
}

}  // namespace
}  // namespace supsafe
