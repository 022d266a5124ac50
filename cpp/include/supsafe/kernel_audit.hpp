#pragma once
/// Soundness audit of a viability kernel: sample continuous states inside kernel cells, simulate
/// every mode through the real vehicle model for one transition, and count the samples from which
/// no mode keeps the car collision-free and ends in the kernel.

#include <array>
#include <cstdint>
#include <vector>

#include "supsafe/grid.hpp"
#include "supsafe/kernel.hpp"

namespace supsafe {

struct KernelAuditOptions {
  std::int64_t samples = 100000;  ///< continuous states drawn (uniformly over the kernel's states)
  std::uint64_t seed = 0;         ///< results depend on (seed, samples) only, not on threads
  int threads = 0;                ///< <= 0: hardware concurrency
  int max_examples = 10;          ///< violating start states kept for inspection
};

struct KernelAuditResult {
  std::int64_t samples = 0;
  std::int64_t violations = 0;     ///< samples with no mode that passes
  std::int64_t all_collide = 0;    ///< of those, samples where every mode's footprint collided
  double violation_rate = 0.0;     ///< violations / samples (0 for an empty kernel)
  double seconds = 0.0;
  /// First violating starts (by sample index): x, y, steer, speed, yaw, yaw rate, slip, then the
  /// FIFO commands (steer_delay_steps of them, zero-padded to 2).
  std::vector<std::array<double, 9>> examples;
};

/// Draws `samples` states: a kernel state uniformly among the safe ones; x, y, yaw uniformly inside
/// its cell and heading bin; speed = params.speed; steering uniformly inside its steering bin (paper:
/// over the whole steering range, since its kernel does not know the steering); yaw rate and slip
/// from a random history (settled at a random steering, ramped into the sampled steering at a random
/// rate up to sv_max, held for 0–5 steps); FIFO commands uniform over ±max_steer. For each mode it
/// runs one transition through supsafe::Vehicle and checks at every physics step that the car's
/// rectangle — grown by the robust margin (rounded corners); the bare rectangle for the paper profile
/// — overlaps no occupied map cell and stays on the map; the end state must be is_safe(). Throws
/// std::invalid_argument when `map` is not the kernel's map (hash) or for samples < 0.
KernelAuditResult audit_kernel(const ViabilityKernel& kernel, const OccupancyGrid& map,
                               const KernelAuditOptions& options = {});

}  // namespace supsafe
