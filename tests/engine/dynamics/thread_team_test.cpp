// The scene's thread team (engine/dynamics/thread_team.h): the tasks of a run go once each to the
// members, at the same time, task 0 on the caller; an exception of any task reaches the caller and
// leaves the team usable; the ranges of a loop cover it once, at their fixed bounds; members that
// have blocked between runs (a pause longer than their spin) wake for the next one; tasks whose
// members cannot start them (more members than cores) run once all the same.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstddef>
#include <mutex>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "engine/dynamics/thread_team.h"

namespace triax {
namespace {

/// Runs one task per member, each of which waits for all the others to arrive: the run returns
/// only if the members run them at once (the caller, in its own task, takes no other).
void expect_members_run_together(ThreadTeam& team) {
  std::atomic<int> arrived{0};
  std::vector<int> runs(static_cast<std::size_t>(team.members()), 0);
  std::vector<std::thread::id> ids(static_cast<std::size_t>(team.members()));
  team.run(team.members(), [&](int t) {
    ++runs[static_cast<std::size_t>(t)];
    ids[static_cast<std::size_t>(t)] = std::this_thread::get_id();
    arrived.fetch_add(1);
    while (arrived.load() < team.members()) std::this_thread::yield();
  });
  for (int t = 0; t < team.members(); ++t) EXPECT_EQ(runs[t], 1) << "task " << t;
  EXPECT_EQ(ids[0], std::this_thread::get_id()) << "task 0 runs on the caller";
  EXPECT_EQ(std::set<std::thread::id>(ids.begin(), ids.end()).size(), ids.size()) << "one thread per task";
}

TEST(ThreadTeam, EachTaskRunsOnceAndAllAtTheSameTime) {
  for (int members : {1, 2, 3}) {
    ThreadTeam team(members);
    EXPECT_EQ(team.members(), members);
    for (int run = 0; run < 200; ++run) expect_members_run_together(team);
  }
}

TEST(ThreadTeam, MembersThatBlockedBetweenRunsWakeForTheNext) {
  ThreadTeam team(2);
  for (int run = 0; run < 5; ++run) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // far beyond the members' spin
    expect_members_run_together(team);
  }
}

TEST(ThreadTeam, AnExceptionOfAnyTaskReachesTheCallerAndTheTeamGoesOn) {
  ThreadTeam team(3);
  for (int thrower : {0, 1, 2}) {
    std::atomic<int> finished{0};
    try {
      team.run(3, [&](int t) {
        if (t == thrower) throw std::runtime_error("task " + std::to_string(t));
        finished.fetch_add(1);
      });
      ADD_FAILURE() << "no exception from task " << thrower;
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "task " + std::to_string(thrower));
    }
    EXPECT_EQ(finished.load(), 2) << "the other tasks finished before the run returned";
    expect_members_run_together(team);
  }
  // Several throw: the lowest task's exception, the same whichever finishes first.
  try {
    team.run(3, [&](int t) {
      if (t == 2) throw std::runtime_error("task 2");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (t == 1) throw std::runtime_error("task 1");
    });
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "task 1");
  }
  expect_members_run_together(team);
}

TEST(ThreadTeam, EveryTaskRunsOnceWhenMembersCannotStartThem) {
  // Four times as many members as cores: most posts find their member off its core, and the
  // caller takes their tasks; a member and the caller may claim one at the same moment.
  ThreadTeam team(4 * static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
  std::vector<std::atomic<int>> runs(static_cast<std::size_t>(team.members()));
  constexpr int kRuns = 500;
  for (int run = 0; run < kRuns; ++run)
    team.run(team.members() - run % 3, [&](int t) { runs[static_cast<std::size_t>(t)].fetch_add(1); });
  for (int t = 0; t < team.members(); ++t) {
    int expected = 0;
    for (int run = 0; run < kRuns; ++run) expected += t < team.members() - run % 3;
    EXPECT_EQ(runs[static_cast<std::size_t>(t)].load(), expected) << "task " << t;
  }
}

TEST(ThreadTeam, RangesCoverTheLoopOnceAtTheirFixedBounds) {
  for (int members : {1, 2, 3}) {
    ThreadTeam team(members);
    for (const auto& [n, grain] : {std::pair<std::size_t, std::size_t>{0, 4}, {1, 4}, {1000, 7}, {1024, 256}}) {
      std::vector<int> visits(n, 0);
      std::mutex mutex;
      std::vector<std::pair<std::size_t, std::size_t>> ranges;
      team.for_ranges(n, grain, [&](std::size_t begin, std::size_t end) {
        for (std::size_t i = begin; i < end; ++i) ++visits[i];
        const std::lock_guard<std::mutex> lock(mutex);
        ranges.emplace_back(begin, end);
      });
      EXPECT_EQ(std::vector<int>(n, 1), visits) << n << " elements in ranges of " << grain;
      EXPECT_EQ(ranges.size(), RangeSplitter::range_count(n, grain));
      for (const auto& [begin, end] : ranges) {
        EXPECT_EQ(begin % grain, 0u);
        EXPECT_EQ(end, std::min(n, begin + grain));
      }
    }
  }
}

TEST(ThreadTeam, MoreMembersThanCoresStillRunTogether) {
  ThreadTeam team(static_cast<int>(std::thread::hardware_concurrency()) + 2);
  for (int run = 0; run < 20; ++run) expect_members_run_together(team);
}

}  // namespace
}  // namespace triax
