// The byte codec of kernel parameters and successor tables (see kernel_codec.hpp).
#include "kernel_codec.hpp"

namespace supsafe::detail {

void write_params(Writer& w, const KernelParams& p) {
  w.i32(static_cast<int>(p.profile));
  w.f64(p.cells_per_metre);
  w.i32(p.headings);
  w.i32(p.modes);
  w.f64(p.max_steer);
  w.f64(p.speed);
  w.f64(p.transition_time);
  w.i32(p.intermediate_points);
  w.f64(p.dt);
  w.i32(static_cast<int>(p.integrator));
  w.i32(p.steer_delay_steps);
  w.f64(p.margin);
  w.i32(p.footprint_disks);
  w.i32(p.check_heading_factor);
  w.i32(p.heading_splits);
  w.i32(p.steer_splits);
  w.i32(p.heading_samples);
  w.i32(p.steer_samples);
  w.i32(p.speeds);
  w.f64(p.stop_speed);
  w.i32(p.speed_samples);
  w.i32(p.live);
  const VehicleParams& v = p.vehicle;
  for (double x : {v.mu, v.C_Sf, v.C_Sr, v.lf, v.lr, v.h, v.m, v.I, v.s_min, v.s_max, v.sv_min, v.sv_max,
                   v.v_switch, v.a_max, v.v_min, v.v_max, v.width, v.length})
    w.f64(x);
}

KernelParams read_params(Reader& r) {
  KernelParams p;
  p.profile = static_cast<KernelProfile>(r.i32());
  p.cells_per_metre = r.f64();
  p.headings = r.i32();
  p.modes = r.i32();
  p.max_steer = r.f64();
  p.speed = r.f64();
  p.transition_time = r.f64();
  p.intermediate_points = r.i32();
  p.dt = r.f64();
  p.integrator = static_cast<Integrator>(r.i32());
  p.steer_delay_steps = r.i32();
  p.margin = r.f64();
  p.footprint_disks = r.i32();
  p.check_heading_factor = r.i32();
  p.heading_splits = r.i32();
  p.steer_splits = r.i32();
  p.heading_samples = r.i32();
  p.steer_samples = r.i32();
  p.speeds = r.i32();
  p.stop_speed = r.f64();
  p.speed_samples = r.i32();
  p.live = r.i32();
  VehicleParams& v = p.vehicle;
  for (double* x : {&v.mu, &v.C_Sf, &v.C_Sr, &v.lf, &v.lr, &v.h, &v.m, &v.I, &v.s_min, &v.s_max, &v.sv_min,
                    &v.sv_max, &v.v_switch, &v.a_max, &v.v_min, &v.v_max, &v.width, &v.length})
    *x = r.f64();
  return p;
}

std::vector<std::uint8_t> encode_table(const detail::SuccessorTable& t) {
  Writer w;
  w.u64(t.endpoint_runs().size());
  w.u64(t.check_runs().size());
  for (auto v : t.endpoint_start()) w.u32(v);
  for (auto v : t.check_start()) w.u32(v);
  for (const auto& s : t.endpoint_runs()) {
    w.i16(s.dj);
    w.i16(s.h);
    w.i16(s.di);
    w.i16(s.n);
  }
  for (const auto& a : t.endpoint_bin_ranges()) {
    w.i16(a.s_lo);
    w.i16(a.s_hi);
    w.i16(a.v_lo);
    w.i16(a.v_hi);
  }
  for (const auto& c : t.check_runs()) {
    w.i16(c.dj);
    w.i16(c.h);
    w.i16(c.di);
    w.i16(c.n);
  }
  for (auto u : t.usable_flags()) w.u8(u);
  return std::move(w.buf);
}


/// SuccessorTable's private fields, for decode_table.
struct TableCodec {
  static SuccessorTable decode(Reader& r, const KernelParams& p) {
    SuccessorTable t;
    t.headings_ = p.headings;
    t.bins_ = p.actuator_bins();
    t.steer_bins_ = p.steer_bins();
    t.sub_cells_ = p.sub_cells();
    t.modes_ = p.mode_count();
    t.check_headings_ = p.check_headings();
    const std::size_t entries = static_cast<std::size_t>(t.headings_) * t.bins_ * t.sub_cells_ * t.modes_;
    const std::uint64_t n_end = r.u64(), n_checks = r.u64();
    // Sizes first, so a corrupt count fails here rather than in an allocation.
    const std::uint64_t want = 8 * static_cast<std::uint64_t>(entries + 1) + 8 * n_end + 8 * static_cast<std::uint64_t>(entries) +
                               8 * n_checks + static_cast<std::uint64_t>(t.bins_) * t.modes_;
    if (n_end > r.left() || n_checks > r.left() || want != r.left()) r.corrupt("table sizes disagree with the parameters");
    const auto starts = [&](std::vector<std::uint32_t>& v, std::uint64_t total) {
      v.resize(entries + 1);
      for (auto& s : v) s = r.u32();
      if (v.front() != 0 || v.back() != total) r.corrupt("table offsets do not span the runs");
      for (std::size_t e = 0; e < entries; ++e)
        if (v[e + 1] < v[e]) r.corrupt("table offsets decrease");
    };
    starts(t.endpoint_start_, n_end);
    starts(t.check_start_, n_checks);
    const auto runs = [&](std::vector<CellRun>& v, std::uint64_t n, int headings) {
      v.resize(n);
      for (auto& c : v) {
        c.dj = r.i16();
        c.h = r.i16();
        c.di = r.i16();
        c.n = r.i16();
        if (c.h < 0 || c.h >= headings || c.n < 1) r.corrupt("a table run outside the heading bins or empty");
      }
    };
    runs(t.endpoints_, n_end, t.headings_);
    t.endpoint_bins_.resize(entries);
    const int speed_bins = t.bins_ / t.steer_bins_;
    for (std::size_t e = 0; e < entries; ++e) {
      ActuatorRange& a = t.endpoint_bins_[e];
      a.s_lo = r.i16();
      a.s_hi = r.i16();
      a.v_lo = r.i16();
      a.v_hi = r.i16();
      if (t.endpoint_start_[e + 1] > t.endpoint_start_[e] &&
          !(0 <= a.s_lo && a.s_lo <= a.s_hi && a.s_hi < t.steer_bins_ && 0 <= a.v_lo && a.v_lo <= a.v_hi &&
            a.v_hi < speed_bins))
        r.corrupt("a table entry's actuator bins outside the parameters'");
    }
    runs(t.checks_, n_checks, t.check_headings_);
    t.usable_.resize(static_cast<std::size_t>(t.bins_) * t.modes_);
    for (auto& u : t.usable_) {
      u = r.u8();
      if (u > 1) r.corrupt("a usable flag other than 0 or 1");
    }
    t.finish();
    return t;
  }
};

SuccessorTable decode_table(Reader& r, const KernelParams& p) { return TableCodec::decode(r, p); }

}  // namespace supsafe::detail
