/// @file
/// @brief A minimal persistent thread pool for the core (which may use the standard library
/// only; engines can instead run Simplifier single-threaded from their own job system).
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace probeplace {

/// Runs for_each(begin..end) jobs on `threads` workers (the caller is one of them). Each job
/// gets its index and the worker number in [0, threads), so that callers keep per-worker
/// scratch. Results must depend on the job index alone for determinism.
///
/// The simplifier calls run() once per removal with a dozen jobs of ~15 us each, so waking
/// workers through a condition variable (tens of microseconds on a VM) would eat the gain:
/// idle workers first spin on the generation counter for about kSpin polls (~0.1 ms) and only
/// then sleep, and the caller spins for the last jobs to finish.
class ThreadPool {
public:
    explicit ThreadPool(unsigned threads = 1) : threads_(std::max(1u, threads)) {
        for (unsigned w = 1; w < threads_; ++w) workers_.emplace_back([this, w] { loop(w); });
    }
    ~ThreadPool() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            stop_.store(true);
        }
        wake_.notify_all();
        for (auto& t : workers_) t.join();
    }
    ThreadPool(const ThreadPool&) = delete;
    ThreadPool& operator=(const ThreadPool&) = delete;

    unsigned size() const { return threads_; }

    /// Calls job(i, worker) for i in [0, count). Blocks until all are done.
    void run(std::size_t count, const std::function<void(std::size_t, unsigned)>& job) {
        if (threads_ == 1 || count < 2) {
            for (std::size_t i = 0; i < count; ++i) job(i, 0);
            return;
        }
        job_ = &job;
        count_ = count;
        next_.store(0, std::memory_order_relaxed);
        busy_.store(threads_ - 1, std::memory_order_relaxed);
        {
            // Under the mutex, so that a worker about to sleep cannot miss the change.
            std::lock_guard<std::mutex> lock(mutex_);
            generation_.fetch_add(1, std::memory_order_release);
        }
        wake_.notify_all();
        work(0);
        for (unsigned spins = 0; busy_.load(std::memory_order_acquire) != 0; ++spins)
            if (spins > kSpin) std::this_thread::yield();
        job_ = nullptr;
    }

private:
    static constexpr unsigned kSpin = 1u << 15;

    void work(unsigned worker) {
        for (;;) {
            const std::size_t i = next_.fetch_add(1, std::memory_order_relaxed);
            if (i >= count_) break;
            (*job_)(i, worker);
        }
    }
    void loop(unsigned worker) {
        std::size_t seen = 0;
        for (;;) {
            std::size_t now = generation_.load(std::memory_order_acquire);
            for (unsigned spins = 0; now == seen && spins < kSpin && !stop_.load(std::memory_order_relaxed); ++spins)
                now = generation_.load(std::memory_order_acquire);
            if (now == seen) {
                std::unique_lock<std::mutex> lock(mutex_);
                wake_.wait(lock, [&] { return stop_.load() || generation_.load() != seen; });
                now = generation_.load(std::memory_order_acquire);
            }
            if (stop_.load()) return;
            seen = now;
            work(worker);
            busy_.fetch_sub(1, std::memory_order_acq_rel);
        }
    }

    unsigned threads_;
    std::vector<std::thread> workers_;
    std::mutex mutex_;
    std::condition_variable wake_;
    const std::function<void(std::size_t, unsigned)>* job_ = nullptr;
    std::size_t count_ = 0;
    std::atomic<std::size_t> next_{0}, generation_{0};
    std::atomic<unsigned> busy_{0};
    std::atomic<bool> stop_{false};
};

}  // namespace probeplace
