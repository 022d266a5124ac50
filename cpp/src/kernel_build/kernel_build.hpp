#pragma once
// The viability kernel's construction, in named parts (not part of the API).
//
// build.cpp runs them in this order:
//   drivable.cpp         K⁰ from the map (the footprint test per cell and heading bin), the bounding box
//   tap_program.cpp      each successor-table entry compiled into word taps, blocks of cells read at once
//   erosion.cpp          the eroded copies the block taps read, and the E upkeep
//   footprint_memo.cpp   what the sweeps remember per word about the static footprint checks
//   word_evaluation.cpp  the skip test and the evaluation of one word of K
//   dirty_marking.cpp    which rows the next sweep must look at
//   sweep.cpp            the sweeps to the greatest fixed point
//
// The tricks, and where each lives:
//  - the double-width fetch (Tap, fetch): bits i + di of 64 neighbouring cells are one shift of a word
//    pair (detail/bits.hpp shift_pair: x86 shrd), so a successor is checked for a whole word at once.
//  - the E upkeep (erosion.cpp, FixedPoint::store_change): E, K eroded by a kE × kE square, lets one
//    tap read a block of endpoint cells; E is kept exact as K shrinks, within the same sweep. It
//    starts as K⁰'s erosion repeated over the actuator bins (sweep.cpp), as K starts as K⁰.
//  - the memo (footprint_memo.cpp, Memo): per word and sub-cell, the modes that are dead for good,
//    whose footprint checks passed for good, and what the others passed (MaskPool); kept only for
//    words that survive their evaluation (MemoStore).
//  - the skip test (word_evaluation.cpp, first_changed_subcell): a sub-cell keeps every bit while no
//    K or E word read by the modes that kept it has changed.
//  - the sweep (sweep.cpp): Gauss–Seidel in place over dirty rows only, multi-threaded; any order
//    reaches the same fixed point, bit for bit.
//
// The reference: tests/python/safety/reference_kernel.py computes the same fixed point the slow,
// obviously correct way (whole-array numpy over the successor table and K⁰ this build exports), and
// tests/python/safety/test_kernel.py requires this build to equal it bit for bit (both profiles,
// one and two threads). Keep that test passing with every change here.
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <iterator>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "supsafe/detail/bits.hpp"
#include "supsafe/kernel.hpp"

