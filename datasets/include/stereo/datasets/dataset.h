// Stereo benchmark scenes: find them on disk, load them in one canonical form.
//
//   for (const SceneRef& ref : DiscoverScenes("/data")) {   // cheap: paths only
//     const Scene scene = LoadScene(ref);                    // images, GT, masks, range
//     StereoFrame frame = MakeFrame(scene);                  // ready for Pipeline::Run
//   }
//
// DiscoverScenes walks a scene folder, a dataset folder or a whole tree of datasets and
// recognises the official layouts (file names as the benchmarks ship them):
//
//   Middlebury 2014/2021  <scene>/im0.png im1.png calib.txt [disp0GT.pfm|disp0.pfm]
//                         [disp1GT.pfm|disp1.pfm] [mask0nocc.png]. Range: [0, calib ndisp).
//                         The MiddEval3 split folder (trainingQ, testH, ...) is part of the name.
//                         Resolution (full_resolution_scale): the split's letter (F 1, H 2, Q 4);
//                         outside a split folder, calib width / image width when that is 2 or 4
//                         (images downsampled next to a full-size calib.txt; the range is then
//                         ndisp / that, rounded up), else 1.
//                         calib isint=1 sets round_estimates.
//   Middlebury 2005/2006  <scene>/view1.png view5.png [disp1.png] [disp5.png] [dmin.txt]
//                         [drange.txt]. GT is 8-bit, value / scale with the scale told by the
//                         image width: >= 1000 px full size (1), >= 550 half (2), else third (3).
//                         Range: [dmin, dmax] from drange.txt ("dmin=0\ndmax=128", a common
//                         non-official file) if present, else [0, 128 * 2 / scale) (128 at half
//                         size, 256 full, 86 third). dmin.txt (official) is the offset from these
//                         disparities to the uncropped full-size ones: kept in SceneRef, not
//                         applied, since GT and images agree without it.
//   Middlebury 2001/2003  Evaluation-v2 layout <scene>/imL.png imR.png [groundtruth.png]
//                         [nonocc.png] [all.png] [disc.png] [info.txt]: info.txt holds the GT
//                         scale, then the largest disparity (range [0, that + 1)); a scale of 4
//                         means a 2003 scene (teddy, cones), 8 or 16 a 2001 scene. all.png
//                         (white = evaluated) invalidates the GT outside it; disc.png 255 marks
//                         discontinuity regions. Original names: tsukuba
//                         scene1.row3.col3.ppm/scene1.row3.col4.ppm/truedisp.row3.col3.pgm (scale
//                         16, range 16); im2/im6 with disp2 [disp6] [nonocc.png] [all.png]
//                         [disc.png] (.png or .ppm/.pgm; the masks as in the v2 layout): venus,
//                         sawtooth, bull, poster, barn1, barn2 are 2001 (scale 8, range 20), any
//                         other folder name is taken as 2003 (teddy, cones: scale 4, range 60 at
//                         the 450 px quarter size; scale and range follow the width like 2005).
//   KITTI 2012            <split>/colored_0|image_0, colored_1|image_1 (colour preferred per
//                         frame), [disp_occ] [disp_noc] [calib/<id>.txt]; only <id>_10 frames.
//                         GT = disp_occ (else disp_noc); non-occluded = valid in disp_noc.
//   KITTI 2015            <split>/image_2 image_3 [disp_occ_0] [disp_noc_0] [obj_map]
//                         [calib_cam_to_cam/<id>.txt]; same rules. Range for both KITTIs:
//                         DiscoverOptions::kitti_max_disparity (192; 256 covers every GT pixel).
//   ETH3D two-view        two_view_<split>/<scene>/im0.png im1.png calib.txt and GT in
//                         two_view_<split>_gt/<scene>/disp0GT.pfm [mask0nocc.png]. ETH3D's ndisp
//                         equals the image width and is useless as a range: eth3d_max_disparity
//                         (64) is used instead.
//   SceneFlow             official frames_cleanpass|frames_finalpass/<...>/left|right/<f>.png with
//                         GT disparity/<...>/left|right/<f>.pfm next to the frames folder; and the
//                         flattened STTR sample RGB_cleanpass|RGB_finalpass/left|right/<f>.png,
//                         disparity/left|right/<f>.pfm, [occlusion/left|right/<f>.png, non-zero
//                         = occluded]. Range: sceneflow_max_disparity (192).
//
// Every loaded Scene keeps the disparity convention of the toolkit (d > 0: left x matches right
// x - d; NaN = unknown) whatever the file format.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/disparity_map.h"
#include "stereo/core/frame.h"
#include "stereo/core/image.h"
#include "stereo/core/metrics.h"

