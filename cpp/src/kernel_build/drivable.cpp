// K⁰, the drivable states: robust — the car's rectangle plus margin is free for every pose in the
// cell and heading bin (disks covering the rectangle, tested against a conservative clearance
// field); paper — the cell centre is at least `margin` from the walls. Also the footprint-check set
// at finer heading bins, and the bounding box of the candidate cells (which sizes the bit rows).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {
namespace {

class Drivable {
 public:
  Drivable(const OccupancyGrid& m, const KernelParams& params, const SuccessorTable& t, int nthreads,
           KernelLayout& layout)
      : map(m), p(params), table(t), threads(nthreads), L(layout) {}

  // ---- grid geometry ----------------------------------------------------------------------------
  double cs() const { return p.cell_size(); }

  /// Map pixel range [lo, hi] overlapped by kernel cells [i·cs, (i+1)·cs) along one axis; lo may be
  /// < 0 or hi >= n when the kernel cell sticks out of the map.
  void pixel_range(int i, int& lo, int& hi) const {
    const double a = i * cs() / map.resolution(), b = (i + 1) * cs() / map.resolution();
    // The tolerance keeps exactly aligned grids (40/m over 0.05 m pixels) from touching an extra pixel.
    lo = static_cast<int>(std::floor(a + 1e-9));
    hi = static_cast<int>(std::ceil(b - 1e-9)) - 1;
    if (hi < lo) hi = lo;
  }

