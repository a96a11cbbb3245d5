#include "block_copy.h"

#include <algorithm>
#include <cstdint>
#include <cstring>

#include "op_util.h"
#include "streaming_store.h"

namespace stereo::nn::detail {
namespace {

constexpr size_t kPieceBytes = size_t{128} << 10;  // one parallel work item
// Copies (concat, slices) stream only past the size of a last-level cache: their output is read
// again at once by the next op (lastconv reads the concatenated features), which then finds it
// in cache; measured on the Zen 5 VM, feature concat 10.5 MB: 0.26 ms streamed.
constexpr int64_t kCopyStreamMinBytes = int64_t{32} << 20;

void StreamCopy(char* dst, const char* src, size_t bytes) {
#if defined(__AVX2__) && defined(__FMA__)
  const size_t head = std::min(bytes, (32 - reinterpret_cast<uintptr_t>(dst) % 32) % 32);
  std::memcpy(dst, src, head);
  size_t i = head;
  for (; i + 32 <= bytes; i += 32) {
    _mm256_stream_si256(reinterpret_cast<__m256i*>(dst + i),
                        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + i)));
  }
  std::memcpy(dst + i, src + i, bytes - i);
#else
  std::memcpy(dst, src, bytes);
#endif
}

}  // namespace

void CopyRanges(const std::vector<CopyRange>& ranges) {
  size_t total = 0;
  for (const CopyRange& r : ranges) total += r.bytes;
  const bool stream = static_cast<int64_t>(total) >= kCopyStreamMinBytes;
  // Pieces of at most kPieceBytes; small ranges are one piece each.
  std::vector<CopyRange> pieces;
  for (const CopyRange& r : ranges) {
    for (size_t at = 0; at < r.bytes; at += kPieceBytes) {
      pieces.push_back({r.dst + at, r.src + at, std::min(kPieceBytes, r.bytes - at)});
    }
  }
  // Pieces grouped so that one work item moves about kPieceBytes even when ranges are tiny.
  const size_t mean = pieces.empty() ? 1 : std::max<size_t>(1, total / pieces.size());
  const int grain = static_cast<int>(std::max<size_t>(1, kPieceBytes / mean));
  ParallelFor(0, ToInt(static_cast<int64_t>(pieces.size()), "copy"), grain, [&](int b, int e) {
    for (int p = b; p < e; ++p) {
      if (stream) {
        StreamCopy(pieces[p].dst, pieces[p].src, pieces[p].bytes);
      } else {
        std::memcpy(pieces[p].dst, pieces[p].src, pieces[p].bytes);
      }
    }
    if (stream) StreamFence();
  });
}

}  // namespace stereo::nn::detail
