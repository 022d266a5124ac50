// Successor table generation: the transition model rolled forward once per (heading, steering, mode).
#include "supsafe/detail/successor_table.hpp"

#include "kernel_internal.hpp"
#include "supsafe/detail/bits.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>

namespace supsafe::detail {
namespace {

constexpr double kPi = 3.14159265358979323846264338327950288;

/// What one simulated transition looks like at a recorded instant, in the frame of its start pose:
/// displacement (dx, dy), heading change dpsi (unwrapped), the steering angle and the speed.
struct Snapshot {
  double dx, dy, dpsi, steer, speed;
};

/// What a stopped car can still move after KernelParams::creep_steps (added to the inflation).
constexpr double kCreepResidual = 1e-6;

/// Wraps an angle difference into (-π, π].
double wrap_pi(double a) {
  while (a > kPi) a -= 2.0 * kPi;
  while (a <= -kPi) a += 2.0 * kPi;
  return a;
}

int floor_div(double x, double cell) { return static_cast<int>(std::floor(x / cell)); }

/// Physics steps (1-based) at which a transition is recorded: the intermediate checks, then the end.
/// A stopped car braking (absorbing): every step of the creep horizon, all footprint checks.
std::vector<int> recorded_steps(const KernelParams& p, bool absorbing = false) {
  if (absorbing) {
    std::vector<int> all(static_cast<std::size_t>(p.creep_steps()));
    for (std::size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k + 1);
    return all;
  }
  const int n = p.steps_per_transition();
  std::vector<int> steps;
  for (int k = 1; k <= p.intermediate_points; ++k) {
    const int s = static_cast<int>(std::lround(static_cast<double>(k) * n / (p.intermediate_points + 1)));
    if (s >= 1 && s < n && (steps.empty() || steps.back() != s)) steps.push_back(s);
  }
  steps.push_back(n);
  return steps;
}

// ---- robust: yaw rate and slip at the start of a transition -------------------------------------

/// (yaw rate, slip) after a steering history that ends at `delta0`: held at a start value for long
/// enough to settle, then ramped into delta0 at `rate` (0: held at delta0 all along). The ramps at
/// the actuator's full rate bound how far r and β can lag the steering.
std::array<double, 2> lateral_after_history(double delta0, double rate, double v0, const KernelParams& p) {
  const VehicleParams& vp = p.vehicle;
  const ModelTerms model(vp);
  const double ramp_time = 0.2;  // several time constants of the lateral dynamics at 2 m/s
  double start = std::clamp(delta0 - rate * ramp_time, vp.s_min, vp.s_max);
  State x = State::Zero();
  x[kSpeed] = v0;
  x[kSteer] = start;
  const auto settled = detail::steady_lateral(start, v0, p);
  x[kYawRate] = settled[0];
  x[kSlip] = settled[1];
  for (int k = 0; k < 100000 && x[kSteer] != delta0; ++k) {
    const double diff = delta0 - x[kSteer];
    const double sv = std::copysign(std::min(std::abs(rate), std::abs(diff) / p.dt), diff);
    x = integrate(x, ActuatorInput{sv, 0.0}, p.dt, p.integrator, model);
    x[kSpeed] = v0;  // held: the history is steering only
    if (std::abs(delta0 - x[kSteer]) < 1e-12) x[kSteer] = delta0;
  }
  return {x[kYawRate], x[kSlip]};
}

/// Simulates mode (steer, speed) from steering delta0 and speed v0 with (r, β) and the FIFO commands
/// replaced by their only effect on a bang-bang actuator: a steering rate of sign[k] * sv (k < delay).
/// Records snapshots; returns false at the first step that exceeds the friction limit.
bool simulate_robust(const KernelParams& p, double delta0, double v0, const std::array<double, 2>& lateral,
                     const int* signs, double mode, double mode_speed, const std::vector<int>& record_at,
                     Snapshot* out) {
  const VehicleParams& vp = p.vehicle;
  const ModelTerms model(vp);
  const int n = record_at.back();
  State x;
  // Start facing π so the yaw stays far from f1tenth_gym's [0, 2π) wrap during the transition.
  x << 0.0, 0.0, delta0, v0, kPi, lateral[0], lateral[1];
  double yaw_prev = kPi, yaw = kPi;
  std::size_t r = 0;
  for (int k = 0; k < n; ++k) {
    ActuatorInput u = actuator_input(mode, mode_speed, x, vp);
    if (k < p.steer_delay_steps) u.steer_rate = signs[k] > 0 ? vp.sv_max : (signs[k] < 0 ? vp.sv_min : 0.0);
    x = integrate(x, u, p.dt, p.integrator, model);
    if (p.over_friction_limit(x[kSpeed], x[kSteer])) return false;  // the snapshots are then of no use
    yaw += wrap_pi(x[kYaw] - yaw_prev);
    yaw_prev = x[kYaw];
    if (r < record_at.size() && record_at[r] == k + 1) {
      out[r] = Snapshot{-x[kX], -x[kY], yaw - kPi, x[kSteer], x[kSpeed]};  // rotate the displacement by -π
      ++r;
    }
  }
  return true;
}

/// All snapshots of one (actuator bin, mode): samples over delta0 (a), history (b), FIFO signs (c),
/// and v0 (speed kernels: nv samples over the speed bin; else 1 at the kernel speed). The steering
/// bin is split into `splits` parts sharing their boundary samples; per split and recorded instant,
/// how far apart neighbouring samples land (the sampling gap), except across a cut (see
/// steering_samples). Absorbing: a stopped car braking, followed over the creep horizon with
/// footprint checks only (no successor).
struct ModeSamples {
  int na = 0, nb = 0, nc = 0, nv = 1, nr = 0, splits = 0;
  bool absorbing = false, feasible = true;
  std::vector<double> delta;         // [a] the sampled start steering, ascending
  std::vector<char> cut;             // [a]: a and a + 1 lie on either side of a switch (no gap between)
  std::vector<int> first_a, last_a;  // [split] its first and last sample
  std::vector<Snapshot> snap;  // [((v * na + a) * nb + b) * nc + c][r]
  std::vector<double> eps_pos, eps_psi, eps_steer, eps_speed;  // [split * nr + r]
  const Snapshot& at(int v, int a, int b, int c, int r) const {
    return snap[(((static_cast<std::size_t>(v) * na + a) * nb + b) * nc + c) * nr + r];
  }
  int first(int split) const { return first_a[static_cast<std::size_t>(split)]; }
  int last(int split) const { return last_a[static_cast<std::size_t>(split)]; }
};

/// How far either side of a switch its two samples lie [rad]: the outcome moves by about this much
/// over the unsampled sliver, which kSwitchSlack covers.
constexpr double kSwitchOffset = 1e-10;
constexpr double kSwitchSlack = 1e-8;

/// The start steering samples of steering bin [lo, hi] for mode command `mode`: `steer_samples` evenly
/// spaced per split (neighbouring splits share their boundary), and both sides of every *switch* in
/// the bin. The bang-bang actuator steps the steering by whole steps of sv·dt, so where it crosses
/// the command (± the deadband) — which step pattern the transition follows — depends on the start
/// steering: at the start steerings mode ± deadband − (i·up + j·down) the pattern changes, and so
/// the chatter around the command jumps between two phases. Between switches the outcome is smooth
/// in the start steering, which is what the neighbour-gap bound needs; across one it is not (a 0.3 s
/// transition's heading change differed by 3 mrad from its sampled neighbours' on either side, on
/// a 0.9 m hairpin at 1 m/s, where the 361 heading bins are 17 mrad wide), so a switch is sampled
/// on both sides and no gap is taken across it.
void steering_samples(const KernelParams& p, double lo, double hi, double mode, int transition_steps,
                      ModeSamples& ms) {
  const VehicleParams& vp = p.vehicle;
  const double up = vp.sv_max * p.dt;
  const double down = std::min(vp.sv_max, -vp.sv_min) * p.dt;  // the actuator's -sv_max, clipped to sv_min
  const int n = transition_steps + p.steer_delay_steps;
  std::vector<double> switches;
  for (double side : {-kSteerDeadband, kSteerDeadband}) {
    if (up == down) {  // f1tenth_gym's actuator: one lattice of net step counts
      for (int k = -n; k <= n; ++k) {
        const double t = mode + side - k * up;
        if (t > lo && t < hi) switches.push_back(t);
      }
      continue;
    }
    for (int i = 0; i <= n; ++i)  // i steps up and j down before the crossing
      for (int j = 0; i + j <= n; ++j) {
        const double t = mode + side - i * up + j * down;
        if (t > lo && t < hi) switches.push_back(t);
      }
  }
  // The same net step count gives the same switch up to rounding: one each (their samples, 1e-10
  // either side, cover any rounding of 1e-12).
  std::sort(switches.begin(), switches.end());
  switches.erase(std::unique(switches.begin(), switches.end(), [](double a, double b) { return b - a < 1e-12; }),
                 switches.end());
  // The evenly spaced samples, then both sides of each switch, in one ascending list.
  std::vector<double> grid;
  for (int k = 0; k < ms.splits; ++k)
    for (int q = k == 0 ? 0 : 1; q < p.steer_samples; ++q) {
      const double a0 = lo + (hi - lo) * k / ms.splits, a1 = lo + (hi - lo) * (k + 1) / ms.splits;
      grid.push_back(q + 1 == p.steer_samples ? a1 : a0 + (a1 - a0) * q / (p.steer_samples - 1));
    }
  ms.delta = grid;
  for (const double t : switches) {
    ms.delta.push_back(std::max(lo, t - kSwitchOffset));
    ms.delta.push_back(std::min(hi, t + kSwitchOffset));
  }
  std::sort(ms.delta.begin(), ms.delta.end());
  ms.delta.erase(std::unique(ms.delta.begin(), ms.delta.end()), ms.delta.end());
  ms.na = static_cast<int>(ms.delta.size());
  const auto index_of = [&ms](double x) {
    return static_cast<int>(std::lower_bound(ms.delta.begin(), ms.delta.end(), x) - ms.delta.begin());
  };
  ms.first_a.assign(static_cast<std::size_t>(ms.splits), 0);
  ms.last_a.assign(static_cast<std::size_t>(ms.splits), 0);
  for (int k = 0; k < ms.splits; ++k) {
    ms.first_a[static_cast<std::size_t>(k)] = index_of(grid[static_cast<std::size_t>(k) * (p.steer_samples - 1)]);
    ms.last_a[static_cast<std::size_t>(k)] = index_of(grid[static_cast<std::size_t>(k + 1) * (p.steer_samples - 1)]);
  }
  // No gap across a switch: each interval holding one is at most 2 · kSwitchOffset wide.
  ms.cut.assign(ms.delta.size(), 0);
  std::size_t w = 0;
  for (std::size_t a = 0; a + 1 < ms.delta.size(); ++a) {
    while (w < switches.size() && switches[w] < ms.delta[a]) ++w;
    if (w < switches.size() && switches[w] <= ms.delta[a + 1]) ms.cut[a] = 1;
  }
}

ModeSamples sample_mode(const KernelParams& p, int act, int m, const std::vector<int>& transition_steps) {
  ModeSamples ms;
  const int s = act % p.steer_bins(), vb = act / p.steer_bins();
  ms.absorbing = p.creeps(m, vb);
  if (p.live && p.holds_standstill(m, vb)) {
    // Live: staying stopped certifies nothing by itself (a stop must lead to moving off again),
    // and holding a standstill is what the stopped bin's other states do anyway: unusable.
    ms.feasible = false;
    return ms;
  }
  const std::vector<int> creep_steps = ms.absorbing ? recorded_steps(p, true) : std::vector<int>{};
  const std::vector<int>& record_at = ms.absorbing ? creep_steps : transition_steps;
  double v_lo, v_hi;
  p.speed_bin_bounds(vb, v_lo, v_hi);
  ms.nv = p.speeds > 1 ? p.speed_samples : 1;
  double lo, hi;
  p.steer_bin_bounds(s, lo, hi);
  ms.splits = p.steer_splits;
  const double mode = p.mode_steer(m), mode_speed = p.mode_speed(m, vb);
  steering_samples(p, lo, hi, mode, record_at.back(), ms);
  const double sv = p.vehicle.sv_max;
  const std::array<double, 5> rates{-sv, -0.5 * sv, 0.0, 0.5 * sv, sv};  // ordered: neighbours are close
  ms.nb = static_cast<int>(rates.size());
  const int d = p.steer_delay_steps;
  ms.nc = 1;
  for (int k = 0; k < d; ++k) ms.nc *= 3;
  ms.nr = static_cast<int>(record_at.size());
  ms.snap.resize(static_cast<std::size_t>(ms.nv) * ms.na * ms.nb * ms.nc * ms.nr);
  for (int v = 0; v < ms.nv; ++v) {
    const double v0 = ms.nv > 1 ? v_lo + (v_hi - v_lo) * v / (ms.nv - 1) : p.speed;
    for (int a = 0; a < ms.na; ++a) {
      const double delta0 = ms.delta[static_cast<std::size_t>(a)];
      for (int b = 0; b < ms.nb; ++b) {
        const auto lateral = lateral_after_history(delta0, rates[b], v0, p);
        for (int c = 0; c < ms.nc; ++c) {
          int signs[4] = {0, 0, 0, 0};
          for (int k = 0, code = c; k < d; ++k, code /= 3) signs[k] = code % 3 - 1;
          const std::size_t at = (((static_cast<std::size_t>(v) * ms.na + a) * ms.nb + b) * ms.nc + c) * ms.nr;
          if (!simulate_robust(p, delta0, v0, lateral, signs, mode, mode_speed, record_at, &ms.snap[at])) {
            // Beyond the friction limit from this bin: never used, so nothing else about it is needed.
            ModeSamples unusable;
            unusable.absorbing = ms.absorbing;
            unusable.feasible = false;
            return unusable;
          }
        }
      }
    }
  }
  // Any continuous (delta0, history) lies within half a grid step of a sample in each sampled
  // dimension; neighbouring samples' distance bounds how far its outcome can be from theirs.
  ms.eps_pos.assign(static_cast<std::size_t>(ms.splits) * ms.nr, 0.0);
  ms.eps_psi.assign(ms.eps_pos.size(), 0.0);
  ms.eps_steer.assign(ms.eps_pos.size(), 0.0);
  ms.eps_speed.assign(ms.eps_pos.size(), 0.0);
  for (int k = 0; k < ms.splits; ++k)
    for (int r = 0; r < ms.nr; ++r) {
      double ga[4] = {0, 0, 0, 0}, gb[4] = {0, 0, 0, 0}, gv[4] = {0, 0, 0, 0};
      for (int v = 0; v < ms.nv; ++v)
        for (int a = ms.first(k); a <= ms.last(k); ++a)
          for (int b = 0; b < ms.nb; ++b)
            for (int c = 0; c < ms.nc; ++c) {
              const Snapshot& q = ms.at(v, a, b, c, r);
              auto gap = [&q](const Snapshot& o, double* g) {
                g[0] = std::max(g[0], std::hypot(o.dx - q.dx, o.dy - q.dy));
                g[1] = std::max(g[1], std::abs(o.dpsi - q.dpsi));
                g[2] = std::max(g[2], std::abs(o.steer - q.steer));
                g[3] = std::max(g[3], std::abs(o.speed - q.speed));
              };
              if (a < ms.last(k) && !ms.cut[static_cast<std::size_t>(a)]) gap(ms.at(v, a + 1, b, c, r), ga);
              if (b + 1 < ms.nb) gap(ms.at(v, a, b + 1, c, r), gb);
              if (v + 1 < ms.nv) gap(ms.at(v + 1, a, b, c, r), gv);
            }
      const std::size_t i = static_cast<std::size_t>(k) * ms.nr + r;
      ms.eps_pos[i] = 0.5 * (ga[0] + gb[0] + gv[0]) + 1e-9 + kSwitchSlack + (ms.absorbing ? kCreepResidual : 0.0);
      ms.eps_psi[i] = 0.5 * (ga[1] + gb[1] + gv[1]) + 1e-12 + kSwitchSlack;
      ms.eps_steer[i] = 0.5 * (ga[2] + gb[2] + gv[2]) + 1e-12 + kSwitchSlack;
      ms.eps_speed[i] = 0.5 * (ga[3] + gb[3] + gv[3]) + 1e-12;
    }
  return ms;
}

/// What the projection per heading needs of one (steering split, instant): the convex hull of the
/// sampled displacements (the box of rotated points is the box of the rotated hull) and the ranges.
struct Summary {
  std::vector<std::pair<double, double>> hull;
  double reach = 0, psi0 = 0, psi1 = 0, steer0 = 0, steer1 = 0, speed0 = 0, speed1 = 0;
  double eps_pos = 0, eps_psi = 0, eps_steer = 0, eps_speed = 0;
};

double cross(const std::pair<double, double>& o, const std::pair<double, double>& a, const std::pair<double, double>& b) {
  return (a.first - o.first) * (b.second - o.second) - (a.second - o.second) * (b.first - o.first);
}

std::vector<std::pair<double, double>> convex_hull(std::vector<std::pair<double, double>> pts) {
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return pts;
  std::vector<std::pair<double, double>> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {  // monotone chain, lower then upper
    while (k >= 2 && cross(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross(h[k - 2], h[k - 1], pts[i - 1]) <= 0) --k;
    h[k++] = pts[i - 1];
  }
  // An exact-size copy: h's capacity is twice the samples, and a speed kernel keeps thousands of
  // hulls (one per mode, steering split and instant) of a dozen points each until the projection.
  return std::vector<std::pair<double, double>>(h.begin(), h.begin() + static_cast<std::ptrdiff_t>(k - 1));
}

std::vector<Summary> summarize(const ModeSamples& ms) {
  std::vector<Summary> out(static_cast<std::size_t>(ms.splits) * ms.nr);
  for (int ks = 0; ks < ms.splits; ++ks)
    for (int r = 0; r < ms.nr; ++r) {
      Summary& su = out[static_cast<std::size_t>(ks) * ms.nr + r];
      std::vector<std::pair<double, double>> pts;
      su.psi0 = su.steer0 = su.speed0 = 1e300;
      su.psi1 = su.steer1 = su.speed1 = -1e300;
      for (int v = 0; v < ms.nv; ++v)
        for (int a = ms.first(ks); a <= ms.last(ks); ++a)
          for (int b = 0; b < ms.nb; ++b)
            for (int c = 0; c < ms.nc; ++c) {
              const Snapshot& z = ms.at(v, a, b, c, r);
              pts.emplace_back(z.dx, z.dy);
              su.reach = std::max(su.reach, std::hypot(z.dx, z.dy));
              su.psi0 = std::min(su.psi0, z.dpsi);
              su.psi1 = std::max(su.psi1, z.dpsi);
              su.steer0 = std::min(su.steer0, z.steer);
              su.steer1 = std::max(su.steer1, z.steer);
              su.speed0 = std::min(su.speed0, z.speed);
              su.speed1 = std::max(su.speed1, z.speed);
            }
      su.hull = convex_hull(std::move(pts));
      const std::size_t ei = static_cast<std::size_t>(ks) * ms.nr + r;
      su.eps_pos = ms.eps_pos[ei];
      su.eps_psi = ms.eps_psi[ei];
      su.eps_steer = ms.eps_steer[ei];
      su.eps_speed = ms.eps_speed[ei];
    }
  return out;
}

// ---- item collection ------------------------------------------------------------------------------

std::uint64_t key(int di, int dj, int h, int s) {
  // Order-preserving packing of the four small integers (di, dj biased into 16 bits).
  return (static_cast<std::uint64_t>(di + 32768) << 48) | (static_cast<std::uint64_t>(dj + 32768) << 32) |
         (static_cast<std::uint64_t>(h) << 16) | static_cast<std::uint64_t>(s);
}
int key_di(std::uint64_t k) { return static_cast<int>((k >> 48) & 0xffff) - 32768; }
int key_dj(std::uint64_t k) { return static_cast<int>((k >> 32) & 0xffff) - 32768; }
int key_h(std::uint64_t k) { return static_cast<int>((k >> 16) & 0xffff); }
int key_s(std::uint64_t k) { return static_cast<int>(k & 0xffff); }

/// One entry's items as runs along rows (SuccessorTable::endpoints_begin).
struct EntryRuns {
  std::vector<CellRun> end;
  ActuatorRange bins{0, 0, 0, 0};
  std::vector<CellRun> checks;
};

/// Sorts the items `keys` (key(di, dj, h, s), any order, each once) by row (h, s, dj), then di, and
/// appends make(dj, h, s, di, n) for each run of neighbouring cells of a row.
template <typename Run, typename Make>
void append_runs(const std::vector<std::uint64_t>& keys, std::vector<std::uint64_t>& by_row, std::vector<Run>& out,
                 Make make) {
  by_row.clear();
  for (auto k : keys)
    by_row.push_back((static_cast<std::uint64_t>(key_h(k)) << 48) | (static_cast<std::uint64_t>(key_s(k)) << 32) |
                     (static_cast<std::uint64_t>(key_dj(k) + 32768) << 16) |
                     static_cast<std::uint64_t>(key_di(k) + 32768));
  std::sort(by_row.begin(), by_row.end());
  for (std::size_t q = 0; q < by_row.size();) {
    std::size_t r = q + 1;
    while (r < by_row.size() && (by_row[r] >> 16) == (by_row[q] >> 16) &&
           (by_row[r] & 0xffff) == (by_row[r - 1] & 0xffff) + 1)
      ++r;
    const std::uint64_t k = by_row[q];
    out.push_back(make(static_cast<std::int16_t>(static_cast<int>((k >> 16) & 0xffff) - 32768),
                       static_cast<std::int16_t>(k >> 48), static_cast<std::int16_t>((k >> 32) & 0xffff),
                       static_cast<std::int16_t>(static_cast<int>(k & 0xffff) - 32768),
                       static_cast<std::int16_t>(r - q)));
    q = r;
  }
}

/// The entry's runs from its endpoint cells and footprint-check items (keys with s = 0) and the
/// actuator bins of the endpoints.
EntryRuns to_runs(const std::vector<std::uint64_t>& end_cells, ActuatorRange bins,
                  const std::vector<std::uint64_t>& check_keys) {
  EntryRuns out;
  out.bins = bins;
  std::vector<std::uint64_t> by_row;
  const auto cell_run = [](std::int16_t dj, std::int16_t h, std::int16_t, std::int16_t di, std::int16_t n) {
    return CellRun{dj, h, di, n};
  };
  append_runs(end_cells, by_row, out.end, cell_run);
  append_runs(check_keys, by_row, out.checks, cell_run);
  return out;
}

void sort_unique(std::vector<std::uint64_t>& v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
}

int wrap_bin(int h, int n) { return ((h % n) + n) % n; }

/// A box of items: cells [i_lo, i_hi] × [j_lo, j_hi] in heading bins [h_lo, h_hi] (unwrapped).
struct ItemBox {
  int i_lo, i_hi, j_lo, j_hi, h_lo, h_hi;
};

/// What entry (h, s, u, m) must check, as boxes: every cell / heading bin / actuator bin that the
/// continuous start set (cell × heading split × steering split × histories × FIFO) can reach.
/// Endpoints: kernel heading bins, each box in every actuator bin of [s_lo, s_hi] × [v_lo, v_hi];
/// checks: the finer footprint-check bins.
struct EntryBoxes {
  std::vector<ItemBox> end, checks;
  int s_lo = 0, s_hi = 0, v_lo = 0, v_hi = 0;
  void clear() {
    end.clear();
    checks.clear();
    s_lo = s_hi = v_lo = v_hi = 0;  // an entry without endpoints (a creep) keeps the range 0
  }
};

/// The boxes of entry (h, s, u, m) from the mode's samples. Sub-cell u = heading split kh ×
/// steer_splits + steering split ks.
void robust_boxes(const KernelParams& p, int h, int kh, int ks, const ModeSamples& ms, const std::vector<Summary>& sums,
                  EntryBoxes& out) {
  const double cs = p.cell_size();
  const double bw = p.heading_bin_width();
  const double split = bw / p.heading_splits;
  const int nps = p.heading_samples;
  const double sub = split / nps;  // heading interval around each heading sample
  out.clear();
  for (int r = 0; r < ms.nr; ++r) {
    const bool endpoint = r == ms.nr - 1 && !ms.absorbing;
    const Summary& su = sums[static_cast<std::size_t>(ks) * ms.nr + r];
    if (endpoint) {
      const double lo = std::clamp(su.steer0 - su.eps_steer, p.vehicle.s_min, p.vehicle.s_max);
      const double hi = std::clamp(su.steer1 + su.eps_steer, p.vehicle.s_min, p.vehicle.s_max);
      out.s_lo = p.steer_bin(lo);
      out.s_hi = p.steer_bin(hi);
      out.v_lo = out.v_hi = 0;
      if (p.speeds > 1) {
        // Speeds stay in [0, top level]: the controller never overshoots its command.
        out.v_lo = p.speed_bin(std::clamp(su.speed0 - su.eps_speed, 0.0, p.speed));
        out.v_hi = p.speed_bin(std::clamp(su.speed1 + su.eps_speed, 0.0, p.speed));
      }
    }
    for (int k = 0; k < nps; ++k) {
      const double psi0 = h * bw - 0.5 * bw + kh * split + (k + 0.5) * sub;
      const double c = std::cos(psi0), sn = std::sin(psi0);
      double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
      for (const auto& [dx, dy] : su.hull) {
        const double X = c * dx - sn * dy, Y = sn * dx + c * dy;
        x0 = std::min(x0, X);
        x1 = std::max(x1, X);
        y0 = std::min(y0, Y);
        y1 = std::max(y1, Y);
      }
      // The start heading varies ±sub/2 around psi0: that rotates the displacement by at most
      // reach * sub / 2 and shifts the end heading by sub / 2. The start position spans the cell.
      const double e = su.eps_pos + su.reach * 0.5 * sub;
      const double ep = su.eps_psi + 0.5 * sub;
      const double hw = endpoint ? bw : bw / p.check_heading_factor;
      ItemBox b{floor_div(x0 - e, cs), floor_div(x1 + e + cs, cs), floor_div(y0 - e, cs), floor_div(y1 + e + cs, cs),
                static_cast<int>(std::floor((psi0 + su.psi0 - ep) / hw + 0.5)),
                static_cast<int>(std::floor((psi0 + su.psi1 + ep) / hw + 0.5))};
      if (std::max({std::abs(b.i_lo), std::abs(b.i_hi), std::abs(b.j_lo), std::abs(b.j_hi)}) > 16000)
        throw std::logic_error("supsafe: a successor more than 16000 cells away");
      (endpoint ? out.end : out.checks).push_back(b);
    }
  }
}

/// The reference projection: every item of every box, one by one, sorted and deduplicated; the
/// implied footprint checks (a cell and fine heading bin inside an endpoint successor's bin: the
/// kernel lies inside K⁰, and K⁰_f contains K⁰ on the fine bins of each kernel bin) removed.
EntryRuns runs_by_cells(const KernelParams& p, const EntryBoxes& b) {
  std::vector<std::uint64_t> end_keys, check_keys;
  const int nh = p.headings, f = p.check_heading_factor, nf = p.check_headings();
  for (const ItemBox& x : b.end)
    for (int di = x.i_lo; di <= x.i_hi; ++di)
      for (int dj = x.j_lo; dj <= x.j_hi; ++dj)
        for (int hh = x.h_lo; hh <= x.h_hi; ++hh)
          for (int vv = b.v_lo; vv <= b.v_hi; ++vv)
            for (int ss = b.s_lo; ss <= b.s_hi; ++ss)
              end_keys.push_back(key(di, dj, wrap_bin(hh, nh), p.actuator_bin(ss, vv)));
  for (const ItemBox& x : b.checks)
    for (int di = x.i_lo; di <= x.i_hi; ++di)
      for (int dj = x.j_lo; dj <= x.j_hi; ++dj)
        for (int hh = x.h_lo; hh <= x.h_hi; ++hh) check_keys.push_back(key(di, dj, wrap_bin(hh, nf), 0));
  sort_unique(end_keys);
  sort_unique(check_keys);
  std::vector<std::uint64_t> end_cells;
  for (auto k : end_keys)
    for (int q = -(f - 1) / 2; q <= (f - 1) / 2; ++q)
      end_cells.push_back(key(key_di(k), key_dj(k), wrap_bin(key_h(k) * f + q, nf), 0));
  sort_unique(end_cells);
  check_keys.erase(std::remove_if(check_keys.begin(), check_keys.end(),
                                  [&](std::uint64_t k) {
                                    return std::binary_search(end_cells.begin(), end_cells.end(), k);
                                  }),
                   check_keys.end());
  // The endpoint items are every cell in every actuator bin of the range: the cells of the first.
  const int a0 = p.actuator_bin(b.s_lo, b.v_lo);
  std::vector<std::uint64_t> cells;
  for (auto k : end_keys)
    if (key_s(k) == a0) cells.push_back(key(key_di(k), key_dj(k), key_h(k), 0));
  const std::size_t bins = static_cast<std::size_t>(b.s_hi - b.s_lo + 1) * (b.v_hi - b.v_lo + 1);
  if (cells.size() * bins != end_keys.size())
    throw std::logic_error("supsafe: an entry's endpoints are not the same cells in each actuator bin");
  const auto i16 = [](int v) { return static_cast<std::int16_t>(v); };
  return to_runs(cells, ActuatorRange{i16(b.s_lo), i16(b.s_hi), i16(b.v_lo), i16(b.v_hi)}, check_keys);
}

/// The fast projection, equal to runs_by_cells run for run: the boxes are marked as bit rows (one
/// per wrapped heading bin and dj, bits along di) and the runs read off the rows in order. About
/// ten times faster on speed kernels, whose endpoint boxes span several actuator bins.
class RowProjection {
 public:
  RowProjection(int kernel_bins, int check_bins) : end_(kernel_bins), checks_(check_bins) {}

  EntryRuns project(const KernelParams& p, const EntryBoxes& b) {
    EntryRuns out;
    end_.mark(b.end);
    checks_.mark(b.checks);
    // Implied checks: each endpoint cell, in the fine bins of its kernel bin.
    const int f = p.check_heading_factor, nf = p.check_headings();
    for (std::size_t q = 0; q < end_.bins.size(); ++q)
      for (int fine = -(f - 1) / 2; fine <= (f - 1) / 2; ++fine) {
        const int hc = wrap_bin(end_.bins[q] * f + fine, nf);
        if (checks_.slot_of[hc] < 0) continue;
        for (int dj = end_.j0; dj <= end_.j1; ++dj) {
          if (dj < checks_.j0 || dj > checks_.j1) continue;
          const std::uint64_t* er = end_.row(static_cast<int>(q), dj);
          std::uint64_t* cr = checks_.row(checks_.slot_of[hc], dj);
          for (int w = 0; w < end_.words; ++w)
            for (std::uint64_t x = er[w]; x; x &= x - 1) {
              const int ci = end_.i0 + 64 * w + detail::lowest_bit(x) - checks_.i0;
              if (ci >= 0 && ci < 64 * checks_.words) cr[ci >> 6] &= ~(std::uint64_t{1} << (ci & 63));
            }
        }
      }
    const auto i16 = [](int v) { return static_cast<std::int16_t>(v); };
    out.bins = ActuatorRange{i16(b.s_lo), i16(b.s_hi), i16(b.v_lo), i16(b.v_hi)};
    for (std::size_t q = 0; q < end_.bins.size(); ++q)
      for (int dj = end_.j0; dj <= end_.j1; ++dj)
        end_.runs(static_cast<int>(q), dj, [&](int di, int n) {
          out.end.push_back(CellRun{i16(dj), i16(end_.bins[q]), i16(di), i16(n)});
        });
    for (std::size_t q = 0; q < checks_.bins.size(); ++q)
      for (int dj = checks_.j0; dj <= checks_.j1; ++dj)
        checks_.runs(static_cast<int>(q), dj, [&](int di, int n) {
          out.checks.push_back(CellRun{i16(dj), i16(checks_.bins[q]), i16(di), i16(n)});
        });
    end_.reset();
    checks_.reset();
    return out;
  }

 private:
  /// Bit rows over the boxes' bounding box: slot q (wrapped bin bins[q], ascending), row dj, bits
  /// along di from i0.
  struct Rows {
    explicit Rows(int nbins) : slot_of(static_cast<std::size_t>(nbins), -1), nbins_(nbins) {}
    std::vector<int> slot_of, bins;
    std::vector<std::uint64_t> bits;
    int i0 = 0, j0 = 0, j1 = -1, words = 0;

    std::uint64_t* row(int q, int dj) {
      return bits.data() + (static_cast<std::size_t>(q) * (j1 - j0 + 1) + (dj - j0)) * words;
    }
    void mark(const std::vector<ItemBox>& boxes) {
      if (boxes.empty()) return;
      int i1 = boxes[0].i_hi;
      i0 = boxes[0].i_lo;
      j0 = boxes[0].j_lo;
      j1 = boxes[0].j_hi;
      for (const ItemBox& x : boxes) {
        i0 = std::min(i0, x.i_lo);
        i1 = std::max(i1, x.i_hi);
        j0 = std::min(j0, x.j_lo);
        j1 = std::max(j1, x.j_hi);
        for (int hh = x.h_lo; hh <= x.h_hi; ++hh) {
          const int hb = wrap_bin(hh, nbins_);
          if (slot_of[hb] < 0) {
            slot_of[hb] = 0;
            bins.push_back(hb);
          }
        }
      }
      std::sort(bins.begin(), bins.end());
      for (std::size_t q = 0; q < bins.size(); ++q) slot_of[bins[q]] = static_cast<int>(q);
      words = (i1 - i0) / 64 + 1;
      bits.assign(bins.size() * static_cast<std::size_t>(j1 - j0 + 1) * words, 0);
      for (const ItemBox& x : boxes)
        for (int hh = x.h_lo; hh <= x.h_hi; ++hh) {
          const int q = slot_of[wrap_bin(hh, nbins_)];
          for (int dj = x.j_lo; dj <= x.j_hi; ++dj) {
            std::uint64_t* r = row(q, dj);
            for (int b = x.i_lo - i0; b <= x.i_hi - i0;) {  // bits [b, end of word or of the box]
              const int take = std::min(64 - (b & 63), x.i_hi - i0 + 1 - b);
              r[b >> 6] |= (take == 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << take) - 1)) << (b & 63);
              b += take;
            }
          }
        }
    }
    /// emit(di, n) for each run of set bits of row (q, dj), in order.
    template <typename Emit>
    void runs(int q, int dj, Emit emit) {
      const std::uint64_t* r = row(q, dj);
      int start = -1;
      for (int w = 0; w < words; ++w) {
        const std::uint64_t x = r[w];
        for (int b = 0; b < 64;) {
          const std::uint64_t rest = (start < 0 ? x : ~x) >> b;
          if (!rest) break;
          b += detail::lowest_bit(rest);
          if (start < 0) {
            start = 64 * w + b;
          } else {
            emit(i0 + start, 64 * w + b - start);
            start = -1;
          }
        }
      }
      if (start >= 0) emit(i0 + start, 64 * words - start);
    }
    void reset() {
      for (int hb : bins) slot_of[hb] = -1;
      bins.clear();
      j1 = j0 - 1;
    }

   private:
    int nbins_;
  };
  Rows end_, checks_;
};

/// Paper items of entry (h, m): the authors' kinematic bicycle from the cell centre, steering = mode,
/// Euler substeps; the cell and the nearest heading bin at each recorded instant.
EntryRuns paper_items(const KernelParams& p, int h, int m, const std::vector<int>& record_at) {
  const double cs = p.cell_size();
  const double wheelbase = p.vehicle.lf + p.vehicle.lr;
  const double delta = p.mode_steer(m);
  double x = 0.5 * cs, y = 0.5 * cs, psi = h * p.heading_bin_width();
  std::vector<std::uint64_t> end_keys, check_keys;
  std::size_t r = 0;
  for (int k = 0; k < p.steps_per_transition(); ++k) {
    const double nx = x + p.speed * std::cos(psi) * p.dt;
    const double ny = y + p.speed * std::sin(psi) * p.dt;
    psi += p.speed / wheelbase * std::tan(delta) * p.dt;
    x = nx;
    y = ny;
    if (r < record_at.size() && record_at[r] == k + 1) {
      const int di = floor_div(x, cs), dj = floor_div(y, cs), hb = p.heading_bin(psi);
      if (r + 1 == record_at.size()) end_keys.push_back(key(di, dj, hb, 0));
      else check_keys.push_back(key(di, dj, hb, 0));
      ++r;
    }
  }
  sort_unique(check_keys);
  return to_runs(end_keys, ActuatorRange{0, 0, 0, 0}, check_keys);
}

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  const unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(hc);
}

}  // namespace

