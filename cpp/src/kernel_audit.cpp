// Kernel audit: continuous samples, the real vehicle model, an exact footprint test.
#include "supsafe/kernel_audit.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <thread>

#include "kernel_internal.hpp"
#include "supsafe/detail/bits.hpp"
#include "supsafe/detail/kernel_storage.hpp"

namespace supsafe {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

/// SplitMix64: tiny, fast, and seeded per sample so results do not depend on the thread split.
struct Rng {
  std::uint64_t s;
  std::uint64_t next() noexcept {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  double uniform() noexcept { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform(); }
};

/// The car's rectangle (centred on the pose), optionally grown by a margin with rounded corners,
/// against the occupied cells of the map: exact (separating axes, then polygon distance), with a
/// distance-field early-out. Off the map counts as a collision.
class Footprint {
 public:
  Footprint(const OccupancyGrid& map, double length, double width, double margin)
      : map_(map), a_(0.5 * length), b_(0.5 * width), margin_(margin) {
    res_ = map.resolution();
    hp_ = 0.5 * res_;
    cos_o_ = std::cos(map.origin().yaw);
    sin_o_ = std::sin(map.origin().yaw);
    // Any point of the car is within this of its centre; any point of a cell within √2·hp of the
    // cell's centre: the distance field beyond their sum + margin proves no contact.
    clear_ = std::hypot(a_, b_) + margin_ + 2.0 * std::sqrt(2.0) * hp_;
  }

  bool collides(double x, double y, double yaw) const noexcept {
    if (!(std::isfinite(x) && std::isfinite(y) && std::isfinite(yaw))) return true;
    const double dx = x - map_.origin().x, dy = y - map_.origin().y;
    const double mx = cos_o_ * dx + sin_o_ * dy, my = -sin_o_ * dx + cos_o_ * dy;
    const double th = yaw - map_.origin().yaw;
    const double c = std::cos(th), s = std::sin(th);
    const double ex = a_ * std::abs(c) + b_ * std::abs(s) + margin_;
    const double ey = a_ * std::abs(s) + b_ * std::abs(c) + margin_;
    const double W = map_.nx() * res_, H = map_.ny() * res_;
    if (mx - ex < 0.0 || my - ey < 0.0 || mx + ex > W || my + ey > H) return true;
    const int ci = static_cast<int>(std::floor(mx / res_)), cj = static_cast<int>(std::floor(my / res_));
    if (map_.distance_field()[static_cast<std::size_t>(cj) * map_.nx() + ci] > clear_) return false;
    const int i0 = static_cast<int>(std::floor((mx - ex) / res_)), i1 = static_cast<int>(std::floor((mx + ex) / res_));
    const int j0 = static_cast<int>(std::floor((my - ey) / res_)), j1 = static_cast<int>(std::floor((my + ey) / res_));
    for (int j = std::max(0, j0); j <= std::min(map_.ny() - 1, j1); ++j)
      for (int i = std::max(0, i0); i <= std::min(map_.nx() - 1, i1); ++i)
        if (!map_.is_free(i, j) && touches((i + 0.5) * res_, (j + 0.5) * res_, mx, my, c, s)) return true;
    return false;
  }

 private:
  /// Is the square centred (sx, sy) with half-side hp within `margin` of the rectangle?
  bool touches(double sx, double sy, double mx, double my, double c, double s) const noexcept {
    const double tx = sx - mx, ty = sy - my;
    // Separating axes: the map axes, then the car's axes.
    const double rx = a_ * std::abs(c) + b_ * std::abs(s), ry = a_ * std::abs(s) + b_ * std::abs(c);
    const double u = c * tx + s * ty, v = -s * tx + c * ty;  // square centre in the car frame
    const double su = hp_ * (std::abs(c) + std::abs(s));      // square's half-extent on either car axis
    const bool separated = std::abs(tx) > rx + hp_ || std::abs(ty) > ry + hp_ || std::abs(u) > a_ + su ||
                           std::abs(v) > b_ + su;
    if (!separated) return true;
    if (margin_ <= 0.0) return false;
    // Disjoint convex polygons: the distance is attained at a vertex of one of them.
    double best = 1e300;
    for (int k = 0; k < 4; ++k) {
      const double px = tx + ((k & 1) ? hp_ : -hp_), py = ty + ((k & 2) ? hp_ : -hp_);  // square corner, car-centred
      const double pu = c * px + s * py, pv = -s * px + c * py;
      const double du = std::max(0.0, std::abs(pu) - a_), dv = std::max(0.0, std::abs(pv) - b_);
      best = std::min(best, du * du + dv * dv);
      const double cu = (k & 1) ? a_ : -a_, cv = (k & 2) ? b_ : -b_;  // car corner, map frame rel. to square
      const double qx = c * cu - s * cv - tx, qy = s * cu + c * cv - ty;
      const double ddx = std::max(0.0, std::abs(qx) - hp_), ddy = std::max(0.0, std::abs(qy) - hp_);
      best = std::min(best, ddx * ddx + ddy * ddy);
    }
    return best <= margin_ * margin_;
  }

