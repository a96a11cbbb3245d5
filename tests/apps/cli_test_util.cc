#include "cli_test_util.h"

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "stereo/core/io.h"

namespace stereo::cli_test {

RunResult RunStereo(const std::string& arguments, const std::string& dir) {
  const std::string err_file = dir + "/.stderr.txt";
  const std::string command =
      "cd '" + dir + "' && '" STEREO_CLI_PATH "' " + arguments + " 2>'" + err_file + "'";
  RunResult result;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n = 0;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) result.out.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.err = ReadText(err_file);
  std::remove(err_file.c_str());
  result.output = result.out + result.err;
  return result;
}

TempDir::TempDir() {
  char pattern[] = "/tmp/stereo_cli_test_XXXXXX";
  const char* made = mkdtemp(pattern);
  path_ = made == nullptr ? "/tmp" : made;
}

TempDir::~TempDir() {
  if (path_ != "/tmp") std::system(("rm -rf '" + path_ + "'").c_str());
}

bool Exists(const std::string& path) {
  struct stat info {};
  return stat(path.c_str(), &info) == 0;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

datasets::SyntheticPair WritePair(const std::string& dir, uint64_t seed, int width, int height) {
  datasets::SyntheticOptions options;
  options.width = width;
  options.height = height;
  options.seed = seed;
  options.max_disparity = 20.0f;
  datasets::SyntheticPair pair = datasets::MakeSyntheticPair(options);
  io::WriteImage(dir + "/left.png", pair.left.ToU8());
  io::WriteImage(dir + "/right.png", pair.right.ToU8());
  return pair;
}

datasets::SyntheticPair WriteMiddlebury2014Scene(const std::string& dir, uint64_t seed, int ndisp) {
  mkdir(dir.c_str(), 0777);
  datasets::SyntheticOptions options;
  options.seed = seed;
  options.max_disparity = 20.0f;
  datasets::SyntheticPair pair = datasets::MakeSyntheticPair(options);
  io::WriteImage(dir + "/im0.png", pair.left.ToU8());
  io::WriteImage(dir + "/im1.png", pair.right.ToU8());
  io::WriteDisparity(dir + "/disp0GT.pfm", pair.ground_truth);
  // mask0nocc.png: 255 = non-occluded, 128 = occluded (Middlebury 2014 encoding).
  cv::Mat mask(pair.nonoccluded.size(), CV_8UC1, cv::Scalar(128));
  mask.setTo(255, pair.nonoccluded == 255);
  io::WriteImage(dir + "/mask0nocc.png", mask);
  std::ostringstream calib;
  calib << "cam0=[100 0 65; 0 100 48; 0 0 1]\ncam1=[100 0 65; 0 100 48; 0 0 1]\ndoffs=0\nbaseline=100\n"
        << "width=" << pair.left.width() << "\nheight=" << pair.left.height() << "\nndisp=" << ndisp
        << "\nisint=0\nvmin=1\nvmax=" << ndisp - 1 << "\n";
  WriteText(dir + "/calib.txt", calib.str());
  return pair;
}

}  // namespace stereo::cli_test
