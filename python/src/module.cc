// The `stereo._stereo` extension: the toolkit's one-call matcher, pipelines, disparity I/O,
// benchmark scoring and dataset loading for NumPy users. python/stereo/__init__.py is the
// documented surface; this file only binds. Every pipeline run releases the GIL.
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/options.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"
#include "stereo/core/stage.h"
#include "stereo/datasets/dataset.h"
#include "stereo/eval/eval.h"
#include "stereo/stages/builtin.h"
#include "stereo/stages/match.h"

namespace py = pybind11;

namespace stereo::python {
namespace {

// The Python exception classes, created once in the module init.
struct Exceptions {
  PyObject* error = nullptr;
  PyObject* io = nullptr;
  PyObject* format = nullptr;
  PyObject* invalid = nullptr;
  PyObject* resource = nullptr;
};
Exceptions g_exceptions;

PyObject* NewException(py::module_& m, const char* name, py::tuple bases, const char* doc) {
  const std::string qualified = std::string("stereo.") + name;
  PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, bases.ptr(), nullptr);
  if (type == nullptr) throw py::error_already_set();
  m.add_object(name, py::handle(type));
  return type;
}

void RegisterExceptions(py::module_& m) {
  py::handle runtime(PyExc_RuntimeError), os_error(PyExc_OSError), value_error(PyExc_ValueError),
      memory_error(PyExc_MemoryError);
  g_exceptions.error = NewException(m, "Error", py::make_tuple(runtime), "Base of every error the toolkit raises.");
  py::handle base(g_exceptions.error);
  g_exceptions.io = NewException(m, "IoError", py::make_tuple(base, os_error), "A file could not be read or written.");
  g_exceptions.format = NewException(m, "FormatError", py::make_tuple(base, value_error),
                                     "A file's content is not what its format requires.");
  g_exceptions.invalid = NewException(m, "InvalidArgument", py::make_tuple(base, value_error),
                                      "A value outside its documented range (options, specs, ranges, arrays).");
  g_exceptions.resource = NewException(m, "ResourceError", py::make_tuple(base, memory_error),
                                       "A memory budget would be exceeded.");
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const IoError& e) {
      PyErr_SetString(g_exceptions.io, e.what());
    } catch (const FormatError& e) {
      PyErr_SetString(g_exceptions.format, e.what());
    } catch (const InvalidArgument& e) {
      PyErr_SetString(g_exceptions.invalid, e.what());
    } catch (const ResourceError& e) {
      PyErr_SetString(g_exceptions.resource, e.what());
    } catch (const Error& e) {
      PyErr_SetString(g_exceptions.error, e.what());
    } catch (const cv::Exception& e) {
      PyErr_SetString(g_exceptions.error, e.what());
    }
  });
}

MatchOptions MakeOptions(std::optional<int> max_disp, std::optional<int> min_disp, std::optional<std::string> weights,
                         std::optional<int> threads, std::optional<size_t> max_memory) {
  MatchOptions options;
  options.max_disparity = max_disp;
  options.min_disparity = min_disp;
  if (weights) options.weights_path = *weights;
  if (threads) options.num_threads = *threads;
  if (max_memory) options.max_memory_bytes = *max_memory;
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  return options;
}

// A Matcher plus the report of its last run, as the Python `Pipeline` class.
class PyPipeline {
 public:
  explicit PyPipeline(const std::string& spec) : matcher_(spec) {}

  py::array Run(const py::object& left, const py::object& right, std::optional<int> max_disp,
                std::optional<int> min_disp, std::optional<std::string> weights, std::optional<int> threads,
                std::optional<size_t> max_memory) {
    const MatchOptions options = MakeOptions(max_disp, min_disp, weights, threads, max_memory);
    py::object keep_left, keep_right;
    Image left_image = ImageFromObject(left, "left image", &keep_left);
    Image right_image = ImageFromObject(right, "right image", &keep_right);
    DisparityMap disparity;
    {
      py::gil_scoped_release release;
      // A Matcher runs one frame at a time: calls from several Python threads on one Pipeline
      // object wait for each other (separate Pipeline objects run side by side).
      std::lock_guard<std::mutex> lock(*mutex_);
      disparity = matcher_.Run(std::move(left_image), std::move(right_image), options, &report_);
    }
    return ArrayFromMat(disparity.values);
  }

  const PipelineSpec& spec() const { return matcher_.spec(); }
  const MatchReport& report() const { return report_; }

 private:
  Matcher matcher_;
  MatchReport report_;
  std::unique_ptr<std::mutex> mutex_ = std::make_unique<std::mutex>();
};

py::list Timings(const MatchReport& report) {
  py::list list;
  for (const StageTiming& t : report.timings) {
    py::dict d;
    d["stage"] = t.name;
    d["wall_ms"] = t.wall_ms;
    d["cpu_ms"] = t.cpu_ms;
    d["peak_rss_bytes"] = t.peak_rss_bytes;
    list.append(d);
  }
  return list;
}