namespace supsafe {
namespace kernel_build {

using detail::KernelLayout;
using detail::SuccessorTable;

// ---- shared helpers ------------------------------------------------------------------------------

using Clock = std::chrono::steady_clock;
inline double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// SUPSAFE_KERNEL_DEBUG=1 prints per-sweep counts to stderr (for tuning; off by default).
inline bool debug_output() { return std::getenv("SUPSAFE_KERNEL_DEBUG") != nullptr; }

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

// ---- drivable.cpp: K⁰ --------------------------------------------------------------------------

/// K⁰ of `map` (classes headings) and, when the check bins are finer, the footprint-check set
/// (classes headings · check_heading_factor; else left empty: it is K⁰). Sets L's bounding box and
/// padding (L.nx, L.ny set by the caller).
void compute_drivable(const OccupancyGrid& map, const KernelParams& p, const SuccessorTable& table, int threads,
                      KernelLayout& L, std::vector<std::uint64_t>& drivable, std::vector<std::uint64_t>& footprint);

// ---- tap_program.cpp: the tap program ----------------------------------------------------------

/// A rectangle of cells read by one tap, anchored at its lower-left cell.
struct BlockShape {
  int w, h;
};

/// Side of the square erosion E of K the endpoint taps read (endpoint blobs are a few cells
/// across: 4×4 blocks cover them with about a quarter fewer reads than 3×3 ones).
constexpr int kE = 4;

/// Blocks of footprint checks, largest first. Footprint checks form bands a few cells wide; these
/// cover them with ~20 % fewer reads than 3×3 blocks alone, for one more copy of the footprint set.
constexpr BlockShape kFootprintBlocks[] = {{4, 4}, {3, 3}, {3, 2}, {2, 3}, {2, 1}, {1, 2}};
constexpr int kFootprintBlockCount = static_cast<int>(std::size(kFootprintBlocks));

/// The array a tap reads.
enum TapKind : int {
  kKernelTap,               ///< K: one endpoint successor cell
  kErodedKernelTap,         ///< E: a kE × kE block of endpoint successor cells
  kFootprintTap,            ///< F0, the footprint set: one footprint-check cell
  kFootprintBlockTap,       ///< F0 eroded by kFootprintBlocks[0]; kFootprintBlocks[q] is this + q
  kTapKinds = kFootprintBlockTap + kFootprintBlockCount
};
/// K and E: the kinds below this are endpoint taps, relative to the evaluated word's class; the
/// others are footprint taps, relative to class 0 (check bins are not kernel bins).
constexpr int kEndpointKinds = kFootprintTap;

/// The order a word evaluation reads a mode's taps: E before K (eroded reads: cheap and broad),
/// and the footprint blocks, largest first, before F0's single cells.
constexpr TapKind kEndpointReadOrder[] = {kErodedKernelTap, kKernelTap};
constexpr std::array<TapKind, kTapKinds - kEndpointKinds> footprint_read_order() {
  std::array<TapKind, kTapKinds - kEndpointKinds> order{};
  for (int q = 0; q < kFootprintBlockCount; ++q) order[q] = static_cast<TapKind>(kFootprintBlockTap + q);
  order[kFootprintBlockCount] = kFootprintTap;
  return order;
}
constexpr std::array<TapKind, kTapKinds - kEndpointKinds> kFootprintReadOrder = footprint_read_order();

struct Tap {
  std::int32_t off;  // word offset from the evaluated word (8-byte taps: half the cache footprint)
  std::uint32_t sh;  // bit shift within the word pair
};

/// The double-width fetch: bits i + di for i in the word at `at`: the word pair at t.off (next word
/// on top) shifted down by t.sh. Relaxed atomic loads: another thread may be storing a (smaller)
/// value into the word.
inline std::uint64_t fetch(const std::uint64_t* at, const Tap& t) noexcept {
  return detail::shift_pair(detail::load_relaxed(at + t.off), detail::load_relaxed(at + t.off + 1), t.sh);
}

/// x AND the taps [q, end) read relative to `at`, stopping once x is 0. Pointers passed by value
/// so they stay in registers (the atomic loads would otherwise force reloading them from memory).
inline std::uint64_t and_taps(std::uint64_t x, const std::uint64_t* at, const Tap* q, const Tap* end,
                              std::int64_t& reads) noexcept {
  const Tap* const first = q;
  for (; x && q != end; ++q) x &= fetch(at, *q);
  reads += q - first;
  return x;
}

/// Every successor-table entry e = (c * sub_cells + u) * modes + m (c = h * steer_bins + s) as taps:
/// its endpoint cells grouped by successor class, its checks by check heading, each group covered
/// by blocks lying inside it (the AND over the blocks is the AND over the cells, in far fewer reads).
struct TapProgram {
  /// Entry e's taps of kind k: taps[k][start[k][e] .. start[k][e + 1]), in memory order.
  std::array<std::vector<Tap>, kTapKinds> taps;
  std::array<std::vector<std::uint32_t>, kTapKinds> start;
  int qmin = 0, qmax = 0;  ///< range of the taps' word offsets along a row (floor(di / 64))
  /// Per entry, the K and the E words its endpoint taps read, each once (neighbouring taps mostly
  /// read the same words), as offsets like the taps': watched[k][watched_start[k][e] .. [e + 1]).
  std::array<std::vector<std::int32_t>, kEndpointKinds> watched;
  std::array<std::vector<std::uint32_t>, kEndpointKinds> watched_start;

  bool reads(int kind) const noexcept { return !taps[kind].empty(); }
};

/// Throws std::invalid_argument when the kernel's bits do not fit the taps' 32-bit offsets.
TapProgram compile_taps(const SuccessorTable& table, const KernelLayout& L, int steer_bins, int threads);

// ---- erosion.cpp -----------------------------------------------------------------------------------

/// dst = erosion of src by a w × h rectangle anchored at its lower-left cell: bit (i, j) survives
/// when bits i..i+w-1 of rows j..j+h-1 are all set (content rows and words; padding stays 0).
void erode_rect(const std::vector<std::uint64_t>& src, std::vector<std::uint64_t>& dst, const KernelLayout& L,
                int classes, int w, int h, int threads);

// ---- footprint_memo.cpp: the memo --------------------------------------------------------------

/// Footprint-check masks remembered per (word, sub-cell, mode): the checks are static, so what a
/// mode's checks passed once they pass for good. Singly linked lists, one per (word, sub-cell),
/// whose nodes live in blocks that never move: the thread evaluating a word may prepend to its
/// list while other threads read lists built in earlier sweeps. Each thread allocates from its
/// own share of blocks; when that is used up, push() fails and the caller reads the checks again.
class MaskPool {
 public:
  explicit MaskPool(int threads);

