// Dirty marking: which rows the next sweep must look at. A row of K is re-evaluated only when some
// row it reads changed in the sweep before (the first sweep looks at every row); within a row,
// only the groups of words near the changed ones. The readers of each class come from the
// successor table (predecessors), the word spans from the tap program.
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {

void FixedPoint::find_readers() {
  // Predecessors: a change in row j2 of class c2 (and so in rows j2 - kE + 1 .. j2 of E) must
  // re-evaluate rows j2 - hi .. j2 - lo of each reader class c: the row offsets its endpoints
  // read in c2, widened by the rows an E word covers, merged into intervals. Sorted by c.
  rev.assign(nc, {});
  std::vector<std::vector<std::pair<int, int>>> reads(nc);
  for (int e = 0; e < entries; ++e) {
    const int c = e / (nu * nm);
    const detail::ActuatorRange& a = t.endpoint_bins(e);
    for (auto it = t.endpoints_begin(e); it != t.endpoints_end(e); ++it)  // a run lies in one row
      for (int v = a.v_lo; v <= a.v_hi; ++v)
        for (int s = a.s_lo; s <= a.s_hi; ++s) reads[it->h * ns + t.actuator_bin(s, v)].emplace_back(c, it->dj);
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

  // Dirty rows: one bit per group of `group` words; the row (c, j) is row id c * bh + j.
  group = (words + 63) / 64;
  ngroups = (words + group - 1) / group;
  all_groups = ngroups >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << ngroups) - 1;
  // Predecessor word w reads successor words w + q and w + q + 1, and an E word depends on K
  // words w and w + 1: a change in K word w' affects predecessor words w' - q - 2 ... w' - q.
  const int wspan = std::max(program.qmax + 1, -program.qmin) + 1;
  gspan = (wspan + group - 1) / group;
  dirty.assign(static_cast<std::size_t>(nc) * bh, all_groups);
}

void FixedPoint::mark_dirty_rows() {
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
}

}  // namespace supsafe::kernel_build
