// Private to the AVX2 SGM sweeps (sgm_avx2.cc: 16-bit path costs, sgm_avx2_u8.cc: 8-bit): the
// path costs a sweep keeps per direction, and the per-pixel lookup of "the previous pixel on the
// path" (pointers, its minimum, P2) that both kernels do before their chunk loops.
//
// Direction t with step (di, dj) keeps a ring of di + 1 rows of path costs and minima (the
// horizontal direction, di == 0, only 2 pixels). Each pixel's costs sit between `pad` guard
// elements holding the type's maximum, so a kernel may read one element before and after them;
// neighbouring pixels share the guard between them (lanes + pad per pixel, not lanes + 2 pad:
// at KITTI D = 128 with AVX-512 a quarter less ring memory for the caches to hold).
//
// kInPlace: a direction with di == 1 keeps one row instead of two, in place: row i's pixel 0 sits
// at slot o(i) = o(i - 1) - dj, so p = (i, j) finds L(p - r) = L(i - 1, j - dj) in the very slot
// where L(p) goes (prev == cur), and a pixel whose path starts here writes one of the |dj| slots
// the previous row leaves free. The rows slide by dj over W + |dj| (R + 1) slots; every R rows
// (never at KITTI size: R >= H) BeginRow moves the previous row back to the far end, so the ring
// never needs more than the two rows it replaces and the slots are a function of i alone (what
// checkpoints need). Half the ring memory (at KITTI D = 128: ~0.7 instead of ~1.4 MB per sweep,
// inside a 1 MB L2). A kernel using it must read all of a pixel's previous costs it needs before
// overwriting them: chunk k + 1 reads the last element of chunk k (its d - 1 neighbour), so chunk
// k is stored only after chunk k + 1 has been loaded.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <vector>

#include "sgm_internal.h"
#include "stereo/base/buffer_allocator.h"

namespace stereo::aggregation::sgm_internal {

// A `fill`-initialised, 64-byte aligned array (whole-chunk loads and stores never split a cache
// line), drawn from the recycling allocator (stereo/base/buffer_allocator.h): the sweeps make
// their rings anew every frame, and fresh pages would fault on first touch each time (~15 us per
// 4 KiB page on a VM; a KITTI D = 128 sweep's rings are ~120 pages). From 2 MiB on (a ring of
// 2964 pixels x 512 disparities is 1.5 MB a row) the array starts on a 2 MiB boundary inside a
// buffer 2 MiB larger: the allocator advises its fresh big buffers for transparent huge pages,
// which back only whole aligned 2 MiB spans, so that an unaligned 3 MB ring had at most one
// (fused 2964x2000, D = 512, 2 threads: ~-5 % CPU aligned).
template <typename T>
class AlignedArray {
 public:
  AlignedArray(size_t n, T fill) {
    constexpr size_t kHugePage = size_t{2} << 20;
    const size_t bytes = (n * sizeof(T) + 63) / 64 * 64;
    const size_t slack = bytes >= kHugePage ? kHugePage : 0;
    size_t capacity = 0;
    uint8_t* base = static_cast<uint8_t*>(AcquireBuffer(bytes + slack, &capacity));
    if (base == nullptr) throw std::bad_alloc();
    const size_t skip = slack == 0 ? 0 : (kHugePage - reinterpret_cast<uintptr_t>(base) % kHugePage) % kHugePage;
    T* data = reinterpret_cast<T*>(base + skip);
    data_ = std::unique_ptr<T, Release>(data, Release{base, capacity});
    std::fill(data, data + bytes / sizeof(T), fill);
  }
  T* get() const { return data_.get(); }

 private:
  struct Release {
    uint8_t* base;
    size_t capacity;
    void operator()(T*) const { ReleaseBuffer(base, capacity); }
  };
  std::unique_ptr<T, Release> data_;
};

// P2(p, r) of sgm.h for adaptive_p2 at image pixel (y, x) of a sweep; (pi, pj) = p - r in sweep
// coordinates, inside the image.
inline uint32_t AdaptiveP2(const Problem& p, bool backward, int y, int x, int pi, int pj) {
  const int yp = backward ? p.height - 1 - pi : pi, xp = backward ? p.width - 1 - pj : pj;
  const int g = p.gray[static_cast<size_t>(y) * p.width + x];
  const int gp = p.gray[static_cast<size_t>(yp) * p.width + xp];
  return p.p2_table[std::abs(g - gp)];
}

template <typename T, int kDirs, bool kInPlace = false>
class PathRings {
 public:
  static constexpr T kGuard = std::numeric_limits<T>::max();

