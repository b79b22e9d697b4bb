// The persistent pool behind parallel_for: every item exactly once at any thread count, reuse
// across many loops, loops inside loops and from two threads at once (both fall back to their
// own threads), exceptions, and a forked child (which has none of the parent's threads).
#include "restir/core/parallel.h"

#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>
#include <stdexcept>

namespace restir {
namespace {

uint64_t sum_of_squares(uint64_t n, unsigned threads) {
    std::vector<uint64_t> out(n, 0);
    parallel_for(n, threads, [&](uint64_t i, unsigned) { out[i] = i * i; });
    uint64_t s = 0;
    for (uint64_t v : out) s += v;
    return s;
}

uint64_t expected(uint64_t n) { return (n - 1) * n * (2 * n - 1) / 6; }

TEST(WorkerPool, EveryItemOnceAtAnyThreadCountAndTheThreadsPersist) {
    for (int rep = 0; rep < 50; ++rep)
        for (unsigned t = 1; t <= 8; ++t) ASSERT_EQ(sum_of_squares(1000 + rep, t), expected(1000 + rep));
    const unsigned after = pool_size();
    EXPECT_GE(after, 7u);  // grown to the largest request (8 = caller + 7 helpers) ...
    for (int rep = 0; rep < 20; ++rep) ASSERT_EQ(sum_of_squares(500, 8), expected(500));
    EXPECT_EQ(pool_size(), after);  // ... and reused, not restarted
}

TEST(WorkerPool, WorkerIdsStayBelowTheThreadCount) {
    std::vector<std::atomic<int>> seen(4);
    parallel_for(4000, 4, [&](uint64_t, unsigned w) {
        ASSERT_LT(w, 4u);
        seen[w].fetch_add(1);
    });
    int total = 0;
    for (auto& s : seen) total += s.load();
    EXPECT_EQ(total, 4000);
}

TEST(WorkerPool, NestedLoopsAndConcurrentCallersComplete) {
    std::vector<uint64_t> inner(64, 0);
    parallel_for(64, 4, [&](uint64_t i, unsigned) { inner[i] = sum_of_squares(200 + i, 3); });
    for (uint64_t i = 0; i < 64; ++i) ASSERT_EQ(inner[i], expected(200 + i));
    uint64_t a = 0, b = 0;
    std::thread ta([&] {
        for (int k = 0; k < 100; ++k) a += sum_of_squares(3000, 4) == expected(3000);
    });
    std::thread tb([&] {
        for (int k = 0; k < 100; ++k) b += sum_of_squares(3000, 4) == expected(3000);
    });
    ta.join();
    tb.join();
    EXPECT_EQ(a, 100u);
    EXPECT_EQ(b, 100u);
}

TEST(WorkerPool, AnExceptionReachesTheCallerAndThePoolStaysUsable) {
    EXPECT_THROW(parallel_for(1000, 4,
                              [&](uint64_t i, unsigned) {
                                  if (i == 377) throw std::runtime_error("item 377");
                              }),
                 std::runtime_error);
    EXPECT_EQ(sum_of_squares(1000, 4), expected(1000));
}

TEST(WorkerPool, AForkedChildStartsItsOwnPool) {
    ASSERT_EQ(sum_of_squares(1000, 4), expected(1000));  // the parent's pool exists
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
        alarm(20);  // a hang in the child must not hang the test run
        const bool ok = sum_of_squares(5000, 4) == expected(5000) && pool_size() >= 3;
        _exit(ok ? 0 : 1);
    }
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "child killed by signal " << (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    EXPECT_EQ(WEXITSTATUS(status), 0);
}

}  // namespace
}  // namespace restir
