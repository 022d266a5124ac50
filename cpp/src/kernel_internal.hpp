#pragma once
// Helpers shared by the kernel's translation units (not part of the public API).
#include <array>

#include "supsafe/kernel_params.hpp"

namespace supsafe::detail {

/// Steady-state (yaw rate, slip) of the single-track model holding steering `steer` at `speed`. The model is linear in (r, β) for fixed steering and speed, so three derivative
/// evaluations give the exact equilibrium. Below the kinematic switch speed: the kinematic yaw rate.
std::array<double, 2> steady_lateral(double steer, double speed, const KernelParams& p) noexcept;

}  // namespace supsafe::detail
