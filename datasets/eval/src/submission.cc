// Benchmark submission layouts for `stereo eval --out`.
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include <sys/stat.h>

#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/eval/eval.h"

namespace stereo::eval {
namespace {

void MakeDirectories(const std::string& path) {
  for (size_t slash = path.find('/', 1);; slash = path.find('/', slash + 1)) {
    const std::string prefix = slash == std::string::npos ? path : path.substr(0, slash);
    if (!prefix.empty() && mkdir(prefix.c_str(), 0777) != 0 && errno != EEXIST) {
      throw IoError("cannot create directory '" + prefix + "': " + std::strerror(errno));
    }
    if (slash == std::string::npos) break;
  }
}

std::string Parent(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? "." : path.substr(0, slash);
}

// "middlebury2014/trainingQ/Motorcycle" -> "trainingQ/Motorcycle"; "#2" suffixes become "_2".
std::string WithoutDataset(const std::string& name) {
  const size_t slash = name.find('/');
  std::string rest = slash == std::string::npos ? name : name.substr(slash + 1);
  for (char& c : rest) if (c == '#') c = '_';
  return rest;
}

std::string LastComponent(const std::string& name) {
  const size_t slash = name.find_last_of('/');
  return slash == std::string::npos ? name : name.substr(slash + 1);
}

std::string Seconds(double seconds) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.6f", seconds);
  return buffer;
}

}  // namespace

std::string SafeLabel(const std::string& label) {
  std::string out;
  for (char c : label) {
    const bool ok = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
    if (ok) out += c;
    else if (out.empty() || out.back() != '_') out += '_';
  }
  while (!out.empty() && (out.back() == '_' || out.back() == '.')) out.pop_back();
  while (!out.empty() && out.front() == '.') out.erase(0, 1);
  if (out.size() > 64) out.resize(64);
  return out.empty() ? "pipeline" : out;
}

std::string WriteSubmission(const std::string& out_dir, const std::string& pipeline,
                            const datasets::SceneRef& scene, const DisparityMap& estimate, double seconds) {
  using datasets::DatasetKind;
  const std::string label = SafeLabel(pipeline);
  const std::string root = out_dir + "/" + label;
  std::string path;
  switch (scene.kind) {
    case DatasetKind::kKitti2012:
    case DatasetKind::kKitti2015: {
      path = root + (scene.kind == DatasetKind::kKitti2012 ? "/kitti2012" : "") + "/disp_0/" +
             LastComponent(scene.name) + ".png";
      DisparityMap storable;
      storable.values = estimate.values.clone();
      // A KITTI PNG holds [0, 256): anything else is submitted as "no estimate".
      storable.values.forEach<float>([](float& d, const int*) {
        if (!(d >= 0.0f && d < 255.99f)) d = DisparityMap::kInvalid;
      });
      MakeDirectories(Parent(path));
      io::WriteKittiDisparity(path, storable);
      break;
    }
    case DatasetKind::kEth3d: {
      const std::string base = root + "/low_res_two_view/" + LastComponent(scene.name);
      path = base + ".pfm";
      MakeDirectories(Parent(path));
      io::WriteDisparity(path, estimate);
      io::WriteFileAtomic(base + ".txt", "runtime " + Seconds(seconds) + "\n");
      break;
    }
    case DatasetKind::kSceneFlow: {
      path = root + "/sceneflow/" + WithoutDataset(scene.name) + ".pfm";
      MakeDirectories(Parent(path));
      io::WriteDisparity(path, estimate);
      break;
    }
    default: {
      const std::string dir = root + "/" + WithoutDataset(scene.name);
      path = dir + "/disp0" + label + ".pfm";
      MakeDirectories(dir);
      io::WriteDisparity(path, estimate);
      io::WriteFileAtomic(dir + "/time" + label + ".txt", Seconds(seconds) + "\n");
      break;
    }
  }
  return path;
}

}  // namespace stereo::eval
