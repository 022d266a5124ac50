#include "supsafe/lidar.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#if SUPSAFE_LIDAR_AVX2
#include <immintrin.h>
#endif

namespace supsafe {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("supsafe: LidarParams: " + what);
}

}  // namespace

void LidarParams::validate() const {
  require(num_beams >= 1, "num_beams must be >= 1, got " + std::to_string(num_beams));
  require(std::isfinite(fov) && fov >= 0.0 && fov <= kTwoPi, "fov must be in [0, 2π] rad, got " + std::to_string(fov));
  require(std::isfinite(max_range) && max_range > 0.0, "max_range must be finite and > 0, got " + std::to_string(max_range));
  require(std::isfinite(eps) && eps > 0.0, "eps must be finite and > 0, got " + std::to_string(eps));
  require(angle_table >= 0 && angle_table != 1, "angle_table must be 0 (exact angles) or >= 2, got " +
                                                     std::to_string(angle_table));
  require(std::isfinite(noise_std) && noise_std >= 0.0, "noise_std must be finite and >= 0, got " + std::to_string(noise_std));
}

Lidar::Lidar(const OccupancyGrid& grid, const LidarParams& params)
    : params_(params),
      nx_(grid.nx()),
      ny_(grid.ny()),
      res_(grid.resolution()),
      ox_(grid.origin().x),
      oy_(grid.origin().y),
      cos_o_(std::cos(grid.origin().yaw)),
      sin_o_(std::sin(grid.origin().yaw)),
      width_m_(grid.nx() * grid.resolution()),
      height_m_(grid.ny() * grid.resolution()),
      rotated_(grid.origin().yaw != 0.0) {
  params_.validate();
#if SUPSAFE_LIDAR_AVX2
  simd_ = __builtin_cpu_supports("avx2");
#endif
  // The field as f1tenth_gym holds it: resolution * sqrt(integer squared cell distance), in double.
  // Rebuilt from the exact squared transform rather than the grid's float field so every step
  // length, and so every cell a ray lands in, is bit-for-bit the recording's.
  const auto& free = grid.free_cells();
  std::vector<std::uint8_t> occupied(free.size());
  for (std::size_t k = 0; k < free.size(); ++k) occupied[k] = free[k] ? 0 : 1;
  const std::vector<float> sq = squared_distance_transform(nx_, ny_, occupied);
  // Values beyond max_range all end a march in one step; capping keeps a map without walls
  // (infinite distances) finite.
  const double cap = params_.max_range + 1.0;
  field_.resize(sq.size());
  for (std::size_t k = 0; k < sq.size(); ++k) {
    field_[k] = std::isfinite(sq[k]) ? std::fmin(res_ * std::sqrt(static_cast<double>(sq[k])), cap) : cap;
  }

  const int n = params_.num_beams;
  beam_cos_.resize(n);
  beam_sin_.resize(n);
  for (int b = 0; b < n; ++b) {
    beam_cos_[b] = std::cos(beam_angle(b));
    beam_sin_[b] = std::sin(beam_angle(b));
  }
  if (params_.angle_table > 0) {
    const int t = params_.angle_table;
    table_cos_.resize(t);
    table_sin_.resize(t);
    for (int k = 0; k < t; ++k) {
      // np.linspace(0, 2π, t) has the endpoint, so its step is 2π/(t-1) while indices are computed
      // with 2π/t: the quirk the recordings carry. Same expression as numpy's linspace.
      const double a = k * (kTwoPi / (t - 1));
      table_cos_[k] = std::cos(a);
      table_sin_[k] = std::sin(a);
    }
  }
}

void Lidar::use_simd(bool on) noexcept {
#if SUPSAFE_LIDAR_AVX2
  simd_ = on && __builtin_cpu_supports("avx2");
#else
  (void)on;
#endif
}

