// The ray floor of a frame (ray_floor.h): record one frame's Embree queries, replay them alone.
#include "restir/render/ray_floor.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

#include "restir/accel/embree_scene.h"
#include "restir/core/parallel.h"
#include "restir/render/restir_session.h"
#include "restir/scene/scene.h"

namespace restir {

namespace {

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

RayFloor RestirSession::measure_ray_floor(uint32_t repetitions) {
    check_idle("measure_ray_floor");
    if (!m_scene) throw std::logic_error("measure_ray_floor: set a scene first");
    repetitions = std::max(1u, repetitions);
    RayFloor out;
    begin_ray_recording();
    std::vector<std::unique_ptr<RayLog>> logs;
    try {
        render_frame();
    } catch (...) {
        end_ray_recording();
        throw;
    }
    logs = end_ray_recording();
    for (const auto& log : logs) {
        out.calls += log->calls.size();
        out.rays += log->rays.size();
        for (const RayLog::Call& c : log->calls)
            if (c.kind == RayLog::Kind::Intersect8 || c.kind == RayLog::Kind::Occluded8) out.packet_rays += c.count;
    }
    out.threads = uint32_t(logs.size());
    const EmbreeScene& accel = m_scene->accel();
    std::vector<double> floor_ms, frame_ms;
    for (uint32_t r = 0; r < repetitions; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        parallel_for(logs.size(), unsigned(std::max<size_t>(1, logs.size())),
                     [&](uint64_t i, unsigned) { accel.replay(*logs[i]); });
        floor_ms.push_back(ms_since(t0));
    }
    for (uint32_t r = 0; r < repetitions; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        render_frame();
        frame_ms.push_back(ms_since(t0));
    }
    out.floor_ms = median(floor_ms);
    out.frame_ms = median(frame_ms);
    return out;
}

}  // namespace restir
