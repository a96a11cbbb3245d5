// Layout detectors used by DiscoverScenes (discover.cc), one file per benchmark family.
//
// A detector looks at one folder. It appends the scenes it finds there and returns true when
// the folder belongs to its layout (a scene folder, a KITTI split folder, a SceneFlow frames
// folder), so that the walker does not descend into it. It throws FormatError when a folder is
// clearly meant as its layout but lacks a required file. Only small text files (calib.txt,
// info.txt, drange.txt) and PNG headers are read.
#pragma once

#include <string>
#include <vector>

#include "fs_util.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets::internal {

using Detector = bool (*)(const fs::path& dir, const DiscoverOptions& options,
                          std::vector<SceneRef>* scenes);

bool DetectMiddlebury2014(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes);  // + ETH3D
bool DetectMiddlebury2005(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes);
bool DetectMiddlebury2001(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes);  // + 2003
bool DetectKitti(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes);
bool DetectSceneFlow(const fs::path& dir, const DiscoverOptions& options, std::vector<SceneRef>* scenes);

// One line per layout, for the "no recognisable scene" message.
std::vector<std::string> LayoutDescriptions();

// A SceneRef with kind, dataset (DatasetKindName unless given), semantics-independent defaults
// and name "<dataset>/<tail>".
SceneRef MakeRef(DatasetKind kind, const std::string& tail, const std::string& dataset = "");

// Throws FormatError: `dir` looks like `layout` but `missing` is not there.
[[noreturn]] void ThrowMissing(const fs::path& dir, const std::string& layout, const fs::path& missing);

}  // namespace stereo::datasets::internal
