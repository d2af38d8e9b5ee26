#pragma once
// A run cut short and resumed from its checkpoint, for the tests that compare it bit for bit with
// the uninterrupted run.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "engine/protocol/triaxial_run.h"

namespace triax::test_support {

/// A file name of this test process in the temporary folder.
inline std::filesystem::path scratch(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("triax-test-" + std::to_string(::getpid()) + "-" + name);
}

struct Resumed {
  CaseSummary summary;
  std::vector<SeriesRow> rows;     ///< the resumed run's rows, the first copy of each step kept
  std::int64_t resumed_from = -1;  ///< the step of the checkpoint it resumed from
};

/// Runs `d` with `options`, a checkpoint every `checkpoint_interval` steps (0: at stage ends) at
/// `checkpoint`, cuts it at the first recorded row where `cut_at(row)` holds, then resumes it from
/// the checkpoint, which it removes. The resumed run records again the rows after its checkpoint;
/// `rows` keeps the first copy of each step, so that it lines up with the uninterrupted run's.
inline Resumed cut_and_resume(const CaseDescription& d, const RunOptions& options,
                              const std::filesystem::path& checkpoint, std::int64_t checkpoint_interval,
                              const std::function<bool(const SeriesRow&)>& cut_at) {
  struct Interrupt {};
  std::filesystem::remove(checkpoint);
  RunOptions cut = options;
  cut.checkpoint_path = checkpoint;
  cut.checkpoint_interval = checkpoint_interval;
  cut.hooks.record = [&](const SeriesRow& row) {
    if (cut_at(row)) throw Interrupt{};
  };
  EXPECT_THROW(run_triaxial_test(d, cut), Interrupt);
  EXPECT_TRUE(std::filesystem::exists(checkpoint));
  RunOptions resume = options;
  resume.checkpoint_path = checkpoint;
  resume.checkpoint_interval = checkpoint_interval;
  Resumed out;
  resume.resumed = [&](std::int64_t step, std::size_t) { out.resumed_from = step; };
  std::vector<SeriesRow> rows;
  out.summary = run_triaxial_test(d, resume, &rows);
  std::filesystem::remove(checkpoint);
  for (const SeriesRow& r : rows)
    if (out.rows.empty() || r.step > out.rows.back().step || r.stage != out.rows.back().stage) out.rows.push_back(r);
  return out;
}

}  // namespace triax::test_support