  /// Prepends (mode, mask) to the list whose head is `head` (0: empty), on thread t.
  bool push(int t, std::uint32_t& head, int mode, std::uint64_t mask) noexcept {
    Share& sh = threads_[t];
    if (sh.used == kBlockSize && !next_block(sh)) return false;
    const std::uint32_t id = static_cast<std::uint32_t>(sh.next - 1) * kBlockSize + sh.used++;
    Block& b = *blocks_[id / kBlockSize];
    b.mask[id % kBlockSize] = mask;
    b.next[id % kBlockSize] = head;
    b.mode[id % kBlockSize] = static_cast<std::uint8_t>(mode);
    head = id + 1;
    return true;
  }

  /// The mask stored for `mode` in the list at `head`, or nullptr.
  const std::uint64_t* find(std::uint32_t head, int mode) const noexcept {
    for (std::uint32_t id = head; id != 0;) {
      const Block& b = *blocks_[(id - 1) / kBlockSize];
      const std::uint32_t k = (id - 1) % kBlockSize;
      if (b.mode[k] == mode) return &b.mask[k];
      id = b.next[k];
    }
    return nullptr;
  }

  /// Nodes in use (for the debug output).
  std::size_t nodes() const noexcept;

 private:
  static constexpr std::uint32_t kBlockSize = 1u << 16;
  /// Nodes as arrays (13 bytes a node; a struct would be padded to 16, and a big speed kernel keeps
  /// tens of millions of nodes).
  struct Block {
    std::uint64_t mask[kBlockSize];
    std::uint32_t next[kBlockSize];  // id + 1 of the next node, 0 at the end
    std::uint8_t mode[kBlockSize];   // modes are < 64
  };
  static constexpr int kMaxBlocks = 1 << 15;  // ids (and ids + 1) fit in 32 bits
  /// A thread's blocks [first, end): the next to allocate and the nodes used in the current one.
  /// One cache line each: every push writes it.
  struct alignas(64) Share {
    int first = 0, next = 0, end = 0;
    std::uint32_t used = kBlockSize;
  };
  /// Allocates the thread's next block; false when its share is used up or memory is short.
  bool next_block(Share& sh) noexcept;

  std::vector<std::unique_ptr<Block>> blocks_;
  std::vector<Share> threads_;
};

/// What the sweeps learn per (word, sub-cell), bit m for mode m, in the narrowest ModeSet that holds
/// the modes:
///  - live: m may still keep some bit of the word. K only shrinks, so a mode that keeps none of
///    the word's bits now never will again: dropping it is exact.
///  - support: m kept some bit at the sub-cell's last evaluation (none: never evaluated).
///  - clear: m's footprint checks passed for every bit the word still had when they were first
///    read. They are static and the word only loses bits, so they never need reading again.
///  - blocked: those checks were read once and failed some bit; what they passed is in the
///    mask pool (the sub-cell's list, whose head MemoStore keeps beside the memo), or, once the
///    pool is full, they are read again. (A read cut short — the checks had failed every bit the
///    successors left — sets neither.)
template <typename ModeSet>
struct Memo {
  ModeSet live, support, clear, blocked;
};

/// Memo slots exist only for words where K⁰ has a bit (K⁰ is shared by a heading's steering bins):
/// slot of (h, j, w) at [(h * bh + j) * words + w], -1 for none; `count` receives the number used.
std::vector<std::int32_t> memo_slots(const KernelLayout& L, const std::vector<std::uint64_t>& drivable, int headings,
                                     std::size_t& count);

/// The memos of the words that survived an evaluation: one group of `sub_cells` Memo per word of K
/// (slot × actuator bin), allocated when the word first keeps a bit. Most words of a speed kernel
/// lose every bit in their first evaluation and are never evaluated again: they need no memo (on
/// MCO to 6 m/s a group for every word with a drivable bit would take 2.3 GB; the survivors take
/// 1.0). An evaluation works on a per-thread copy (WordEvaluator). A word's group is read and
/// written only by the thread evaluating it (once per sweep; the sweeps are joined in between);
/// threads allocate blocks from a shared counter, and blocks never move.
template <typename ModeSet>
class MemoStore {
 public:
  /// Room for a group per word of `words`, allocated by at most `threads` threads.
  MemoStore(std::size_t words, int sub_cells, int threads)
      : sub_cells_(sub_cells), group_of_(words, 0), blocks_(words / kGroupsPerBlock + 1 + threads) {}

