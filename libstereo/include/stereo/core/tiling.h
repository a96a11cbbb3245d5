// Tiled processing: run a pipeline on horizontal bands of rows when the whole frame's cost volume
// does not fit the memory budget (Context::max_memory_bytes).
//
//   TilingOptions tiling;            // band_rows = 0: chosen from the budget
//   TilingReport report = RunTiled(pipeline, context, &frame, tiling);
//
// Each band spans the full image width (so every disparity of the range stays searchable) and
// `overlap_rows` extra rows above and below its central rows; the pipeline runs on the band and
// only the central rows are copied back into frame->disparity, disparity_right, the confidence
// and outliers. Results are deterministic (the band layout depends only on the image size, the
// range, the budget and the options, never on the thread count).
//
// How tiled results differ from untiled ones: a stage whose output at a pixel depends only on
// rows within `overlap_rows` of it (AD/Census/box/CBCA/WTA/median, radius <= overlap) gives
// exactly the untiled result everywhere. Stages that look further (SGM's vertical and diagonal
// paths, scanline optimisation, hole filling along columns) differ only in rows near band seams,
// because the paths restart at the band's edge; the overlap keeps most of those rows outside
// the central part. frame->cost is not stitched: after RunTiled it holds the last band's volume.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "stereo/core/context.h"
#include "stereo/core/frame.h"
#include "stereo/core/pipeline.h"

namespace stereo {

struct TilingOptions {
  // Central rows per band, >= 1; 0 = choose from context.max_memory_bytes (the whole image in
  // one band when there is no budget).
  int band_rows = 0;
  // Extra rows run above and below each band's central rows and then dropped, >= 0. Should be at
  // least the vertical radius of the pipeline's widest local window.
  int overlap_rows = 32;
  bool IsValid(std::string* error) const;
};

struct TilingReport {
  int band_rows = 0;     // central rows per band actually used (the last band may be shorter)
  int overlap_rows = 0;  // as used
  int num_bands = 0;     // 1 = untiled
  int attempts = 1;      // automatic layouts tried (> 1 when the estimate was too optimistic)
  // Per-stage wall time summed over bands; peak RSS is the process peak after the last band.
  std::vector<StageTiming> timings;
};

// Bytes one image row is expected to need in the largest stage buffer (a row of a W x D float
// cost volume plus descriptors, W * (4 * D + 32)): the basis of the automatic band height. Stages
// with bigger buffers make the first layout fail, and RunTiled then shrinks the bands.
size_t EstimateBytesPerRow(int width, int num_disparities);

// Central rows per band for an automatic layout: the largest band whose estimated buffers
// (band_rows + 2 * overlap_rows rows) fit `max_memory_bytes`; `height` when the budget is 0 or
// the whole image fits. Throws ResourceError when not even one central row fits, naming the
// budget and suggesting a smaller overlap.
int AutoBandRows(int width, int height, int num_disparities, size_t max_memory_bytes, int overlap_rows);

// Runs `pipeline` on bands of `frame` and stitches the results into it (see above). With
// band_rows = 0 the band height comes from AutoBandRows; if a band still exceeds the budget
// (ResourceError from a stage) the layout is retried with 3/4 of the band height until it fits
// or a band would have no central row, in which case the last ResourceError propagates.
// Throws InvalidArgument for invalid options or frames (see ValidateFrame) and whatever the
// stages throw.
TilingReport RunTiled(Pipeline& pipeline, const Context& context, StereoFrame* frame,
                      const TilingOptions& options);

}  // namespace stereo
