/// @file
/// @brief A minimal persistent thread pool for the core (which may use the standard library
/// only; engines can instead run Simplifier single-threaded from their own job system).
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace probeplace {

/// Runs for_each(begin..end) jobs on `threads` workers (the caller is one of them). Each job
/// gets its index and the worker number in [0, threads), so that callers keep per-worker
/// scratch. Results must depend on the job index alone for determinism.
///
/// run_owned() gives each worker a range of its own to take jobs from first, then lets it take
/// the jobs left in the others' ranges, so a caller can send related jobs to the same worker
/// (its caches) without losing the dynamic balance.
///
/// A job (or prologue) that throws, on any worker, stops the batch: the jobs not yet started are
/// skipped, and run() rethrows the first exception on the caller once every worker has stopped
/// (an exception leaving a worker thread would end the process, e.g. std::bad_alloc at 10^6
/// probes, and one leaving the caller early would leave the workers running its jobs). The pool
/// stays usable.
///
/// The simplifier calls run() once per removal with a dozen jobs of ~10 us each, so waking
/// workers through a condition variable (tens of microseconds on a VM) would eat the gain:
/// idle workers first spin on the generation counter for kSpinTime and only then sleep, and
/// the caller spins for the last jobs to finish. The spin window outlasts one long trial of the
/// caller's, so that a worker does not fall asleep between two batches of one run.
class ThreadPool {
public:
    explicit ThreadPool(unsigned threads = 1) : threads_(std::max(1u, threads)), ranges_(threads_) {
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
        for (unsigned w = 0; w < threads_; ++w) {  // one shared range
            ranges_[w].next.store(w == 0 ? 0 : count, std::memory_order_relaxed);
            ranges_[w].end = count;
        }
        start(job);
    }

    /// Like run(), over count = bounds[size()] jobs: worker w first takes the jobs of
    /// [bounds[w], bounds[w + 1]) in order, then those left in the other ranges. prologue
    /// (optional) is called once by every worker, w, before it takes any job (even when
    /// there are fewer jobs than workers).
    void run_owned(const std::size_t* bounds, const std::function<void(std::size_t, unsigned)>& job,
                   const std::function<void(unsigned)>* prologue = nullptr) {
        const std::size_t count = bounds[threads_];
        if (threads_ == 1 || (count < 2 && !prologue)) {
            if (prologue) (*prologue)(0);
            for (std::size_t i = 0; i < count; ++i) job(i, 0);
            return;
        }
        for (unsigned w = 0; w < threads_; ++w) {
            ranges_[w].next.store(bounds[w], std::memory_order_relaxed);
            ranges_[w].end = bounds[w + 1];
        }
        prologue_ = prologue;
        start(job);
    }

private:
    static constexpr unsigned kSpin = 1u << 15;  // the caller's polls before it yields
    static constexpr std::chrono::microseconds kSpinTime{250};

    void start(const std::function<void(std::size_t, unsigned)>& job) {
        job_ = &job;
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
        prologue_ = nullptr;
        if (error_) {
            const std::exception_ptr e = error_;
            error_ = nullptr;
            std::rethrow_exception(e);
        }
    }

    void work(unsigned worker) {
        try {
            if (prologue_) (*prologue_)(worker);
            for (unsigned k = 0; k < threads_; ++k) {  // its own range first, then the others'
                Range& r = ranges_[(worker + k) % threads_];
                while (r.next.load(std::memory_order_relaxed) < r.end) {
                    const std::size_t i = r.next.fetch_add(1, std::memory_order_relaxed);
                    if (i >= r.end) break;
                    (*job_)(i, worker);
                }
            }
        } catch (...) {
            {
                std::lock_guard<std::mutex> lock(error_mutex_);
                if (!error_) error_ = std::current_exception();
            }
            for (Range& r : ranges_) r.next.store(r.end, std::memory_order_relaxed);  // skip the rest
        }
    }
    void loop(unsigned worker) {
        std::size_t seen = 0;
        for (;;) {
            std::size_t now = generation_.load(std::memory_order_acquire);
            if (now == seen) {
                const auto deadline = std::chrono::steady_clock::now() + kSpinTime;
                for (unsigned spins = 1; now == seen && !stop_.load(std::memory_order_relaxed); ++spins) {
                    if (spins % 256 == 0 && std::chrono::steady_clock::now() > deadline) break;
                    now = generation_.load(std::memory_order_acquire);
                }
            }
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
    /// A worker's range of jobs; its own cache line, as its owner claims from it constantly.
    struct alignas(64) Range {
        std::atomic<std::size_t> next{0};
        std::size_t end = 0;
    };
    std::vector<Range> ranges_;
    const std::function<void(std::size_t, unsigned)>* job_ = nullptr;
    const std::function<void(unsigned)>* prologue_ = nullptr;
    std::mutex error_mutex_;
    std::exception_ptr error_;  // the batch's first exception (read by the caller after busy_ is 0)
    std::atomic<std::size_t> generation_{0};
    std::atomic<unsigned> busy_{0};
    std::atomic<bool> stop_{false};
};

}  // namespace probeplace