double Lidar::beam_angle(int b) const noexcept {
  if (params_.num_beams == 1) return 0.0;
  return -0.5 * params_.fov + b * (params_.fov / (params_.num_beams - 1));
}

// f1tenth_gym's xy_2_rc + lookup, expression for expression (translation, rotation, the bounds
// test in metres, a division by the resolution) so the same points land in the same cells.
double Lidar::field_at(double x, double y) const noexcept {
  double xr = x - ox_, yr = y - oy_;
  if (rotated_) {
    const double xt = xr, yt = yr;
    xr = xt * cos_o_ + yt * sin_o_;
    yr = -xt * sin_o_ + yt * cos_o_;
  }
  if (!(xr >= 0.0 && xr < width_m_ && yr >= 0.0 && yr < height_m_)) return 0.0;  // and NaN
  const int i = std::min(static_cast<int>(xr / res_), nx_ - 1);
  const int j = std::min(static_cast<int>(yr / res_), ny_ - 1);
  return field_[static_cast<std::size_t>(j) * nx_ + i];
}

Lidar::Heading Lidar::heading(double yaw) const noexcept {
  Heading h;
  if (params_.angle_table > 0) {
    const double t = params_.angle_table;
    // Index arithmetic as f1tenth_gym: start index wrapped into [0, t), then + step per beam.
    h.t0 = std::fmod(t * (yaw - params_.fov / 2.0) / kTwoPi, t);
    while (h.t0 < 0.0) h.t0 += t;
    h.tstep = params_.num_beams > 1 ? t * (params_.fov / (params_.num_beams - 1)) / kTwoPi : 0.0;
  } else {
    h.c = std::cos(yaw);
    h.s = std::sin(yaw);
  }
  return h;
}

void Lidar::table_direction(double ti, double& c, double& s) const noexcept {
  const double t = params_.angle_table;
  while (ti >= t) ti -= t;
  const int k = std::min(static_cast<int>(ti), params_.angle_table - 1);
  c = table_cos_[k];
  s = table_sin_[k];
}

void Lidar::direction(const Heading& h, int beam, double& c, double& s) const noexcept {
  if (params_.angle_table > 0) {
    table_direction(h.t0 + beam * h.tstep, c, s);
    return;
  }
  c = h.c * beam_cos_[beam] - h.s * beam_sin_[beam];
  s = h.s * beam_cos_[beam] + h.c * beam_sin_[beam];
}

double Lidar::range(double x, double y, double angle) const noexcept {
  const double c = std::cos(angle), s = std::sin(angle);
  double d = field_at(x, y), total = d;
  while (d > params_.eps && total <= params_.max_range) {
    x += d * c;
    y += d * s;
    d = field_at(x, y);
    total += d;
  }
  return std::fmin(total, params_.max_range);
}

void Lidar::scan(double x, double y, double yaw, double* out) const noexcept {
  march(x, y, yaw, nullptr, params_.num_beams, out);  // beams == nullptr: all, in order
}

void Lidar::scan_beams(double x, double y, double yaw, const int* beams, int n, double* out) const noexcept {
  march(x, y, yaw, beams, n, out);
}

