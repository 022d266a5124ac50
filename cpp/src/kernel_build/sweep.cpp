// The sweeps to the greatest fixed point: K starts as K⁰ (repeated over the steering bins) and
// each sweep re-evaluates the dirty words of K in place (Gauss–Seidel), on all threads, until a
// sweep removes nothing. Any sweep order reaches the same set, bit for bit: the fixed point is
// unique, and a sweep that changes nothing has verified every word against the final K.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {

FixedPoint::FixedPoint(const KernelParams& params, const KernelLayout& layout, const SuccessorTable& table,
                       std::vector<std::uint64_t>& kernel, const std::vector<std::uint64_t>& drivable,
                       const std::vector<std::uint64_t>& footprint, int nthreads)
    : p(params),
      L(layout),
      t(table),
      K(kernel),
      K0(drivable),
      F0(footprint),
      threads(nthreads),
      debug_(debug_output()),
      nh(params.headings),
      ns(params.actuator_bins()),
      nm(params.mode_count()),
      nc(nh * ns),
      nu(table.sub_cells()),
      entries(nc * nu * nm),
      bh(layout.bh),
      words(layout.words),
      cw(layout.class_words()),
      pool(nthreads) {
  nf = cw ? static_cast<int>(F0.size() / cw) : 0;
  K.assign(static_cast<std::size_t>(nc) * cw, 0);
  for (int c = 0; c < nc; ++c)
    std::copy(K0.begin() + static_cast<std::ptrdiff_t>((c / ns) * cw),
              K0.begin() + static_cast<std::ptrdiff_t>((c / ns + 1) * cw),
              K.begin() + static_cast<std::ptrdiff_t>(c * cw));
}

FixedPoint::~FixedPoint() = default;

int FixedPoint::run(const KernelProgress& progress) {
  if (L.bw == 0) return 0;

  const auto t_taps = Clock::now();
  program = compile_taps(t, L, ns, threads);
  const double taps_s = seconds_since(t_taps);
  // The eroded copies, only those some tap reads (the paper profile needs none).
  const auto t_erode = Clock::now();
  use_e = program.reads(kErodedKernelTap);
  if (use_e) {
    // K starts as K⁰ repeated over the actuator bins of each heading, so E does too: erode K⁰'s
    // classes once (a 6 m/s kernel has 91 actuator bins) and copy them, on all threads.
    std::vector<std::uint64_t> e0;
    erode_rect(K0, e0, L, nh, kE, kE, threads);
    E.reset(new std::uint64_t[K.size()]);  // every word is written below
    parallel(threads, [&](int th) {
      for (int c = th; c < nc; c += threads)
        std::copy(e0.begin() + static_cast<std::ptrdiff_t>((c / ns) * cw),
                  e0.begin() + static_cast<std::ptrdiff_t>((c / ns + 1) * cw),
                  E.get() + static_cast<std::ptrdiff_t>(c * cw));
    });
  }
  for (int q = 0; q < kFootprintBlockCount; ++q)
    if (program.reads(kFootprintBlockTap + q))
      erode_rect(F0, FE[q], L, nf, kFootprintBlocks[q].w, kFootprintBlocks[q].h, threads);
  if (debug_) {
    const auto per_entry = [&](int kind) { return static_cast<double>(program.taps[kind].size()) / entries; };
    std::fprintf(stderr, "supsafe kernel taps in %.2f s, erosions in %.2f s, per entry: K %.1f E %.1f F0 %.1f",
                 taps_s, seconds_since(t_erode), per_entry(kKernelTap), per_entry(kErodedKernelTap),
                 per_entry(kFootprintTap));
    for (int q = 0; q < kFootprintBlockCount; ++q)
      std::fprintf(stderr, " F%dx%d %.1f", kFootprintBlocks[q].w, kFootprintBlocks[q].h,
                   per_entry(kFootprintBlockTap + q));
    std::fprintf(stderr, "\n");
  }
  // Mode order per class: the mode nearest the current steering (robust) or straight ahead
  // (paper) first, then the nearest speed — the one most likely to keep a whole word.
  order.assign(static_cast<std::size_t>(nc) * nm, 0);
  std::vector<double> mode_steer(nm);
  for (int m = 0; m < nm; ++m) mode_steer[m] = p.mode_steer(m);
  const int nsteer = p.steer_bins();
  for (int c = 0; c < nc; ++c) {
    const int s = (c % ns) % nsteer, b = (c % ns) / nsteer;
    const double ref = nsteer > 1 ? p.steer_level(s) : 0.0;
    double lo, hi;
    p.speed_bin_bounds(b, lo, hi);
    const double vref = 0.5 * (lo + hi);
    int* o = &order[static_cast<std::size_t>(c) * nm];
    for (int m = 0; m < nm; ++m) o[m] = m;
    std::stable_sort(o, o + nm, [&](int x, int y) {
      const double dx = std::abs(mode_steer[x] - ref), dy = std::abs(mode_steer[y] - ref);
      if (dx != dy) return dx < dy;
      return std::abs(p.mode_speed(x, b) - vref) < std::abs(p.mode_speed(y, b) - vref);
    });
  }
  const auto t_readers = Clock::now();
  find_readers();
  const double readers_s = seconds_since(t_readers);
  out.assign(threads, ThreadOut{});
  base[kKernelTap] = K.data();
  base[kErodedKernelTap] = E.get();
  base[kFootprintTap] = F0.data();
  for (int q = 0; q < kFootprintBlockCount; ++q) base[kFootprintBlockTap + q] = FE[q].data();
  for (int kind = 0; kind < kTapKinds; ++kind) {
    tp[kind] = program.taps[kind].data();
    st[kind] = program.start[kind].data();
  }
  const auto t_memo = Clock::now();
  evaluator = make_row_evaluator(*this);
  const double memo_s = seconds_since(t_memo);
  changed_k.assign((K.size() + 63) / 64, 0);
  changed_e.assign(use_e ? changed_k.size() : 0, 0);
  changed_k_next.assign(changed_k.size(), 0);
  changed_e_next.assign(changed_e.size(), 0);
  std::vector<std::size_t> todo;
  todo.reserve(dirty.size());

  if (debug_)
    std::fprintf(stderr, "supsafe kernel set-up done at %.2f s into the fixed point (readers %.2f s, memo %.2f s)\n",
                 seconds_since(t_taps), readers_s, memo_s);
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
        for (std::size_t q = b; q < e; ++q) evaluator->evaluate_row(th, o, todo[q], iter);
      }
    });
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
      return iter;
    }
    changed_k.swap(changed_k_next);
    changed_e.swap(changed_e_next);
    std::fill(changed_k_next.begin(), changed_k_next.end(), 0);
    std::fill(changed_e_next.begin(), changed_e_next.end(), 0);
    mark_dirty_rows();
    if (debug_)
      std::fprintf(stderr,
                   "supsafe kernel marking for sweep %d: %.3f s; %zu footprint masks kept, memos %.0f MB (%.0f MB "
                   "for every drivable word)\n",
                   iter + 1, seconds_since(t_mark), pool.nodes(), evaluator->memo_bytes() / 1e6,
                   evaluator->memo_bytes_every_word() / 1e6);
    if (progress) progress(iter, removed);
  }
}

}  // namespace supsafe::kernel_build
