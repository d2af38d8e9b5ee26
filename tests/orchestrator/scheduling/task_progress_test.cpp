// A runner's progress file: what is written is read back, a newline in a value cannot start a new
// entry, and a reader never sees a half-written file (the writer renames a whole one into place).
#include "orchestrator/scheduling/task_progress.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/orchestrator/store/store_fixtures.h"

namespace triax {
namespace {

using namespace triax::test;  // NOLINT: the scratch folder

TEST(TaskProgress, ReadsBackWhatWasWritten) {
  const ScratchFolder folder;
  const fs::path path = folder.file("cases-001.progress");
  EXPECT_FALSE(read_task_progress(path));
  TaskProgress written{
      "cases-001",          "running", "node7",     4242, "12_1", 5, 2, 1, "[loose-p300-G20 shear εa 0.031/0.12]",
      "line one\nline=two", 1.7e9,     1.7e9 + 12.5};
  write_task_progress(path, written);
  const std::optional<TaskProgress> read = read_task_progress(path);
  ASSERT_TRUE(read);
  EXPECT_EQ(read->task, "cases-001");
  EXPECT_EQ(read->state, "running");
  EXPECT_EQ(read->host, "node7");
  EXPECT_EQ(read->pid, 4242);
  EXPECT_EQ(read->job_id, "12_1");
  EXPECT_EQ(read->nodes, 5);
  EXPECT_EQ(read->done, 2);
  EXPECT_EQ(read->failed, 1);
  EXPECT_EQ(read->running, written.running);
  EXPECT_EQ(read->message, "line one line=two");
  EXPECT_DOUBLE_EQ(read->updated_unix - read->started_unix, 12.5);
  // Only the file itself is left: the temporary one was renamed.
  int files = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(path.parent_path())) ++files;
  EXPECT_EQ(files, 1);
}

}  // namespace
}  // namespace triax
