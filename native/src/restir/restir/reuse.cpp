// Screen-space reuse helpers (see reuse.h).
#include "restir/restir/reuse.h"

#include <algorithm>
#include <cmath>

namespace restir {

const std::vector<Vec2>& neighbor_offsets() {
    static const std::vector<Vec2> table = [] {
        std::vector<Vec2> t;
        t.reserve(8192);
        // R2 sequence (Roberts 2018): plastic-number increments, start 0.5.
        const double g = 1.32471795724474602596;
        const double a1 = 1.0 / g, a2 = 1.0 / (g * g);
        double u = 0.5, v = 0.5;
        while (t.size() < 8192) {
            u = std::fmod(u + a1, 1.0);
            v = std::fmod(v + a2, 1.0);
            const double x = u - 0.5, y = v - 0.5;
            if (x * x + y * y > 0.25) continue;  // keep the disc of radius 0.5
            t.push_back({float(2.0 * x), float(2.0 * y)});
        }
        return t;
    }();
    return table;
}

int mirror_coord(int v, int size) {
    if (size <= 1) return 0;
    const int period = 2 * size;
    v %= period;
    if (v < 0) v += period;
    return v < size ? v : period - 1 - v;
}

void apply_permutation(int& x, int& y, uint32_t frame_random) {
    const int ox = int(frame_random & 3u), oy = int((frame_random >> 2) & 3u);
    x += ox;
    y += oy;
    x ^= 3;
    y ^= 3;
    x -= ox;
    y -= oy;
}

bool checkerboard_active(CheckerboardMode mode, uint32_t frame_index, int x, int y) {
    if (mode == CheckerboardMode::Off) return true;
    const uint32_t field = (mode == CheckerboardMode::Black) ? (frame_index & 1u) : ((frame_index + 1u) & 1u);
    return uint32_t((x + y) & 1) == field;
}

uint32_t boiling_filter(Reservoir* const* group, uint32_t count, float strength) {
    const float s = clampf(strength, 1e-6f, 1.f);
    const double multiplier = 10.0 / double(s) - 9.0;
    double sum = 0.0;
    uint32_t nonzero = 0;
    for (uint32_t i = 0; i < count; ++i) {
        const float w = group[i]->ucw;
        if (w > 0.f) {
            sum += w;
            ++nonzero;
        }
    }
    if (nonzero == 0) return 0;
    const double limit = sum / double(nonzero) * multiplier;
    uint32_t removed = 0;
    for (uint32_t i = 0; i < count; ++i) {
        if (double(group[i]->ucw) > limit) {
            *group[i] = empty_reservoir();
            ++removed;
        }
    }
    return removed;
}

}  // namespace restir