std::array<double, 2> steady_lateral(double steer, double speed, const KernelParams& p) noexcept {
  const VehicleParams& vp = p.vehicle;
  if (speed < kKinematicSpeed) return {speed / (vp.lf + vp.lr) * std::tan(steer), 0.0};
  State x = State::Zero();
  x[kSpeed] = speed;
  x[kSteer] = steer;
  const State f0 = dynamics(x, 0.0, 0.0, vp);
  x[kYawRate] = 1.0;
  const State fr = dynamics(x, 0.0, 0.0, vp);
  x[kYawRate] = 0.0;
  x[kSlip] = 1.0;
  const State fb = dynamics(x, 0.0, 0.0, vp);
  // [r_dot, beta_dot] = A [r, beta] + f0: solve A z = -f0.
  const double a11 = fr[kYawRate] - f0[kYawRate], a12 = fb[kYawRate] - f0[kYawRate];
  const double a21 = fr[kSlip] - f0[kSlip], a22 = fb[kSlip] - f0[kSlip];
  const double det = a11 * a22 - a12 * a21;
  if (!(std::abs(det) > 0.0)) return {0.0, 0.0};
  return {(-f0[kYawRate] * a22 + f0[kSlip] * a12) / det, (-a11 * f0[kSlip] + a21 * f0[kYawRate]) / det};
}

