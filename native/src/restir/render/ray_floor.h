// The ray floor of a frame (issue 8; docs/benchmarks.md, "Ray floor"): the Embree queries one
// frame makes, recorded per thread as the renderer issued them (accel/embree_scene.h RayLog), then
// replayed with the same calls (8-ray packets as packets, one worker per recording thread) and
// timed alone. The frame made those calls and did everything else as well, so frame / floor >= 1
// up to timing noise; what is above 1 is the cost of everything that is not Embree.
#pragma once

#include <cstdint>

namespace restir {

struct RayFloor {
    double frame_ms = 0.0;     // median wall time of `repetitions` frames after the recorded one
    double floor_ms = 0.0;     // median wall time of `repetitions` replays of its queries
    uint64_t calls = 0;        // Embree queries of the recorded frame
    uint64_t rays = 0;         // rays in them
    uint64_t packet_rays = 0;  // of which in 8-ray packets
    uint32_t threads = 0;      // threads that made queries (= replay workers)
};

}  // namespace restir
