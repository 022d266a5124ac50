// Viability kernel construction: K⁰ from the map, then the greatest fixed point over bit-packed
// rows (shift-and-AND over 64-bit words), multi-threaded and in place (Gauss–Seidel), re-evaluating
// only words whose supporting successors changed in the previous sweep, and remembering per word
// which modes are dead, which footprint checks already passed and what the others passed.
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <limits>
#include <memory>
#include <new>
#include <stdexcept>
#include <thread>
#include <utility>

#include "supsafe/kernel.hpp"

namespace supsafe {

using detail::KernelLayout;
using detail::SuccessorTable;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  const unsigned hc = std::thread::hardware_concurrency();
  return hc == 0 ? 1 : static_cast<int>(hc);
}

/// Runs work(t) for t in [0, n) on n threads (the caller is thread 0). An exception thrown by any
/// of them is rethrown here once all have finished.
template <typename F>
void parallel(int n, F&& work) {
  if (n <= 1) {
    work(0);
    return;
  }
  std::vector<std::exception_ptr> errors(n);
  auto guarded = [&](int t) {
    try {
      work(t);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(n - 1);
  for (int t = 1; t < n; ++t) pool.emplace_back(guarded, t);
  guarded(0);
  for (auto& th : pool) th.join();
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

int floor_div64(int v) { return v >= 0 ? v / 64 : -((-v + 63) / 64); }

/// Kernel grid size covering `extent` metres at `cpm` cells per metre.
int cells_covering(double extent, double cpm) {
  const double n = std::ceil(extent * cpm - 1e-9);
  if (!(n >= 1.0) || n > 1e6) throw std::invalid_argument("supsafe: kernel grid would have " +
                                                          std::to_string(n) + " cells along an axis");
  return static_cast<int>(n);
}

/// Footprint-check masks remembered per (word, sub-cell, mode): the checks are static, so what a
/// mode's checks passed once they pass for good. Singly linked lists, one per (word, sub-cell),
/// whose nodes live in blocks that never move: the thread evaluating a word may prepend to its
/// list while other threads read lists built in earlier sweeps. Each thread allocates from its
/// own share of blocks; when that is used up, push() fails and the caller reads the checks again.
class MaskPool {
 public:
  explicit MaskPool(int threads) : blocks_(kMaxBlocks), threads_(threads) {
    const int share = kMaxBlocks / std::max(1, threads);
    for (int t = 0; t < threads; ++t) threads_[t] = Share{t * share, t * share, (t + 1) * share, kBlockSize};
  }

  /// Prepends (mode, mask) to the list whose head is `head` (0: empty), on thread t.
  bool push(int t, std::uint32_t& head, int mode, std::uint64_t mask) noexcept {
    Share& sh = threads_[t];
    if (sh.used == kBlockSize) {
      if (sh.next == sh.end) return false;
      Node* b = new (std::nothrow) Node[kBlockSize];
      if (!b) return false;
      blocks_[sh.next++].reset(b);
      sh.used = 0;
    }
    const std::uint32_t id = static_cast<std::uint32_t>(sh.next - 1) * kBlockSize + sh.used++;
    blocks_[id / kBlockSize][id % kBlockSize] = Node{mask, head, static_cast<std::uint32_t>(mode)};
    head = id + 1;
    return true;
  }

  /// Nodes in use (for the debug output).
  std::size_t nodes() const noexcept {
    std::size_t n = 0;
    for (const Share& sh : threads_)
      if (sh.next > sh.first) n += static_cast<std::size_t>(sh.next - sh.first - 1) * kBlockSize + sh.used;
    return n;
  }

  /// The mask stored for `mode` in the list at `head`, or nullptr.
  const std::uint64_t* find(std::uint32_t head, int mode) const noexcept {
    for (std::uint32_t id = head; id != 0;) {
      const Node& n = blocks_[(id - 1) / kBlockSize][(id - 1) % kBlockSize];
      if (static_cast<int>(n.mode) == mode) return &n.mask;
      id = n.next;
    }
    return nullptr;
  }

 private:
  struct Node {
    std::uint64_t mask;
    std::uint32_t next;  // id + 1 of the next node, 0 at the end
    std::uint32_t mode;
  };
  static constexpr std::uint32_t kBlockSize = 1u << 16;
  static constexpr int kMaxBlocks = 1 << 15;  // ids (and ids + 1) fit in 32 bits
  /// A thread's blocks [first, end): the next to allocate and the nodes used in the current one.
  /// One cache line each: every push writes it.
  struct alignas(64) Share {
    int first = 0, next = 0, end = 0;
    std::uint32_t used = kBlockSize;
  };
  std::vector<std::unique_ptr<Node[]>> blocks_;
  std::vector<Share> threads_;
};

}  // namespace

/// Everything build() does, with access to the kernel's internals.
struct KernelBuilder {
  KernelBuilder(const OccupancyGrid& m, const KernelParams& params, int nthreads, ViabilityKernel& kernel)
      : map(m), p(params), threads(nthreads), k(kernel) {}

  const OccupancyGrid& map;
  const KernelParams& p;
  int threads;
  ViabilityKernel& k;
  // SUPSAFE_KERNEL_DEBUG=1 prints per-sweep counts to stderr (for tuning; off by default).
  bool debug_ = std::getenv("SUPSAFE_KERNEL_DEBUG") != nullptr;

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
    const int nx = k.layout_.nx, ny = k.layout_.ny, mnx = map.nx(), mny = map.ny();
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
    const int nx = k.layout_.nx, ny = k.layout_.ny;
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
  std::vector<float> clearance; // distance from each kernel cell centre to the nearest occupied kernel cell centre [m], framed
  int fx = 0;

  void prepare_footprint() {
    const int n = p.footprint_disks;
    const double L = p.vehicle.length, W = p.vehicle.width;
    const double half_seg = 0.5 * L / n;
    radius = std::sqrt(half_seg * half_seg + 0.25 * W * W) + p.margin;
    disks.clear();
    for (int d = 0; d < n; ++d) disks.push_back(Disk{-0.5 * L + (d + 0.5) * L / n, 0.0});
    // Innermost disk first: the one most likely to decide.
    std::sort(disks.begin(), disks.end(), [](const Disk& x, const Disk& y) { return std::abs(x.a) < std::abs(y.a); });
    const auto occ = occupancy_with_frame();
    fx = k.layout_.nx + 2;
    clearance = squared_distance_transform(fx, k.layout_.ny + 2, occ);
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
      if (qi < 0 || qj < 0 || qi >= k.layout_.nx || qj >= k.layout_.ny) return false;
      if (!(clear_at(qi, qj) > t.need)) return false;
    }
    return true;
  }

  void compute_drivable() {
    KernelLayout& L = k.layout_;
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
    const SuccessorTable& t = k.table_;
    L.i0 = i1 < 0 ? 0 : i0;
    L.j0 = j1 < 0 ? 0 : j0;
    L.bw = i1 < 0 ? 0 : i1 - i0 + 1;
    L.bh = j1 < 0 ? 0 : j1 - j0 + 1;
    L.pad_for(t);
    const int f = robust ? p.check_heading_factor : 1, nf = nh * f;
    k.drivable_.assign(static_cast<std::size_t>(nh) * L.class_words(), 0);
    // With check bins equal to the kernel's, the footprint set is K⁰ itself: not stored twice.
    k.footprint_.assign(f > 1 ? static_cast<std::size_t>(nf) * L.class_words() : 0, 0);
    if (L.bw == 0) return;
    const std::vector<DiskTest> coarse = robust ? disk_tests(nh, p.heading_bin_width()) : std::vector<DiskTest>{};
    const std::vector<DiskTest> fine = robust ? disk_tests(nf, p.heading_bin_width() / f) : std::vector<DiskTest>{};
    const std::size_t nd = disks.size();
    std::uint64_t* d = k.drivable_.data();
    std::uint64_t* fp = f > 1 ? k.footprint_.data() : nullptr;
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

  // ---- the fixed point ----------------------------------------------------------------------------

  struct Tap {
    std::int32_t off;  // word offset from the evaluated word (8-byte taps: half the cache footprint)
    std::uint32_t sh;  // bit shift within the word pair
  };

  static std::uint64_t fetch(const std::uint64_t* at, const Tap& t) noexcept {
    // Bits i + di for i in this word: the word pair (next word on top) shifted down by sh.
    // Relaxed atomic loads: another thread may be storing a (smaller) value into the word.
    const std::uint64_t lo = __atomic_load_n(at + t.off, __ATOMIC_RELAXED);
    const std::uint64_t hi = __atomic_load_n(at + t.off + 1, __ATOMIC_RELAXED);
#if defined(__SIZEOF_INT128__)
    // One double-width shift (x86: shrd), a tenth off the whole build: this is its hottest line.
    __extension__ using Pair = unsigned __int128;
    return static_cast<std::uint64_t>(((static_cast<Pair>(hi) << 64) | lo) >> (t.sh & 63));
#else
    // (hi << 1) << (63 - sh) is hi << (64 - sh) without the undefined shift by 64 when sh == 0.
    return (lo >> t.sh) | ((hi << 1) << (63 - t.sh));
#endif
  }

  /// x AND the taps [q, end) read relative to `at`, stopping once x is 0. Pointers passed by value
  /// so they stay in registers (the atomic loads would otherwise force reloading them from memory).
  static std::uint64_t and_taps(std::uint64_t x, const std::uint64_t* at, const Tap* q, const Tap* end,
                                std::int64_t& reads) noexcept {
    const Tap* const first = q;
    for (; x && q != end; ++q) x &= fetch(at, *q);
    reads += q - first;
    return x;
  }

  /// Side of the square erosion E of K the endpoint taps read (endpoint blobs are a few cells
  /// across: 4×4 blocks cover them with about a quarter fewer reads than 3×3 ones).
  static constexpr int kE = 4;

  /// Word of E at `at`: bit i set when bits i..i+kE-1 of rows j..j+kE-1 of K are all set (the
  /// square anchored at its lower-left cell). `rows_left`: content rows from this one up (fewer
  /// than kE: the square reaches above the bounding box, where nothing is safe). Sequentially
  /// consistent loads, because other threads may be changing K while E is kept up to date.
  static std::uint64_t erode_e_word(const std::uint64_t* at, std::ptrdiff_t stride, int rows_left) noexcept {
    if (rows_left < kE) return 0;
    std::uint64_t r = ~std::uint64_t{0};
    for (int d = 0; d < kE && r; ++d) {
      const std::uint64_t* p = at + d * stride;
      const std::uint64_t x = __atomic_load_n(p, __ATOMIC_SEQ_CST), y = __atomic_load_n(p + 1, __ATOMIC_SEQ_CST);
      for (int di = 0; di < kE; ++di) r &= di == 0 ? x : (x >> di) | (y << (64 - di));
    }
    return r;
  }

  /// dst = erosion of src by a w × h rectangle anchored at its lower-left cell: bit (i, j) survives
  /// when bits i..i+w-1 of rows j..j+h-1 are all set (content rows and words; padding stays 0).
  /// Separable, a class at a time: its rows eroded along x into a buffer, then h buffer rows ANDed
  /// (w + h reads a word, not w · h).
  void erode_rect(const std::vector<std::uint64_t>& src, std::vector<std::uint64_t>& dst, int classes, int w,
                  int h) const {
    const KernelLayout& L = k.layout_;
    dst.assign(src.size(), 0);
    parallel(threads, [&](int th) {
      std::vector<std::uint64_t> along_x(static_cast<std::size_t>(L.bh) * L.words);
      for (int c = th; c < classes; c += threads) {
        for (int j = 0; j < L.bh; ++j) {
          const std::uint64_t* row = src.data() + L.word_index(c, j, 0);
          for (int wd = 0; wd < L.words; ++wd) {
            const std::uint64_t x = row[wd], y = row[wd + 1];
            std::uint64_t r = x;
            for (int di = 1; di < w; ++di) r &= (x >> di) | (y << (64 - di));
            along_x[static_cast<std::size_t>(j) * L.words + wd] = r;
          }
        }
        // A rectangle reaching above the bounding box covers rows where nothing is set.
        for (int j = 0; j + h <= L.bh; ++j) {
          std::uint64_t* out = dst.data() + L.word_index(c, j, 0);
          const std::uint64_t* in = along_x.data() + static_cast<std::size_t>(j) * L.words;
          for (int wd = 0; wd < L.words; ++wd) {
            std::uint64_t r = in[wd];
            for (int dj = 1; dj < h; ++dj) r &= in[static_cast<std::size_t>(dj) * L.words + wd];
            out[wd] = r;
          }
        }
      }
    });
  }

  /// A cover of a cell set by rectangles lying inside it (so the AND over the rectangles equals the
  /// AND over the set, with far fewer reads), first fit over the cells in order, largest shape
  /// first, each placed where it covers the most cells still uncovered; leftovers are single cells.
  /// Output (shape index or -1 for a single cell, anchor di, anchor dj).
  static std::vector<std::array<int, 3>> cover(const std::vector<std::pair<int, int>>& cells,
                                               const std::vector<std::pair<int, int>>& shapes) {
    int a0 = 1 << 30, a1 = -(1 << 30), b0 = 1 << 30, b1 = -(1 << 30);
    for (const auto& [a, b] : cells) {
      a0 = std::min(a0, a);
      a1 = std::max(a1, a);
      b0 = std::min(b0, b);
      b1 = std::max(b1, b);
    }
    const int gw = a1 - a0 + 1, gh = b1 - b0 + 1;
    // 0 = not in the set, 1 = in the set and uncovered, 2 = covered.
    std::vector<std::uint8_t> g(static_cast<std::size_t>(gw) * gh, 0);
    const auto at = [&](int a, int b) -> std::uint8_t& { return g[static_cast<std::size_t>(b - b0) * gw + (a - a0)]; };
    const auto in = [&](int a, int b) { return a >= a0 && a <= a1 && b >= b0 && b <= b1 && at(a, b) != 0; };
    for (const auto& [a, b] : cells) at(a, b) = 1;
    std::vector<std::array<int, 3>> out;
    for (int b = b0; b <= b1; ++b)
      for (int a = a0; a <= a1; ++a) {
        if (at(a, b) != 1) continue;
        int best_shape = -1, best_a = a, best_b = b, best_gain = 1;
        for (int sh = 0; sh < static_cast<int>(shapes.size()); ++sh) {
          const auto [w, h] = shapes[sh];
          for (int x = 0; x < w; ++x)
            for (int y = 0; y < h; ++y) {
              const int ca = a - x, cb = b - y;
              int gain = 0;
              bool fits = true;
              for (int u = 0; u < w && fits; ++u)
                for (int v = 0; v < h && fits; ++v) {
                  fits = in(ca + u, cb + v);
                  if (fits) gain += at(ca + u, cb + v) == 1;
                }
              if (fits && gain > best_gain) {
                best_gain = gain;
                best_shape = sh;
                best_a = ca;
                best_b = cb;
              }
            }
        }
        if (best_shape < 0) {
          out.push_back({-1, a, b});
          at(a, b) = 2;
          continue;
        }
        const auto [w, h] = shapes[best_shape];
        for (int u = 0; u < w; ++u)
          for (int v = 0; v < h; ++v) at(best_a + u, best_b + v) = 2;
        out.push_back({best_shape, best_a, best_b});
      }
    return out;
  }

  /// The fixed point, with mode sets held in the narrowest type that fits the modes (the memo has
  /// four per word and sub-cell).
  void fixed_point(const KernelProgress& progress) {
    if (p.modes <= 16) fixed_point_with<std::uint16_t>(progress);
    else fixed_point_with<std::uint32_t>(progress);
  }

  template <typename ModeSet>
  void fixed_point_with(const KernelProgress& progress) {
    const KernelLayout& L = k.layout_;
    const int nh = p.headings, ns = k.steer_bins_, nm = p.modes, nc = nh * ns;
    const std::size_t cw = L.class_words();
    std::vector<std::uint64_t>& K = k.safe_;
    const std::vector<std::uint64_t>& K0 = k.drivable_;
    const std::vector<std::uint64_t>& F0 = k.footprint_bits();  // footprint checks (maybe finer bins)
    const int nf = static_cast<int>(F0.size() / cw);
    K.assign(static_cast<std::size_t>(nc) * cw, 0);
    for (int c = 0; c < nc; ++c)
      std::copy(K0.begin() + static_cast<std::ptrdiff_t>((c / ns) * cw),
                K0.begin() + static_cast<std::ptrdiff_t>((c / ns + 1) * cw),
                K.begin() + static_cast<std::ptrdiff_t>(c * cw));
    k.stats_.iterations = 0;
    if (L.bw == 0) return;

    // Eroded copies: E = erosion of K by a kE × kE square (kept up to date as K shrinks), and
    // the footprint set eroded by a few rectangles (static: checks never change).
    // Built after the covers below, and only those some tap reads (the paper profile needs none).
    std::vector<std::uint64_t> E;
    // Largest first. Footprint checks form bands a few cells wide; these cover them with ~20 %
    // fewer reads than 3×3 blocks alone, for one more copy of the footprint set.
    const std::vector<std::pair<int, int>> static_shapes{{4, 4}, {3, 3}, {3, 2}, {2, 3}, {2, 1}, {1, 2}};
    std::vector<std::vector<std::uint64_t>> FE(static_shapes.size());

    // Taps per entry e = (c * nu + u) * modes + m (c = h * ns + s), the table's entry order, by the
    // array they read: 0 = K, 1 = E (endpoints); 2 = F0, 3.. = its erosions by static_shapes
    // (footprint checks; their offsets are relative to class 0, since check bins are not kernel bins).
    const SuccessorTable& t = k.table_;
    const int nu = t.sub_cells();
    const int entries = nc * nu * nm;
    constexpr int kKinds = 3 + 6;  // K, E, F0, F0's erosions by static_shapes
    std::array<std::vector<Tap>, kKinds> taps;
    std::array<std::vector<std::uint32_t>, kKinds> start;
    for (auto& st : start) st.assign(1, 0);
    // Taps address words as 32-bit offsets within the kernel's bits (any class to any class).
    if (static_cast<double>(nc) * static_cast<double>(cw) >= 2147483647.0)
      throw std::invalid_argument("supsafe: kernel too large (" + std::to_string(nc) + " classes of " +
                                  std::to_string(cw) + " words; at most 2^31 words)");
    // Each entry's taps on its own (in parallel: covers are the slow part), then concatenated.
    using EntryTaps = std::array<std::vector<Tap>, kKinds>;
    std::vector<EntryTaps> per_entry(entries);
    std::vector<std::pair<int, int>> qrange(threads, {0, 0});
    const auto t_taps = Clock::now();
    std::atomic<int> next_entry{0};
    parallel(threads, [&](int th) {
      int& qmin_t = qrange[th].first;
      int& qmax_t = qrange[th].second;
      std::vector<std::pair<int, std::pair<int, int>>> ends, chks;
      std::vector<std::pair<int, int>> cells;
      for (int e; (e = next_entry.fetch_add(1)) < entries;) {
        EntryTaps& out_taps = per_entry[e];
        auto tap = [&](int kind, std::ptrdiff_t class_delta, int di, int dj) {
          const int q = floor_div64(di);
          qmin_t = std::min(qmin_t, q);
          qmax_t = std::max(qmax_t, q);
          const std::ptrdiff_t off = class_delta * static_cast<std::ptrdiff_t>(cw) + static_cast<std::ptrdiff_t>(dj) * L.stride + q;
          out_taps[kind].push_back(Tap{static_cast<std::int32_t>(off), static_cast<std::uint32_t>(di - 64 * q)});
        };
        const int c = e / (nu * nm);
        // Endpoints grouped by successor class, checks by heading: each group is a cell set to cover.
        ends.clear();
        chks.clear();
        for (auto it = t.endpoints_begin(e); it != t.endpoints_end(e); ++it)
          ends.push_back({it->h * ns + it->s, {it->di, it->dj}});
        for (auto it = t.checks_begin(e); it != t.checks_end(e); ++it) chks.push_back({it->h, {it->di, it->dj}});
        std::sort(ends.begin(), ends.end());
        std::sort(chks.begin(), chks.end());
        for (std::size_t q = 0; q < ends.size();) {
          std::size_t r = q;
          cells.clear();
          while (r < ends.size() && ends[r].first == ends[q].first) cells.push_back(ends[r++].second);
          for (const auto& b : cover(cells, {{kE, kE}}))
            if (b[0] < 0) tap(0, ends[q].first - c, b[1], b[2]);
            else tap(1, ends[q].first - c, b[1], b[2]);
          q = r;
        }
        for (std::size_t q = 0; q < chks.size();) {
          std::size_t r = q;
          cells.clear();
          while (r < chks.size() && chks[r].first == chks[q].first) cells.push_back(chks[r++].second);
          for (const auto& b : cover(cells, static_shapes)) tap(3 + b[0], chks[q].first, b[1], b[2]);
          q = r;
        }
        // Memory order: neighbouring taps read neighbouring words.
        for (auto& v : out_taps)
          std::sort(v.begin(), v.end(), [](const Tap& x, const Tap& y) { return x.off != y.off ? x.off < y.off : x.sh < y.sh; });
      }
    });
    int qmin = 0, qmax = 0;
    for (const auto& [lo, hi] : qrange) {
      qmin = std::min(qmin, lo);
      qmax = std::max(qmax, hi);
    }
    for (int e = 0; e < entries; ++e)
      for (int kind = 0; kind < kKinds; ++kind) {
        taps[kind].insert(taps[kind].end(), per_entry[e][kind].begin(), per_entry[e][kind].end());
        start[kind].push_back(static_cast<std::uint32_t>(taps[kind].size()));
      }
    per_entry = {};
    const double taps_s = seconds_since(t_taps);
    const auto t_erode = Clock::now();
    const bool use_e = !taps[1].empty();
    if (use_e) erode_rect(K, E, nc, kE, kE);
    for (std::size_t q = 0; q < static_shapes.size(); ++q)
      if (!taps[3 + q].empty()) erode_rect(F0, FE[q], nf, static_shapes[q].first, static_shapes[q].second);
    if (debug_) {
      std::size_t n[kKinds];
      for (int kind = 0; kind < kKinds; ++kind) n[kind] = taps[kind].size();
      std::fprintf(stderr, "supsafe kernel taps in %.2f s, erosions in %.2f s, per entry: K %.1f E %.1f F0 %.1f",
                   taps_s, seconds_since(t_erode),
                   double(n[0]) / entries, double(n[1]) / entries, double(n[2]) / entries);
      for (std::size_t q = 0; q < static_shapes.size(); ++q)
        std::fprintf(stderr, " F%dx%d %.1f", static_shapes[q].first, static_shapes[q].second, double(n[3 + q]) / entries);
      std::fprintf(stderr, "\n");
    }
    // Mode order per class: the mode nearest the current steering (robust) or straight ahead
    // (paper) first — the one most likely to keep a whole word.
    std::vector<int> order(static_cast<std::size_t>(nc) * nm);
    for (int c = 0; c < nc; ++c) {
      const int s = c % ns;
      const double ref = ns > 1 ? p.mode_steer(s) : 0.0;
      int* o = &order[static_cast<std::size_t>(c) * nm];
      for (int m = 0; m < nm; ++m) o[m] = m;
      std::stable_sort(o, o + nm, [&](int x, int y) {
        return std::abs(p.mode_steer(x) - ref) < std::abs(p.mode_steer(y) - ref);
      });
    }
    // Predecessors: a change in row j2 of class c2 (and so in rows j2 - kE + 1 .. j2 of E) must
    // re-evaluate rows j2 - hi .. j2 - lo of each reader class c: the row offsets its endpoints
    // read in c2, widened by the rows an E word covers, merged into intervals. Sorted by c.
    struct Readers {
      int c, lo, hi;
    };
    std::vector<std::vector<Readers>> rev(nc);
    {
      std::vector<std::vector<std::pair<int, int>>> reads(nc);
      for (int e = 0; e < entries; ++e) {
        const int c = e / (nu * nm);
        for (auto it = t.endpoints_begin(e); it != t.endpoints_end(e); ++it) reads[it->h * ns + it->s].emplace_back(c, it->dj);
      }
      const int widen = use_e ? kE - 1 : 0;
      for (int c2 = 0; c2 < nc; ++c2) {
        auto& r = reads[c2];
        std::sort(r.begin(), r.end());
        r.erase(std::unique(r.begin(), r.end()), r.end());
        for (const auto& [c, dj] : r)
          if (!rev[c2].empty() && rev[c2].back().c == c && dj <= rev[c2].back().hi + 1)
            rev[c2].back().hi = std::max(rev[c2].back().hi, dj + widen);
          else
            rev[c2].push_back(Readers{c, dj, dj + widen});
      }
    }

    // Dirty rows: one bit per group of `group` words; the row (c, j) is row id c * bh + j.
    const int bh = L.bh, words = L.words;
    const int group = (words + 63) / 64;
    const int ngroups = (words + group - 1) / group;
    const std::uint64_t all_groups = ngroups >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << ngroups) - 1;
    // Predecessor word w reads successor words w + q and w + q + 1, and an E word depends on K
    // words w and w + 1: a change in K word w' affects predecessor words w' - q - 2 ... w' - q.
    const int wspan = std::max(qmax + 1, -qmin) + 1;
    const int gspan = (wspan + group - 1) / group;
    const std::size_t nrows = static_cast<std::size_t>(nc) * bh;
    std::vector<std::uint64_t> dirty(nrows, all_groups);

    struct RowChange {
      std::size_t row;
      std::uint64_t groups;
    };
    // Per thread and sweep: changed rows, removed states, and what the evaluations cost (words
    // evaluated, modes tried, endpoint words read, footprint checks evaluated and words read).
    constexpr int kHinted = 16;
    struct alignas(64) ThreadOut {  // a cache line of its own: each thread writes its own often
      std::vector<RowChange> rows;
      // Per sub-cell, the modes that kept the thread's last word of the current row: the first
      // tried on a word never evaluated (neighbours along a row are mostly kept by the same modes).
      std::uint32_t hint[kHinted] = {};
      std::int64_t removed = 0, evals = 0, modes = 0, endpoint_reads = 0, footprint_evals = 0, footprint_reads = 0;
      void add_counts(const ThreadOut& o) {
        removed += o.removed;
        evals += o.evals;
        modes += o.modes;
        endpoint_reads += o.endpoint_reads;
        footprint_evals += o.footprint_evals;
        footprint_reads += o.footprint_reads;
      }
    };
    std::vector<ThreadOut> out(threads);
    std::vector<std::size_t> todo;
    todo.reserve(nrows);

    const std::uint64_t* base[kKinds] = {K.data(), E.data(), F0.data()};
    for (std::size_t q = 0; q < static_shapes.size(); ++q) base[3 + q] = FE[q].data();
    const Tap* tp[kKinds];
    const std::uint32_t* st[kKinds];
    for (int kind = 0; kind < kKinds; ++kind) {
      tp[kind] = taps[kind].data();
      st[kind] = start[kind].data();
    }
    // Memo slots exist only for words where K⁰ has a bit (K⁰ is shared by a heading's steering bins).
    std::vector<std::int32_t> slot(static_cast<std::size_t>(nh) * bh * words, -1);
    std::size_t nslots = 0;
    for (int h = 0; h < nh; ++h)
      for (int j = 0; j < bh; ++j)
        for (int w = 0; w < words; ++w)
          if (K0[L.word_index(h, j, w)]) slot[(static_cast<std::size_t>(h) * bh + j) * words + w] = static_cast<std::int32_t>(nslots++);
    // What the sweeps learn per (word, sub-cell), bit m for mode m:
    //  - live: m may still keep some bit of the word. K only shrinks, so a mode that keeps none of
    //    the word's bits now never will again: dropping it is exact.
    //  - support: m kept some bit at the sub-cell's last evaluation (none: never evaluated).
    //  - clear: m's footprint checks passed for every bit the word still had when they were first
    //    read. They are static and the word only loses bits, so they never need reading again.
    //  - blocked: those checks were read once and failed some bit; what they passed is in the
    //    mask pool (list `masks`), or, once the pool is full, they are read again. (A read cut
    //    short — the checks had failed every bit the successors left — sets neither.)
    struct Memo {
      ModeSet live, support, clear, blocked;
      std::uint32_t masks;
    };
    const std::uint32_t all_modes = nm >= 32 ? ~std::uint32_t{0} : (std::uint32_t{1} << nm) - 1;
    std::vector<Memo> memo(nslots * ns * nu, Memo{static_cast<ModeSet>(all_modes), 0, 0, 0, 0});
    MaskPool pool(threads);
    // Words of K and of E that changed in the previous sweep, one bit per word of K's index space.
    std::vector<std::uint64_t> changed_k((K.size() + 63) / 64, 0), changed_e(use_e ? changed_k.size() : 0, 0);
    auto bit_of = [](const std::vector<std::uint64_t>& bits, std::size_t i) { return (bits[i >> 6] >> (i & 63)) & 1u; };
    auto memo_of = [&](int c, int j, int w) {
      const int h = c / ns, s = c % ns;
      return &memo[(static_cast<std::size_t>(slot[(static_cast<std::size_t>(h) * bh + j) * words + w]) * ns + s) * nu];
    };

    // Per entry, the K and the E words its endpoint taps read, each once (neighbouring taps
    // mostly read the same words), as offsets like the taps'.
    std::array<std::vector<std::int32_t>, 2> watched;
    std::array<std::vector<std::uint32_t>, 2> watched_start;
    for (int kind = 0; kind < 2; ++kind) {
      std::vector<std::int32_t> offs;
      watched_start[kind].assign(1, 0);
      for (int e = 0; e < entries; ++e) {
        offs.clear();
        for (std::uint32_t q = st[kind][e]; q < st[kind][e + 1]; ++q) {
          offs.push_back(tp[kind][q].off);
          if (tp[kind][q].sh) offs.push_back(tp[kind][q].off + 1);
        }
        std::sort(offs.begin(), offs.end());
        offs.erase(std::unique(offs.begin(), offs.end()), offs.end());
        watched[kind].insert(watched[kind].end(), offs.begin(), offs.end());
        watched_start[kind].push_back(static_cast<std::uint32_t>(watched[kind].size()));
      }
    }

    // A sub-cell of a word still keeps every bit of the word when none of the K or E words its
    // supporting modes read has changed: each bit is still kept by the mode that kept it, and
    // no bit can come back. (No support: never evaluated.)
    auto subcell_unchanged = [&](int c, int u, std::size_t idx, const Memo& mu) -> bool {
      std::uint32_t sup = mu.support;
      if (!sup) return false;
      const int eb = (c * nu + u) * nm;
      while (sup) {
        const int e = eb + __builtin_ctz(sup);
        sup &= sup - 1;
        for (int kind = 0; kind < 2; ++kind) {
          const auto& bits = kind == 0 ? changed_k : changed_e;
          const std::int32_t* q = watched[kind].data() + watched_start[kind][e];
          const std::int32_t* const end = watched[kind].data() + watched_start[kind][e + 1];
          for (; q != end; ++q)
            if (bit_of(bits, static_cast<std::size_t>(static_cast<std::ptrdiff_t>(idx) + *q))) return false;
        }
      }
      return true;
    };
    // The first sub-cell of the word that may have lost a bit (nu: none, the word keeps its value).
    auto first_changed_subcell = [&](int c, int j, int w, std::size_t idx) -> int {
      const Memo* mv = memo_of(c, j, w);
      int u = 0;
      while (u < nu && subcell_unchanged(c, u, idx, mv[u])) ++u;
      return u;
    };

    // A bit survives when every sub-cell has some mode whose successors are all still safe.
    // Sub-cells before `first` are known unchanged (first_changed_subcell); later ones are tested.
    auto eval = [&](int th, ThreadOut& cost, int c, int j, int w, int first) -> std::uint64_t {
      const std::size_t idx = L.word_index(c, j, w);
      const std::size_t idx0 = L.word_index(0, j, w);
      std::uint64_t alive = base[0][idx];
      // Endpoint taps are relative to this word's class, footprint taps to class 0.
      const std::uint64_t* at[kKinds];
      for (int kind = 0; kind < kKinds; ++kind) at[kind] = base[kind] + (kind < 2 ? idx : idx0);
      const int* o = &order[static_cast<std::size_t>(c) * nm];
      Memo* mv = memo_of(c, j, w);
      // Counted in locals (registers), added to the thread's totals once.
      std::int64_t modes = 0, endpoint_reads = 0, footprint_evals = 0, footprint_reads = 0;
      for (int u = 0; u < nu && alive; ++u) {
        Memo& mu = mv[u];
        if (u < first || (u > first && subcell_unchanged(c, u, idx, mu))) continue;  // keeps every bit
        std::uint64_t acc = 0;
        std::uint32_t support = 0;
        const std::uint32_t prev = mu.support ? mu.support : (u < kHinted ? cost.hint[u] : 0u);
        const int eb = (c * nu + u) * nm;
        // Modes that kept bits last time first: they most likely keep the word whole again.
        for (int pass = 0; pass < 2 && acc != alive; ++pass)
          for (int mi = 0; mi < nm; ++mi) {
            const int m = o[mi];
            const std::uint32_t mb = std::uint32_t{1} << m;
            if (!(mu.live & mb) || ((prev >> m) & 1u) != (pass == 0 ? 1u : 0u)) continue;
            const int e = eb + m;
            // Until some mode has kept a bit, x is exactly this mode's survivors: zero proves the
            // mode dead for this word. After that only the bits still uncovered matter.
            std::uint64_t x = alive & ~acc;
            ++modes;
            // Successors first (eroded reads: cheap and broad), then the static footprint checks.
            for (int kind : {1, 0})
              x = and_taps(x, at[kind], tp[kind] + st[kind][e], tp[kind] + st[kind][e + 1], endpoint_reads);
            if (x && !(mu.clear & mb)) {
              const std::uint64_t* known = (mu.blocked & mb) ? pool.find(mu.masks, m) : nullptr;
              std::uint64_t f = alive;
              bool complete = true;
              if (known) {
                f &= *known;
              } else {
                // Read on every bit still alive (not only x): what they pass now, they pass for
                // every later (smaller) set of bits. But once they fail every bit of x, this
                // evaluation is decided: stop, and remember nothing (f is then incomplete).
                ++footprint_evals;
                for (int kind : {3, 4, 5, 6, 7, 8, 2}) {
                  const Tap* q = tp[kind] + st[kind][e];
                  const Tap* end = tp[kind] + st[kind][e + 1];
                  const Tap* const first = q;
                  for (; q != end && (f & x); ++q) f &= fetch(at[kind], *q);
                  footprint_reads += q - first;
                  if (q != end) {
                    complete = false;
                    break;
                  }
                }
                if (complete && f != alive && f) {
                  mu.blocked = static_cast<ModeSet>(mu.blocked | mb);
                  pool.push(th, mu.masks, m, f);
                }
              }
              if (complete && f == alive) mu.clear = static_cast<ModeSet>(mu.clear | mb);
              if (!f) mu.live = static_cast<ModeSet>(mu.live & ~mb);  // the checks fail every bit: dead for good
              x &= f;
            }
            if (!x && !acc) mu.live = static_cast<ModeSet>(mu.live & ~mb);
            if (x) support |= mb;
            acc |= x;
            if (acc == alive) break;
          }
        mu.support = static_cast<ModeSet>(support);
        if (u < kHinted) cost.hint[u] = support;
        alive = acc;
      }
      cost.modes += modes;
      cost.endpoint_reads += endpoint_reads;
      cost.footprint_evals += footprint_evals;
      cost.footprint_reads += footprint_reads;
      return alive;
    };

    // Gauss–Seidel: a changed word is stored at once, so words evaluated later in the same sweep
    // already see it. Other threads may read the old or the new value; both are sound (K only
    // shrinks), and a change is re-examined by its readers in the next sweep, so a sweep that
    // changes nothing has verified every word against the final K.
    std::vector<std::uint64_t> changed_k_next(changed_k.size(), 0), changed_e_next(changed_e.size(), 0);
    auto mark = [](std::vector<std::uint64_t>& bits, std::size_t i) {
      __atomic_fetch_or(&bits[i >> 6], std::uint64_t{1} << (i & 63), __ATOMIC_RELAXED);
    };
    auto store_change = [&](std::size_t idx, std::uint64_t nv) {
      // Sequentially consistent store and loads: of two threads changing neighbouring K words, at
      // least one sees both changes when it recomputes the E words between them.
      __atomic_store_n(&K[idx], nv, __ATOMIC_SEQ_CST);
      mark(changed_k_next, idx);
      if (!use_e) return;
      // The E words whose square covers a bit of this word: rows j - kE + 1 .. j, words w - 1, w.
      const std::size_t wpos = idx % L.stride, rpos = (idx / L.stride) % L.rows;
      for (int dj = -(kE - 1); dj <= 0; ++dj) {
        const long jr = static_cast<long>(rpos) - L.pad_rows + dj;
        if (jr < 0 || jr >= bh) continue;
        for (int dw = -1; dw <= 0; ++dw) {
          const long wr = static_cast<long>(wpos) - L.pad_left + dw;
          if (wr < 0 || wr >= words) continue;
          const std::size_t ei = idx + static_cast<std::ptrdiff_t>(dj) * L.stride + dw;
          // E only shrinks, so the word now lies inside any value read of it: when that already
          // lies inside ev (or is 0), the atomic AND would change nothing and is skipped.
          const std::uint64_t seen = __atomic_load_n(&E[ei], __ATOMIC_RELAXED);
          if (!seen) continue;
          const std::uint64_t ev = erode_e_word(K.data() + ei, L.stride, bh - static_cast<int>(jr));
          if ((seen & ev) == seen) continue;
          const std::uint64_t old = __atomic_fetch_and(&E[ei], ev, __ATOMIC_SEQ_CST);
          if ((old & ev) != old) mark(changed_e_next, ei);
        }
      }
    };

    if (debug_) std::fprintf(stderr, "supsafe kernel set-up done at %.2f s into the fixed point\n", seconds_since(t_taps));
    for (int iter = 1;; ++iter) {
      // Heading-major, then row, then steering bin: the steering bins of a heading read nearly the
      // same words (successor headings, footprint bins), so they run while those are in cache.
      todo.clear();
      for (int h = 0; h < nh; ++h)
        for (int j = 0; j < bh; ++j)
          for (int s = 0; s < ns; ++s) {
            const std::size_t r = static_cast<std::size_t>(h * ns + s) * bh + j;
            if (dirty[r]) todo.push_back(r);
          }
      const auto t_sw = Clock::now();
      std::atomic<std::size_t> next{0};
      constexpr std::size_t kChunk = 64;
      parallel(threads, [&](int th) {
        ThreadOut& o = out[th];
        o = ThreadOut{};
        for (;;) {
          const std::size_t b = next.fetch_add(kChunk);
          if (b >= todo.size()) break;
          const std::size_t e = std::min(todo.size(), b + kChunk);
          for (std::size_t q = b; q < e; ++q) {
            const std::size_t row = todo[q];
            const int c = static_cast<int>(row / bh), j = static_cast<int>(row % bh);
            std::uint64_t groups = dirty[row], changed = 0;
            for (auto& hnt : o.hint) hnt = 0;
            while (groups) {
              const int g = __builtin_ctzll(groups);
              groups &= groups - 1;
              const int w1 = std::min(words, (g + 1) * group);
              for (int w = g * group; w < w1; ++w) {
                const std::size_t idx = L.word_index(c, j, w);
                const std::uint64_t cur = base[0][idx];  // only this thread writes this word
                if (!cur) continue;
                const int first = iter > 1 ? first_changed_subcell(c, j, w, idx) : 0;
                if (first == nu) continue;
                const std::uint64_t nv = eval(th, o, c, j, w, first);
                ++o.evals;
                if (nv != cur) {
                  store_change(idx, nv);
                  o.removed += __builtin_popcountll(cur & ~nv);
                  changed |= std::uint64_t{1} << g;
                }
              }
            }
            if (changed) o.rows.push_back(RowChange{row, changed});
          }
        }
      });
      k.stats_.iterations = iter;
      const double sweep_s = seconds_since(t_sw);
      const auto t_mark = Clock::now();
      ThreadOut sum;
      for (const auto& o : out) sum.add_counts(o);
      const std::int64_t removed = sum.removed;
      if (debug_)
        std::fprintf(stderr,
                     "supsafe kernel sweep %d: %zu dirty rows, %lld word evaluations, %lld removed, %.3f s; "
                     "%lld modes tried, %lld endpoint reads, %lld footprint evaluations, %lld footprint reads\n",
                     iter, todo.size(), static_cast<long long>(sum.evals), static_cast<long long>(removed), sweep_s,
                     static_cast<long long>(sum.modes), static_cast<long long>(sum.endpoint_reads),
                     static_cast<long long>(sum.footprint_evals), static_cast<long long>(sum.footprint_reads));
      if (removed == 0) {
        if (progress) progress(iter, 0);
        break;
      }
      changed_k.swap(changed_k_next);
      changed_e.swap(changed_e_next);
      std::fill(changed_k_next.begin(), changed_k_next.end(), 0);
      std::fill(changed_e_next.begin(), changed_e_next.end(), 0);
      std::fill(dirty.begin(), dirty.end(), 0);
      // Each thread marks the rows of its own share of reader classes (no two write one row).
      parallel(threads, [&](int th) {
        const int c_lo = static_cast<int>(static_cast<long>(nc) * th / threads);
        const int c_hi = static_cast<int>(static_cast<long>(nc) * (th + 1) / threads);
        const auto by_class = [](const Readers& r, int c) { return r.c < c; };
        for (const auto& o : out)
          for (const auto& rc : o.rows) {
            std::uint64_t dil = 0;
            for (int sft = -gspan; sft <= gspan; ++sft) dil |= sft >= 0 ? rc.groups << sft : rc.groups >> -sft;
            dil &= all_groups;
            const int c2 = static_cast<int>(rc.row / bh), j2 = static_cast<int>(rc.row % bh);
            const auto& rv = rev[c2];
            for (auto it = std::lower_bound(rv.begin(), rv.end(), c_lo, by_class); it != rv.end() && it->c < c_hi; ++it) {
              std::uint64_t* d = &dirty[static_cast<std::size_t>(it->c) * bh];
              const int ja = std::max(0, j2 - it->hi), jb = std::min(bh - 1, j2 - it->lo);
              for (int j = ja; j <= jb; ++j) d[j] |= dil;
            }
          }
      });
      if (debug_)
        std::fprintf(stderr, "supsafe kernel marking for sweep %d: %.3f s; %zu footprint masks kept\n", iter + 1,
                     seconds_since(t_mark), pool.nodes());
      if (progress) progress(iter, removed);
    }
  }

  void run(const KernelProgress& progress) {
    const auto t0 = Clock::now();
    p.validate();
    k.params_ = p;
    k.steer_bins_ = p.steer_bins();
    k.origin_ = map.origin();
    k.cos_o_ = std::cos(k.origin_.yaw);
    k.sin_o_ = std::sin(k.origin_.yaw);
    k.map_hash_ = map.hash();
    k.map_nx_ = map.nx();
    k.map_ny_ = map.ny();
    k.map_resolution_ = map.resolution();
    k.layout_.nx = cells_covering(map.nx() * map.resolution(), p.cells_per_metre);
    k.layout_.ny = cells_covering(map.ny() * map.resolution(), p.cells_per_metre);

    k.table_ = SuccessorTable::generate(p, threads);
    k.stats_.table_seconds = seconds_since(t0);
    const auto t1 = Clock::now();
    compute_drivable();
    k.stats_.drivable_seconds = seconds_since(t1);
    const auto t2 = Clock::now();
    fixed_point(progress);
    k.stats_.fixed_point_seconds = seconds_since(t2);
    k.stats_.build_seconds = seconds_since(t0);
    count();
  }

  void count() {
    const KernelLayout& L = k.layout_;
    KernelStats& s = k.stats_;
    s.states = static_cast<std::uint64_t>(L.nx) * L.ny * p.headings * k.steer_bins_;
    std::uint64_t d = 0, safe = 0;
    for (auto w : k.drivable_) d += static_cast<std::uint64_t>(__builtin_popcountll(w));
    for (auto w : k.safe_) safe += static_cast<std::uint64_t>(__builtin_popcountll(w));
    s.drivable_states = d * k.steer_bins_;
    s.safe_states = safe;
    std::uint64_t free_cells = 0;
    for (int j = 0; j < L.ny; ++j)
      for (int i = 0; i < L.nx; ++i) {
        const int pi = static_cast<int>(std::floor((i + 0.5) * p.cell_size() / map.resolution()));
        const int pj = static_cast<int>(std::floor((j + 0.5) * p.cell_size() / map.resolution()));
        if (map.is_free(pi, pj)) ++free_cells;
      }
    s.free_states = free_cells * p.headings * k.steer_bins_;
  }
};

ViabilityKernel ViabilityKernel::build(const OccupancyGrid& map, const KernelParams& params, int threads,
                                       const KernelProgress& progress) {
  params.validate();
  ViabilityKernel k;
  KernelBuilder b(map, params, std::max(1, resolve_threads(threads)), k);
  b.run(progress);
  return k;
}

}  // namespace supsafe
