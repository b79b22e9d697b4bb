// Minimal deterministic parallel loop: workers pull item indices from an atomic counter: no new
// runtime in Blender's process, deterministic tiles (docs/robustness-notes.md). Results must
// depend only on the item index, never on which thread ran it.
// The workers are one persistent pool of std::threads (parallel.cpp), started on first use and
// grown to the largest count asked for; a frame's passes reuse them instead of starting threads
// per pass. A loop that finds the pool busy (another session rendering at the same time, or a
// loop inside a loop) runs on threads of its own, as every loop did before the pool.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include <pmmintrin.h>
#include <xmmintrin.h>

namespace restir {

inline unsigned resolve_thread_count(int requested) {
    if (requested > 0) return unsigned(std::min(requested, 256));
    const unsigned hw = std::thread::hardware_concurrency();
    return hw > 0 ? hw : 1u;
}

// Embree wants flush-to-zero / denormals-are-zero in every thread that traces rays.
inline void set_ftz_daz() {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

// Runs job(w) for w in [1, threads) on the pool's threads and job(0) on the calling thread,
// returning when all have returned. False (nothing run) when the pool is busy. job must not throw.
bool pool_run(unsigned threads, const std::function<void(unsigned)>& job);
// Threads the pool holds now (tests).
unsigned pool_size();

// Runs fn(item, worker) for item in [0, count) on `threads` workers. The first exception thrown
// by any worker stops further items and is rethrown on the calling thread.
inline void parallel_for(uint64_t count, unsigned threads, const std::function<void(uint64_t, unsigned)>& fn) {
    if (count == 0) return;
    threads = std::max(1u, std::min<unsigned>(threads, unsigned(std::min<uint64_t>(count, 256))));
    std::atomic<uint64_t> next{0};
    std::atomic<bool> failed{false};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto worker = [&](unsigned w) {
        set_ftz_daz();
        for (;;) {
            if (failed.load(std::memory_order_relaxed)) return;
            const uint64_t i = next.fetch_add(1, std::memory_order_relaxed);
            if (i >= count) return;
            try {
                fn(i, w);
            } catch (...) {
                std::lock_guard<std::mutex> lock(error_mutex);
                if (!error) error = std::current_exception();
                failed = true;
            }
        }
    };
    // The calling thread works too (it is Blender's render or main thread): its floating-point
    // control state (FTZ/DAZ) is restored afterwards so Blender's own code is unaffected.
    const unsigned saved_csr = _mm_getcsr();
    if (threads == 1) {
        worker(0);
    } else if (!pool_run(threads, worker)) {
        std::vector<std::thread> own;
        own.reserve(threads - 1);
        for (unsigned w = 1; w < threads; ++w) own.emplace_back(worker, w);
        worker(0);
        for (auto& t : own) t.join();
    }
    _mm_setcsr(saved_csr);
    if (error) std::rethrow_exception(error);
}

}  // namespace restir
