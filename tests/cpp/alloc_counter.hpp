#pragma once
// Counts global operator new calls in the test binary, so tests can show a hot path allocates nothing.
#include <atomic>
#include <cstddef>

namespace supsafe_test {
std::size_t allocations() noexcept;  // operator new calls so far (all threads)
}