  /// Per kernel cell, conservative occupancy: 1 when it overlaps an occupied map cell or leaves
  /// the map. Returned with a one-cell occupied frame: (nx + 2) × (ny + 2), j-major.
  std::vector<std::uint8_t> occupancy_with_frame() const {
    const int nx = L.nx, ny = L.ny, mnx = map.nx(), mny = map.ny();
    // 2-D prefix sums of occupied map cells make each kernel cell's test O(1) at any resolution.
    std::vector<std::uint32_t> sum(static_cast<std::size_t>(mnx + 1) * (mny + 1), 0);
    for (int j = 0; j < mny; ++j)
      for (int i = 0; i < mnx; ++i)
        sum[static_cast<std::size_t>(j + 1) * (mnx + 1) + i + 1] =
            (map.is_free(i, j) ? 0u : 1u) + sum[static_cast<std::size_t>(j) * (mnx + 1) + i + 1] +
            sum[static_cast<std::size_t>(j + 1) * (mnx + 1) + i] - sum[static_cast<std::size_t>(j) * (mnx + 1) + i];
    std::vector<int> xlo(nx), xhi(nx), ylo(ny), yhi(ny);
    for (int i = 0; i < nx; ++i) pixel_range(i, xlo[i], xhi[i]);
    for (int j = 0; j < ny; ++j) pixel_range(j, ylo[j], yhi[j]);
    const int fx = nx + 2;
    std::vector<std::uint8_t> occ(static_cast<std::size_t>(fx) * (ny + 2), 1);
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        std::uint8_t o = 1;
        if (xlo[i] >= 0 && ylo[j] >= 0 && xhi[i] < mnx && yhi[j] < mny) {
          const auto at = [&](int ii, int jj) { return sum[static_cast<std::size_t>(jj) * (mnx + 1) + ii]; };
          const std::uint32_t n = at(xhi[i] + 1, yhi[j] + 1) - at(xlo[i], yhi[j] + 1) - at(xhi[i] + 1, ylo[j]) +
                                  at(xlo[i], ylo[j]);
          o = n ? 1 : 0;
        }
        occ[static_cast<std::size_t>(j + 1) * fx + i + 1] = o;
      }
    }
    return occ;
  }

  // ---- K⁰ -----------------------------------------------------------------------------------------

  /// Paper: the map's distance field at the cell centre >= margin (cell centre on the map).
  std::vector<std::uint8_t> paper_cells() const {
    const int nx = L.nx, ny = L.ny;
    std::vector<std::uint8_t> ok(static_cast<std::size_t>(nx) * ny, 0);
    const auto& edt = map.distance_field();
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int pi = static_cast<int>(std::floor((i + 0.5) * cs() / map.resolution()));
        const int pj = static_cast<int>(std::floor((j + 0.5) * cs() / map.resolution()));
        if (!map.is_free(pi, pj)) continue;
        if (edt[static_cast<std::size_t>(pj) * map.nx() + pi] >= p.margin) ok[static_cast<std::size_t>(j) * nx + i] = 1;
      }
    return ok;
  }

  struct Disk {
    double a;       // centre offset along the car's axis [m]
    double slack;   // |q - nominal q| bound over the cell and heading bin [m]
  };

  /// Robust footprint test set-up: disks covering the rectangle and the clearance field.
  std::vector<Disk> disks;
  double radius = 0.0;          // disk radius + margin
  // Distance from each kernel cell centre to the nearest occupied kernel cell centre [m], framed.
  std::vector<float> clearance;
  int fx = 0;

  void prepare_footprint() {
    const int n = p.footprint_disks;
    const double len = p.vehicle.length, W = p.vehicle.width;
    const double half_seg = 0.5 * len / n;
    radius = std::sqrt(half_seg * half_seg + 0.25 * W * W) + p.margin;
    disks.clear();
    for (int d = 0; d < n; ++d) disks.push_back(Disk{-0.5 * len + (d + 0.5) * len / n, 0.0});
    // Innermost disk first: the one most likely to decide.
    std::sort(disks.begin(), disks.end(), [](const Disk& x, const Disk& y) { return std::abs(x.a) < std::abs(y.a); });
    const auto occ = occupancy_with_frame();
    fx = L.nx + 2;
    clearance = squared_distance_transform(fx, L.ny + 2, occ);
    for (auto& c : clearance) c = static_cast<float>(std::sqrt(static_cast<double>(c)) * cs());
  }

  double clear_at(int i, int j) const { return clearance[static_cast<std::size_t>(j + 1) * fx + i + 1]; }

  /// Necessary condition for any heading, at any bin width, to pass (the distance field is
  /// 1-Lipschitz: the innermost disk's cell is within |a| + hk of this one): used for the bbox.
  bool robust_maybe(int i, int j) const {
    const double hk = 0.5 * std::sqrt(2.0) * cs();
    return clear_at(i, j) + std::abs(disks.front().a) + hk > radius + 2.0 * hk;
  }

  /// Per (heading, disk): where the disk's nominal centre lands relative to the start cell and the
  /// clearance it needs there. Cell centres form a lattice, so this is the same for every cell.
  struct DiskTest {
    int di, dj;
    double need;
  };

  /// The rectangle + margin is free for every pose in cell (i, j) with heading in the bin of width
  /// `bw` centred on psi: each disk's nominal centre q lies in kernel cell Q; any point of the disk
  /// is within |q - c_Q| + slack + radius of Q's centre (slack: the cell's half-diagonal plus the
  /// arc the disk centre sweeps over the bin), and obstacles are at least clear(Q) - hk away from it.
  std::vector<DiskTest> disk_tests(int bins, double bw) const {
    const double hk = 0.5 * std::sqrt(2.0) * cs();
    std::vector<DiskTest> out;
    for (int h = 0; h < bins; ++h) {
      const double psi = h * bw;
      for (const Disk& d : disks) {
        const double ox = std::cos(psi) * d.a / cs(), oy = std::sin(psi) * d.a / cs();  // in cells
        const int di = static_cast<int>(std::floor(0.5 + ox)), dj = static_cast<int>(std::floor(0.5 + oy));
        const double off = std::hypot(ox - di, oy - dj) * cs();
        const double slack = hk + 2.0 * std::abs(d.a) * std::sin(0.25 * bw);
        out.push_back(DiskTest{di, dj, off + slack + radius + hk});
      }
    }
    return out;
  }

  bool footprint_free(int i, int j, const DiskTest* tests) const {
    for (std::size_t d = 0; d < disks.size(); ++d) {
      const DiskTest& t = tests[d];
      const int qi = i + t.di, qj = j + t.dj;
      if (qi < 0 || qj < 0 || qi >= L.nx || qj >= L.ny) return false;
      if (!(clear_at(qi, qj) > t.need)) return false;
    }
    return true;
  }

  void run(std::vector<std::uint64_t>& drivable, std::vector<std::uint64_t>& footprint) {
    const int nx = L.nx, ny = L.ny, nh = p.headings;
    const bool robust = p.profile == KernelProfile::Robust;
    std::vector<std::uint8_t> cells;  // paper: exact; robust: necessary condition (bbox only)
    if (robust) {
      prepare_footprint();
      cells.assign(static_cast<std::size_t>(nx) * ny, 0);
      const int nt = threads;
      parallel(nt, [&](int t) {
        for (int j = t; j < ny; j += nt)
          for (int i = 0; i < nx; ++i) cells[static_cast<std::size_t>(j) * nx + i] = robust_maybe(i, j) ? 1 : 0;
      });
    } else {
      cells = paper_cells();
    }
    // Bounding box of candidate cells.
    int i0 = nx, i1 = -1, j0 = ny, j1 = -1;
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (cells[static_cast<std::size_t>(j) * nx + i]) {
          i0 = std::min(i0, i);
          i1 = std::max(i1, i);
          j0 = std::min(j0, j);
          j1 = std::max(j1, j);
        }
    L.i0 = i1 < 0 ? 0 : i0;
    L.j0 = j1 < 0 ? 0 : j0;
    L.bw = i1 < 0 ? 0 : i1 - i0 + 1;
    L.bh = j1 < 0 ? 0 : j1 - j0 + 1;
    L.pad_for(table);
    const int f = robust ? p.check_heading_factor : 1, nf = nh * f;
    drivable.assign(static_cast<std::size_t>(nh) * L.class_words(), 0);
    // With check bins equal to the kernel's, the footprint set is K⁰ itself: not stored twice.
    footprint.assign(f > 1 ? static_cast<std::size_t>(nf) * L.class_words() : 0, 0);
    if (L.bw == 0) return;
    const std::vector<DiskTest> coarse = robust ? disk_tests(nh, p.heading_bin_width()) : std::vector<DiskTest>{};
    const std::vector<DiskTest> fine = robust ? disk_tests(nf, p.heading_bin_width() / f) : std::vector<DiskTest>{};
    const std::size_t nd = disks.size();
    std::uint64_t* d = drivable.data();
    std::uint64_t* fp = f > 1 ? footprint.data() : nullptr;
    parallel(threads, [&](int th) {
      for (int lj = th; lj < L.bh; lj += threads) {
        for (int li = 0; li < L.bw; ++li) {
          const int i = li + L.i0, j = lj + L.j0;
          if (!cells[static_cast<std::size_t>(j) * nx + i]) continue;
          const std::uint64_t bit = std::uint64_t{1} << (li & 63);
          for (int h = 0; h < nh; ++h) {
            const bool ok = !robust || footprint_free(i, j, &coarse[h * nd]);
            if (ok) d[L.word_index(h, lj, li >> 6)] |= bit;
            // The fine bins of kernel bin h: their own test, or implied by the coarse one (so an
            // endpoint in the kernel implies every footprint check inside its bin).
            for (int q = -(f - 1) / 2; fp && q <= (f - 1) / 2; ++q) {
              const int fb = (h * f + q + nf) % nf;
              if (ok || footprint_free(i, j, &fine[fb * nd])) fp[L.word_index(fb, lj, li >> 6)] |= bit;
            }
          }
        }
      }
    });
  }

 private:
  const OccupancyGrid& map;
  const KernelParams& p;
  const SuccessorTable& table;
  int threads;
  KernelLayout& L;
};

}  // namespace

void compute_drivable(const OccupancyGrid& map, const KernelParams& p, const SuccessorTable& table, int threads,
                      KernelLayout& L, std::vector<std::uint64_t>& drivable, std::vector<std::uint64_t>& footprint) {
  Drivable(map, p, table, threads, L).run(drivable, footprint);
}

}  // namespace supsafe::kernel_build