SuccessorTable SuccessorTable::generate(const KernelParams& p, int threads) {
  return generate(p, threads, Projection::Rows);
}

SuccessorTable SuccessorTable::generate_reference(const KernelParams& p) { return generate(p, 1, Projection::Cells); }

SuccessorTable SuccessorTable::generate(const KernelParams& p, int threads, Projection projection) {
  p.validate();
  const std::vector<int> record_at = recorded_steps(p);
  const int nh = p.headings, ns = p.actuator_bins(), nu = p.sub_cells(), nm = p.mode_count();
  std::vector<EntryRuns> items(static_cast<std::size_t>(nh) * ns * nu * nm);
  // Per (actuator bin, mode): whether the mode keeps within the friction limit from that bin.
  std::vector<std::uint8_t> usable(static_cast<std::size_t>(ns) * nm, 1);
  const int nt = std::max(1, std::min(resolve_threads(threads), nh));

  if (p.profile == KernelProfile::Robust) {
    // The body-frame samples depend on (s, m) only; each heading bin rotates them.
    std::vector<ModeSamples> samples(static_cast<std::size_t>(ns) * nm);
    std::vector<std::vector<Summary>> sums(samples.size());
    auto sample_work = [&](int t) {
      for (int e = t; e < ns * nm; e += nt) {
        samples[e] = sample_mode(p, e / nm, e % nm, record_at);
        sums[e] = summarize(samples[e]);
        // The summaries are all the projection reads: free the snapshots (GBs for speed kernels).
        samples[e].snap = std::vector<Snapshot>{};
      }
    };
    auto project_work = [&](int t) {
      EntryBoxes boxes;
      RowProjection rows(nh, p.check_headings());
      for (int h = t; h < nh; h += nt)
        for (int s = 0; s < ns; ++s)
          for (int u = 0; u < nu; ++u)
            for (int m = 0; m < nm; ++m) {
              // A mode beyond the friction limit is never used from this bin: no items needed.
              if (!samples[s * nm + m].feasible) continue;
              robust_boxes(p, h, u / p.steer_splits, u % p.steer_splits, samples[s * nm + m], sums[s * nm + m], boxes);
              items[((static_cast<std::size_t>(h) * ns + s) * nu + u) * nm + m] =
                  projection == Projection::Rows ? rows.project(p, boxes) : runs_by_cells(p, boxes);
            }
    };
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (int t = 1; t < nt; ++t) pool.emplace_back(sample_work, t);
    sample_work(0);
    for (auto& th : pool) th.join();
    const auto t1 = std::chrono::steady_clock::now();
    for (std::size_t e = 0; e < samples.size(); ++e) usable[e] = samples[e].feasible ? 1 : 0;
    pool.clear();
    for (int t = 1; t < nt; ++t) pool.emplace_back(project_work, t);
    project_work(0);
    for (auto& th : pool) th.join();
    if (std::getenv("SUPSAFE_KERNEL_DEBUG"))
      std::fprintf(stderr, "supsafe successor table: sampling %.2f s, projection %.2f s\n",
                   std::chrono::duration<double>(t1 - t0).count(),
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count());
  } else {
    for (int h = 0; h < nh; ++h)
      for (int m = 0; m < nm; ++m) items[static_cast<std::size_t>(h) * nm + m] = paper_items(p, h, m, record_at);
  }

  SuccessorTable t;
  t.headings_ = nh;
  t.bins_ = ns;
  t.steer_bins_ = p.steer_bins();
  t.sub_cells_ = nu;
  t.modes_ = nm;
  t.check_headings_ = p.check_headings();
  t.usable_ = std::move(usable);
  t.endpoint_start_.assign(1, 0);
  t.check_start_.assign(1, 0);
  // Exact sizes first, and each entry's items freed once copied: the peak stays near one table
  // (speed kernels have hundreds of thousands of entries and GBs of footprint checks).
  std::size_t n_end = 0, n_checks = 0;
  for (const auto& it : items) {
    n_end += it.end.size();
    n_checks += it.checks.size();
  }
  t.endpoints_.reserve(n_end);
  t.checks_.reserve(n_checks);
  t.endpoint_start_.reserve(items.size() + 1);
  t.endpoint_bins_.reserve(items.size());
  t.check_start_.reserve(items.size() + 1);
  for (auto& it : items) {
    t.endpoints_.insert(t.endpoints_.end(), it.end.begin(), it.end.end());
    t.checks_.insert(t.checks_.end(), it.checks.begin(), it.checks.end());
    t.endpoint_start_.push_back(static_cast<std::uint32_t>(t.endpoints_.size()));
    t.endpoint_bins_.push_back(it.bins);
    t.check_start_.push_back(static_cast<std::uint32_t>(t.checks_.size()));
    it = EntryRuns{};
  }
  t.finish();
  return t;
}