py::list Stages() {
  RegisterBuiltinStages();
  py::list list;
  for (const StageInfo* info : StageRegistry::Global().List()) {
    py::dict stage;
    stage["name"] = info->name;
    stage["kind"] = StageKindName(info->kind);
    stage["help"] = info->help;
    py::list options;
    for (const OptionInfo& o : info->options) {
      py::dict option;
      option["name"] = o.key;
      option["type"] = OptionTypeName(o.type);
      option["default"] = o.default_value;
      option["help"] = o.help;
      option["choices"] = o.choices;
      option["range"] = o.range.Describe();
      options.append(option);
    }
    stage["options"] = options;
    list.append(stage);
  }
  return list;
}

py::dict Presets() {
  RegisterBuiltinStages();
  py::dict dict;
  for (const Preset& p : PresetRegistry::Global().List()) dict[py::str(p.name)] = p.spec;
  return dict;
}

py::dict Columns(const std::vector<std::pair<std::string, double>>& columns) {
  py::dict d;
  for (const auto& [name, value] : columns) d[py::str(name)] = value;
  return d;
}

datasets::DatasetKind KindFromName(const std::string& name) {
  static const std::pair<const char*, datasets::DatasetKind> kAliases[] = {
      {"kitti", datasets::DatasetKind::kKitti2015},
      {"middlebury", datasets::DatasetKind::kMiddlebury2014},
      {"middlebury2006", datasets::DatasetKind::kMiddlebury2005},
      {"middlebury2021", datasets::DatasetKind::kMiddlebury2014},
  };
  for (const auto& [alias, kind] : kAliases) {
    if (name == alias) return kind;
  }
  datasets::DatasetKind kind;
  if (datasets::ParseDatasetKind(name, &kind)) return kind;
  throw InvalidArgument("evaluate: unknown kind '" + name +
                        "' (expected kitti, kitti2012, kitti2015, middlebury, middlebury2001, middlebury2003, "
                        "middlebury2005, middlebury2006, middlebury2014, eth3d or sceneflow)");
}

void CheckSameSize(const cv::Mat& a, const cv::Mat& b, const std::string& what) {
  if (!b.empty() && a.size() != b.size()) {
    throw InvalidArgument(what + " is " + std::to_string(b.cols) + "x" + std::to_string(b.rows) +
                          " but the estimate is " + std::to_string(a.cols) + "x" + std::to_string(a.rows));
  }
}

// evaluate(estimate, gt_array, kind, nonoccluded, max_disp): a Scene assembled from arrays.
py::dict EvaluateArrays(const py::object& estimate, const py::object& ground_truth, const std::string& kind_name,
                        const py::object& nonoccluded, std::optional<int> max_disp, float png_scale) {
  py::object keep_estimate, keep_gt, keep_mask;
  const DisparityMap estimate_map = DisparityFromObject(estimate, "estimate", &keep_estimate);
  datasets::Scene scene;
  scene.ref.kind = KindFromName(kind_name);
  scene.ref.dataset = datasets::DatasetKindName(scene.ref.kind);
  scene.ref.name = "evaluate";
  scene.ground_truth = DisparityFromObject(ground_truth, "ground truth", &keep_gt, png_scale);
  CheckSameSize(estimate_map.values, scene.ground_truth.values, "ground truth");
  const cv::Mat mask = MaskFromObject(nonoccluded, "nonoccluded", &keep_mask);
  CheckSameSize(estimate_map.values, mask, "nonoccluded mask");
  if (!mask.empty()) scene.nonoccluded = mask != 0;
  if (max_disp) {
    scene.max_disparity = *max_disp;
  } else {
    double largest = 0.0;
    cv::Mat valid = scene.ground_truth.values == scene.ground_truth.values;  // NaN != NaN
    cv::minMaxLoc(scene.ground_truth.values, nullptr, &largest, nullptr, nullptr, valid);
    scene.max_disparity = static_cast<int>(std::ceil(largest)) + 1;
  }
  scene.semantics = datasets::SemanticsOf(scene.ref.kind);
  return Columns(eval::ScoreScene(scene, estimate_map));
}

py::dict EvaluateScene(const py::object& estimate, const datasets::Scene& scene) {
  py::object keep;
  const DisparityMap estimate_map = DisparityFromObject(estimate, "estimate", &keep);
  CheckSameSize(scene.left.pixels, estimate_map.values, "estimate");
  return Columns(eval::ScoreScene(scene, estimate_map));
}

py::object OptionalArray(const cv::Mat& mat) {
  if (mat.empty()) return py::none();
  return ArrayFromMat(mat);
}

}  // namespace
}  // namespace stereo::python

