#include "sampling_figure.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "stereo/base/error.h"

namespace stereo::ablate::internal {
namespace {

constexpr int kMaxWidth = 400;  // as the report's other pictures
constexpr int kInset = 96;      // inset side in pixels

const cv::Scalar kColours[4] = {{0, 220, 255}, {255, 120, 0}, {80, 255, 80}, {255, 60, 255}};

// In each quadrant of the central 10-90 % of the image, the pixel whose neighbours reach
// farthest (largest weighted mean distance): where the re-assembly does most. Ties: first in
// row-major order.
std::vector<cv::Point> PickPixels(const cv::Mat& sampling) {
  const int w = sampling.cols, h = sampling.rows, nodes = sampling.channels() / 3;
  std::vector<cv::Point> out;
  for (int q = 0; q < 4; ++q) {
    const int x0 = w / 10 + (q % 2) * (w * 4 / 10), x1 = std::max(x0 + 1, std::min(w, x0 + w * 4 / 10));
    const int y0 = h / 10 + (q / 2) * (h * 4 / 10), y1 = std::max(y0 + 1, std::min(h, y0 + h * 4 / 10));
    cv::Point best(std::min(x0, w - 1), std::min(y0, h - 1));
    double farthest = -1.0;
    for (int y = y0; y < std::min(y1, h); ++y)
      for (int x = x0; x < std::min(x1, w); ++x) {
        const float* s = sampling.ptr<float>(y) + static_cast<size_t>(x) * 3 * nodes;
        double reach = 0;
        for (int k = 0; k < nodes; ++k) reach += s[3 * k + 2] * std::hypot(s[3 * k], s[3 * k + 1]);
        if (reach > farthest) {
          farthest = reach;
          best = cv::Point(x, y);
        }
      }
    out.push_back(best);
  }
  return out;
}

}  // namespace

cv::Mat DrawSamplingFigure(const Image& left, const cv::Mat& sampling) {
  if (sampling.rows != left.height() || sampling.cols != left.width() || sampling.depth() != CV_32F ||
      sampling.channels() % 3 != 0) {
    throw InvalidArgument("sampling figure: expected a " + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + " CV_32FC(3K) map of neighbours");
  }
  const int nodes = sampling.channels() / 3;
  cv::Mat image8;
  left.pixels.convertTo(image8, left.channels() == 3 ? CV_8UC3 : CV_8UC1);
  if (image8.channels() == 1) cv::cvtColor(image8, image8, cv::COLOR_GRAY2BGR);
  const double scale = std::min(1.0, static_cast<double>(kMaxWidth) / left.width());
  cv::Mat overview;
  cv::resize(image8, overview, cv::Size(std::max(1, static_cast<int>(left.width() * scale)),
                                        std::max(1, static_cast<int>(left.height() * scale))),
             0, 0, cv::INTER_AREA);
  const std::vector<cv::Point> pixels = PickPixels(sampling);
  // The insets share one zoom: a window that holds the farthest sampled point of any pixel.
  double reach = 3.0;
  for (const cv::Point& p : pixels) {
    const float* s = sampling.ptr<float>(p.y) + static_cast<size_t>(p.x) * 3 * nodes;
    for (int k = 0; k < nodes; ++k) reach = std::max({reach, std::fabs(s[3 * k]) + 1.5, std::fabs(s[3 * k + 1]) + 1.5});
  }
  const int radius = static_cast<int>(std::ceil(std::min(reach, 40.0)));
  const double zoom = static_cast<double>(kInset) / (2 * radius + 1);
  const int columns = std::max(1, std::min(4, overview.cols / (kInset + 4)));
  const int rows = (static_cast<int>(pixels.size()) + columns - 1) / columns;
  cv::Mat figure(overview.rows + rows * (kInset + 4) + 4, std::max(overview.cols, columns * (kInset + 4)), CV_8UC3,
                 cv::Scalar(255, 255, 255));
  overview.copyTo(figure(cv::Rect(0, 0, overview.cols, overview.rows)));
  auto to_overview = [&](double x, double y) { return cv::Point2d((x + 0.5) * scale, (y + 0.5) * scale); };
  const int shift = 4;  // sub-pixel drawing: coordinates in 1/16 px
  auto fixed = [](cv::Point2d p) { return cv::Point(cvRound(p.x * 16), cvRound(p.y * 16)); };
  for (size_t i = 0; i < pixels.size(); ++i) {
    const cv::Point p = pixels[i];
    const cv::Scalar colour = kColours[i % 4];
    const float* s = sampling.ptr<float>(p.y) + static_cast<size_t>(p.x) * 3 * nodes;
    // Overview: the pixel as a ring, a line to each sampled point (offsets are often a few
    // pixels, so the lines are drawn at least 6 px long in the overview's direction).
    const cv::Point2d centre = to_overview(p.x, p.y);
    for (int k = 0; k < nodes; ++k) {
      cv::Point2d d(s[3 * k] * scale, s[3 * k + 1] * scale);
      const double length = std::hypot(d.x, d.y);
      if (length > 0 && length < 6) d *= 6 / length;
      cv::line(figure, fixed(centre), fixed(centre + d), colour, 1, cv::LINE_AA, shift);
    }
    cv::circle(figure, fixed(centre), 4 << shift, colour, 2, cv::LINE_AA, shift);
    // Inset: the window around the pixel, magnified, with the pixel's centre as a cross and
    // each sampled point as a disc of area proportional to its weight.
    const int ix = static_cast<int>(i % columns) * (kInset + 4) + 2;
    const int iy = overview.rows + 4 + static_cast<int>(i / columns) * (kInset + 4);
    cv::Mat window(2 * radius + 1, 2 * radius + 1, CV_8UC3, cv::Scalar(0, 0, 0));
    for (int y = -radius; y <= radius; ++y)
      for (int x = -radius; x <= radius; ++x) {
        const int sx = p.x + x, sy = p.y + y;
        if (sx >= 0 && sy >= 0 && sx < image8.cols && sy < image8.rows)
          window.at<cv::Vec3b>(y + radius, x + radius) = image8.at<cv::Vec3b>(sy, sx);
      }
    cv::Mat inset;
    cv::resize(window, inset, cv::Size(kInset, kInset), 0, 0, cv::INTER_NEAREST);
    auto to_inset = [&](double dx, double dy) { return cv::Point2d((radius + dx + 0.5) * zoom, (radius + dy + 0.5) * zoom); };
    const cv::Point2d c = to_inset(0, 0);
    cv::drawMarker(inset, cv::Point(cvRound(c.x), cvRound(c.y)), colour, cv::MARKER_CROSS, 10, 2);
    for (int k = 0; k < nodes; ++k) {
      const cv::Point2d q = to_inset(s[3 * k], s[3 * k + 1]);
      const int r = std::max(2, static_cast<int>(std::lround(7.0 * std::sqrt(std::max(0.0f, s[3 * k + 2])))));
      cv::line(inset, fixed(c), fixed(q), colour, 1, cv::LINE_AA, shift);
      cv::circle(inset, fixed(q), r << shift, colour, cv::FILLED, cv::LINE_AA, shift);
      cv::circle(inset, fixed(q), r << shift, cv::Scalar(0, 0, 0), 1, cv::LINE_AA, shift);
    }
    cv::rectangle(inset, cv::Rect(0, 0, kInset, kInset), colour, 2);
    inset.copyTo(figure(cv::Rect(ix, iy, kInset, kInset)));
  }
  return figure;
}

}  // namespace stereo::ablate::internal