  const OccupancyGrid& map_;
  double a_, b_, margin_, res_, hp_, cos_o_, sin_o_, clear_;
};

/// Uniform choice among the safe states via per-row prefix counts.
class SafeStateSampler {
 public:
  explicit SafeStateSampler(const ViabilityKernel& k) : k_(k) {
    const detail::KernelLayout& L = detail::KernelStorage::layout(k);
    const int classes = k.headings() * k.actuator_bins();
    prefix_.assign(static_cast<std::size_t>(classes) * L.bh + 1, 0);
    std::size_t r = 0;
    for (int c = 0; c < classes; ++c)
      for (int j = 0; j < L.bh; ++j, ++r) {
        std::uint64_t n = 0;
        const std::uint64_t* row = detail::KernelStorage::safe_bits(k).data() + L.word_index(c, j, 0);
        for (int w = 0; w < L.words; ++w) n += static_cast<std::uint64_t>(detail::count_bits(row[w]));
        prefix_[r + 1] = prefix_[r] + n;
      }
  }
  std::uint64_t total() const noexcept { return prefix_.back(); }

  KernelCell pick(std::uint64_t u) const noexcept {
    const detail::KernelLayout& L = detail::KernelStorage::layout(k_);
    const auto it = std::upper_bound(prefix_.begin(), prefix_.end(), u);
    const std::size_t r = static_cast<std::size_t>(it - prefix_.begin()) - 1;
    std::uint64_t rest = u - prefix_[r];
    const int c = static_cast<int>(r / L.bh), j = static_cast<int>(r % L.bh);
    const std::uint64_t* row = detail::KernelStorage::safe_bits(k_).data() + L.word_index(c, j, 0);
    for (int w = 0; w < L.words; ++w) {
      std::uint64_t word = row[w];
      const auto n = static_cast<std::uint64_t>(detail::count_bits(word));
      if (rest >= n) {
        rest -= n;
        continue;
      }
      for (; rest; --rest) word &= word - 1;
      const int li = 64 * w + detail::lowest_bit(word);
      return KernelCell{li + L.i0, j + L.j0, c / k_.actuator_bins(), c % k_.actuator_bins()};
    }
    return KernelCell{};  // unreachable when u < total()
  }

