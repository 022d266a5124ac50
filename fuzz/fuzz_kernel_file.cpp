// libFuzzer target: the kernel file reader (ViabilityKernel::load against a fixed map and the two
// fixed parameter sets of fuzz_support.hpp). The checksum is patched in, so the fuzzer explores the
// header, the run-length sections and their consistency checks. Loading must either succeed or
// throw std::runtime_error / std::invalid_argument; anything else is a finding.
#include <cstring>
#include <stdexcept>
#include <vector>

#include "fuzz_support.hpp"
#include "supsafe/kernel.hpp"

namespace {

const supsafe::OccupancyGrid& map() {
  static const supsafe::OccupancyGrid m = supsafe::fuzz::fuzz_ring_map();
  return m;
}

void try_load(const std::string& path, const supsafe::KernelParams& params) {
  try {
    const supsafe::ViabilityKernel k = supsafe::ViabilityKernel::load(path, map(), params);
    // A loaded kernel answers lookups anywhere (noexcept, in bounds).
    const auto& o = map().origin();
    for (double d = -0.5; d < 4.5; d += 0.37) {
      (void)k.is_safe(o.x + d, o.y + 0.3 * d, d, 0.05);
      (void)k.safe_modes(o.x + 0.7 * d, o.y + d, -d, -0.1);
      (void)k.drivable(o.x + d, o.y + d, 2 * d);
    }
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static supsafe::fuzz::ScratchDir dir;
  std::vector<std::uint8_t> bytes(data, data + size);
  if (bytes.size() >= 24) {
    const std::uint64_t sum = supsafe::fuzz::fnv1a(bytes.data(), bytes.size() - 8);
    for (int b = 0; b < 8; ++b) bytes[bytes.size() - 8 + b] = static_cast<std::uint8_t>(sum >> (8 * b));
  }
  const std::string path = dir.write("input.kernel", bytes.data(), bytes.size());
  try_load(path, supsafe::fuzz::fuzz_paper_params());
  try_load(path, supsafe::fuzz::fuzz_robust_params());
  return 0;
}
