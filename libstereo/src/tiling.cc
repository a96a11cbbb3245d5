#include "stereo/core/tiling.h"

#include <algorithm>
#include <cstdint>

#include "stereo/base/error.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif

namespace stereo {
namespace {

// Bytes per cost-volume cell assumed by the automatic layout: one float volume, the largest
// buffer of most stages (census/SGM keep 1-2 bytes, CBCA and scanline up to 11). A band that
// still exceeds the budget is caught by the retry in RunTiled; a guess on the safe side would
// instead make every band mostly overlap.
constexpr size_t kBytesPerCell = 4;
// Per-pixel bytes for descriptors and images (census words of both views, float images).
constexpr size_t kBytesPerPixel = 32;

// Rows [begin, end) of `mat`, copied so that every stage sees a continuous matrix.
cv::Mat Rows(const cv::Mat& mat, int begin, int end) { return mat.rowRange(begin, end).clone(); }

// Copies rows [from_begin, from_begin + count) of `band` into rows [to_begin, ...) of `*full`,
// allocating `*full` (height x band.cols, band's type) on first use.
void PasteRows(const cv::Mat& band, int from_begin, int to_begin, int count, int height, cv::Mat* full) {
  if (band.empty()) return;
  if (full->empty()) full->create(height, band.cols, band.type());
  band.rowRange(from_begin, from_begin + count).copyTo(full->rowRange(to_begin, to_begin + count));
}

struct Band {
  int begin, end;            // rows run through the pipeline
  int center_begin, center_end;  // rows kept
};

// `num_bands` bands whose central parts split [0, height) as evenly as possible.
std::vector<Band> Layout(int height, int band_rows, int overlap_rows) {
  const int num_bands = (height + band_rows - 1) / band_rows;
  std::vector<Band> bands;
  for (int i = 0; i < num_bands; ++i) {
    Band b;
    b.center_begin = static_cast<int>(static_cast<int64_t>(height) * i / num_bands);
    b.center_end = static_cast<int>(static_cast<int64_t>(height) * (i + 1) / num_bands);
    b.begin = std::max(0, b.center_begin - overlap_rows);
    b.end = std::min(height, b.center_end + overlap_rows);
    bands.push_back(b);
  }
  return bands;
}

void AddTimings(const std::vector<StageTiming>& band, std::vector<StageTiming>* total) {
  if (total->empty()) {
    *total = band;
    return;
  }
  for (size_t i = 0; i < band.size() && i < total->size(); ++i) {
    (*total)[i].wall_ms += band[i].wall_ms;
    (*total)[i].cpu_ms += band[i].cpu_ms;
    (*total)[i].peak_rss_bytes = band[i].peak_rss_bytes;
  }
}

// One pass over a fixed layout; writes the stitched maps into `*frame` only when every band ran.
void RunBands(Pipeline& pipeline, const Context& context, StereoFrame* frame, const std::vector<Band>& bands,
              std::vector<StageTiming>* timings) {
  const int height = frame->left.height();
  DisparityMap disparity, disparity_right;
  cv::Mat outliers;
  CostVolume last_cost;
  timings->clear();
  for (const Band& b : bands) {
    StereoFrame band;
    band.left.pixels = Rows(frame->left.pixels, b.begin, b.end);
    band.left.source_bit_depth = frame->left.source_bit_depth;
    band.right.pixels = Rows(frame->right.pixels, b.begin, b.end);
    band.right.source_bit_depth = frame->right.source_bit_depth;
    band.min_disparity = frame->min_disparity;
    band.max_disparity = frame->max_disparity;
    pipeline.Run(context, &band);
    AddTimings(pipeline.timings(), timings);
    const int from = b.center_begin - b.begin, count = b.center_end - b.center_begin;
    PasteRows(band.disparity.values, from, b.center_begin, count, height, &disparity.values);
    PasteRows(band.disparity.confidence, from, b.center_begin, count, height, &disparity.confidence);
    PasteRows(band.disparity_right.values, from, b.center_begin, count, height, &disparity_right.values);
    PasteRows(band.disparity_right.confidence, from, b.center_begin, count, height,
              &disparity_right.confidence);
    PasteRows(band.outliers, from, b.center_begin, count, height, &outliers);
    last_cost = std::move(band.cost);
    band = StereoFrame();
#ifdef __GLIBC__
    // Band buffers are freed here, but glibc keeps them in its heap (its mmap threshold grows
    // after the first big free), where bands of slightly different sizes fragment it: without
    // trimming, peak RSS grew with the number of bands beyond the untiled run's.
    malloc_trim(0);
#endif
  }
  frame->disparity = std::move(disparity);
  frame->disparity_right = std::move(disparity_right);
  frame->outliers = outliers;
  frame->cost = std::move(last_cost);
}

}  // namespace

bool TilingOptions::IsValid(std::string* error) const {
  if (band_rows < 0) {
    *error = "band_rows must be >= 0 (0 = automatic), got " + std::to_string(band_rows);
    return false;
  }
  if (overlap_rows < 0) {
    *error = "overlap_rows must be >= 0, got " + std::to_string(overlap_rows);
    return false;
  }
  return true;
}

size_t EstimateBytesPerRow(int width, int num_disparities) {
  return static_cast<size_t>(width) * (static_cast<size_t>(num_disparities) * kBytesPerCell + kBytesPerPixel);
}

int AutoBandRows(int width, int height, int num_disparities, size_t max_memory_bytes, int overlap_rows) {
  if (max_memory_bytes == 0) return height;
  const size_t per_row = EstimateBytesPerRow(width, num_disparities);
  const size_t fit = max_memory_bytes / per_row;  // rows of a band, overlap included
  if (fit >= static_cast<size_t>(height)) return height;
  const size_t overlap = 2 * static_cast<size_t>(overlap_rows);
  if (fit <= overlap) {
    throw ResourceError("memory budget of " + std::to_string(max_memory_bytes) + " bytes fits about " +
                        std::to_string(fit) + " rows of " + std::to_string(width) + "x" +
                        std::to_string(num_disparities) + " cost volume (" + std::to_string(per_row) +
                        " bytes per row), not even one band row plus 2 x " + std::to_string(overlap_rows) +
                        " overlap rows; raise the memory budget or lower the overlap");
  }
  return static_cast<int>(fit - overlap);
}

TilingReport RunTiled(Pipeline& pipeline, const Context& context, StereoFrame* frame,
                      const TilingOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("tiling: " + error);
  pipeline.Validate();
  ValidateFrame(*frame);
  const int width = frame->left.width(), height = frame->left.height();
  TilingReport report;
  report.overlap_rows = options.overlap_rows;
  const bool automatic = options.band_rows == 0;
  int band_rows = automatic ? AutoBandRows(width, height, frame->num_disparities(), context.max_memory_bytes,
                                           options.overlap_rows)
                            : std::min(options.band_rows, height);
  for (;;) {
    try {
      if (band_rows >= height) {
        // One band: the plain run, so a tiled call on a small image costs nothing extra.
        pipeline.Run(context, frame);
        report.band_rows = height;
        report.num_bands = 1;
        report.timings = pipeline.timings();
        return report;
      }
      const std::vector<Band> bands = Layout(height, band_rows, options.overlap_rows);
      RunBands(pipeline, context, frame, bands, &report.timings);
      report.band_rows = band_rows;
      report.num_bands = static_cast<int>(bands.size());
      return report;
    } catch (const ResourceError&) {
      const int smaller = std::min(band_rows, height) * 3 / 4;
      if (!automatic || smaller < 1) throw;
      band_rows = smaller;
      ++report.attempts;
    }
  }
}

}  // namespace stereo