  // What a kernel needs for direction t at one pixel.
  struct Step {
    const T* prev;  // L(p - r, .) (or the start costs, all 0, where the path starts here)
    T prev_min;     // min_k L(p - r, k) (0 where the path starts)
    T* cur;         // where L(p, .) goes
    T* cur_min;     // where min_k L(p, k) goes
    bool starts;    // p - r is outside the image
    int pi, pj;     // p - r in sweep coordinates
  };

  // `lanes`: the padded number of disparities; `pad`: guard elements on each side.
  PathRings(const Problem& p, int lanes, int pad)
      : width_(p.width), pad_(pad), stride_(lanes + pad),
        start_(static_cast<size_t>(stride_ + pad), kGuard) {
    std::fill(start_.get() + pad, start_.get() + pad + lanes, T{0});
    for (int t = 0; t < kDirs; ++t) {
      dirs_[t] = p.dirs[t];
      const int shift = std::abs(dirs_[t].dj);
      // In place: bands of R rows, as many as fit in the two rows' memory (at least 1).
      band_[t] = shift == 0 ? 1 : std::max(1, std::min(p.height, width_ / shift - 1));
      const size_t pixels = dirs_[t].di == 0 ? 2
                            : InPlace(t)     ? static_cast<size_t>(width_) + static_cast<size_t>(shift) * (band_[t] + 1)
                                             : static_cast<size_t>(dirs_[t].di + 1) * width_;
      // The trailing pad: the last pixel's upper guard.
      const size_t ring_elems = pixels * stride_ + pad;
      rings_.emplace_back(ring_elems, kGuard);
      mins_.emplace_back(pixels, T{0});
      bytes_ += (ring_elems + mins_.back().size()) * sizeof(T);
      const Direction standard = kForwardDirectionOrder[t];
      standard_order_ = standard_order_ && dirs_[t].di == standard.di && dirs_[t].dj == standard.dj;
      if (dirs_[t].di == 0) {
        horizontal_ = rings_.back().get() + pad_;
        horizontal_mins_ = mins_.back().data();
      }
    }
    standard_order_ = standard_order_ && horizontal_ != nullptr && static_cast<int>(p.dirs.size()) == kDirs;
  }

  // Row pointers of every direction for sweep row i (no divisions in the pixel loop).
  void BeginRow(int i) {
    i_ = i;
    // Interior pixels: p - r inside the image for every direction.
    int lo = 0, hi = width_;
    bool interior = standard_order_;
    for (int t = 0; t < kDirs; ++t) {
      interior = interior && i - dirs_[t].di >= 0;
      lo = std::max(lo, dirs_[t].dj);
      hi = std::min(hi, width_ + dirs_[t].dj);
    }
    interior_begin_ = interior ? lo : 0;
    interior_end_ = interior ? std::max(lo, hi) : 0;
    for (int t = 0; t < kDirs; ++t) {
      if (dirs_[t].di == 0) continue;
      row_starts_[t] = i - dirs_[t].di < 0;
      // Pixel 0 of the row the path comes from, and of this row, as slots of the ring.
      size_t prev_at, cur_at;
      if (InPlace(t)) {
        cur_at = InPlaceSlot(t, i);
        prev_at = row_starts_[t] ? cur_at : cur_at + dirs_[t].dj;
        // A band's first row: the previous row moves from the near end to where this row expects it.
        if (!row_starts_[t] && InPlaceSlot(t, i - 1) != prev_at) MoveRow(t, InPlaceSlot(t, i - 1), prev_at);
      } else {
        const int slots = dirs_[t].di + 1;
        prev_at = static_cast<size_t>(row_starts_[t] ? 0 : (i - dirs_[t].di) % slots) * width_;
        cur_at = static_cast<size_t>(i % slots) * width_;
      }
      prev_row_[t] = rings_[t].get() + prev_at * stride_ + pad_;
      cur_row_[t] = rings_[t].get() + cur_at * stride_ + pad_;
      prev_mins_[t] = mins_[t].data() + prev_at;
      cur_mins_[t] = mins_[t].data() + cur_at;
    }
  }

