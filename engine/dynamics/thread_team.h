#pragma once
// The threads of one scene (docs/performance.md, "Two threads"): the thread that drives the scene
// and members − 1 threads of the team's own, which run the phases of a step together, chunk t on
// member t, and the loops of a neighbour-list rebuild. A phase is short (~40 and ~15 µs on the
// reference scene on two threads); a thread woken from sleep for each one, as TBB's workers are
// on an idle host, costs a good part of that (a halted vCPU is woken through the hypervisor). So
// between runs the members spin on their slots, across steps and calls of Simulation::run() too,
// and block only after a bounded spin (an idle scene, a loaded machine). A task that its member
// has not started when the caller is done with its own runs on the caller: a member kept off its
// core by other work (or asleep, or one of more members than cores) delays a run by at most its
// task. Which thread runs which task, and which ranges make a loop, never changes a result.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <thread>
#include <vector>

#include "engine/core/parallel_ranges.h"

namespace triax {

class ThreadTeam final : public RangeSplitter {
 public:
  /// A team of `members` ≥ 1 threads, the caller of run() being member 0: one member starts no
  /// thread (run() calls the tasks on the caller).
  explicit ThreadTeam(int members);
  /// Joins the team's threads.
  ~ThreadTeam();
  ThreadTeam(const ThreadTeam&) = delete;
  ThreadTeam& operator=(const ThreadTeam&) = delete;

  [[nodiscard]] int members() const { return static_cast<int>(threads_.size()) + 1; }

  /// Runs task(t) for t in [0, tasks), tasks ≤ members(), at once: task t on member t, task 0 on
  /// the calling thread, a task that its member has not started by the time the caller is done
  /// with its own on the caller. Returns when all are done; if tasks threw, rethrows the
  /// exception of the lowest of them (after all are done), and the team stays usable. One thread
  /// at a time drives a team; a task does not start another run of its own team.
  template <class Task>
  void run(int tasks, const Task& task) {
    if (tasks <= 1 || threads_.empty()) {
      for (int t = 0; t < tasks; ++t) task(t);
      return;
    }
    start(
        tasks, [](const void* f, int t) { (*static_cast<const Task*>(f))(t); }, &task);
  }

 protected:
  /// Member m's share of the ranges: the m-th of members() contiguous runs of them, so that what a
  /// member writes sits in the cache of the core whose chunk reads it.
  void run_ranges(std::size_t n, std::size_t grain, RangeCall call, const void* body) override;

 private:
  using Invoke = void (*)(const void* job, int task);
  /// What the caller posts to member m for a run (one line, read by the member alone while it
  /// waits, so that a post costs one line transfer), and how the member and the caller agree on
  /// who runs the task.
  struct alignas(64) Slot {
    /// (run << 2) | phase, run counted modulo 2^30: the member waits for a new posted run.
    std::atomic<std::uint32_t> state{0};
    std::atomic<bool> sleeping{false};  ///< the member waits blocked on `state`
    Invoke invoke = nullptr;
    const void* job = nullptr;
  };
  enum Phase : std::uint32_t { kIdle = 0, kPosted = 1, kClaimed = 2, kStop = 3 };
  static std::uint32_t state_of(std::uint32_t run, Phase phase) { return (run << 2) | phase; }

  void start(int tasks, Invoke invoke, const void* job);
  /// Runs task t on the calling thread; a thrown exception is kept in errors_[t].
  void run_task(Invoke invoke, const void* job, int t);
  void serve(int member);

  std::vector<std::thread> threads_;        ///< members 1, 2, ...
  std::unique_ptr<Slot[]> slots_;           ///< per member (slot 0 unused)
  std::vector<std::exception_ptr> errors_;  ///< per task of the current run
  std::chrono::microseconds spin_;          ///< how long a waiting thread spins before it blocks
  std::uint32_t run_count_ = 0;             ///< runs started (the caller's alone)
  /// Member tasks of the current run done; the caller waits for it to reach their count.
  alignas(64) std::atomic<std::uint32_t> done_{0};
  std::atomic<bool> caller_sleeping_{false};
};

}  // namespace triax
