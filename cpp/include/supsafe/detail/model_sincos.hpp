#pragma once
/// Implementation detail (not part of the API): sine and cosine of one angle for the vehicle model.
/// The model takes sin/cos of the heading four times per RK4 step, and libm's sincos was 45 % of a
/// step (the step is the supervisor check's and the kernel table's inner loop). Angles there are a
/// few radians, so this reduces by π/2 in three exact parts (Cody–Waite) and sums the Taylor series
/// far enough that its truncation (below 1e-19) is dwarfed by rounding: within 2 ulp of libm's
/// results (tests/cpp/test_vehicle.cpp checks it). |x| > 2^19 and non-finite x go to libm.

#include <cmath>

namespace supsafe::detail {

inline void model_sincos(double x, double& s, double& c) noexcept {
  if (!(std::abs(x) <= 524288.0)) {  // 2^19 (and NaN, ±inf): n·kPio2Hi would not be exact
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  // π/2 = kPio2Hi + kPio2Mid + kPio2Lo; the first two have 33 significant bits, so n·part is exact.
  constexpr double kTwoOverPi = 0x1.45f306dc9c883p-1;
  constexpr double kPio2Hi = 0x1.921fb544p+0;
  constexpr double kPio2Mid = 0x1.0b4611a6p-34;
  constexpr double kPio2Lo = 0x1.3198a2e037073p-69;
  // Round to the nearest integer by adding and removing 1.5·2^52 (exact for |x·2/π| < 2^51; the
  // default rounding mode), not nearbyint: without SSE4.1 that is a libm call.
  constexpr double kRound = 0x1.8p52;
  const double n = (x * kTwoOverPi + kRound) - kRound;
  const double r = ((x - n * kPio2Hi) - n * kPio2Mid) - n * kPio2Lo;  // |r| <= π/4 (+ rounding)
  const double r2 = r * r;
  // sin r = r − r³/3! + … + r¹⁷/17!, cos r = 1 − r²/2! + … + r¹⁸/18!, the polynomials in r² summed
  // by Estrin's scheme: a step's four evaluations depend on each other, so the chain's latency
  // is what costs (Horner's 16 dependent operations took as long as libm).
  const double r4 = r2 * r2, r8 = r4 * r4;
  const double sp = ((-1.0 / 6 + r2 * (1.0 / 120)) + r4 * (-1.0 / 5040 + r2 * (1.0 / 362880))) +
                    r8 * ((-1.0 / 39916800 + r2 * (1.0 / 6227020800)) +
                          r4 * (-1.0 / 1307674368000 + r2 * (1.0 / 355687428096000)));
  const double cp = ((1.0 / 24 + r2 * (-1.0 / 720)) + r4 * (1.0 / 40320 + r2 * (-1.0 / 3628800))) +
                    r8 * ((1.0 / 479001600 + r2 * (-1.0 / 87178291200)) +
                          r4 * (1.0 / 20922789888000 + r2 * (-1.0 / 6402373705728000)));
  const double sr = r + r * r2 * sp;
  const double cr = 1.0 - 0.5 * r2 + r4 * cp;
  switch (static_cast<long>(n) & 3) {
    case 0: s = sr; c = cr; break;
    case 1: s = cr; c = -sr; break;
    case 2: s = -sr; c = -cr; break;
    default: s = -cr; c = sr; break;
  }
}

}  // namespace supsafe::detail