  // What a sweep carries into its row i: for every direction that looks back di >= 1 rows, the
  // path costs and minima of rows i - di .. i - 1 (the horizontal direction restarts each row).
  // For checkpoints: SaveState(i) before row i, later RestoreState(i) into a sweep of the same
  // problem and direction, and Row(i), Row(i + 1), ... continue exactly as the first did.
  // Bytes of the rings and minima (what one sweep object holds).
  size_t Bytes() const { return bytes_; }
  size_t StateBytes() const {
    size_t elems = 0;
    for (int t = 0; t < kDirs; ++t) elems += static_cast<size_t>(dirs_[t].di) * (RowElems() + width_);
    return elems * sizeof(T);
  }
  void SaveState(int i, uint8_t* out) const {
    ForEachCarriedRow(i, [&](T* costs, T* mins) {
      out = CopyBytes(costs, RowElems(), out);
      out = CopyBytes(mins, width_, out);
    });
  }
  void RestoreState(int i, const uint8_t* in) {
    ForEachCarriedRow(i, [&](T* costs, T* mins) {
      std::memcpy(costs, in, RowElems() * sizeof(T));
      in += RowElems() * sizeof(T);
      std::memcpy(mins, in, width_ * sizeof(T));
      in += width_ * sizeof(T);
    });
  }

  // Every direction at one pixel, as the chunk loops of both kernels want them.
  struct PixelSteps {
    const T* prev[kDirs];
    T* cur[kDirs];
    T* cur_min[kDirs];
    T prev_min[kDirs];
    uint32_t p2[kDirs];  // P2(p, r) (sgm.h): the table's value for adaptive P2, else p.p2
  };

  // Sweep pixels [InteriorBegin(), InteriorEnd()) of the current row: every path comes from inside
  // the image (an empty range where one starts on the whole row, or for other directions than
  // ForwardDirections' order).
  int InteriorBegin() const { return interior_begin_; }
  int InteriorEnd() const { return interior_end_; }

  // Gather for an interior pixel: the same steps, without the start checks, the directions known
  // at compile time (KITTI D = 128, one thread: ~1.5 of ~38 ms census>sgm>wta, loaded machine).
  template <bool kAdaptive>
  void GatherInterior(const Problem& p, bool backward, int y, int x, int j, PixelSteps* s) const {
    const size_t at = static_cast<size_t>(j) * stride_;
#pragma GCC unroll 8
    for (int t = 0; t < kDirs; ++t) {
      const Direction r = kForwardDirectionOrder[t];
      if (r.di == 0) {
        s->prev[t] = horizontal_ + ((j - 1) & 1) * stride_;
        s->cur[t] = horizontal_ + (j & 1) * stride_;
        s->prev_min[t] = horizontal_mins_[(j - 1) & 1];
        s->cur_min[t] = horizontal_mins_ + (j & 1);
      } else {
        s->prev[t] = prev_row_[t] + at - static_cast<ptrdiff_t>(r.dj) * stride_;
        s->cur[t] = cur_row_[t] + at;
        s->prev_min[t] = prev_mins_[t][j - r.dj];
        s->cur_min[t] = cur_mins_[t] + j;
      }
      s->p2[t] = kAdaptive ? AdaptiveP2(p, backward, y, x, i_ - r.di, j - r.dj) : p.p2;
    }
  }

  // Sweep pixel j of the current row, image pixel (y, x).
  template <bool kAdaptive>
  void Gather(const Problem& p, bool backward, int y, int x, int j, PixelSteps* s) {
#pragma GCC unroll 8
    for (int t = 0; t < kDirs; ++t) {
      const Step step = At(t, j);
      s->prev[t] = step.prev;
      s->cur[t] = step.cur;
      s->cur_min[t] = step.cur_min;
      s->prev_min[t] = step.prev_min;
      s->p2[t] = kAdaptive && !step.starts ? AdaptiveP2(p, backward, y, x, step.pi, step.pj) : p.p2;
    }
  }

