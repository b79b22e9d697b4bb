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

#include <new>

#include <pthread.h>

namespace restir {

namespace {

// POSIX mutex and condition variable, not std::condition_variable: libstdc++ 12 versions
// condition_variable::wait as GLIBCXX_3.4.30, which would raise the wheel's libstdc++ requirement
// (tests/addon/test_extension_wheel.py reads it) for nothing pthreads do not do.
class Lock {
  public:
    explicit Lock(pthread_mutex_t& m) : m_(m) { pthread_mutex_lock(&m_); }
    ~Lock() { pthread_mutex_unlock(&m_); }
    Lock(const Lock&) = delete;
    Lock& operator=(const Lock&) = delete;

  private:
    pthread_mutex_t& m_;
};

class WorkerPool {
  public:
    WorkerPool() {
        pthread_mutex_init(&m_mutex, nullptr);
        pthread_cond_init(&m_wake, nullptr);
        pthread_cond_init(&m_done, nullptr);
    }
    ~WorkerPool() {
        {
            Lock lock(m_mutex);
            m_stop = true;
            pthread_cond_broadcast(&m_wake);
        }
        for (std::thread& t : m_threads) t.join();
        pthread_cond_destroy(&m_done);
        pthread_cond_destroy(&m_wake);
        pthread_mutex_destroy(&m_mutex);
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
            Lock lock(m_mutex);
            while (m_threads.size() < helpers) {
                const unsigned index = unsigned(m_threads.size()) + 1;
                m_threads.emplace_back([this, index] { loop(index); });
            }
            m_job = &job;
            m_active = helpers;
            m_pending = helpers;
            ++m_generation;
            pthread_cond_broadcast(&m_wake);
        }
        job(0);
        Lock lock(m_mutex);
        while (m_pending != 0) pthread_cond_wait(&m_done, &m_mutex);
        m_job = nullptr;
        return true;
    }

    unsigned size() {
        Lock lock(m_mutex);
        return unsigned(m_threads.size());
    }

  private:
    void loop(unsigned index) {
        uint64_t seen = 0;
        for (;;) {
            const std::function<void(unsigned)>* job = nullptr;
            {
                Lock lock(m_mutex);
                while (!m_stop && m_generation == seen) pthread_cond_wait(&m_wake, &m_mutex);
                if (m_stop) return;
                seen = m_generation;
                if (index > m_active) continue;  // this job needs fewer threads
                job = m_job;
            }
            (*job)(index);
            Lock lock(m_mutex);
            if (--m_pending == 0) pthread_cond_signal(&m_done);
        }
    }

    std::atomic<bool> m_busy{false};  // set by the caller of run() for the whole job
    pthread_mutex_t m_mutex;          // guards everything below
    pthread_cond_t m_wake, m_done;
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