namespace stereo::datasets {

// Layout / format family of a scene. Middlebury 2005 covers 2006 too (same files); 2014 covers
// 2021 and the full 2014 release.
enum class DatasetKind {
  kMiddlebury2014,
  kMiddlebury2005,
  kMiddlebury2003,
  kMiddlebury2001,
  kKitti2012,
  kKitti2015,
  kEth3d,
  kSceneFlow,
};
// "middlebury2014", "middlebury2005", "middlebury2003", "middlebury2001", "kitti2012",
// "kitti2015", "eth3d", "sceneflow".
const char* DatasetKindName(DatasetKind kind);
// Inverse of DatasetKindName; false for an unknown name.
bool ParseDatasetKind(const std::string& name, DatasetKind* kind);

// The benchmark rules a scene is scored by (see stereo/core/metrics.h): kMiddlebury for the
// Middlebury sets and ETH3D, kKitti for KITTI 2012/2015, kPlain (end-point error) for SceneFlow.
metrics::Semantics SemanticsOf(DatasetKind kind);

// How SceneRef::nonoccluded_mask encodes visibility.
enum class MaskEncoding {
  kNone,               // no mask file
  kMiddlebury2014,     // mask0nocc.png (Middlebury 2014, ETH3D): 255 non-occluded, 128 occluded, 0 no GT
  kWhiteNonOccluded,   // Middlebury v2 nonocc.png: white (>= 128) = non-occluded
  kValidDisparity,     // KITTI disp_noc: a pixel with a valid disparity is non-occluded
  kNonZeroOccluded,    // SceneFlow (STTR) occlusion/left: non-zero = occluded
};

// A scene on disk. Cheap to make and copy: paths and numbers only, nothing is read.
struct SceneRef {
  DatasetKind kind = DatasetKind::kMiddlebury2014;
  std::string dataset;  // "middlebury2014", ...; "middlebury2006" for the 2006 scene names
  // Unique, stable id independent of the root given to DiscoverScenes, e.g.
  // "middlebury2014/trainingQ/Motorcycle", "kitti2015/training/000046_10", "eth3d/terrace",
  // "sceneflow/RGB_cleanpass/A-0032-0006". A second scene with the same id gets "#2", ...
  std::string name;
  // Files; an empty string means "not part of this scene".
  std::string left, right;
  std::string ground_truth;        // left-view GT (KITTI: disp_occ, else disp_noc)
  std::string ground_truth_right;  // right-view GT (Middlebury disp1GT/disp5, SceneFlow right)
  std::string nonoccluded_mask;    // see mask_encoding
  MaskEncoding mask_encoding = MaskEncoding::kNone;
  std::string evaluation_mask;     // Middlebury v2 all.png: GT outside it (black) is dropped
  std::string discontinuity_mask;  // Middlebury v2 disc.png: 255 = near a discontinuity
  std::string calib;               // calib.txt or KITTI calib file
  std::string object_map;          // KITTI 2015 obj_map
  float gt_png_scale = 0.0f;       // 8-bit GT: disparity = value / scale; 0 for PFM / KITTI 16-bit
  int min_disparity = 0;           // search range [min, max), from calib/info/defaults (see top)
  int max_disparity = 0;
  float dmin_offset = 0.0f;        // Middlebury 2005/2006 dmin.txt (not applied), else 0
  // Middlebury 2014: full-resolution pixels per pixel of these images (MiddEval3 F 1, H 2, Q 4);
  // the website scores errors in full-resolution pixels, so figures are multiplied by it. 1 else.
  int full_resolution_scale = 1;
  // Middlebury 2014 calib.txt isint=1: GT of integer precision, estimates rounded before scoring.
  bool round_estimates = false;
};

// A loaded scene in canonical form.
struct Scene {
  SceneRef ref;
  Image left, right;                // same size and channel count (checked)
  DisparityMap ground_truth;        // left view, NaN = unknown; empty when the scene has no GT
  DisparityMap ground_truth_right;  // right view when shipped, else empty
  cv::Mat nonoccluded;      // CV_8UC1: 255 = non-occluded, 0 = occluded (or no GT); empty = unknown
  cv::Mat discontinuities;  // CV_8UC1: 255 = near a depth discontinuity; empty = unknown
  cv::Mat object_map;       // KITTI 2015 obj_map as stored (CV_8UC1, 0 = background); empty if none
  // KITTI disp_noc / disp_noc_0 values (the devkits score the nonoccluded figures against them);
  // empty for other encodings.
  DisparityMap ground_truth_nonoccluded;
  // Search range [min, max); max is clamped to the image width so the frame always validates.
  int min_disparity = 0, max_disparity = 0;
  metrics::Semantics semantics = metrics::Semantics::kMiddlebury;
};

struct DiscoverOptions {
  int kitti_max_disparity = 192;      // KITTI 2012/2015 search range, 1..1024 (256 covers all GT)
  int eth3d_max_disparity = 64;       // ETH3D range, 1..1024 (its calib ndisp = width is useless)
  int sceneflow_max_disparity = 192;  // SceneFlow range, 1..1024 (a few GT pixels exceed 192)
  int max_depth = 8;                  // folder levels below the root that are searched, 0..64
  bool IsValid(std::string* error) const;
};

// Walks `root` (a scene folder, a dataset folder or a tree of datasets), detects every layout
// listed at the top of this file and returns the scenes sorted by name. Hidden folders (".x")
// are skipped. Throws InvalidArgument when root does not exist, is not a folder, or holds no
// recognisable scene (the message lists the layouts looked for), or when options are invalid;
// FormatError when a folder is clearly one layout but lacks a required file (e.g. im0.png and
// calib.txt without im1.png, a KITTI left frame without its right frame); IoError when a folder
// cannot be listed. Reads only small text files (calib.txt, info.txt, drange.txt, dmin.txt) and
// PNG headers, no images.
std::vector<SceneRef> DiscoverScenes(const std::string& root, const DiscoverOptions& options = {});

// Reads every file of the scene. Throws IoError / FormatError naming the file (missing, corrupt,
// or of the wrong size: every image, GT and mask must match the left image).
Scene LoadScene(const SceneRef& ref);

// A frame holding the scene's images and search range, for Pipeline::Run.
StereoFrame MakeFrame(const Scene& scene);

// What metrics::Evaluate needs to score an estimate of this scene by its benchmark's rules:
//   metrics::Evaluate(frame.disparity, scene.ground_truth, EvaluationMasksOf(scene),
//                     MetricsOptionsOf(scene));
// Masks: the scene's nonoccluded mask, KITTI object map and KITTI disp_noc values (empty when
// unknown). Options: the
// scene's semantics; for kMiddlebury the estimate clipping bound is the scene's max_disparity
// (calib ndisp for Middlebury 2014); error_scale = ref.full_resolution_scale and
// round_estimates = ref.round_estimates (MiddEval3). Bad-pixel thresholds keep metrics' defaults.
metrics::EvaluationMasks EvaluationMasksOf(const Scene& scene);
metrics::MetricsOptions MetricsOptionsOf(const Scene& scene);

// The small scene bundled with the toolkit (Middlebury 2001 tsukuba, see
// datasets/sample/tsukuba/ATTRIBUTION.md): the source tree's datasets/sample when it exists,
// else the installed <prefix>/share/stereo/sample. Discoverable by DiscoverScenes.
std::string BundledSampleDir();

}  // namespace stereo::datasets
