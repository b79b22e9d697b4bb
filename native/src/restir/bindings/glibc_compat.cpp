// glibc symbol versions above 2.28, pinned back so the Python module loads on glibc 2.28
// (RHEL/Rocky 8, Blender's own baseline; the wheel's manylinux_2_28 tag, docs/install.md).
// The module links libstdc++ statically and hidden (native/CMakeLists.txt), so it needs no
// GLIBCXX/CXXABI version; what that static libstdc++ and our code still want from a newer glibc
// (objdump -T on a Debian 12 build: glibc 2.36, gcc 12) is sent to older versions that every
// glibc since 2.2.5 still exports, through -Wl,--wrap=<name>:
// - exp@GLIBC_2.29 (exp without the SVID error wrapper): the GLIBC_2.2.5 exp returns the same
//   values; only its errno handling on overflow differs, which nothing here reads.
// - pthread_create/join/detach@GLIBC_2.34 (moved from libpthread into libc): the 2.2.5 versions
//   are the same functions.
// - arc4random (2.36, std::random_device): getrandom (2.25), retried on EINTR.
// - __libc_single_threaded (2.32, libstdc++'s shortcut past atomics in single-threaded
//   processes): a hidden definition of our own, always 0, so libstdc++ always takes the atomic
//   path, as on older glibc; right for a module living in Blender's many-threaded process.
#include <cerrno>
#include <cstdint>
#include <cstdlib>

#include <pthread.h>
#include <sys/random.h>

extern "C" {
double restir_exp_2_2_5(double);
__asm__(".symver restir_exp_2_2_5, exp@GLIBC_2.2.5");
double __wrap_exp(double x) { return restir_exp_2_2_5(x); }

int restir_pthread_create_2_2_5(pthread_t*, const pthread_attr_t*, void* (*)(void*), void*);
int restir_pthread_join_2_2_5(pthread_t, void**);
int restir_pthread_detach_2_2_5(pthread_t);
__asm__(".symver restir_pthread_create_2_2_5, pthread_create@GLIBC_2.2.5");
__asm__(".symver restir_pthread_join_2_2_5, pthread_join@GLIBC_2.2.5");
__asm__(".symver restir_pthread_detach_2_2_5, pthread_detach@GLIBC_2.2.5");
int __wrap_pthread_create(pthread_t* t, const pthread_attr_t* a, void* (*f)(void*), void* arg) {
    return restir_pthread_create_2_2_5(t, a, f, arg);
}
int __wrap_pthread_join(pthread_t t, void** r) { return restir_pthread_join_2_2_5(t, r); }
int __wrap_pthread_detach(pthread_t t) { return restir_pthread_detach_2_2_5(t); }

uint32_t __wrap_arc4random(void) {
    uint32_t v = 0;
    unsigned char* p = reinterpret_cast<unsigned char*>(&v);
    size_t got = 0;
    while (got < sizeof v) {
        const ssize_t r = getrandom(p + got, sizeof v - got, 0);
        if (r > 0)
            got += size_t(r);
        else if (r < 0 && errno != EINTR)
            std::abort();  // no entropy source at all
    }
    return v;
}

__attribute__((visibility("hidden"))) char __libc_single_threaded = 0;
}