 private:
  // Direction t at sweep pixel j of the current row.
  Step At(int t, int j) {
    const Direction& r = dirs_[t];
    Step s;
    s.pi = i_ - r.di;
    s.pj = j - r.dj;
    const T* start = start_.get() + pad_;
    if (r.di == 0) {
      T* ring = rings_[t].get() + pad_;
      s.starts = s.pj < 0;
      s.prev = s.starts ? start : ring + (s.pj & 1) * stride_;
      s.prev_min = s.starts ? T{0} : mins_[t][s.pj & 1];
      s.cur = ring + (j & 1) * stride_;
      s.cur_min = &mins_[t][j & 1];
    } else {
      s.starts = row_starts_[t] || s.pj < 0 || s.pj >= width_;
      s.prev = s.starts ? start : prev_row_[t] + static_cast<size_t>(s.pj) * stride_;
      s.prev_min = s.starts ? T{0} : prev_mins_[t][s.pj];
      s.cur = cur_row_[t] + static_cast<size_t>(j) * stride_;
      s.cur_min = &cur_mins_[t][j];
    }
    return s;
  }

  size_t RowElems() const { return static_cast<size_t>(width_) * stride_; }
  bool InPlace(int t) const { return kInPlace && dirs_[t].di == 1; }
  // The slot of L(i, 0) of in-place direction t (as it stands when row i is swept): the rows of a
  // band of R slide from the far end by dj each (dj > 0 towards slot 0, dj < 0 away from it).
  size_t InPlaceSlot(int t, int i) const {
    const int dj = dirs_[t].dj, shift = std::abs(dj), r = band_[t], in_band = i % r;
    return static_cast<size_t>(dj > 0 ? shift * (r - in_band) : dj < 0 ? shift * (in_band + 1) : 0);
  }
  void MoveRow(int t, size_t from, size_t to) {
    std::memmove(rings_[t].get() + pad_ + to * stride_, rings_[t].get() + pad_ + from * stride_,
                 RowElems() * sizeof(T));
    std::memmove(mins_[t].data() + to, mins_[t].data() + from, width_ * sizeof(T));
  }
  // f(path costs, minima) of each ring slot that row i reads (rows i - di .. i - 1 that exist).
  template <typename F>
  void ForEachCarriedRow(int i, F f) const {
    for (int t = 0; t < kDirs; ++t) {
      const int slots = dirs_[t].di + 1;
      for (int back = 1; back <= dirs_[t].di; ++back) {
        const int row = std::max(i - back, 0);
        // In place: where row i - 1 stands before BeginRow(i) (which may move it).
        const size_t at = InPlace(t) ? InPlaceSlot(t, row) : static_cast<size_t>(row % slots) * width_;
        f(rings_[t].get() + pad_ + at * stride_, const_cast<T*>(mins_[t].data()) + at);
      }
    }
  }
  static uint8_t* CopyBytes(const T* from, size_t n, uint8_t* to) {
    std::memcpy(to, from, n * sizeof(T));
    return to + n * sizeof(T);
  }

  int width_, pad_, stride_;
  size_t bytes_ = 0;  // Bytes(): summed as the constructor makes the rings
  int i_ = 0;
  AlignedArray<T> start_;  // L before a path starts: 0 on every lane, guards max
  Direction dirs_[kDirs];
  std::vector<AlignedArray<T>> rings_;
  std::vector<std::vector<T>> mins_;
  T* prev_row_[kDirs] = {};
  T* cur_row_[kDirs] = {};
  T* prev_mins_[kDirs] = {};
  T* cur_mins_[kDirs] = {};
  bool row_starts_[kDirs] = {};
  bool standard_order_ = true;  // dirs_ in ForwardDirections' order (GatherInterior assumes it)
  int interior_begin_ = 0, interior_end_ = 0;
  T* horizontal_ = nullptr;  // the horizontal direction's two pixels and minima
  T* horizontal_mins_ = nullptr;
  int band_[kDirs] = {};  // in place: R, the rows between two moves
};

}  // namespace stereo::aggregation::sgm_internal
