// Runs the built `stereo` binary without a shell, so a crash shows up as a signal, not as a
// shell exit code.
#pragma once

#include <string>
#include <vector>

namespace stereo::reliability {

struct CliResult {
  bool signaled = false;  // killed by a signal (a crash: SIGSEGV, SIGABRT, ...)
  int signal = 0;
  int exit_code = -1;
  std::string out, err;
};

// Runs STEREO_CLI_PATH with `args` in working directory `dir`.
CliResult RunCli(const std::vector<std::string>& args, const std::string& dir);

// Every path under `dir` (recursive, relative), sorted.
std::vector<std::string> ListTree(const std::string& dir);

// A fresh folder under /tmp, removed by the destructor.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

}  // namespace stereo::reliability