 private:
  const ViabilityKernel& k_;
  std::vector<std::uint64_t> prefix_;
};

}  // namespace

KernelAuditResult audit_kernel(const ViabilityKernel& kernel, const OccupancyGrid& map,
                               const KernelAuditOptions& opt) {
  if (map.hash() != kernel.map_hash())
    throw std::invalid_argument("supsafe: audit_kernel: the map is not the one the kernel was built for");
  if (opt.samples < 0) throw std::invalid_argument("supsafe: audit_kernel: samples must be >= 0");
  const auto t0 = std::chrono::steady_clock::now();
  KernelAuditResult res;
  const SafeStateSampler sampler(kernel);
  if (sampler.total() == 0 || opt.samples == 0) {
    res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
  }
  const KernelParams& p = kernel.params();
  const VehicleParams& vp = p.vehicle;
  const ModelTerms model(vp);
  const bool robust = p.profile == KernelProfile::Robust;
  const Footprint footprint(map, vp.length, vp.width, robust ? p.margin : 0.0);
  const int steps = p.steps_per_transition();
  const double cs = p.cell_size(), bw = p.heading_bin_width();
  const GridOrigin& o = map.origin();
  const double co = std::cos(o.yaw), so = std::sin(o.yaw);

  int nt = opt.threads > 0 ? opt.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  nt = static_cast<int>(std::min<std::int64_t>(nt, opt.samples));
  struct Out {
    std::int64_t violations = 0, all_collide = 0;
    std::vector<std::pair<std::int64_t, std::array<double, 9>>> examples;
  };
  std::vector<Out> outs(nt);

  auto work = [&](int t) {
    Out& out = outs[t];
    Vehicle car(vp, p.integrator, p.dt, p.steer_delay_steps);
    const std::int64_t begin = opt.samples * t / nt, end = opt.samples * (t + 1) / nt;
    std::array<int, 64> order{};
    const int nm = p.mode_count();
    for (std::int64_t n = begin; n < end; ++n) {
      Rng rng{opt.seed * 0x632BE59BD9B4E019ULL + static_cast<std::uint64_t>(n) * 0xD1342543DE82EF95ULL};
      rng.next();
      const KernelCell cell = sampler.pick(static_cast<std::uint64_t>(rng.uniform() * sampler.total()) %
                                           sampler.total());
      const double mx = (cell.i + rng.uniform()) * cs, my = (cell.j + rng.uniform()) * cs;
      const double x = o.x + co * mx - so * my, y = o.y + so * mx + co * my;
      double yaw = std::fmod(cell.h * bw + (rng.uniform() - 0.5) * bw + o.yaw, kTwoPi);
      if (yaw < 0.0) yaw += kTwoPi;
      double lo, hi;
      p.steer_bin_bounds(cell.s % p.steer_bins(), lo, hi);
      const double delta0 = rng.uniform(lo, hi);
      double v_lo, v_hi;
      const int vbin = cell.s / p.steer_bins();
      p.speed_bin_bounds(vbin, v_lo, v_hi);
      const double v0 = p.speeds > 1 ? rng.uniform(v_lo, v_hi) : p.speed;
      // Speed kernels: the car reached v0 by accelerating or braking from up to 0.3 s away at up to
      // a_max (after the steering history), which moves yaw rate and slip off their held values.
      const double v_start =
          p.speeds > 1 ? std::clamp(v0 + rng.uniform(-1.0, 1.0) * 0.3 * vp.a_max, 0.0, p.speed) : v0;
      // History: settled at a random steering, ramped into delta0 at a random rate, held a little.
      State s = State::Zero();
      s[kSpeed] = v_start;
      const double rate = rng.uniform(0.05, 1.0) * vp.sv_max;
      double start = rng.uniform(vp.s_min, vp.s_max);
      const double max_ramp = 0.3;
      if (std::abs(delta0 - start) > rate * max_ramp) start = delta0 - std::copysign(rate * max_ramp, delta0 - start);
      const auto settled = detail::steady_lateral(start, v_start, p);
      s[kSteer] = start;
      s[kYawRate] = settled[0];
      s[kSlip] = settled[1];
      for (int k = 0; k < 1000 && s[kSteer] != delta0; ++k) {
        const double diff = delta0 - s[kSteer];
        const double sv = std::copysign(std::min(rate, std::abs(diff) / p.dt), diff);
        s = integrate(s, ActuatorInput{sv, 0.0}, p.dt, p.integrator, model);
        if (std::abs(delta0 - s[kSteer]) < 1e-12) s[kSteer] = delta0;
      }
      if (v_start != v0) {
        const int n_ramp = std::max(1, static_cast<int>(std::ceil(std::abs(v0 - v_start) / (vp.a_max * p.dt))));
        const double accel = (v0 - v_start) / (n_ramp * p.dt);
        for (int k = 0; k < n_ramp; ++k) s = integrate(s, ActuatorInput{0.0, accel}, p.dt, p.integrator, model);
        s[kSpeed] = v0;
      }
      const int dwell = static_cast<int>(rng.uniform() * 6.0);
      for (int k = 0; k < dwell; ++k) s = integrate(s, ActuatorInput{0.0, 0.0}, p.dt, p.integrator, model);
      s[kX] = x;
      s[kY] = y;
      s[kYaw] = yaw;
      std::array<double, Vehicle::kMaxSteerDelay> fifo{};
      for (int k = 0; k < p.steer_delay_steps; ++k) fifo[k] = rng.uniform(-p.max_steer, p.max_steer);

      // Try the modes nearest the current steering (then speed) first: the likeliest to pass.
      for (int m = 0; m < nm; ++m) order[m] = m;
      std::sort(order.begin(), order.begin() + nm, [&](int a, int b) {
        const double da = std::abs(kernel.mode_steer(a) - delta0), db = std::abs(kernel.mode_steer(b) - delta0);
        if (da != db) return da < db;
        return std::abs(kernel.mode_speed(a, vbin) - v0) < std::abs(kernel.mode_speed(b, vbin) - v0);
      });
      bool passed = false, any_collision_free = false;
      for (int mi = 0; mi < nm && !passed; ++mi) {
        const double steer = kernel.mode_steer(order[mi]), speed = kernel.mode_speed(order[mi], vbin);
        car.reset(s, fifo);
        bool hit = false, slides = false;
        // Braking from the stopped bin is certified by its creep staying clear (no end check).
        const bool creep = p.creeps(order[mi], vbin);
        const int n = creep ? p.creep_steps() : steps;
        for (int k = 0; k < n && !hit && !slides; ++k) {
          car.step(steer, speed);
          const State& z = car.state();
          hit = footprint.collides(z[kX], z[kY], z[kYaw]);
          slides = p.over_friction_limit(z[kSpeed], z[kSteer]);
        }
        if (hit || slides) continue;
        any_collision_free = true;
        const State& z = car.state();
        passed = creep || kernel.is_safe(z[kX], z[kY], z[kYaw], z[kSteer], z[kSpeed]);
      }
      if (!passed) {
        ++out.violations;
        if (!any_collision_free) ++out.all_collide;
        if (static_cast<int>(out.examples.size()) < opt.max_examples)
          out.examples.push_back({n, {s[0], s[1], s[2], s[3], s[4], s[5], s[6], fifo[0], fifo[1]}});
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < nt; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();

  std::vector<std::pair<std::int64_t, std::array<double, 9>>> ex;
  for (const auto& out : outs) {
    res.violations += out.violations;
    res.all_collide += out.all_collide;
    ex.insert(ex.end(), out.examples.begin(), out.examples.end());
  }
  std::sort(ex.begin(), ex.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (std::size_t i = 0; i < ex.size() && static_cast<int>(i) < opt.max_examples; ++i) res.examples.push_back(ex[i].second);
  res.samples = opt.samples;
  res.violation_rate = static_cast<double>(res.violations) / static_cast<double>(res.samples);
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace supsafe
