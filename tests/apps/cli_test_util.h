// Helpers for the CLI tests: run the built binary, make temp folders and tiny scenes.
#pragma once

#include <string>

#include "stereo/datasets/synthetic.h"

namespace stereo::cli_test {

struct RunResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
  std::string out, err;
};

// Runs `stereo <arguments>` (arguments are passed to the shell as written) in `dir`.
RunResult RunStereo(const std::string& arguments, const std::string& dir);

// A fresh temp folder, removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

bool Exists(const std::string& path);
std::string ReadText(const std::string& path);
void WriteText(const std::string& path, const std::string& text);

// Writes a synthetic pair as `<dir>/left.png` and `<dir>/right.png` and returns it.
datasets::SyntheticPair WritePair(const std::string& dir, uint64_t seed, int width = 131, int height = 97);

// A Middlebury-2014-layout scene: <dir>/im0.png im1.png disp0GT.pfm mask0nocc.png calib.txt
// (ndisp = `ndisp`).
datasets::SyntheticPair WriteMiddlebury2014Scene(const std::string& dir, uint64_t seed, int ndisp);

}  // namespace stereo::cli_test
