// curves.png: training loss (left panel) and training / validation EPE (right panel) against the
// iteration, drawn with OpenCV from log.csv.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "stereo/core/io.h"
#include "stereo/nn/train/trainer.h"

namespace stereo::nn::train {
namespace {

struct Series {
  std::vector<double> x, y;
  cv::Scalar colour;
  std::string label;
};

void Panel(cv::Mat* image, cv::Rect area, const std::string& title, const std::vector<Series>& series) {
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& s : series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
    }
  }
  cv::putText(*image, title, {area.x + 50, area.y + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  const cv::Rect plot(area.x + 60, area.y + 30, area.width - 80, area.height - 70);
  cv::rectangle(*image, plot, black, 1);
  if (x0 > x1) return;
  if (x1 == x0) x1 = x0 + 1;
  y0 = std::min(y0, 0.0);
  if (y1 <= y0) y1 = y0 + 1;
  auto px = [&](double x, double y) {
    return cv::Point(plot.x + static_cast<int>((x - x0) / (x1 - x0) * plot.width),
                     plot.y + plot.height - static_cast<int>((y - y0) / (y1 - y0) * plot.height));
  };
  for (int k = 0; k <= 4; ++k) {
    const double y = y0 + (y1 - y0) * k / 4.0;
    cv::line(*image, px(x0, y), px(x1, y), grey, 1);
    char b[32];
    std::snprintf(b, sizeof(b), "%.3g", y);
    cv::putText(*image, b, {area.x + 5, px(x0, y).y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  }
  char b[64];
  std::snprintf(b, sizeof(b), "iteration %.0f .. %.0f", x0, x1);
  cv::putText(*image, b, {plot.x, plot.y + plot.height + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  int legend = 0;
  for (const auto& s : series) {
    for (size_t i = 1; i < s.x.size(); ++i) cv::line(*image, px(s.x[i - 1], s.y[i - 1]), px(s.x[i], s.y[i]), s.colour, 1, cv::LINE_AA);
    if (s.x.size() == 1) cv::circle(*image, px(s.x[0], s.y[0]), 2, s.colour, -1);
    if (s.x.size() > 1 && s.x.size() < 40) for (size_t i = 0; i < s.x.size(); ++i) cv::circle(*image, px(s.x[i], s.y[i]), 2, s.colour, -1);
    cv::putText(*image, s.label, {plot.x + plot.width - 150, plot.y + 15 + 15 * legend++}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                s.colour, 1, cv::LINE_AA);
  }
}

}  // namespace

void WriteCurvesPng(const std::string& csv_path, const std::string& png_path) {
  std::ifstream in(csv_path);
  std::string line;
  std::getline(in, line);  // header
  Series loss{{}, {}, cv::Scalar(180, 90, 0), "training loss"};
  Series epe{{}, {}, cv::Scalar(0, 140, 0), "training EPE"};
  Series val{{}, {}, cv::Scalar(0, 0, 200), "validation EPE"};
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream s(line);
    std::string cell;
    while (std::getline(s, cell, ',')) f.push_back(cell);
    if (f.size() < 6) continue;
    const double it = std::atof(f[0].c_str());
    if (!f[3].empty()) loss.x.push_back(it), loss.y.push_back(std::atof(f[3].c_str()));
    if (!f[4].empty()) epe.x.push_back(it), epe.y.push_back(std::atof(f[4].c_str()));
    if (f.size() >= 8 && !f[7].empty()) val.x.push_back(it), val.y.push_back(std::atof(f[7].c_str()));
  }
  cv::Mat image(360, 960, CV_8UC3, cv::Scalar(255, 255, 255));
  Panel(&image, {0, 0, 480, 360}, "loss", {loss});
  Panel(&image, {480, 0, 480, 360}, "end-point error (px)", {epe, val});
  io::WriteImage(png_path, image);
}

}  // namespace stereo::nn::train
