// The evaluation of one word of K (64 states along a row of one class), and the skip test that
// avoids most evaluations. A bit survives when every sub-cell has some mode whose taps all pass;
// the memo (footprint_memo.cpp) spares the footprint checks, the mode order and the hints find the
// keeping mode early, and the skip test spares whole sub-cells whose inputs did not change.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernel_build.hpp"

namespace supsafe::kernel_build {
namespace {

template <typename ModeSet>
class WordEvaluator final : public RowEvaluator {
 public:
  explicit WordEvaluator(FixedPoint& fp) : f(fp) {
    slot = memo_slots(f.L, f.K0, f.nh, nslots);
    // A mode the actuator bin cannot use (the friction limit) is dead from the start.
    usable.assign(f.ns, 0);
    for (int a = 0; a < f.ns; ++a)
      for (int m = 0; m < f.nm; ++m)
        if (f.t.usable(a, m)) usable[a] = static_cast<ModeSet>(usable[a] | (ModeSet{1} << m));
    const std::size_t words = nslots * static_cast<std::size_t>(f.ns);
    if (words >= (std::size_t{1} << 31))
      throw std::length_error("supsafe: the kernel has too many words for its memo (" + std::to_string(words) + ")");
    store = std::make_unique<MemoStore<ModeSet>>(words, f.nu, f.threads);
    scratch.resize(f.threads);
    for (auto& sc : scratch) {
      sc.memo.resize(f.nu);
      sc.masks.resize(f.nu);
      sc.pending.reserve(static_cast<std::size_t>(f.nu) * f.nm);
    }
  }

  std::size_t memo_bytes() const override { return store->bytes(); }
  std::size_t memo_bytes_every_word() const override {
    return nslots * f.ns * f.nu * (sizeof(Memo<ModeSet>) + sizeof(std::uint32_t));
  }

  void evaluate_row(int th, ThreadOut& o, std::size_t row, int iter) override {
    const KernelLayout& L = f.L;
    const int c = static_cast<int>(row / f.bh), j = static_cast<int>(row % f.bh);
    std::uint64_t groups = f.dirty[row], changed = 0;
    for (auto& hnt : o.hint) hnt = 0;
    while (groups) {
      const int g = detail::lowest_bit(groups);
      groups &= groups - 1;
      const int w1 = std::min(f.words, (g + 1) * f.group);
      for (int w = g * f.group; w < w1; ++w) {
        const std::size_t idx = L.word_index(c, j, w);
        const std::uint64_t cur = f.base[kKernelTap][idx];  // only this thread writes this word
        if (!cur) continue;
        const std::size_t q = memo_word(c, j, w);
        const std::uint32_t kept = store->group(q);
        const int first = iter > 1 && kept ? first_changed_subcell(c, idx, store->memo(kept)) : 0;
        if (first == f.nu) continue;
        const std::uint64_t nv = eval(th, o, c, j, w, first, kept);
        ++o.evals;
        if (nv) keep_memo(th, q, kept);
        if (nv != cur) {
          f.store_change(idx, nv);
          o.removed += detail::count_bits(cur & ~nv);
          changed |= std::uint64_t{1} << g;
        }
      }
    }
    if (changed) o.rows.push_back(RowChange{row, changed});
  }

 private:
  static bool bit_of(const std::vector<std::uint64_t>& bits, std::size_t i) {
    return (bits[i >> 6] >> (i & 63)) & 1u;
  }

  /// The memo store's index of word w of row j of class c.
  std::size_t memo_word(int c, int j, int w) const {
    const int h = c / f.ns, s = c % f.ns;
    return static_cast<std::size_t>(slot[(static_cast<std::size_t>(h) * f.bh + j) * f.words + w]) * f.ns + s;
  }

  /// After an evaluation that left the word some bit: the thread's scratch memo becomes the word's
  /// (its group allocated on the first such evaluation), and the masks it found go to the pool.
  void keep_memo(int th, std::size_t q, std::uint32_t kept) {
    Scratch& sc = scratch[th];
    if (!kept) kept = store->add(q, sc.cursor);
    std::copy(sc.memo.begin(), sc.memo.end(), store->memo(kept));
    std::uint32_t* heads = store->masks(kept);
    std::copy(sc.masks.begin(), sc.masks.end(), heads);
    for (const Pending& pm : sc.pending) f.pool.push(th, heads[pm.u], pm.mode, pm.mask);
  }

