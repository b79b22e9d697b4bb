// Memory the machine can give a new allocation: MemAvailable of /proc/meminfo (Linux), the figure
// the kernel uses for "can be allocated without swapping". Used to refuse an image or table that
// cannot fit with a clear message instead of meeting the OOM killer halfway through allocating.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstring>

namespace restir {

// Bytes available, or 0 when unknown (not Linux, /proc unreadable): then no check is made.
inline uint64_t available_memory_bytes() {
    std::FILE* f = std::fopen("/proc/meminfo", "r");
    if (!f) return 0;
    char line[256];
    uint64_t kb = 0;
    while (std::fgets(line, sizeof line, f)) {
        unsigned long long v = 0;
        if (std::sscanf(line, "MemAvailable: %llu kB", &v) == 1) {
            kb = v;
            break;
        }
    }
    std::fclose(f);
    return kb * 1024;
}

}  // namespace restir
