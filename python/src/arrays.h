// NumPy <-> OpenCV conversions for the Python bindings. Views share memory where the layout allows:
// C-contiguous float32 inputs become cv::Mat headers over the NumPy buffer (no copy), and outputs
// are NumPy arrays over the cv::Mat's buffer, kept alive by a capsule that owns the Mat.
#pragma once

#include <string>

#include <opencv2/core.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "stereo/core/disparity_map.h"
#include "stereo/core/image.h"

namespace stereo::python {

namespace py = pybind11;

// A cv::Mat header over `array`'s buffer (H x W -> 1 channel, H x W x C -> C channels, C in
// 1..4); the array must be C-contiguous (callers pass py::array::ensure results) of dtype uint8,
// uint16 or float32. Throws InvalidArgument naming `what` otherwise. The Mat does not own memory:
// keep `array` alive while it is used.
cv::Mat MatView(const py::array& array, const std::string& what);

// An image in canonical form from a NumPy array (any of MatView's layouts) or a path (str or
// os.PathLike, read with io::ReadImage). C-contiguous float32 gray or 3-channel arrays are used
// without a copy; `keep_alive` receives the array that must outlive the Image.
Image ImageFromObject(const py::object& object, const std::string& what, py::object* keep_alive);

// A disparity map from a 2-D array (any real dtype; float32 C-contiguous without a copy; NaN =
// invalid) or a path (io::ReadDisparity, 8-bit PNGs with `png_scale`).
DisparityMap DisparityFromObject(const py::object& object, const std::string& what, py::object* keep_alive,
                                 float png_scale = 0.0f);

// A 2-D uint8 mask (non-zero = set) from an array; empty Mat for None.
cv::Mat MaskFromObject(const py::object& object, const std::string& what, py::object* keep_alive);

// NumPy array sharing `mat`'s buffer (cloned first when not continuous). 1-channel -> H x W,
// else H x W x C.
py::array ArrayFromMat(const cv::Mat& mat);

}  // namespace stereo::python