PYBIND11_MODULE(_stereo, m) {
  using namespace stereo;
  using namespace stereo::python;
  m.doc() = "C++ core of the stereo package (see stereo.__doc__)";
  m.attr("__version__") = STEREO_VERSION;
  RegisterExceptions(m);

  py::class_<PyPipeline>(m, "Pipeline")
      .def(py::init<const std::string&>(), py::arg("spec") = "")
      .def("run", &PyPipeline::Run, py::arg("left"), py::arg("right"), py::arg("max_disp") = py::none(),
           py::arg("min_disp") = py::none(), py::arg("weights") = py::none(), py::arg("threads") = py::none(),
           py::arg("max_memory") = py::none())
      .def_property_readonly("spec", [](const PyPipeline& p) { return p.spec().ToString(); })
      .def_property_readonly("name", [](const PyPipeline& p) { return p.spec().name; })
      .def_property_readonly("spec_min_disp", [](const PyPipeline& p) { return p.spec().min_disparity; })
      .def_property_readonly("spec_max_disp", [](const PyPipeline& p) { return p.spec().max_disparity; })
      .def_property_readonly("timings", [](const PyPipeline& p) { return Timings(p.report()); })
      .def_property_readonly("last_range", [](const PyPipeline& p) {
        return py::make_tuple(p.report().min_disparity, p.report().max_disparity);
      })
      .def_property_readonly("converted_to_gray", [](const PyPipeline& p) { return p.report().converted_to_gray; });

  m.def("stages", &Stages);
  m.def("presets", &Presets);
  m.def("default_preset", [] { return DefaultPresetName(); });
  m.def("read_disparity",
        [](const py::object& path, float png_scale) {
          py::object keep;
          return ArrayFromMat(DisparityFromObject(path, "path", &keep, png_scale).values);
        },
        py::arg("path"), py::arg("png_scale") = 0.0f);
  m.def("write_disparity",
        [](const std::string& path, const py::object& disparity) {
          py::object keep;
          const DisparityMap map = DisparityFromObject(disparity, "disparity", &keep);
          py::gil_scoped_release release;
          io::WriteDisparity(path, map);
        },
        py::arg("path"), py::arg("disparity"));
  m.def("colorize",
        [](const py::object& disparity, float min_disp, float max_disp) {
          py::object keep;
          const DisparityMap map = DisparityFromObject(disparity, "disparity", &keep);
          return ArrayFromMat(io::ColorizeDisparity(map, min_disp, max_disp));
        },
        py::arg("disparity"), py::arg("min_disp") = 0.0f, py::arg("max_disp") = 0.0f);
  m.def("evaluate_arrays", &EvaluateArrays, py::arg("estimate"), py::arg("gt"), py::arg("kind"),
        py::arg("nonoccluded") = py::none(), py::arg("max_disp") = py::none(), py::arg("png_scale") = 0.0f);
  m.def("evaluate_scene", &EvaluateScene, py::arg("estimate"), py::arg("scene"));

  py::class_<datasets::SceneRef>(m, "SceneRef")
      .def_readonly("name", &datasets::SceneRef::name)
      .def_readonly("dataset", &datasets::SceneRef::dataset)
      .def_readonly("left_path", &datasets::SceneRef::left)
      .def_readonly("right_path", &datasets::SceneRef::right)
      .def_readonly("ground_truth_path", &datasets::SceneRef::ground_truth)
      .def_readonly("min_disp", &datasets::SceneRef::min_disparity)
      .def_readonly("max_disp", &datasets::SceneRef::max_disparity)
      .def("load",
           [](const datasets::SceneRef& ref) {
             py::gil_scoped_release release;
             return datasets::LoadScene(ref);
           })
      .def("__repr__", [](const datasets::SceneRef& r) { return "<stereo.SceneRef " + r.name + ">"; });
  py::class_<datasets::Scene>(m, "Scene")
      .def_property_readonly("name", [](const datasets::Scene& s) { return s.ref.name; })
      .def_property_readonly("dataset", [](const datasets::Scene& s) { return s.ref.dataset; })
      .def_property_readonly("kind", [](const datasets::Scene& s) { return datasets::DatasetKindName(s.ref.kind); })
      .def_property_readonly("left", [](const datasets::Scene& s) { return ArrayFromMat(s.left.pixels); })
      .def_property_readonly("right", [](const datasets::Scene& s) { return ArrayFromMat(s.right.pixels); })
      .def_property_readonly("ground_truth",
                             [](const datasets::Scene& s) { return OptionalArray(s.ground_truth.values); })
      .def_property_readonly("nonoccluded", [](const datasets::Scene& s) { return OptionalArray(s.nonoccluded); })
      .def_readonly("min_disp", &datasets::Scene::min_disparity)
      .def_readonly("max_disp", &datasets::Scene::max_disparity)
      .def("__repr__", [](const datasets::Scene& s) {
        return "<stereo.Scene " + s.ref.name + " " + std::to_string(s.left.width()) + "x" +
               std::to_string(s.left.height()) + " [" + std::to_string(s.min_disparity) + ", " +
               std::to_string(s.max_disparity) + ")>";
      });
  m.def("discover",
        [](const std::string& root, int kitti_max_disp, int eth3d_max_disp, int sceneflow_max_disp) {
          datasets::DiscoverOptions options;
          options.kitti_max_disparity = kitti_max_disp;
          options.eth3d_max_disparity = eth3d_max_disp;
          options.sceneflow_max_disparity = sceneflow_max_disp;
          return datasets::DiscoverScenes(root, options);
        },
        py::arg("root"), py::arg("kitti_max_disp") = 192, py::arg("eth3d_max_disp") = 64,
        py::arg("sceneflow_max_disp") = 192);
}
