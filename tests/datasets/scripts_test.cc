// The download scripts: usage and argument errors, dry runs, and one full run of the SceneFlow
// script against a local file:// mirror (the real sites are not reachable from CI).
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "fixture_tree.h"
#include "stereo/datasets/dataset.h"

namespace stereo::datasets {
namespace {

using namespace stereo::datasets::testing;  // NOLINT

const std::string kScripts = STEREO_DATASETS_SCRIPTS_DIR;

struct Result {
  int code = -1;
  std::string output;  // stdout and stderr
};

Result Shell(const std::string& command, const fs::path& scratch) {
  const fs::path log = scratch / "log.txt";
  const int status = std::system((command + " >'" + log.string() + "' 2>&1 </dev/null").c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::ostringstream s;
  s << in.rdbuf();
  r.output = s.str();
  return r;
}

bool HasTool(const std::string& tool) {
  return std::system(("command -v " + tool + " >/dev/null 2>&1").c_str()) == 0;
}

std::string Script(const std::string& name) { return "bash '" + kScripts + "/" + name + "'"; }

const char* kAll[] = {"download_middlebury2014.sh", "download_kitti2015.sh", "download_kitti2012.sh",
                      "download_eth3d.sh", "download_sceneflow.sh"};

TEST(DownloadScripts, HelpAndArgumentErrors) {
  if (!HasTool("bash")) GTEST_SKIP() << "bash is not installed";
  TempDir scratch;
  for (const char* name : kAll) {
    const Result help = Shell(Script(name) + " --help", scratch.path());
    EXPECT_EQ(help.code, 0) << name;
    EXPECT_NE(help.output.find("Usage:"), std::string::npos) << name << help.output;
    EXPECT_NE(help.output.find("--dry-run"), std::string::npos) << name;
    const Result none = Shell(Script(name), scratch.path());
    EXPECT_EQ(none.code, 2) << name;
    EXPECT_NE(none.output.find("missing the target folder"), std::string::npos) << name << none.output;
    const Result bad = Shell(Script(name) + " --frobnicate /tmp/x", scratch.path());
    EXPECT_EQ(bad.code, 2) << name;
    EXPECT_NE(bad.output.find("unknown option '--frobnicate'"), std::string::npos) << name << bad.output;
    const Result two = Shell(Script(name) + " a b", scratch.path());
    EXPECT_EQ(two.code, 2) << name;
  }
  const Result size = Shell(Script("download_middlebury2014.sh") + " --size X t", scratch.path());
  EXPECT_EQ(size.code, 2);
  EXPECT_NE(size.output.find("--size must be Q, H or F"), std::string::npos) << size.output;
  const Result subset = Shell(Script("download_sceneflow.sh") + " --subset kitti t", scratch.path());
  EXPECT_EQ(subset.code, 2);
}

TEST(DownloadScripts, DryRunNamesOfficialUrlsAndTouchesNothing) {
  if (!HasTool("bash")) GTEST_SKIP() << "bash is not installed";
  TempDir scratch;
  const fs::path target = scratch.path() / "target";
  struct Case {
    std::string args, url;
  };
  const Case cases[] = {
      {Script("download_middlebury2014.sh") + " -n --size H",
       "https://vision.middlebury.edu/stereo/submit3/zip/MiddEval3-GT0-H.zip"},
      {Script("download_kitti2015.sh") + " -n --calib",
       "https://s3.eu-central-1.amazonaws.com/avg-kitti/data_scene_flow_calib.zip"},
      {Script("download_kitti2012.sh") + " -n", "https://s3.eu-central-1.amazonaws.com/avg-kitti/data_stereo_flow.zip"},
      {Script("download_eth3d.sh") + " -n", "https://www.eth3d.net/data/two_view_training_gt.7z"},
      {Script("download_sceneflow.sh") + " -n --subset monkaa --pass final",
       "/Monkaa/raw_data/monkaa__frames_finalpass.tar"},
  };
  for (const Case& c : cases) {
    const Result r = Shell("env -u STEREO_DOWNLOAD_MIRROR " + c.args + " '" + target.string() + "'", scratch.path());
    EXPECT_EQ(r.code, 0) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.url), std::string::npos) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find("dry run: nothing was downloaded"), std::string::npos) << r.output;
  }
  EXPECT_FALSE(fs::exists(target));
}

TEST(DownloadScripts, SceneFlowFromAFileMirrorIsDiscoverableAndChecksummed) {
  for (const char* tool : {"bash", "curl", "tar", "bzip2", "sha256sum"}) {
    if (!HasTool(tool)) GTEST_SKIP() << tool << " is not installed";
  }
  TempDir scratch;
  // The mirror holds the two official archives, built from a fixture tree.
  const fs::path tree = scratch.path() / "tree";
  WriteSceneFlowOfficial(tree, MakePair(41, 19, 3, 2, 12, 5));
  const fs::path mirror = scratch.path() / "mirror" / "FlyingThings3D";
  fs::create_directories(mirror / "raw_data");
  fs::create_directories(mirror / "derived_data");
  const std::string src = (tree / "FlyingThings3D").string();
  ASSERT_EQ(Shell("tar -cf '" + (mirror / "raw_data" / "flyingthings3d__frames_cleanpass.tar").string() + "' -C '" +
                    src + "' frames_cleanpass",
                scratch.path()).code, 0);
  ASSERT_EQ(Shell("tar -cjf '" + (mirror / "derived_data" / "flyingthings3d__disparity.tar.bz2").string() + "' -C '" +
                    src + "' disparity",
                scratch.path()).code, 0);

  const fs::path target = scratch.path() / "data";
  const std::string env = "STEREO_DOWNLOAD_MIRROR='file://" + (scratch.path() / "mirror").string() + "' ";
  const Result r = Shell(env + Script("download_sceneflow.sh") + " --accept-license '" + target.string() + "'",
                       scratch.path());
  ASSERT_EQ(r.code, 0) << r.output;
  const auto refs = DiscoverScenes(target.string());
  ASSERT_EQ(refs.size(), 1u);
  EXPECT_EQ(refs[0].name, "sceneflow/frames_cleanpass/TRAIN/A/0000/0006");
  EXPECT_FALSE(refs[0].ground_truth.empty());
  EXPECT_FALSE(fs::exists(target / ".archives" / "flyingthings3d__frames_cleanpass.tar"));  // removed
  ASSERT_TRUE(fs::exists(target / "SHA256SUMS"));

  // A second run verifies against the recorded sums; a changed archive is caught.
  const std::string sums = (target / "SHA256SUMS").string();
  const Result again = Shell(env + Script("download_sceneflow.sh") + " --accept-license --checksums '" + sums + "' '" +
                               target.string() + "'",
                           scratch.path());
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("checksum ok: flyingthings3d__disparity.tar.bz2"), std::string::npos) << again.output;
  std::ofstream(mirror / "raw_data" / "flyingthings3d__frames_cleanpass.tar", std::ios::app) << "tampered";
  const Result bad = Shell(env + Script("download_sceneflow.sh") + " --accept-license --checksums '" + sums + "' '" +
                             target.string() + "'",
                         scratch.path());
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.output.find("checksum mismatch"), std::string::npos) << bad.output;

  // Without --accept-license and no terminal, the terms are refused.
  const Result refused = Shell(env + Script("download_sceneflow.sh") + " '" + (scratch.path() / "other").string() + "'",
                             scratch.path());
  EXPECT_EQ(refused.code, 1);
  EXPECT_NE(refused.output.find("terms not accepted"), std::string::npos) << refused.output;
}

}  // namespace
}  // namespace stereo::datasets