  /// A thread's current block: the next group to allocate is used within block.
  struct Cursor {
    std::uint32_t block = 0, used = kGroupsPerBlock;
  };

  /// Word q's group (slot × actuator bin) + 1, or 0 before the word first kept a bit.
  std::uint32_t group(std::size_t q) const noexcept { return group_of_[q]; }
  /// The sub-cells' memos of group g (+ 1, as group() gives it), and their mask-pool list heads.
  Memo<ModeSet>* memo(std::uint32_t g) const noexcept {
    return &blocks_[(g - 1) / kGroupsPerBlock].memo[offset(g)];
  }
  std::uint32_t* masks(std::uint32_t g) const noexcept {
    return &blocks_[(g - 1) / kGroupsPerBlock].masks[offset(g)];
  }

  /// Allocates word q's group (q has none yet) from the thread's cursor; returns it (+ 1).
  /// Throws std::bad_alloc.
  std::uint32_t add(std::size_t q, Cursor& cur) {
    if (cur.used == kGroupsPerBlock) {
      cur.block = next_.fetch_add(1, std::memory_order_relaxed);  // < blocks_.size(): one group per word
      const std::size_t n = static_cast<std::size_t>(kGroupsPerBlock) * sub_cells_;
      blocks_[cur.block].memo.reset(new Memo<ModeSet>[n]);
      blocks_[cur.block].masks.reset(new std::uint32_t[n]);
      cur.used = 0;
    }
    const std::uint32_t g = cur.block * kGroupsPerBlock + cur.used++ + 1;
    group_of_[q] = g;
    return g;
  }

  /// Bytes of the groups allocated, used or not (for the debug output).
  std::size_t bytes() const noexcept {
    return static_cast<std::size_t>(next_.load()) * kGroupsPerBlock * sub_cells_ *
           (sizeof(Memo<ModeSet>) + sizeof(std::uint32_t));
  }

 private:
  static constexpr std::uint32_t kGroupsPerBlock = 1u << 12;
  std::size_t offset(std::uint32_t g) const noexcept {
    return static_cast<std::size_t>((g - 1) % kGroupsPerBlock) * sub_cells_;
  }
  struct Block {
    std::unique_ptr<Memo<ModeSet>[]> memo;
    // Apart from the memos: in a Memo of 64-bit sets each 4-byte head would be padded to 8 bytes.
    std::unique_ptr<std::uint32_t[]> masks;
  };
  int sub_cells_;
  std::vector<std::uint32_t> group_of_;  // 0: none, else group + 1
  std::vector<Block> blocks_;
  std::atomic<std::uint32_t> next_{0};
};

// ---- the fixed point (sweep.cpp, with word_evaluation.cpp, dirty_marking.cpp, erosion.cpp) ------

struct RowChange {
  std::size_t row;
  std::uint64_t groups;
};

/// Sub-cells whose last supporting modes are remembered per thread (ThreadOut::hint).
constexpr int kHinted = 16;

/// Per thread and sweep: changed rows, removed states, and what the evaluations cost (words
/// evaluated, modes tried, endpoint words read, footprint checks evaluated and words read).
struct alignas(64) ThreadOut {  // a cache line of its own: each thread writes its own often
  std::vector<RowChange> rows;
  // Per sub-cell, the modes that kept the thread's last word of the current row: the first
  // tried on a word never evaluated (neighbours along a row are mostly kept by the same modes).
  std::uint64_t hint[kHinted] = {};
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

/// Readers of a class: a change in row j2 of it must re-evaluate rows j2 - hi .. j2 - lo of class c.
struct Readers {
  int c, lo, hi;
};

class RowEvaluator;

/// The greatest fixed point of K, starting from K⁰ repeated over the steering bins. Everything the
/// sweeps share; the parts are defined in the files named at each.
class FixedPoint {
 public:
  /// Writes K (classes headings · steer bins) from K⁰ and the footprint set F0.
  FixedPoint(const KernelParams& params, const KernelLayout& layout, const SuccessorTable& table,
             std::vector<std::uint64_t>& kernel, const std::vector<std::uint64_t>& drivable,
             const std::vector<std::uint64_t>& footprint, int threads);
  ~FixedPoint();