void SuccessorTable::finish() {
  max_di_ = max_dj_ = min_di_ = max_di_pos_ = 0;
  auto take = [this](int di, int n, int dj) {
    max_di_ = std::max({max_di_, std::abs(di), std::abs(di + n - 1)});
    max_dj_ = std::max(max_dj_, std::abs(dj));
    min_di_ = std::min(min_di_, di);
    max_di_pos_ = std::max(max_di_pos_, di + n - 1);
  };
  for (const auto& s : endpoints_) take(s.di, s.n, s.dj);
  for (const auto& c : checks_) take(c.di, c.n, c.dj);
}

void SuccessorTable::expand(int e, std::vector<KernelSuccessor>& endpoints,
                            std::vector<KernelFootprintCheck>& checks) const {
  const ActuatorRange& a = endpoint_bins(e);
  for (auto first = endpoints_begin(e); first != endpoints_end(e);) {
    auto last = first;  // the runs of one heading bin: [first, last)
    while (last != endpoints_end(e) && last->h == first->h) ++last;
    for (int v = a.v_lo; v <= a.v_hi; ++v)
      for (int s = a.s_lo; s <= a.s_hi; ++s)
        for (auto it = first; it != last; ++it)
          for (int k = 0; k < it->n; ++k)
            endpoints.push_back(KernelSuccessor{static_cast<std::int16_t>(it->di + k), it->dj, it->h,
                                                static_cast<std::int16_t>(actuator_bin(s, v))});
    first = last;
  }
  for (auto it = checks_begin(e); it != checks_end(e); ++it)
    for (int k = 0; k < it->n; ++k)
      checks.push_back(KernelFootprintCheck{static_cast<std::int16_t>(it->di + k), it->dj, it->h});
}

bool SuccessorTable::operator==(const SuccessorTable& o) const noexcept {
  return headings_ == o.headings_ && bins_ == o.bins_ && sub_cells_ == o.sub_cells_ &&
         modes_ == o.modes_ && check_headings_ == o.check_headings_ && usable_ == o.usable_ &&
         steer_bins_ == o.steer_bins_ && endpoint_start_ == o.endpoint_start_ && endpoints_ == o.endpoints_ &&
         endpoint_bins_ == o.endpoint_bins_ && check_start_ == o.check_start_ &&
         checks_ == o.checks_;
}

}  // namespace supsafe::detail
