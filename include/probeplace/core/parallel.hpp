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
class ThreadPool {
public:
    explicit ThreadPool(unsigned threads = 1) : threads_(std::max(1u, threads)) {
        for (unsigned w = 1; w < threads_; ++w) workers_.emplace_back([this, w] { loop(w); });
    }
    ~ThreadPool() {
        {
            std::lock_guard<std::mutex> lock(mutex_);
            stop_ = true;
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
        {
            std::lock_guard<std::mutex> lock(mutex_);
            job_ = &job;
            count_ = count;
            next_.store(0);
            busy_ = threads_ - 1;
            ++generation_;
        }
        wake_.notify_all();
        work(0);
        std::unique_lock<std::mutex> lock(mutex_);
        done_.wait(lock, [this] { return busy_ == 0; });
        job_ = nullptr;
    }

private:
    void work(unsigned worker) {
        for (;;) {
            const std::size_t i = next_.fetch_add(1);
            if (i >= count_) break;
            (*job_)(i, worker);
        }
    }
    void loop(unsigned worker) {
        std::size_t seen = 0;
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(mutex_);
                wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
                if (stop_) return;
                seen = generation_;
            }
            work(worker);
            {
                std::lock_guard<std::mutex> lock(mutex_);
                --busy_;
            }
            done_.notify_one();
        }
    }

    unsigned threads_;
    std::vector<std::thread> workers_;
    std::mutex mutex_;
    std::condition_variable wake_, done_;
    const std::function<void(std::size_t, unsigned)>* job_ = nullptr;
    std::size_t count_ = 0;
    std::atomic<std::size_t> next_{0};
    unsigned busy_ = 0;
    std::size_t generation_ = 0;
    bool stop_ = false;
};

}  // namespace probeplace
