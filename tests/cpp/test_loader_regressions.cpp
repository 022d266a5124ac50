// Regression tests for what the sanitizers and fuzzers (issue 14; fuzz/, .ci/sanitizers) found in
// the file loaders. Each test names the input that misbehaved; the fixed loader refuses it with
// the documented exception, and the sanitizer build runs it without a report.
#include <gtest/gtest.h>

#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "supsafe/detail/fnv1a.hpp"
#include "supsafe/kernel.hpp"
#include "supsafe/map_io.hpp"

namespace supsafe {
namespace {

/// A file name of the running test's own: ctest runs each test of this file as its own process, in
/// parallel, so two tests must never share a path.
std::string temp_path(const std::string& name) {
  const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? std::string(info->test_suite_name()) + "_" + info->name() + "_" : "";
  return ::testing::TempDir() + "supsafe_regression_" + test + name;
}

void write_bytes(const std::string& path, const std::vector<std::uint8_t>& b) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<std::uint8_t>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string runtime_error_of(void (*f)(const std::string&), const std::string& path) {
  try {
    f(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

// ---- PGM ------------------------------------------------------------------------------------------

// fuzz_pgm: a header claiming a huge image made read_pgm allocate width × height bytes before it
// looked at the file's size (std::bad_alloc, or ASan's allocation-size-too-big, for a 30-byte file;
// gigabytes actually allocated for e.g. 40000 × 40000).
TEST(LoaderRegressionTest, PgmHeaderClaimingAHugeImageIsRefusedBeforeAllocating) {
  const std::string path = temp_path("huge.pgm");
  for (const std::string header : {"P5\n999999999 999999999\n255\n", "P2\n999999999 999999999\n255\n",
                                   "P5 40000 40000 255 ", "P2 40000 40000 255 1 2 3"}) {
    const std::string data = header + "\x01\x02\x03";
    write_bytes(path, std::vector<std::uint8_t>(data.begin(), data.end()));
    const std::string msg = runtime_error_of([](const std::string& p) { (void)read_pgm(p); }, path);
    EXPECT_NE(msg.find("truncated PGM"), std::string::npos) << header << ": " << msg;
  }
  std::remove(path.c_str());
}

// ---- kernel files ---------------------------------------------------------------------------------

using supsafe::detail::fnv1a;

/// Rewrites the trailing checksum, as a crafted (not a damaged) file would have it.
void reseal(std::vector<std::uint8_t>& file) {
  const std::uint64_t sum = fnv1a(file.data(), file.size() - 8);
  for (int b = 0; b < 8; ++b) file[file.size() - 8 + b] = static_cast<std::uint8_t>(sum >> (8 * b));
}

template <typename T>
void patch(std::vector<std::uint8_t>& file, std::size_t offset, T value) {
  ASSERT_LE(offset + sizeof(T), file.size());
  std::memcpy(file.data() + offset, &value, sizeof(T));  // the format is little-endian, like x86
}

// Header offsets (kernel_io.cpp, version 3): 16 bytes of magic, version and header size; 260 bytes
// of parameters; then the map hash (u64), map nx, ny (i32), resolution (f64), origin (3 f64), and
// the kernel grid nx, ny, i0, j0, bw, bh (i32).
constexpr std::size_t kMapResolution = 16 + 260 + 8 + 8;
constexpr std::size_t kLayoutI0 = kMapResolution + 8 + 24 + 8;

OccupancyGrid small_ring() {
  const int n = 60, wall = 2, w = 18;
  std::vector<std::uint8_t> free(static_cast<std::size_t>(n) * n, 0);
  for (int j = wall; j < n - wall; ++j)
    for (int i = wall; i < n - wall; ++i)
      free[static_cast<std::size_t>(j) * n + i] =
          i >= wall + w && i < n - wall - w && j >= wall + w && j < n - wall - w ? 0 : 1;
  return OccupancyGrid(n, n, 0.05, GridOrigin{-1.0, 2.0, 0.0}, free);
}

KernelParams small_paper() {
  KernelParams p = KernelParams::paper();
  p.cells_per_metre = 10;
  p.headings = 17;
  p.modes = 5;
  p.speed = 1.0;
  return p;
}

class KernelFileRegressionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ViabilityKernel k = ViabilityKernel::build(map_, small_paper(), 1);
    k.save(path_);
    good_ = read_bytes(path_);
    ASSERT_GT(good_.size(), kLayoutI0 + 24);
    // The offsets above are where this build writes them.
    double res = 0.0;
    std::memcpy(&res, good_.data() + kMapResolution, 8);
    ASSERT_EQ(res, map_.resolution());
    std::int32_t i0 = -1;
    std::memcpy(&i0, good_.data() + kLayoutI0, 4);
    ASSERT_GE(i0, 0);
    ASSERT_LT(i0, k.nx());
  }
  void TearDown() override { std::remove(path_.c_str()); }

  OccupancyGrid map_ = small_ring();
  std::string path_ = temp_path("kernel.bin");
  std::vector<std::uint8_t> good_;
};

// fuzz_kernel_file: a bounding box starting at INT_MAX made the check `i0 + bw > nx` overflow (UBSan:
// signed-integer-overflow); without the sanitizer the sum wrapped negative and the corrupt file
// loaded, its every lookup off the box.
TEST_F(KernelFileRegressionTest, BoundingBoxNearIntMaxIsCorrupt) {
  for (const std::size_t field : {kLayoutI0, kLayoutI0 + 4}) {  // i0, j0
    std::vector<std::uint8_t> bad = good_;
    patch<std::int32_t>(bad, field, INT_MAX);
    reseal(bad);
    write_bytes(path_, bad);
    std::string msg;
    try {
      (void)ViabilityKernel::load(path_, map_, small_paper());
    } catch (const std::runtime_error& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find("bounding box outside the grid"), std::string::npos) << msg;
  }
}

// fuzz_kernel_file, its first input: an empty file reached memcmp(data.data(), …, 0) with the
// empty vector's null pointer (UBSan: null passed as a nonnull argument).
TEST_F(KernelFileRegressionTest, EmptyFileIsTruncated) {
  write_bytes(path_, {});
  std::string msg;
  try {
    (void)ViabilityKernel::load(path_, map_);
  } catch (const std::runtime_error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find("is truncated: 0 bytes"), std::string::npos) << msg;
}

// Review under UBSan (float-cast-overflow): read() — no map to compare with — converted
// ceil(map_nx · resolution · cells_per_metre) to int, undefined for a resolution like 1e300.
TEST_F(KernelFileRegressionTest, HugeMapResolutionIsCorruptWhenReadWithoutTheMap) {
  for (const double res : {1e300, 1e12}) {
    std::vector<std::uint8_t> bad = good_;
    patch<double>(bad, kMapResolution, res);
    reseal(bad);
    write_bytes(path_, bad);
    std::string msg;
    try {
      (void)ViabilityKernel::read(path_);
    } catch (const std::runtime_error& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find("kernel grid size disagrees with the map"), std::string::npos) << msg;
  }
}

}  // namespace
}  // namespace supsafe
