#include "arrays.h"

#include <memory>

#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::python {
namespace {

bool IsPath(const py::object& object) {
  return py::isinstance<py::str>(object) || py::hasattr(object, "__fspath__");
}

std::string PathOf(const py::object& object) {
  return py::str(py::module_::import("os").attr("fspath")(object)).cast<std::string>();
}

}  // namespace

cv::Mat MatView(const py::array& array, const std::string& what) {
  int depth = -1;
  if (array.dtype().is(py::dtype::of<uint8_t>())) depth = CV_8U;
  else if (array.dtype().is(py::dtype::of<uint16_t>())) depth = CV_16U;
  else if (array.dtype().is(py::dtype::of<float>())) depth = CV_32F;
  if (depth < 0) {
    throw InvalidArgument(what + ": unsupported dtype '" + py::str(array.dtype()).cast<std::string>() +
                          "' (expected uint8, uint16 or float32)");
  }
  int channels = 1;
  if (array.ndim() == 3) {
    channels = static_cast<int>(array.shape(2));
    if (channels < 1 || channels > 4) {
      throw InvalidArgument(what + ": expected 1, 3 or 4 channels in the last axis, got " + std::to_string(channels));
    }
  } else if (array.ndim() != 2) {
    throw InvalidArgument(what + ": expected an H x W or H x W x C array, got " + std::to_string(array.ndim()) +
                          " dimensions");
  }
  if (array.shape(0) == 0 || array.shape(1) == 0) throw InvalidArgument(what + ": empty image");
  if (!(array.flags() & py::array::c_style)) throw InvalidArgument(what + ": array is not C-contiguous");
  return cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_MAKETYPE(depth, channels),
                 const_cast<void*>(array.data()));
}

Image ImageFromObject(const py::object& object, const std::string& what, py::object* keep_alive) {
  if (object.is_none()) throw InvalidArgument(what + ": expected an image array or a path, got None");
  if (IsPath(object)) return io::ReadImage(PathOf(object));
  py::array array = py::array::ensure(object, py::array::c_style);
  if (!array) throw InvalidArgument(what + ": expected a NumPy array or a path");
  const cv::Mat view = MatView(array, what);
  if (view.depth() == CV_32F && (view.channels() == 1 || view.channels() == 3)) {
    // Already canonical: share the buffer (Image::FromMat would copy).
    if (!cv::checkRange(view, true)) throw InvalidArgument(what + ": image contains NaN or infinite values");
    Image image;
    image.pixels = view;
    *keep_alive = array;
    return image;
  }
  return Image::FromMat(view, what);
}

DisparityMap DisparityFromObject(const py::object& object, const std::string& what, py::object* keep_alive,
                                 float png_scale) {
  if (IsPath(object)) return io::ReadDisparity(PathOf(object), png_scale);
  py::array_t<float, py::array::c_style | py::array::forcecast> array =
      py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(object);
  if (!array) throw InvalidArgument(what + ": expected a 2-D array of disparities or a path");
  if (array.ndim() != 2) {
    throw InvalidArgument(what + ": expected an H x W disparity array, got " + std::to_string(array.ndim()) +
                          " dimensions");
  }
  DisparityMap map;
  map.values = cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_32FC1,
                       const_cast<float*>(array.data()));
  *keep_alive = array;
  return map;
}

cv::Mat MaskFromObject(const py::object& object, const std::string& what, py::object* keep_alive) {
  if (object.is_none()) return cv::Mat();
  py::array_t<uint8_t, py::array::c_style | py::array::forcecast> array =
      py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(object);
  if (!array || array.ndim() != 2) throw InvalidArgument(what + ": expected an H x W mask array");
  cv::Mat view(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_8UC1,
               const_cast<uint8_t*>(array.data()));
  *keep_alive = array;
  return view;
}

py::array ArrayFromMat(const cv::Mat& mat) {
  auto* owner = new cv::Mat(mat.isContinuous() ? mat : mat.clone());
  py::capsule capsule(owner, [](void* p) { delete static_cast<cv::Mat*>(p); });
  py::dtype dtype;
  switch (owner->depth()) {
    case CV_8U: dtype = py::dtype::of<uint8_t>(); break;
    case CV_16U: dtype = py::dtype::of<uint16_t>(); break;
    case CV_32F: dtype = py::dtype::of<float>(); break;
    case CV_64F: dtype = py::dtype::of<double>(); break;
    default: throw Error("internal: no NumPy dtype for OpenCV depth " + std::to_string(owner->depth()));
  }
  const py::ssize_t rows = owner->rows, cols = owner->cols, channels = owner->channels();
  const py::ssize_t item = static_cast<py::ssize_t>(owner->elemSize1());
  if (channels == 1) {
    return py::array(dtype, {rows, cols}, {cols * item, item}, owner->data, capsule);
  }
  return py::array(dtype, {rows, cols, channels}, {cols * channels * item, channels * item, item}, owner->data,
                   capsule);
}

}  // namespace stereo::python
