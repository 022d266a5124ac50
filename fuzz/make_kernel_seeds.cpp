// Writes the kernel-file target's seeds: the fixed map's kernel for each fixed parameter set
// (fuzz_support.hpp); with TABLE_DIR, the table-cache target's seed too (the cache file of the fixed
// speed parameters). Usage: make_kernel_seeds OUT_DIR [TABLE_DIR]. .ci/sanitizers runs it before
// fuzzing so the seeds match this build's successor table even when the committed ones are stale.
#include <cstdio>
#include <string>

#include "fuzz_support.hpp"
#include "supsafe/kernel.hpp"
#include "table_cache.hpp"

int main(int argc, char** argv) {
  if (argc != 2 && argc != 3) {
    std::fprintf(stderr, "usage: %s OUT_DIR [TABLE_DIR]\n", argv[0]);
    return 2;
  }
  const std::string out = argv[1];
  const supsafe::OccupancyGrid map = supsafe::fuzz::fuzz_ring_map();
  const auto paper = supsafe::ViabilityKernel::build(map, supsafe::fuzz::fuzz_paper_params(), 1);
  const auto robust = supsafe::ViabilityKernel::build(map, supsafe::fuzz::fuzz_robust_params(), 1);
  if (argc == 3) {
    const supsafe::KernelParams speed = supsafe::fuzz::fuzz_speed_params();
    (void)supsafe::detail::cached_table(speed, 1, argv[2], false);
    std::printf("table seed: %s\n", supsafe::detail::table_cache_path(argv[2], speed).c_str());
  }
  paper.save(out + "/paper.kernel");
  robust.save(out + "/robust.kernel");
  std::printf("paper: %llu of %llu drivable states safe; robust: %llu of %llu\n",
              static_cast<unsigned long long>(paper.stats().safe_states),
              static_cast<unsigned long long>(paper.stats().drivable_states),
              static_cast<unsigned long long>(robust.stats().safe_states),
              static_cast<unsigned long long>(robust.stats().drivable_states));
  return 0;
}