  /// The skip test: a sub-cell of a word still keeps every bit of the word when none of the K or E
  /// words its supporting modes read has changed: each bit is still kept by the mode that kept it,
  /// and no bit can come back. (No support: never evaluated.)
  bool subcell_unchanged(int c, int u, std::size_t idx, const Memo<ModeSet>& mu) const {
    ModeSet sup = mu.support;
    if (!sup) return false;
    const int eb = (c * f.nu + u) * f.nm;
    while (sup) {
      const int e = eb + detail::lowest_bit(static_cast<std::uint64_t>(sup));
      sup &= sup - 1;
      for (int kind = 0; kind < kEndpointKinds; ++kind) {
        const auto& bits = kind == kKernelTap ? f.changed_k : f.changed_e;
        const std::int32_t* q = f.program.watched[kind].data() + f.program.watched_start[kind][e];
        const std::int32_t* const end = f.program.watched[kind].data() + f.program.watched_start[kind][e + 1];
        for (; q != end; ++q)
          if (bit_of(bits, static_cast<std::size_t>(static_cast<std::ptrdiff_t>(idx) + *q))) return false;
      }
    }
    return true;
  }

  /// The first sub-cell of the word that may have lost a bit (nu: none, the word keeps its value).
  int first_changed_subcell(int c, std::size_t idx, const Memo<ModeSet>* mv) const {
    int u = 0;
    while (u < f.nu && subcell_unchanged(c, u, idx, mv[u])) ++u;
    return u;
  }

