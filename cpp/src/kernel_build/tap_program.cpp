// The tap program: the successor table compiled into word reads. A tap reads the word pair at a
// fixed offset from the evaluated word and shifts it (the double-width fetch, kernel_build.hpp), so
// one tap checks one successor cell for 64 cells along a row. Cells are grouped (endpoints by
// successor class, checks by check heading) and each group is covered by blocks lying inside it:
// one tap of an eroded copy (E, or the footprint set eroded by a kFootprintBlocks shape) then reads
// a whole block. Taps are sorted into memory order.
#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {
namespace {

int floor_div64(int v) { return v >= 0 ? v / 64 : -((-v + 63) / 64); }

/// A cover of a cell set by rectangles lying inside it (so the AND over the rectangles equals the
/// AND over the set, with far fewer reads), first fit over the cells in order, largest shape
/// first, each placed where it covers the most cells still uncovered; leftovers are single cells.
/// Output (shape index or -1 for a single cell, anchor di, anchor dj).
std::vector<std::array<int, 3>> cover(const std::vector<std::pair<int, int>>& cells, const BlockShape* shapes,
                                      int nshapes) {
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
      for (int sh = 0; sh < nshapes; ++sh) {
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

/// Each entry's K, E taps (endpoints) and footprint taps, as per-entry lists.
using EntryTaps = std::array<std::vector<Tap>, kTapKinds>;

void watch_words(TapProgram& prog, int entries) {
  for (int kind = 0; kind < kEndpointKinds; ++kind) {
    const std::vector<Tap>& taps = prog.taps[kind];
    const std::vector<std::uint32_t>& start = prog.start[kind];
    std::vector<std::int32_t> offs;
    prog.watched_start[kind].assign(1, 0);
    for (int e = 0; e < entries; ++e) {
      offs.clear();
      for (std::uint32_t q = start[e]; q < start[e + 1]; ++q) {
        offs.push_back(taps[q].off);
        if (taps[q].sh) offs.push_back(taps[q].off + 1);
      }
      std::sort(offs.begin(), offs.end());
      offs.erase(std::unique(offs.begin(), offs.end()), offs.end());
      prog.watched[kind].insert(prog.watched[kind].end(), offs.begin(), offs.end());
      prog.watched_start[kind].push_back(static_cast<std::uint32_t>(prog.watched[kind].size()));
    }
  }
}

}  // namespace

TapProgram compile_taps(const SuccessorTable& t, const KernelLayout& L, int ns, int threads) {
  const int nu = t.sub_cells(), nm = t.modes(), nc = t.headings() * ns;
  const int entries = nc * nu * nm;
  const std::size_t cw = L.class_words();
  // Taps address words as 32-bit offsets within the kernel's bits (any class to any class).
  if (static_cast<double>(nc) * static_cast<double>(cw) >= 2147483647.0)
    throw std::invalid_argument("supsafe: kernel too large (" + std::to_string(nc) + " classes of " +
                                std::to_string(cw) + " words; at most 2^31 words)");
  constexpr BlockShape kEndpointBlock[] = {{kE, kE}};
  TapProgram prog;
  for (auto& st : prog.start) st.assign(1, 0);
  // Each entry's taps on its own (in parallel: covers are the slow part), then concatenated.
  std::vector<EntryTaps> per_entry(entries);
  std::vector<std::pair<int, int>> qrange(threads, {0, 0});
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
        const std::ptrdiff_t off =
            class_delta * static_cast<std::ptrdiff_t>(cw) + static_cast<std::ptrdiff_t>(dj) * L.stride + q;
        out_taps[kind].push_back(Tap{static_cast<std::int32_t>(off), static_cast<std::uint32_t>(di - 64 * q)});
      };
      const int c = e / (nu * nm);
      // Endpoints grouped by successor class, checks by heading: each group is a cell set to cover.
      // The table's runs come sorted by h, so each group is contiguous as collected here.
      ends.clear();
      chks.clear();
      const detail::ActuatorRange& a = t.endpoint_bins(e);
      for (auto first = t.endpoints_begin(e); first != t.endpoints_end(e);) {
        auto last = first;  // the runs of one heading bin, in each actuator bin in turn
        while (last != t.endpoints_end(e) && last->h == first->h) ++last;
        for (int v = a.v_lo; v <= a.v_hi; ++v)
          for (int s = a.s_lo; s <= a.s_hi; ++s)
            for (auto it = first; it != last; ++it)
              for (int k = 0; k < it->n; ++k)
                ends.push_back({it->h * ns + t.actuator_bin(s, v), {it->di + k, it->dj}});
        first = last;
      }
      for (auto it = t.checks_begin(e); it != t.checks_end(e); ++it)
        for (int k = 0; k < it->n; ++k) chks.push_back({it->h, {it->di + k, it->dj}});
      for (std::size_t q = 0; q < ends.size();) {
        std::size_t r = q;
        cells.clear();
        while (r < ends.size() && ends[r].first == ends[q].first) cells.push_back(ends[r++].second);
        for (const auto& b : cover(cells, kEndpointBlock, 1))
          tap(b[0] < 0 ? kKernelTap : kErodedKernelTap, ends[q].first - c, b[1], b[2]);
        q = r;
      }
      for (std::size_t q = 0; q < chks.size();) {
        std::size_t r = q;
        cells.clear();
        while (r < chks.size() && chks[r].first == chks[q].first) cells.push_back(chks[r++].second);
        for (const auto& b : cover(cells, kFootprintBlocks, kFootprintBlockCount))
          tap(b[0] < 0 ? kFootprintTap : kFootprintBlockTap + b[0], chks[q].first, b[1], b[2]);
        q = r;
      }
      // Memory order: neighbouring taps read neighbouring words.
      for (auto& v : out_taps)
        std::sort(v.begin(), v.end(),
                  [](const Tap& x, const Tap& y) { return x.off != y.off ? x.off < y.off : x.sh < y.sh; });
    }
  });
  for (const auto& [lo, hi] : qrange) {
    prog.qmin = std::min(prog.qmin, lo);
    prog.qmax = std::max(prog.qmax, hi);
  }
  // Exact sizes first, and each entry's taps freed once copied (the peak stays near one program).
  for (int kind = 0; kind < kTapKinds; ++kind) {
    std::size_t n = 0;
    for (const auto& pe : per_entry) n += pe[kind].size();
    prog.taps[kind].reserve(n);
    prog.start[kind].reserve(static_cast<std::size_t>(entries) + 1);
  }
  for (int e = 0; e < entries; ++e) {
    for (int kind = 0; kind < kTapKinds; ++kind) {
      prog.taps[kind].insert(prog.taps[kind].end(), per_entry[e][kind].begin(), per_entry[e][kind].end());
      prog.start[kind].push_back(static_cast<std::uint32_t>(prog.taps[kind].size()));
    }
    per_entry[e] = EntryTaps{};
  }
  per_entry = {};
  watch_words(prog, entries);
  return prog;
}

}  // namespace supsafe::kernel_build
