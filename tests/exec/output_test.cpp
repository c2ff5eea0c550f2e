// Durable output (exec/output.h): the content is synced while it is still the temporary file, the
// rename follows, and the directory is synced after it, so a result a command has reported
// survives a power cut; a commit that fails leaves neither the target nor a temporary.
#include "exec/output.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tests/cli_run.h"

namespace pdamp {
namespace {

namespace fs = std::filesystem;

const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_output_test");
  return dir.path();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(dir)) v.push_back(e.path().filename().string());
  return v;
}

TEST(DurableOutput, TheFileIsSyncedBeforeTheRenameAndItsDirectoryAfter) {
  const fs::path dir = scratch() / "sync";
  fs::create_directories(dir);
  const std::string path = (dir / "result.csv").string(), content = "a,b\n1,2\n";
  for (const char* before : {"", "an older result\n"}) {
    if (*before) write_file(path, before);
    std::vector<std::string> steps;
    write_file_atomic(path, content, [&](std::string_view step, const std::string& p) {
      steps.emplace_back(step);
      if (step == "fsync") {
        EXPECT_NE(p, path) << "the temporary is synced, not the target";
        EXPECT_EQ(fs::path(p).parent_path(), dir)
            << "beside the target, so the rename stays on its file system";
        EXPECT_EQ(pdamp::testing::slurp_file(p), content) << "synced whole";
      }
      if (step == "fsync" || step == "rename") {
        // Until the rename the target is absent or the older file, never a part of the new one.
        if (*before)
          EXPECT_EQ(pdamp::testing::slurp_file(path), before);
        else
          EXPECT_FALSE(fs::exists(path));
      }
      if (step == "fsync-dir") {
        EXPECT_EQ(p, dir.string());
        EXPECT_EQ(pdamp::testing::slurp_file(path), content);
      }
    });
    EXPECT_EQ(steps, (std::vector<std::string>{"fsync", "rename", "fsync-dir"}));
    EXPECT_EQ(files_in(dir), std::vector<std::string>{"result.csv"}) << "no temporary left";
  }
}

TEST(DurableOutput, AFailedCommitLeavesNothing) {
  const fs::path dir = scratch() / "fail";
  fs::create_directories(dir);
  const std::string path = (dir / "out.txt").string();
  AtomicFile f(path);
  f.stream() << "half";
  fs::create_directories(path + "/x");  // the target became a folder with files: rename refuses
  EXPECT_THROW(f.commit(), std::runtime_error);
  fs::remove_all(path);
  EXPECT_TRUE(fs::is_empty(dir)) << "the temporary is removed";
}

}  // namespace
}  // namespace pdamp
