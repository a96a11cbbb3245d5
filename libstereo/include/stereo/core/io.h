// Reading and writing the official file formats.
//
// Every reader validates what it reads and throws IoError (cannot open/read) or FormatError
// (content wrong) naming the file. Every writer is atomic: it writes `<path>.tmp.<pid>` next to
// the target and renames it over the target, so a failed run never leaves a partial file.
#pragma once

#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/disparity_map.h"
#include "stereo/core/image.h"

namespace stereo::io {

// --- Images ---------------------------------------------------------------------------------
// PNG / PPM / PGM / JPEG / TIFF..., 8 or 16 bit, gray, colour, RGBA or palette; canonical Image.
Image ReadImage(const std::string& path);
// Raw matrix as stored (IMREAD_UNCHANGED semantics, palette expanded); throws like ReadImage.
cv::Mat ReadImageRaw(const std::string& path);
// Writes any matrix cv::imwrite accepts, atomically; the format follows the extension.
void WriteImage(const std::string& path, const cv::Mat& image);

// --- PFM ------------------------------------------------------------------------------------
// "Pf" (1 channel) or "PF" (3 channels); negative scale = little-endian, positive = big-endian;
// rows are stored bottom-to-top and returned top-to-bottom. Returns CV_32FC1 / CV_32FC3 as stored
// (INF and NaN kept).
cv::Mat ReadPfm(const std::string& path);
// Writes CV_32FC1 or CV_32FC3 as little-endian PFM ("Pf"/"PF", scale -1), atomically.
void WritePfm(const std::string& path, const cv::Mat& values);

// --- Disparity maps -------------------------------------------------------------------------
// PFM: INF/NaN -> invalid. PNG 16-bit: KITTI (value / 256, 0 = invalid). PNG 8-bit (gray or
// palette): value / png_scale, 0 = invalid; png_scale <= 0 is an error for 8-bit files since the
// scale depends on the dataset (Middlebury 2001: 8 or 16, 2003: 4, 2005/2006 full: 1, half: 2,
// third: 3).
DisparityMap ReadDisparity(const std::string& path, float png_scale = 0.0f);
DisparityMap ReadKittiDisparity(const std::string& path);
DisparityMap ReadScaledPngDisparity(const std::string& path, float scale);
// .pfm: Middlebury convention, invalid = INF. .png: KITTI 16-bit (round(d * 256), 0 = invalid,
// negative or > 255.99 disparities are an error). Other extensions: InvalidArgument.
void WriteDisparity(const std::string& path, const DisparityMap& disparity);
void WriteKittiDisparity(const std::string& path, const DisparityMap& disparity);

// --- Middlebury calib.txt (2014/2021 and ETH3D) -----------------------------------------------
struct MiddleburyCalib {
  double focal_px = 0.0;  // cam0 fx
  double cx0 = 0.0, cy0 = 0.0, cx1 = 0.0;
  double doffs = 0.0;     // x-difference of principal points, cx1 - cx0
  double baseline = 0.0;  // in the file's unit (mm for Middlebury and for ETH3D's two-view calib)
  int width = 0, height = 0;
  int ndisp = 0;          // conservative bound on the number of disparity levels; 0 if absent
  int vmin = 0, vmax = 0; // tight bounds on the GT disparities; 0 if absent
  bool has_vmin_vmax = false;
  // isint=1: the GT has integer precision and MiddEval3's evaldisp rounds estimates before
  // scoring (metrics::MetricsOptions::round_estimates). false when absent or 0.
  bool isint = false;
};
// Throws FormatError for missing cam0/baseline or unparsable values (names the key and line).
MiddleburyCalib ReadMiddleburyCalib(const std::string& path);
// Depth Z = baseline * f / (d + doffs), in the baseline's unit; NaN for invalid disparities.
cv::Mat DepthFromDisparity(const MiddleburyCalib& calib, const DisparityMap& disparity);

// --- Viewing --------------------------------------------------------------------------------
// Colour-coded disparity (CV_8UC3, BGR; jet-like from min to max, invalid = black). When
// min >= max the range is taken from the map's valid values.
cv::Mat ColorizeDisparity(const DisparityMap& disparity, float min_disparity = 0.0f,
                          float max_disparity = 0.0f);
// Error map (CV_8UC3): |est - gt| coloured from good (blue) to bad (red) with threshold
// `bad_threshold` in the middle of the scale; pixels without GT black; invalid estimates white.
cv::Mat ErrorMap(const DisparityMap& estimate, const DisparityMap& ground_truth,
                 float bad_threshold = 2.0f);

}  // namespace stereo::io