void Lidar::march(double x0, double y0, double yaw, const int* beams, int n, double* out) const noexcept {
  if (!(std::isfinite(x0) && std::isfinite(y0) && std::isfinite(yaw))) {
    for (int k = 0; k < n; ++k) out[k] = std::numeric_limits<double>::quiet_NaN();
    return;
  }
  Heading h = heading(yaw);
  // A full scan in table mode accumulates the index beam by beam as f1tenth_gym does.
  const bool accumulate = params_.angle_table > 0 && beams == nullptr;
  const double t = params_.angle_table;
  const double d0 = field_at(x0, y0);
  const int lanes = simd_ ? kLanes : kScalarLanes;
  for (int b0 = 0; b0 < n; b0 += lanes) {
    const int m = std::min(lanes, n - b0);
    double c[kLanes], s[kLanes], tot[kLanes];
    for (int l = 0; l < lanes; ++l) {
      const int k = b0 + (l < m ? l : 0);  // spare lanes repeat a real beam; their result is dropped
      if (accumulate) {
        if (l < m && k > 0) {
          h.t0 += h.tstep;
          while (h.t0 >= t) h.t0 -= t;
        }
        table_direction(h.t0, c[l], s[l]);
      } else {
        direction(h, beams ? beams[k] : k, c[l], s[l]);
      }
    }
#if SUPSAFE_LIDAR_AVX2
    if (simd_) {
      march_lanes_avx2(x0, y0, d0, c, s, tot);
    } else {
      march_lanes(x0, y0, d0, c, s, tot);
    }
#else
    march_lanes(x0, y0, d0, c, s, tot);
#endif
    for (int l = 0; l < m; ++l) out[b0 + l] = std::fmin(tot[l], params_.max_range);
  }
}

// One batch of kLanes rays from a common origin, with field_at()'s arithmetic. The loop body is
// branch-free (finished lanes step by 0 and add 0), so the lanes' serial lookup chains overlap;
// neighbouring beams need similar step counts, so lanes that finish early waste little.
void Lidar::march_lanes(double x0, double y0, double d0, const double* c_in, const double* s_in,
                        double* tot_out) const noexcept {
  // Only locals in the loop: stores through a pointer could alias members and block overlap.
  const double eps = params_.eps, max_range = params_.max_range;
  const double ox = ox_, oy = oy_, co = cos_o_, so = sin_o_, res = res_, wm = width_m_, hm = height_m_;
  const bool rotated = rotated_;
  const int nx = nx_, nx1 = nx_ - 1, ny1 = ny_ - 1;
  const double* f = field_.data();
  constexpr int L = kScalarLanes;
  double x[L], y[L], d[L], c[L], s[L], tot[L];
  const bool alive0 = d0 > eps && d0 <= max_range;
  for (int l = 0; l < L; ++l) {
    x[l] = x0;
    y[l] = y0;
    c[l] = c_in[l];
    s[l] = s_in[l];
    d[l] = alive0 ? d0 : 0.0;
    tot[l] = d0;
  }
  bool any = alive0;
  while (any) {
    any = false;
    for (int l = 0; l < L; ++l) {
      x[l] += d[l] * c[l];
      y[l] += d[l] * s[l];
      double xr = x[l] - ox, yr = y[l] - oy;
      if (rotated) {
        const double xt = xr, yt = yr;
        xr = xt * co + yt * so;
        yr = -xt * so + yt * co;
      }
      const bool in = xr >= 0.0 && xr < wm && yr >= 0.0 && yr < hm;
      // Converted only when on the grid (the conversion of a far-off value would be undefined).
      const int i = std::min(static_cast<int>(in ? xr / res : 0.0), nx1);
      const int j = std::min(static_cast<int>(in ? yr / res : 0.0), ny1);
      const double fd = f[static_cast<std::size_t>(j) * nx + i];  // unconditional load, then select
      const double nd = (in && d[l] > 0.0) ? fd : 0.0;            // off-grid and finished lanes: 0
      tot[l] += nd;
      const bool go = nd > eps && tot[l] <= max_range;
      d[l] = go ? nd : 0.0;
      any |= go;
    }
  }
  for (int l = 0; l < L; ++l) tot_out[l] = tot[l];
}

