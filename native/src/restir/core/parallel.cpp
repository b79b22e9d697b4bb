// The persistent worker pool behind parallel_for (see parallel.h).
//
// One job at a time: pool_run() takes the pool with try_lock and reports "busy" otherwise, so a
// loop nested in a job or a second session's frame falls back to its own threads instead of
// waiting. Workers sleep on a condition variable between jobs. A forked child (Python's
// multiprocessing with the fork start method) inherits the pool's memory but none of its threads:
// the child handler forgets that pool (leaked, never joined) and the child starts a new one.
// The pool is never destroyed: at process exit its idle threads end with the process. Joining
// them in a static destructor could wait for a frame still running on a render thread of
// Blender's, or free the pool under it.
#include "restir/core/parallel.h"

#include <condition_variable>
#include <new>

#include <pthread.h>

namespace restir {

namespace {

class WorkerPool {
  public:
    ~WorkerPool() {
        {
            std::lock_guard<std::mutex> lock(m_mutex);
            m_stop = true;
        }
        m_wake.notify_all();
        for (std::thread& t : m_threads) t.join();
    }

    bool run(unsigned threads, const std::function<void(unsigned)>& job) {
        // An atomic flag, not a mutex: a loop nested in a job asks from a thread that may hold it.
        bool expected = false;
        if (!m_busy.compare_exchange_strong(expected, true, std::memory_order_acquire)) return false;
        struct Release {
            std::atomic<bool>& flag;
            ~Release() { flag.store(false, std::memory_order_release); }
        } release{m_busy};
        const unsigned helpers = threads - 1;
        {
            std::lock_guard<std::mutex> lock(m_mutex);
            while (m_threads.size() < helpers) {
                const unsigned index = unsigned(m_threads.size()) + 1;
                m_threads.emplace_back([this, index] { loop(index); });
            }
            m_job = &job;
            m_active = helpers;
            m_pending = helpers;
            ++m_generation;
        }
        m_wake.notify_all();
        job(0);
        std::unique_lock<std::mutex> lock(m_mutex);
        m_done.wait(lock, [this] { return m_pending == 0; });
        m_job = nullptr;
        return true;
    }

    unsigned size() {
        std::lock_guard<std::mutex> lock(m_mutex);
        return unsigned(m_threads.size());
    }

  private:
    void loop(unsigned index) {
        uint64_t seen = 0;
        for (;;) {
            const std::function<void(unsigned)>* job = nullptr;
            {
                std::unique_lock<std::mutex> lock(m_mutex);
                m_wake.wait(lock, [&] { return m_stop || m_generation != seen; });
                if (m_stop) return;
                seen = m_generation;
                if (index > m_active) continue;  // this job needs fewer threads
                job = m_job;
            }
            (*job)(index);
            std::lock_guard<std::mutex> lock(m_mutex);
            if (--m_pending == 0) m_done.notify_one();
        }
    }

    std::atomic<bool> m_busy{false};  // set by the caller of run() for the whole job
    std::mutex m_mutex;  // guards everything below
    std::condition_variable m_wake, m_done;
    std::vector<std::thread> m_threads;
    const std::function<void(unsigned)>* m_job = nullptr;
    unsigned m_active = 0;   // helpers 1..m_active take part in the current job
    unsigned m_pending = 0;  // helpers that have not finished it
    uint64_t m_generation = 0;
    bool m_stop = false;
};

std::mutex g_pool_mutex;
WorkerPool* g_pool = nullptr;

void forget_pool_in_child() {
    // The parent's pool and its threads do not exist here; a lock another parent thread held at
    // the fork would never be released, so the mutex is made anew too.
    g_pool = nullptr;
    new (&g_pool_mutex) std::mutex();
}

WorkerPool& pool() {
    static const bool fork_handler = [] {
        pthread_atfork(nullptr, nullptr, forget_pool_in_child);
        return true;
    }();
    (void)fork_handler;
    std::lock_guard<std::mutex> lock(g_pool_mutex);
    if (!g_pool) g_pool = new WorkerPool();
    return *g_pool;
}

}  // namespace

bool pool_run(unsigned threads, const std::function<void(unsigned)>& job) {
    if (threads <= 1) {
        job(0);
        return true;
    }
    return pool().run(threads, job);
}

unsigned pool_size() { return pool().size(); }

}  // namespace restir