  /// Sweeps until one removes nothing; returns the number of sweeps (0 when nothing is drivable).
  int run(const KernelProgress& progress);  // sweep.cpp

  // ---- erosion.cpp: the E upkeep ----
  /// Stores a changed word of K, marks it changed and brings the E words over it up to date.
  void store_change(std::size_t idx, std::uint64_t nv);

  // ---- dirty_marking.cpp ----
  /// The readers of every class (rev) and the dirty-row geometry, from the taps.
  void find_readers();
  /// After a sweep: marks the rows that read a changed row (every thread's out[].rows).
  void mark_dirty_rows();

  const KernelParams& p;
  const KernelLayout& L;
  const SuccessorTable& t;
  std::vector<std::uint64_t>& K;
  const std::vector<std::uint64_t>& K0;
  const std::vector<std::uint64_t>& F0;  // footprint checks (maybe finer bins)
  const int threads;
  const bool debug_;
  const int nh, ns, nm, nc, nu, entries, bh, words;
  const std::size_t cw;  // words per class
  int nf = 0;            // footprint classes

  TapProgram program;
  bool use_e = false;
  /// K eroded (kE × kE), K's size. Not a vector: allocated without zeroing, so that its pages are
  /// first touched by the threads that copy into it (a 6 m/s kernel's E is 1.9 GB, and faulting
  /// it in on one thread took 6 s of the build).
  std::unique_ptr<std::uint64_t[]> E;
  std::array<std::vector<std::uint64_t>, kFootprintBlockCount> FE;
  /// Per kind: the array it reads, its taps, the entries' starts.
  const std::uint64_t* base[kTapKinds] = {};
  const Tap* tp[kTapKinds] = {};
  const std::uint32_t* st[kTapKinds] = {};
  /// Per class, the modes in the order they are tried.
  std::vector<int> order;

  // Dirty rows: one bit per group of `group` words; the row (c, j) is row id c * bh + j.
  std::vector<std::vector<Readers>> rev;
  int group = 1, ngroups = 1, gspan = 0;
  std::uint64_t all_groups = 0;
  std::vector<std::uint64_t> dirty;
  // Words of K and of E that changed in the previous sweep (and in this one: _next), one bit per
  // word of K's index space.
  std::vector<std::uint64_t> changed_k, changed_e, changed_k_next, changed_e_next;

  std::vector<ThreadOut> out;
  MaskPool pool;
  std::unique_ptr<RowEvaluator> evaluator;
};

/// Evaluates the dirty words of a row of K (word_evaluation.cpp), with the memo in the narrowest
/// mode set that fits the modes.
class RowEvaluator {
 public:
  virtual ~RowEvaluator() = default;
  /// Re-evaluates the words of `row` in the groups marked dirty, stores the changes, and records
  /// them in `out` (sweep `iter`, 1-based; thread th).
  virtual void evaluate_row(int th, ThreadOut& out, std::size_t row, int iter) = 0;
  /// Bytes the words' memos take, and would take with a memo for every word with a drivable bit
  /// (for the debug output).
  virtual std::size_t memo_bytes() const = 0;
  virtual std::size_t memo_bytes_every_word() const = 0;
};
std::unique_ptr<RowEvaluator> make_row_evaluator(FixedPoint& fp);

}  // namespace kernel_build

/// Everything build() does, with access to the kernel's internals (build.cpp).
struct KernelBuilder {
  KernelBuilder(const OccupancyGrid& m, const KernelParams& params, int nthreads, ViabilityKernel& kernel)
      : map(m), p(params), threads(nthreads), k(kernel) {}

  /// `table_cache`: the successor-table cache folder ("": none; table_cache.hpp).
  void run(const KernelProgress& progress, const std::string& table_cache);
  void count();

  const OccupancyGrid& map;
  const KernelParams& p;
  int threads;
  ViabilityKernel& k;
};

}  // namespace supsafe
