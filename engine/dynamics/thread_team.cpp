#include "engine/dynamics/thread_team.h"

#include <algorithm>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace triax {
namespace {

/// How long a waiting thread spins before it blocks: much longer than the gaps between the
/// phases of consecutive steps (a few µs; tens with a servo's work between step() calls), short
/// against what a scene does without its team (output, other scenes on the machine).
constexpr std::chrono::microseconds kSpinBeforeBlocking{200};
/// How long the caller, done with its own task, waits for the members to finish theirs before it
/// takes the tasks they have not started: a spinning member starts within ~1 µs of the post.
constexpr std::chrono::microseconds kGraceBeforeTaking{10};

inline void pause() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#else
  std::this_thread::yield();
#endif
}

/// Spins until done() or for `spin` (the clock read every few pauses: it costs more than one);
/// returns done().
template <class Done>
bool spin_until(const Done& done, std::chrono::microseconds spin) {
  if (spin.count() == 0) return done();
  constexpr int kPausesPerClockRead = 64;
  const auto deadline = std::chrono::steady_clock::now() + spin;
  for (;;) {
    for (int k = 0; k < kPausesPerClockRead; ++k) {
      if (done()) return true;
      pause();
    }
    if (std::chrono::steady_clock::now() >= deadline) return done();
  }
}

}  // namespace

ThreadTeam::ThreadTeam(int members)
    : slots_(std::make_unique<Slot[]>(static_cast<std::size_t>(std::max(1, members)))),
      errors_(static_cast<std::size_t>(std::max(1, members))),
      // More members than cores: a spinning member would hold the core another one needs.
      spin_(static_cast<unsigned>(members) <= std::max(1u, std::thread::hardware_concurrency())
                ? kSpinBeforeBlocking
                : std::chrono::microseconds{0}) {
  if (members < 1) throw std::invalid_argument("a thread team needs at least one member");
  threads_.reserve(static_cast<std::size_t>(members - 1));
  for (int member = 1; member < members; ++member) threads_.emplace_back([this, member] { serve(member); });
}

ThreadTeam::~ThreadTeam() {
  for (int member = 1; member < members(); ++member) {
    slots_[member].state.store(state_of(0, kStop));
    slots_[member].state.notify_one();
  }
  for (std::thread& thread : threads_) thread.join();
}

void ThreadTeam::run_ranges(std::size_t n, std::size_t grain, RangeCall call, const void* body) {
  const std::size_t ranges = range_count(n, grain);
  const int tasks = static_cast<int>(std::min<std::size_t>(ranges, static_cast<std::size_t>(members())));
  run(tasks, [&](int t) {
    const std::size_t first = ranges * static_cast<std::size_t>(t) / static_cast<std::size_t>(tasks);
    const std::size_t last = ranges * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(tasks);
    for (std::size_t k = first; k < last; ++k) call(body, k * grain, std::min(n, (k + 1) * grain));
  });
}

void ThreadTeam::run_task(Invoke invoke, const void* job, int t) {
  try {
    invoke(job, t);
  } catch (...) {
    errors_[static_cast<std::size_t>(t)] = std::current_exception();
  }
}

void ThreadTeam::start(int tasks, Invoke invoke, const void* job) {
  const std::uint32_t run = ++run_count_ & ((1u << 30) - 1);
  const std::uint32_t member_tasks = static_cast<std::uint32_t>(tasks - 1);
  std::fill(errors_.begin(), errors_.begin() + tasks, nullptr);
  done_.store(0, std::memory_order_relaxed);
  for (int t = 1; t < tasks; ++t) {
    Slot& slot = slots_[t];
    slot.invoke = invoke;
    slot.job = job;
    // Sequentially consistent with the member's flag: either it sees the post before it blocks,
    // or this sees it sleeping and wakes it.
    slot.state.store(state_of(run, kPosted));
    if (slot.sleeping.load()) slot.state.notify_one();
  }
  run_task(invoke, job, 0);
  const auto all_done = [&] { return done_.load(std::memory_order_acquire) == member_tasks; };
  if (!spin_until(all_done, kGraceBeforeTaking)) {
    for (int t = 1; t < tasks; ++t) {
      std::uint32_t posted = state_of(run, kPosted);
      if (slots_[t].state.compare_exchange_strong(posted, state_of(run, kClaimed))) {
        run_task(invoke, job, t);
        done_.fetch_add(1, std::memory_order_release);
      }
    }
    if (!spin_until(all_done, spin_)) {
      // Sequentially consistent with the members' count: either this sees the last one before it
      // blocks, or the member sees it sleeping and wakes it.
      caller_sleeping_.store(true);
      for (std::uint32_t done; (done = done_.load()) != member_tasks;) done_.wait(done);
      caller_sleeping_.store(false, std::memory_order_relaxed);
    }
  }
  for (int t = 0; t < tasks; ++t)
    if (errors_[static_cast<std::size_t>(t)]) std::rethrow_exception(errors_[static_cast<std::size_t>(t)]);
}

void ThreadTeam::serve(int member) {
  Slot& slot = slots_[member];
  std::uint32_t seen = state_of(0, kIdle);
  for (;;) {
    std::uint32_t state = seen;
    const auto changed = [&] { return (state = slot.state.load(std::memory_order_acquire)) != seen; };
    if (!spin_until(changed, spin_)) {
      slot.sleeping.store(true);
      while ((state = slot.state.load()) == seen) slot.state.wait(seen);
      slot.sleeping.store(false, std::memory_order_relaxed);
    }
    seen = state;
    if ((state & 3) == kStop) return;
    if ((state & 3) != kPosted) continue;  // taken by the caller
    // The claim: the caller may be taking the task at the same moment; one of the two wins.
    std::uint32_t posted = state;
    if (!slot.state.compare_exchange_strong(posted, state - kPosted + kClaimed)) continue;
    seen = state - kPosted + kClaimed;
    run_task(slot.invoke, slot.job, member);
    done_.fetch_add(1);
    if (caller_sleeping_.load()) done_.notify_one();
  }
}

}  // namespace triax