  /// The word's new value: a bit survives when every sub-cell has some mode whose successors are
  /// all still safe. Sub-cells before `first` are known unchanged (first_changed_subcell); later
  /// ones are tested. Works on the thread's scratch copy of the word's memo (`kept`, or a fresh one
  /// when the word has none yet) and collects the masks to remember in its `pending`: keep_memo
  /// stores both if the word keeps a bit.
  std::uint64_t eval(int th, ThreadOut& cost, int c, int j, int w, int first, std::uint32_t kept) {
    const KernelLayout& L = f.L;
    const int nu = f.nu, nm = f.nm;
    const std::size_t idx = L.word_index(c, j, w);
    const std::size_t idx0 = L.word_index(0, j, w);
    std::uint64_t alive = f.base[kKernelTap][idx];
    // Endpoint taps are relative to this word's class, footprint taps to class 0. Pointers copied
    // into locals: the atomic loads would otherwise force reloading them from memory.
    const std::uint64_t* at[kTapKinds];
    const Tap* tp[kTapKinds];
    const std::uint32_t* st[kTapKinds];
    for (int kind = 0; kind < kTapKinds; ++kind) {
      // A set this build does not fill (no taps read it) is an empty vector: a null base, and an
      // offset from null is undefined behaviour even unread (clang's UBSan reports it).
      at[kind] = f.base[kind] ? f.base[kind] + (kind < kEndpointKinds ? idx : idx0) : nullptr;
      tp[kind] = f.tp[kind];
      st[kind] = f.st[kind];
    }
    const int* o = &f.order[static_cast<std::size_t>(c) * nm];
    Scratch& sc = scratch[th];
    Memo<ModeSet>* mv = sc.memo.data();
    const std::uint32_t* heads = sc.masks.data();
    sc.pending.clear();
    if (kept) {
      std::copy(store->memo(kept), store->memo(kept) + nu, mv);
      std::copy(store->masks(kept), store->masks(kept) + nu, sc.masks.data());
    } else {
      std::fill(mv, mv + nu, Memo<ModeSet>{usable[c % f.ns], 0, 0, 0});
      std::fill(sc.masks.begin(), sc.masks.end(), 0);
    }
    // Counted in locals (registers), added to the thread's totals once.
    std::int64_t modes = 0, endpoint_reads = 0, footprint_evals = 0, footprint_reads = 0;
    for (int u = 0; u < nu && alive; ++u) {
      Memo<ModeSet>& mu = mv[u];
      if (u < first || (u > first && subcell_unchanged(c, u, idx, mu))) continue;  // keeps every bit
      std::uint64_t acc = 0;
      ModeSet support = 0;
      const ModeSet prev = mu.support ? mu.support : (u < kHinted ? static_cast<ModeSet>(cost.hint[u]) : ModeSet{0});
      const int eb = (c * nu + u) * nm;
      // Modes that kept bits last time first: they most likely keep the word whole again.
      for (int pass = 0; pass < 2 && acc != alive; ++pass)
        for (int mi = 0; mi < nm; ++mi) {
          const int m = o[mi];
          const ModeSet mb = static_cast<ModeSet>(ModeSet{1} << m);
          if (!(mu.live & mb) || ((prev >> m) & 1u) != (pass == 0 ? 1u : 0u)) continue;
          const int e = eb + m;
          // Until some mode has kept a bit, x is exactly this mode's survivors: zero proves the
          // mode dead for this word. After that only the bits still uncovered matter.
          std::uint64_t x = alive & ~acc;
          ++modes;
          // Successors first (eroded reads: cheap and broad), then the static footprint checks.
          for (const TapKind kind : kEndpointReadOrder)
            x = and_taps(x, at[kind], tp[kind] + st[kind][e], tp[kind] + st[kind][e + 1], endpoint_reads);
          if (x && !(mu.clear & mb)) {
            const std::uint64_t* known = (mu.blocked & mb) ? f.pool.find(heads[u], m) : nullptr;
            std::uint64_t fm = alive;
            bool complete = true;
            if (known) {
              fm &= *known;
            } else {
              // Read on every bit still alive (not only x): what they pass now, they pass for
              // every later (smaller) set of bits. But once they fail every bit of x, this
              // evaluation is decided: stop, and remember nothing (fm is then incomplete).
              ++footprint_evals;
              for (const TapKind kind : kFootprintReadOrder) {
                const Tap* q = tp[kind] + st[kind][e];
                const Tap* end = tp[kind] + st[kind][e + 1];
                const Tap* const begin = q;
                for (; q != end && (fm & x); ++q) fm &= fetch(at[kind], *q);
                footprint_reads += q - begin;
                if (q != end) {
                  complete = false;
                  break;
                }
              }
              if (complete && fm != alive && fm) {
                mu.blocked = static_cast<ModeSet>(mu.blocked | mb);
                sc.pending.push_back(Pending{fm, u, m});
              }
            }
            if (complete && fm == alive) mu.clear = static_cast<ModeSet>(mu.clear | mb);
            if (!fm) mu.live = static_cast<ModeSet>(mu.live & ~mb);  // the checks fail every bit: dead for good
            x &= fm;
          }
          if (!x && !acc) mu.live = static_cast<ModeSet>(mu.live & ~mb);
          if (x) support = static_cast<ModeSet>(support | mb);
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
  }

  /// A mask to remember for sub-cell u and mode m once the evaluation is over.
  struct Pending {
    std::uint64_t mask;
    int u, mode;
  };
  /// Per thread: the memo of the word being evaluated, its masks to remember, where it allocates.
  struct alignas(64) Scratch {
    std::vector<Memo<ModeSet>> memo;
    std::vector<std::uint32_t> masks;
    std::vector<Pending> pending;
    typename MemoStore<ModeSet>::Cursor cursor;
  };

  FixedPoint& f;
  std::vector<std::int32_t> slot;
  std::size_t nslots = 0;
  std::vector<ModeSet> usable;  // per actuator bin
  std::unique_ptr<MemoStore<ModeSet>> store;
  std::vector<Scratch> scratch;
};

}  // namespace

// Mode sets in the narrowest type that fits the modes (the memo has four per word and sub-cell).
std::unique_ptr<RowEvaluator> make_row_evaluator(FixedPoint& fp) {
  if (fp.nm <= 16) return std::make_unique<WordEvaluator<std::uint16_t>>(fp);
  if (fp.nm <= 32) return std::make_unique<WordEvaluator<std::uint32_t>>(fp);
  return std::make_unique<WordEvaluator<std::uint64_t>>(fp);
}

}  // namespace supsafe::kernel_build
