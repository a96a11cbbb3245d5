#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using AtomicWriteTest = testing::TempDirTest;

TEST_F(AtomicWriteTest, WritesThroughATemporaryNextToTheTarget) {
  std::string seen_tmp;
  AtomicWrite(Path("out.txt"), [&](const std::string& tmp) {
    seen_tmp = tmp;
    WriteRaw(tmp, "hello");
  });
  EXPECT_EQ(seen_tmp, Path("out.txt") + ".tmp." + std::to_string(::getpid()));
  EXPECT_EQ(ReadRaw(Path("out.txt")), "hello");
  EXPECT_EQ(Listing(), std::vector<std::string>{"out.txt"});
  WriteFileAtomic(Path("out.txt"), "replaced");  // replaces an existing file
  EXPECT_EQ(ReadRaw(Path("out.txt")), "replaced");
}

TEST_F(AtomicWriteTest, ThrowingWriterLeavesNoFileAndKeepsTheOldOne) {
  EXPECT_THROW(AtomicWrite(Path("new.txt"),
                           [&](const std::string& tmp) {
                             WriteRaw(tmp, "partial");
                             throw InvalidArgument("writer failed");
                           }),
               InvalidArgument);
  EXPECT_TRUE(Listing().empty());
  WriteFileAtomic(Path("old.txt"), "old");
  EXPECT_THROW(AtomicWrite(Path("old.txt"),
                           [&](const std::string& tmp) {
                             WriteRaw(tmp, "partial");
                             throw std::runtime_error("boom");
                           }),
               std::runtime_error);
  EXPECT_EQ(ReadRaw(Path("old.txt")), "old");
  EXPECT_EQ(Listing(), std::vector<std::string>{"old.txt"});
}

TEST_F(AtomicWriteTest, WriterThatCreatesNothingIsIoError) {
  EXPECT_THROW(AtomicWrite(Path("x.txt"), [](const std::string&) {}), IoError);
  EXPECT_TRUE(Listing().empty());
}

TEST_F(AtomicWriteTest, MissingOrReadOnlyDirectoryIsIoErrorNamingThePath) {
  try {
    WriteFileAtomic(Path("no/such/dir/out.txt"), "x");
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/dir/out.txt"), std::string::npos) << e.what();
  }
  WriteRaw(Path("file"), "x");
  EXPECT_THROW(WriteFileAtomic(Path("file/out.txt"), "x"), IoError);  // parent is a file
  EXPECT_THROW(WriteFileAtomic(dir_.string(), "x"), IoError);         // target is a directory
}

TEST_F(AtomicWriteTest, ReadOnlyDirectoryIsIoError) {
  if (::geteuid() == 0) GTEST_SKIP() << "root writes everywhere";
  std::filesystem::create_directory(dir_ / "ro");
  ASSERT_EQ(::chmod((dir_ / "ro").c_str(), 0555), 0);
  EXPECT_THROW(WriteFileAtomic(Path("ro/out.txt"), "x"), IoError);
  ::chmod((dir_ / "ro").c_str(), 0755);
}

}  // namespace
}  // namespace stereo::io