#if SUPSAFE_LIDAR_AVX2
// march_lanes() four lanes per AVX2 register, kLanes at once. The same IEEE operations in the same
// order (mul then add, never fused; correctly rounded division; truncating conversion), so the
// results are bit-identical to the portable kernel's; the gathers and the wider batch are the gain.
__attribute__((target("avx2"))) void Lidar::march_lanes_avx2(double x0, double y0, double d0, const double* c_in,
                                                             const double* s_in, double* tot_out) const noexcept {
  constexpr int V = kLanes / 4;
  const __m256d eps = _mm256_set1_pd(params_.eps), max_range = _mm256_set1_pd(params_.max_range);
  const __m256d ox = _mm256_set1_pd(ox_), oy = _mm256_set1_pd(oy_), co = _mm256_set1_pd(cos_o_),
                so = _mm256_set1_pd(sin_o_), res = _mm256_set1_pd(res_), wm = _mm256_set1_pd(width_m_),
                hm = _mm256_set1_pd(height_m_), zero = _mm256_setzero_pd();
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m128i nx = _mm_set1_epi32(nx_), nx1 = _mm_set1_epi32(nx_ - 1), ny1 = _mm_set1_epi32(ny_ - 1);
  const bool rotated = rotated_;
  const double* f = field_.data();
  __m256d x[V], y[V], d[V], c[V], s[V], tot[V];
  const bool alive0 = d0 > params_.eps && d0 <= params_.max_range;
  for (int v = 0; v < V; ++v) {
    x[v] = _mm256_set1_pd(x0);
    y[v] = _mm256_set1_pd(y0);
    c[v] = _mm256_loadu_pd(c_in + 4 * v);
    s[v] = _mm256_loadu_pd(s_in + 4 * v);
    d[v] = _mm256_set1_pd(alive0 ? d0 : 0.0);
    tot[v] = _mm256_set1_pd(d0);
  }
  bool any = alive0;
  while (any) {
    __m256d go_any = zero;
    for (int v = 0; v < V; ++v) {
      x[v] = _mm256_add_pd(x[v], _mm256_mul_pd(d[v], c[v]));
      y[v] = _mm256_add_pd(y[v], _mm256_mul_pd(d[v], s[v]));
      __m256d xr = _mm256_sub_pd(x[v], ox), yr = _mm256_sub_pd(y[v], oy);
      if (rotated) {
        const __m256d xt = xr, yt = yr;
        xr = _mm256_add_pd(_mm256_mul_pd(xt, co), _mm256_mul_pd(yt, so));
        yr = _mm256_add_pd(_mm256_mul_pd(_mm256_xor_pd(xt, sign), so), _mm256_mul_pd(yt, co));
      }
      const __m256d in = _mm256_and_pd(
          _mm256_and_pd(_mm256_cmp_pd(xr, zero, _CMP_GE_OQ), _mm256_cmp_pd(xr, wm, _CMP_LT_OQ)),
          _mm256_and_pd(_mm256_cmp_pd(yr, zero, _CMP_GE_OQ), _mm256_cmp_pd(yr, hm, _CMP_LT_OQ)));
      const __m128i i = _mm_min_epi32(_mm256_cvttpd_epi32(_mm256_and_pd(_mm256_div_pd(xr, res), in)), nx1);
      const __m128i j = _mm_min_epi32(_mm256_cvttpd_epi32(_mm256_and_pd(_mm256_div_pd(yr, res), in)), ny1);
      const __m256d fd = _mm256_i32gather_pd(f, _mm_add_epi32(_mm_mullo_epi32(j, nx), i), 8);
      const __m256d live = _mm256_and_pd(in, _mm256_cmp_pd(d[v], zero, _CMP_GT_OQ));
      const __m256d nd = _mm256_and_pd(fd, live);
      tot[v] = _mm256_add_pd(tot[v], nd);
      const __m256d go = _mm256_and_pd(_mm256_cmp_pd(nd, eps, _CMP_GT_OQ), _mm256_cmp_pd(tot[v], max_range, _CMP_LE_OQ));
      d[v] = _mm256_and_pd(nd, go);
      go_any = _mm256_or_pd(go_any, go);
    }
    any = _mm256_movemask_pd(go_any) != 0;
  }
  for (int v = 0; v < V; ++v) _mm256_storeu_pd(tot_out + 4 * v, tot[v]);
}
#endif

}  // namespace supsafe
