#pragma once
/// Latency measurement of a real-time call, for the binding's benchmark functions (not installed): each call timed on its own with the
/// steady clock, summarised as median / p99 / max. Allocates only for the samples, before timing.

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <vector>

namespace supsafe::bindings {

struct LatencySummary {
  std::size_t calls = 0;
  double median_us = 0.0;
  double p99_us = 0.0;
  double max_us = 0.0;
  double mean_us = 0.0;
};

/// Times `call(k)` for k = 0 .. calls-1 (the caller cycles its inputs by k).
template <typename Call>
LatencySummary measure_latency(std::size_t calls, Call&& call) {
  std::vector<double> us(calls);
  using clock = std::chrono::steady_clock;
  for (std::size_t k = 0; k < calls; ++k) {
    const auto t0 = clock::now();
    call(k);
    const auto t1 = clock::now();
    us[k] = std::chrono::duration<double, std::micro>(t1 - t0).count();
  }
  LatencySummary s;
  s.calls = calls;
  if (calls == 0) return s;
  double total = 0.0;
  for (double v : us) total += v;
  s.mean_us = total / static_cast<double>(calls);
  s.max_us = *std::max_element(us.begin(), us.end());
  auto at = [&](double q) {
    const std::size_t idx = std::min(calls - 1, static_cast<std::size_t>(q * static_cast<double>(calls - 1) + 0.5));
    std::nth_element(us.begin(), us.begin() + static_cast<std::ptrdiff_t>(idx), us.end());
    return us[idx];
  };
  s.p99_us = at(0.99);
  s.median_us = at(0.5);
  return s;
}

}  // namespace supsafe::bindings
