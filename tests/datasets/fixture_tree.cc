#include "fixture_tree.h"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "stereo/core/io.h"

namespace stereo::datasets::testing {

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = fs::temp_directory_path() /
          ("stereo_datasets_test_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

SyntheticPair MakePair(int width, int height, int channels, float background, float max, uint64_t seed) {
  SyntheticOptions o;
  o.width = width;
  o.height = height;
  o.channels = channels;
  o.background_disparity = background;
  o.max_disparity = max;
  o.num_objects = 3;
  o.seed = seed;
  return MakeSyntheticPair(o);
}

cv::Mat ScaledU8(const DisparityMap& d, float scale) {
  cv::Mat out(d.height(), d.width(), CV_8UC1);
  for (int y = 0; y < d.height(); ++y) {
    for (int x = 0; x < d.width(); ++x) {
      const float v = d.at(y, x);
      const double code = DisparityMap::IsValid(v) ? std::round(v * scale) : 0.0;
      if (code < 0 || code > 255) throw std::logic_error("fixture disparity does not fit 8 bits");
      out.at<uint8_t>(y, x) = static_cast<uint8_t>(code);
    }
  }
  return out;
}

DisparityMap WithHoles(const DisparityMap& d, int step) {
  DisparityMap out;
  out.values = d.values.clone();
  for (int i = 0; i < out.width() * out.height(); i += step) {
    out.at(i / out.width(), i % out.width()) = DisparityMap::kInvalid;
  }
  return out;
}

void WriteText(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

void WriteU8(const fs::path& path, const cv::Mat& image) {
  fs::create_directories(path.parent_path());
  io::WriteImage(path.string(), image);
}

void WritePfmGt(const fs::path& path, const DisparityMap& d) {
  fs::create_directories(path.parent_path());
  io::WriteDisparity(path.string(), d);
}

void WriteKittiGt(const fs::path& path, const DisparityMap& d) {
  fs::create_directories(path.parent_path());
  io::WriteKittiDisparity(path.string(), d);
}

namespace {

cv::Mat Gray8(const Image& image) {
  cv::Mat u8 = image.ToU8();
  if (u8.channels() == 1) return u8;
  cv::Mat gray;
  cv::cvtColor(u8, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

// Middlebury 2014 / ETH3D mask: 255 non-occluded, 128 occluded, 0 no GT.
cv::Mat Mask2014(const SyntheticPair& p, const DisparityMap& gt) {
  cv::Mat mask(p.nonoccluded.size(), CV_8UC1);
  for (int y = 0; y < mask.rows; ++y) {
    for (int x = 0; x < mask.cols; ++x) {
      mask.at<uint8_t>(y, x) = !DisparityMap::IsValid(gt.at(y, x)) ? 0 : p.nonoccluded.at<uint8_t>(y, x) ? 255 : 128;
    }
  }
  return mask;
}

// The part of `gt` that is not occluded (KITTI disp_noc).
DisparityMap NonOccludedPart(const SyntheticPair& p, const DisparityMap& gt) {
  DisparityMap out;
  out.values = gt.values.clone();
  out.values.setTo(DisparityMap::kInvalid, p.nonoccluded == 0);
  return out;
}

std::string Calib(int width, int height, int ndisp) {
  return "cam0=[100 0 10; 0 100 10; 0 0 1]\ncam1=[100 0 12; 0 100 10; 0 0 1]\ndoffs=2\nbaseline=50\nwidth=" +
         std::to_string(width) + "\nheight=" + std::to_string(height) + "\nndisp=" + std::to_string(ndisp) + "\n";
}

}  // namespace

fs::path WriteMiddlebury2014(const fs::path& root, const SyntheticPair& p) {
  const fs::path dir = root / "middlebury2014" / "trainingQ" / "Synth";
  const DisparityMap gt = WithHoles(p.ground_truth, 13);
  WriteU8(dir / "im0.png", p.left.ToU8());
  WriteU8(dir / "im1.png", p.right.ToU8());
  WritePfmGt(dir / "disp0GT.pfm", gt);
  WritePfmGt(dir / "disp1GT.pfm", p.ground_truth_right);
  WriteU8(dir / "mask0nocc.png", Mask2014(p, gt));
  WriteText(dir / "calib.txt", Calib(p.left.width(), p.left.height(), p.max_disparity) + "vmin=1\nvmax=20\n");
  return dir;
}

fs::path WriteEth3d(const fs::path& root, const SyntheticPair& p) {
  const fs::path dir = root / "eth3d" / "two_view_training" / "synth";
  const fs::path gt_dir = root / "eth3d" / "two_view_training_gt" / "synth";
  const DisparityMap gt = WithHoles(p.ground_truth, 3);
  WriteU8(dir / "im0.png", Gray8(p.left));
  WriteU8(dir / "im1.png", Gray8(p.right));
  WriteText(dir / "calib.txt", Calib(p.left.width(), p.left.height(), p.left.width()));
  WritePfmGt(gt_dir / "disp0GT.pfm", gt);
  WriteU8(gt_dir / "mask0nocc.png", Mask2014(p, gt));
  return dir;
}

fs::path WriteMiddlebury2005(const fs::path& root, const SyntheticPair& p, const std::string& scene) {
  const fs::path dir = root / "middlebury2005" / scene;
  const float scale = p.left.width() >= 1000 ? 1.0f : p.left.width() >= 550 ? 2.0f : 3.0f;
  WriteU8(dir / "view1.png", p.left.ToU8());
  WriteU8(dir / "view5.png", p.right.ToU8());
  WriteU8(dir / "disp1.png", ScaledU8(p.ground_truth, scale));
  WriteU8(dir / "disp5.png", ScaledU8(p.ground_truth_right, scale));
  WriteText(dir / "dmin.txt", "230\n");
  return dir;
}

fs::path WriteMiddleburyV2(const fs::path& root, const SyntheticPair& p) {
  const fs::path dir = root / "middlebury2001" / "venus";
  WriteU8(dir / "imL.png", p.left.ToU8());
  WriteU8(dir / "imR.png", p.right.ToU8());
  WriteU8(dir / "groundtruth.png", ScaledU8(p.ground_truth, 8.0f));
  WriteU8(dir / "nonocc.png", p.nonoccluded);
  // all.png: a 2-pixel border is not evaluated; disc.png: 255 on the first object rows.
  cv::Mat all(p.nonoccluded.size(), CV_8UC1, cv::Scalar(0));
  all(cv::Rect(2, 2, all.cols - 4, all.rows - 4)).setTo(255);
  WriteU8(dir / "all.png", all);
  cv::Mat disc(p.nonoccluded.size(), CV_8UC1, cv::Scalar(128));
  disc.setTo(0, p.nonoccluded == 0);
  disc.rowRange(0, 3).setTo(255);
  WriteU8(dir / "disc.png", disc);
  WriteText(dir / "info.txt", "8\n" + std::to_string(p.max_disparity - 1));
  return dir;
}

fs::path WriteTsukubaOriginal(const fs::path& root, const SyntheticPair& p) {
  const fs::path dir = root / "orig" / "tsukuba";
  WriteU8(dir / "scene1.row3.col3.ppm", p.left.ToU8());
  WriteU8(dir / "scene1.row3.col4.ppm", p.right.ToU8());
  WriteU8(dir / "truedisp.row3.col3.pgm", ScaledU8(p.ground_truth, 16.0f));
  return dir;
}

fs::path WriteIm2Im6(const fs::path& root, const SyntheticPair& p) {
  const fs::path dir = root / "middlebury2003" / "cones";
  WriteU8(dir / "im2.png", p.left.ToU8());
  WriteU8(dir / "im6.png", p.right.ToU8());
  WriteU8(dir / "disp2.png", ScaledU8(p.ground_truth, 4.0f));
  WriteU8(dir / "disp6.png", ScaledU8(p.ground_truth_right, 4.0f));
  return dir;
}

fs::path WriteKitti2012(const fs::path& root, const SyntheticPair& p) {
  const fs::path split = root / "kitti2012" / "training";
  const DisparityMap occ = WithHoles(p.ground_truth, 2);
  for (const char* frame : {"000000", "000001"}) {
    const std::string f = std::string(frame) + "_10.png";
    WriteU8(split / "image_0" / f, Gray8(p.left));
    WriteU8(split / "image_1" / f, Gray8(p.right));
    WriteKittiGt(split / "disp_occ" / f, occ);
    WriteKittiGt(split / "disp_noc" / f, NonOccludedPart(p, occ));
    WriteText(split / "calib" / (std::string(frame) + ".txt"), "P0: 1 0 0 0 0 1 0 0 0 0 1 0\n");
  }
  // Frame 1 also in colour (preferred); a flow frame (_11) that must be ignored.
  WriteU8(split / "colored_0" / "000001_10.png", p.left.ToU8());
  WriteU8(split / "colored_1" / "000001_10.png", p.right.ToU8());
  WriteU8(split / "image_0" / "000000_11.png", Gray8(p.left));
  return split;
}

fs::path WriteKitti2015(const fs::path& root, const SyntheticPair& p) {
  const fs::path split = root / "kitti2015" / "training";
  const DisparityMap occ = WithHoles(p.ground_truth, 3);
  const std::string f = "000046_10.png";
  WriteU8(split / "image_2" / f, p.left.ToU8());
  WriteU8(split / "image_3" / f, p.right.ToU8());
  WriteKittiGt(split / "disp_occ_0" / f, occ);
  WriteKittiGt(split / "disp_noc_0" / f, NonOccludedPart(p, occ));
  cv::Mat objects = ScaledU8(p.ground_truth, 1.0f) > 4;  // objects are in front of the background
  objects.setTo(1, objects);
  WriteU8(split / "obj_map" / f, objects);
  return split;
}

fs::path WriteSceneFlowOfficial(const fs::path& root, const SyntheticPair& p) {
  const fs::path base = root / "FlyingThings3D";
  const fs::path frames = base / "frames_cleanpass" / "TRAIN" / "A" / "0000";
  cv::Mat left, right;
  cv::cvtColor(p.left.ToU8(), left, cv::COLOR_BGR2BGRA);  // SceneFlow PNGs are RGBA
  cv::cvtColor(p.right.ToU8(), right, cv::COLOR_BGR2BGRA);
  WriteU8(frames / "left" / "0006.png", left);
  WriteU8(frames / "right" / "0006.png", right);
  WritePfmGt(base / "disparity" / "TRAIN" / "A" / "0000" / "left" / "0006.pfm", p.ground_truth);
  WritePfmGt(base / "disparity" / "TRAIN" / "A" / "0000" / "right" / "0006.pfm", p.ground_truth_right);
  return frames;
}

fs::path WriteSceneFlowFlat(const fs::path& root, const SyntheticPair& p) {
  const fs::path base = root / "sceneflow_sample";
  WriteU8(base / "RGB_finalpass" / "left" / "A-0001-0002.png", p.left.ToU8());
  WriteU8(base / "RGB_finalpass" / "right" / "A-0001-0002.png", p.right.ToU8());
  WritePfmGt(base / "disparity" / "left" / "A-0001-0002.pfm", p.ground_truth);
  WritePfmGt(base / "disparity" / "right" / "A-0001-0002.pfm", p.ground_truth_right);
  cv::Mat occluded = p.nonoccluded == 0;
  WriteU8(base / "occlusion" / "left" / "A-0001-0002.png", occluded);
  return base;
}

}  // namespace stereo::datasets::testing
