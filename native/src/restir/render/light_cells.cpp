// Light cells: local-light candidates from a distribution built for each screen block's surfaces.
// After RTXDI's ReGIR (Boksansky, Jukarainen and Wyman 2021, "Rendering many lights with
// grid-based reservoirs", Ray Tracing Gems II ch. 23): light selection that knows where the
// receiver is, amortised over the receivers of one cell. docs/light-cells.md has the derivation
// and the measurements.
//
// Every frame, after the G-buffer, each block of cell_size^2 pixels gets a cell: the bounding
// sphere of its surfaces. The cell's neighbourhood is the 3x3x3 voxels around its centre at the
// finest level of an implicit octree over the lights (their Morton order) that still holds
// cell_min_lights lights (but never a level whose voxels are smaller than the sphere's radius);
// of those it keeps at most cell_max_lights, the ones of largest cell
// target (power x orientation / distance^2 to the sphere), and tabulates the target over them.
// A pixel's local-light candidate comes with probability cell_share from that table and otherwise
// from the power distribution, and its source pmf is the exact mixture of both (the BSDF
// candidates' MIS weights use the same pmf). The power share gives every light with power a
// positive pmf everywhere, so the estimator stays unbiased whatever the cell misses.
//
// Lights beyond a cell's table would otherwise be left to the power distribution, whose pmf ignores
// distance: a lamp 25 m away behind a receiver whose nearest lamps are all occluded then comes
// as a rare, very bright candidate (a firefly). The far field (after a light tree's upper levels,
// Conty Estevez and Kulla 2018) weighs the non-empty voxels of one coarse octree level per cell
// by energy / (distance^2 + radii^2), and a light within its voxel by energy.
//
// Deviations from the SDK's ReGIR, on purpose:
// - cells are screen blocks of this frame's G-buffer, not a world-space grid or onion around the
//   camera: they follow the scene's scale with no cell size in metres to choose;
// - a cell holds an exact distribution over its nearest lights, not RIS-resampled light slots
//   with contribution weights: every candidate's pmf is known exactly, for RIS and for MIS, and
//   a dim light next to the receiver is proposed however many bright lights the scene has (the
//   slots draw their candidates from the power distribution, which cannot propose it).
#include "restir/render/light_cells.h"
#include "restir/render/session_internal.h"

#include <algorithm>
#include <cmath>

#include "restir/core/parallel.h"
#include "restir/scene/light_tree.h"

namespace restir {

namespace {

constexpr uint32_t k_bits = 21;                             // per axis of the Morton code
constexpr float k_orient_floor = 1e-3f;                     // cell target factor of a light facing away
constexpr uint64_t k_max_cell_entries = uint64_t(1) << 22;  // all cells' tables: 32 MB at most
constexpr uint32_t k_scan_factor = 8;                       // a neighbourhood is scanned for at most 8x max lights
// Far-field voxels per scene (a CDF of 4 KB per cell), and all cells' far CDFs: 16 MB at most.
constexpr uint32_t k_far_voxels = 1024;
constexpr uint64_t k_max_far_entries = uint64_t(1) << 22;
constexpr uint32_t k_no_voxel = ~0u;

uint64_t spread_bits_21(uint64_t v) {
    v &= 0x1fffffull;
    v = (v | v << 32) & 0x1f00000000ffffull;
    v = (v | v << 16) & 0x1f0000ff0000ffull;
    v = (v | v << 8) & 0x100f00f00f00f00full;
    v = (v | v << 4) & 0x10c30c30c30c30c3ull;
    v = (v | v << 2) & 0x1249249249249249ull;
    return v;
}

uint64_t interleave(uint32_t x, uint32_t y, uint32_t z) {
    return spread_bits_21(x) | (spread_bits_21(y) << 1) | (spread_bits_21(z) << 2);
}

uint32_t quantise(float t) {
    const float c = std::min(std::max(t, 0.f), float((1u << k_bits) - 1));  // NaN -> 0
    return uint32_t(c);
}

}  // namespace

void LightCells::clear() {
    m_cells.clear();
    m_entry.clear();
    m_cdf.clear();
    m_far_cdf.clear();
    m_cells_x = m_cells_y = 0;
}

void LightCells::set_lights(const std::vector<LightDesc>& lights, float scene_radius,
                            const std::vector<uint32_t>& local, const std::vector<float>& local_pmf) {
    const uint32_t nl = uint32_t(lights.size());
    m_emitter.assign(nl, Emitter{});
    Vec3 lo(3e38f), hi(-3e38f);
    for (uint32_t li : local) {
        if (li >= nl || li >= local_pmf.size() || !(local_pmf[li] > 0.f)) continue;
        const EmitterBounds b = emitter_bounds(lights[li], scene_radius);
        if (!b.valid) continue;
        Emitter& e = m_emitter[li];
        e.center = 0.5f * (b.bmin + b.bmax);
        e.radius = 0.5f * length(b.bmax - b.bmin);
        if (!is_finite(e.center) || !std::isfinite(e.radius)) continue;  // the power share reaches it
        e.axis = b.cone.axis;
        e.theta_o = b.cone.theta_o;
        e.theta_e = b.cone.theta_e;
        e.energy = b.energy;
        lo = vmin(lo, e.center);
        hi = vmax(hi, e.center);
    }
    // One cube for all axes, so that voxels are cubes whatever the lights' layout.
    const Vec3 ext = hi - lo;
    const float side = std::max(std::max(ext.x, ext.y), std::max(ext.z, 1e-20f));
    m_lo = lo;
    m_scale = float((1u << k_bits) - 1) / side;
    std::vector<std::pair<uint64_t, uint32_t>> order;
    order.reserve(local.size());
    for (uint32_t li : local) {
        if (li >= nl) continue;
        Emitter& e = m_emitter[li];
        if (!(e.energy > 0.f)) continue;
        const Vec3 t = (e.center - lo) * m_scale;
        e.q[0] = quantise(t.x);
        e.q[1] = quantise(t.y);
        e.q[2] = quantise(t.z);
        order.emplace_back(interleave(e.q[0], e.q[1], e.q[2]), li);
    }
    std::sort(order.begin(), order.end());
    m_morton_code.resize(order.size());
    m_morton_light.resize(order.size());
    for (size_t k = 0; k < order.size(); ++k) {
        m_morton_code[k] = order[k].first;
        m_morton_light[k] = order[k].second;
    }
    build_far_field();
    clear();
}

void LightCells::build_far_field() {
    m_far.clear();
    const size_t n = m_morton_light.size();
    m_light_far.assign(m_emitter.size(), k_no_voxel);
    m_light_far_pmf.assign(m_emitter.size(), 0.f);
    m_far_prob.assign(n, 1.f);
    m_far_alias.resize(n);
    if (n == 0) return;
    // The level: the finest whose non-empty voxels number at most k_far_voxels. Neighbours in
    // Morton order share the voxels of every level down to their common prefix, so the count at
    // level L is 1 + the number of neighbour pairs whose common prefix is shorter than L.
    uint64_t common_hist[k_bits + 1] = {};
    for (size_t k = 1; k < n; ++k) {
        const uint64_t x = m_morton_code[k] ^ m_morton_code[k - 1];
        // The code has 3 x 21 = 63 bits: bit 63 is always 0.
        const uint32_t common = x == 0 ? k_bits : uint32_t(__builtin_clzll(x) - 1) / 3;
        ++common_hist[std::min(common, k_bits)];
    }
    uint32_t level = 0;
    uint64_t distinct = 1;
    for (uint32_t l = 1; l <= k_bits; ++l) {
        distinct += common_hist[l - 1];
        if (distinct > k_far_voxels) break;
        level = l;
    }
    const uint32_t shift = 3 * (k_bits - level);
    for (size_t k = 0; k < n;) {
        const uint64_t key = m_morton_code[k] >> shift;
        size_t e = k + 1;
        while (e < n && (m_morton_code[e] >> shift) == key) ++e;
        FarVoxel v;
        v.b = uint32_t(k);
        v.e = uint32_t(e);
        Vec3 lo(3e38f), hi(-3e38f);
        std::vector<double> energy(e - k);
        for (size_t i = k; i < e; ++i) {
            const uint32_t li = m_morton_light[i];
            const Emitter& em = m_emitter[li];
            lo = vmin(lo, em.center - Vec3(em.radius));
            hi = vmax(hi, em.center + Vec3(em.radius));
            m_light_far[li] = uint32_t(m_far.size());
            energy[i - k] = double(em.energy);
            v.energy += double(em.energy);
        }
        v.center = 0.5f * (lo + hi);
        v.radius = 0.5f * length(hi - lo);
        // Within the voxel, by energy: its alias table, flat over the Morton order (one cache
        // line per draw instead of a table per voxel behind a pointer).
        const DiscreteDistribution d(energy, 0.0);
        for (size_t i = k; i < e; ++i) {
            const uint32_t j = uint32_t(i - k);
            m_far_prob[i] = d.bucket_prob(j);
            m_far_alias[i] = uint32_t(k) + d.bucket_alias(j);
            m_light_far_pmf[m_morton_light[i]] = d.pmf(j);
        }
        m_far.push_back(v);
        k = e;
    }
}

bool LightCells::build_far_cdf(Vec3 center, float radius, float* cdf) const {
    const uint32_t nv = uint32_t(m_far.size());
    if (nv == 0) return false;
    double acc[k_far_voxels];
    double sum = 0.0;
    for (uint32_t v = 0; v < nv; ++v) {
        const FarVoxel& fv = m_far[v];
        const Vec3 d = center - fv.center;
        const double t = fv.energy / (double(dot(d, d)) + double(fv.radius) * fv.radius + double(radius) * radius);
        if (std::isfinite(t) && t > 0.0) sum += t;
        acc[v] = sum;
    }
    if (!(sum > 0.0) || !std::isfinite(sum)) return false;
    for (uint32_t v = 0; v < nv; ++v) cdf[v] = float(acc[v] / sum);
    cdf[nv - 1] = 1.f;
    return true;
}

uint32_t LightCells::far_bucket(const Cell& c, float u_voxel, float u_light) const {
    // The first voxel whose cumulative weight exceeds u_voxel (std::upper_bound), without branches:
    // the search runs for 65 % of all candidates, and its branches were mispredicted half the time.
    const float* cdf = m_far_cdf.data() + c.far_first;
    const float* first = cdf;
    size_t len = m_far.size();
    while (len > 1) {
        const size_t half = len / 2;
        first += (first[half - 1] <= u_voxel) ? half : 0;
        len -= half;
    }
    const uint32_t v = std::min(uint32_t(first - cdf) + (*first <= u_voxel ? 1u : 0u), uint32_t(m_far.size()) - 1);
    const FarVoxel& fv = m_far[v];
    const uint32_t n = fv.e - fv.b;
    return fv.b + std::min(uint32_t(double(u_light) * double(n)), n - 1);
}

double LightCells::far_pmf(const Cell& c, uint32_t light) const {
    if (!c.far_valid || light >= m_light_far.size()) return 0.0;
    const uint32_t v = m_light_far[light];
    if (v == k_no_voxel) return 0.0;
    const float* cdf = m_far_cdf.data() + c.far_first;
    const double p_voxel = double(cdf[v]) - (v > 0 ? double(cdf[v - 1]) : 0.0);
    return p_voxel * double(m_light_far_pmf[light]);
}

float LightCells::target(const Cell& cell, uint32_t light) const {
    const Emitter& e = m_emitter[light];
    if (!(e.energy > 0.f)) return 0.f;
    const Vec3 d = cell.center - e.center;
    const float d2 = dot(d, d);
    float orient = 1.f;
    if (e.theta_o < k_pi) {
        // Smallest angle between the emission axis and a direction from the light's bounds into
        // the cell's sphere; beyond theta_o + theta_e the light emits nothing towards the cell.
        const float dist = std::sqrt(d2);
        const float reach = cell.radius + e.radius;
        if (dist > reach) {
            const float beta = std::asin(std::min(1.f, reach / dist));
            const float theta = angle_between(e.axis, d * (1.f / dist));
            const float t = theta - e.theta_o - beta;
            if (t >= e.theta_e)
                orient = k_orient_floor;
            else if (t > 0.f)
                orient = std::max(k_orient_floor, std::cos(std::min(t, 0.5f * k_pi)));
        }
    }
    const float t = e.energy * orient / (d2 + cell.radius * cell.radius + e.radius * e.radius);
    return std::isfinite(t) ? t : 0.f;
}

uint32_t LightCells::light_level(const Cell& cell, uint32_t light) const {
    const Emitter& e = m_emitter[light];
    uint32_t level = cell.level;
    while (level < cell.level_fine) {
        const uint32_t shift = k_bits - (level + 1);
        bool near = true;
        for (int a = 0; a < 3; ++a) {
            const int64_t d = int64_t(e.q[a] >> shift) - int64_t(cell.q[a] >> shift);
            near = near && d >= -1 && d <= 1;
        }
        if (!near) break;
        ++level;
    }
    return level;
}

uint32_t LightCells::sample(const Cell& c, float u) const {
    const float* cdf = m_cdf.data() + c.first;
    const uint32_t k = uint32_t(std::upper_bound(cdf, cdf + c.count, u) - cdf);
    return m_entry[c.first + std::min(k, c.count - 1)];
}

double LightCells::pmf(const Cell& c, uint32_t light) const {
    if (c.count == 0 || light >= m_emitter.size()) return 0.0;
    // The light's place in the cell's ascending list (std::lower_bound without branches: this
    // runs for every local-light candidate, whatever technique drew it).
    const uint32_t* entries = m_entry.data() + c.first;
    const uint32_t* first = entries;
    size_t len = c.count;
    while (len > 1) {
        const size_t half = len / 2;
        first += (first[half - 1] < light) ? half : 0;
        len -= half;
    }
    const size_t k = size_t(first - entries) + (*first < light ? 1 : 0);
    if (k >= c.count || entries[k] != light) return 0.0;
    // Its step of the stored CDF: exactly the probability that sample() returns it.
    const float* cdf = m_cdf.data() + c.first;
    return double(cdf[k]) - (k > 0 ? double(cdf[k - 1]) : 0.0);
}

void LightCells::build(uint32_t cells_x, uint32_t cells_y, const std::vector<Bounds>& bounds,
                       const PresamplingParams& pp, unsigned threads) {
    m_cells_x = cells_x;
    m_cells_y = cells_y;
    const uint64_t n_cells = uint64_t(cells_x) * cells_y;
    // Table room per cell: max_lights, fewer if all cells together would pass the cap.
    const uint32_t room = uint32_t(std::max<uint64_t>(
        1, std::min<uint64_t>(pp.cell_max_lights, k_max_cell_entries / std::max<uint64_t>(1, n_cells))));
    const uint32_t want = std::max(1u, std::min(pp.cell_min_lights, room));
    m_cells.assign(n_cells, Cell{});
    m_entry.resize(n_cells * room);
    m_cdf.resize(n_cells * room);
    parallel_for(n_cells, threads, [&](uint64_t c, unsigned) {
        m_cells[c].first = uint32_t(c * room);
        build_cell(m_cells[c], bounds[c], room, want);
    });
    // The far field varies slowly across the image: g x g cells share one (g a power of two, the
    // smallest that keeps all far CDFs within k_max_far_entries).
    const uint64_t nv = m_far.size();
    uint32_t g = 1;
    while (g < 4096 && ((cells_x + g - 1) / g) * uint64_t((cells_y + g - 1) / g) * nv > k_max_far_entries) g *= 2;
    const uint32_t gx = (cells_x + g - 1) / g, gy = (cells_y + g - 1) / g;
    m_far_cdf.resize(uint64_t(gx) * gy * nv);
    std::vector<uint8_t> group_ok(uint64_t(gx) * gy, 0);
    parallel_for(uint64_t(gx) * gy, threads, [&](uint64_t k, unsigned) {
        const uint32_t x0 = uint32_t(k % gx) * g, y0 = uint32_t(k / gx) * g;
        Bounds u;
        for (uint32_t y = y0; y < std::min(y0 + g, cells_y); ++y)
            for (uint32_t x = x0; x < std::min(x0 + g, cells_x); ++x) {
                const Cell& c = m_cells[uint64_t(y) * cells_x + x];
                if (!c.valid) continue;
                u.add(c.center - Vec3(c.radius));
                u.add(c.center + Vec3(c.radius));
            }
        if (!u.valid) return;
        const Vec3 centre = 0.5f * (u.lo + u.hi);
        const float radius = 0.5f * length(u.hi - u.lo);
        if (is_finite(centre) && std::isfinite(radius))
            group_ok[k] = build_far_cdf(centre, radius, m_far_cdf.data() + k * nv);
    });
    for (uint64_t c = 0; c < n_cells; ++c) {
        const uint64_t k = uint64_t(uint32_t(c / cells_x) / g) * gx + uint32_t(c % cells_x) / g;
        m_cells[c].far_first = uint32_t(k * nv);
        // A table that holds every light leaves nothing beyond it: the far field (which has no
        // orientation term) would only take candidates from the table's better weights.
        m_cells[c].far_valid = m_cells[c].valid && group_ok[k] && m_cells[c].count < m_morton_light.size();
    }
}

void LightCells::build_cell(Cell& cell, const Bounds& bounds, uint32_t room, uint32_t want) {
    const uint32_t n_lights = uint32_t(m_morton_light.size());
    if (!bounds.valid || n_lights == 0) return;
    cell.center = 0.5f * (bounds.lo + bounds.hi);
    cell.radius = 0.5f * length(bounds.hi - bounds.lo);
    if (!is_finite(cell.center) || !std::isfinite(cell.radius)) return;  // beyond float range
    cell.valid = true;
    const Vec3 tq = (cell.center - m_lo) * m_scale;
    cell.q[0] = quantise(tq.x);
    cell.q[1] = quantise(tq.y);
    cell.q[2] = quantise(tq.z);
    const uint32_t* q = cell.q;
    // Morton ranges of the 3x3x3 voxels around the centre's voxel at `level`.
    struct Range {
        uint32_t b, e;
    };
    Range ranges[27];
    uint32_t n_ranges = 0;
    auto neighbourhood = [&](uint32_t level) -> uint64_t {
        const uint32_t shift = k_bits - level;
        const int64_t dim = int64_t(1) << level;
        uint64_t total = 0;
        n_ranges = 0;
        for (int dz = -1; dz <= 1; ++dz)
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx) {
                    const int64_t vx = int64_t(q[0] >> shift) + dx, vy = int64_t(q[1] >> shift) + dy,
                                  vz = int64_t(q[2] >> shift) + dz;
                    if (vx < 0 || vy < 0 || vz < 0 || vx >= dim || vy >= dim || vz >= dim) continue;
                    const uint64_t code_lo =
                        interleave(uint32_t(vx) << shift, uint32_t(vy) << shift, uint32_t(vz) << shift);
                    const uint64_t code_hi = code_lo + (uint64_t(1) << (3 * shift));
                    const auto it_b = std::lower_bound(m_morton_code.begin(), m_morton_code.end(), code_lo);
                    const auto it_e = std::lower_bound(it_b, m_morton_code.end(), code_hi);
                    if (it_e > it_b) {
                        ranges[n_ranges++] = {uint32_t(it_b - m_morton_code.begin()),
                                              uint32_t(it_e - m_morton_code.begin())};
                        total += uint64_t(it_e - it_b);
                    }
                }
        return total;
    };
    // The finest level whose neighbourhood still holds n lights (the count shrinks with the
    // level: a finer neighbourhood lies inside the coarser one).
    auto finest_level = [&](uint64_t n) -> uint32_t {
        if (n_lights <= n) return 0;
        uint32_t lo_l = 0, hi_l = k_bits;  // invariant: count(lo_l) >= n
        while (lo_l < hi_l) {
            const uint32_t mid = (lo_l + hi_l + 1) / 2;
            if (neighbourhood(mid) >= n)
                lo_l = mid;
            else
                hi_l = mid - 1;
        }
        return lo_l;
    };
    // A level's neighbourhood reaches at least one voxel beyond the centre's voxel: it holds the
    // whole cell sphere only while a voxel is at least the sphere's radius. Finer levels would
    // favour the lights near the centre of a large cell over those near its other surfaces.
    const double r_q = double(cell.radius) * double(m_scale);
    uint32_t cover = k_bits;
    while (cover > 0 && double(uint64_t(1) << (k_bits - cover)) < r_q) --cover;
    cell.level = std::min(finest_level(want), cover);
    cell.level_fine = std::min(std::max(cell.level, finest_level(1)), std::max(cell.level, cover));
    const uint64_t total = neighbourhood(cell.level);
    // Scan at most k_scan_factor x room lights of it (a uniform stride over the ranges) and keep
    // the `room` of largest target.
    const uint64_t scan = uint64_t(k_scan_factor) * room;
    const uint64_t stride = std::max<uint64_t>(1, (total + scan - 1) / scan);
    std::vector<std::pair<float, uint32_t>> cand;
    cand.reserve(size_t(std::min(total, scan)));
    uint64_t k = 0;
    for (uint32_t r = 0; r < n_ranges; ++r)
        for (uint32_t i = ranges[r].b; i < ranges[r].e; ++i, ++k) {
            if (k % stride != 0) continue;
            const uint32_t li = m_morton_light[i];
            cand.emplace_back(target(cell, li), li);
        }
    if (cand.size() > room) {
        std::nth_element(cand.begin(), cand.begin() + room, cand.end(), [](const auto& a, const auto& b) {
            return a.first > b.first || (a.first == b.first && a.second < b.second);
        });
        cand.resize(room);
    }
    // Ascending light index: the pmf's membership test is a binary search.
    std::sort(cand.begin(), cand.end(), [](const auto& a, const auto& b) { return a.second < b.second; });
    cell.count = uint32_t(cand.size());
    // Each level from the widest to the finest neighbourhood gets an equal part of the weight,
    // shared by its lights in proportion to the target.
    std::vector<uint32_t> lvl(cand.size());
    double level_sum[22] = {};
    for (size_t i = 0; i < cand.size(); ++i) {
        m_entry[cell.first + i] = cand[i].second;
        lvl[i] = light_level(cell, cand[i].second) - cell.level;
        for (uint32_t j = 0; j <= lvl[i]; ++j) level_sum[j] += double(cand[i].first);
    }
    const uint32_t n_levels = cell.level_fine - cell.level + 1;
    uint32_t used = 0;
    for (uint32_t j = 0; j < n_levels; ++j) used += (level_sum[j] > 0.0 && std::isfinite(level_sum[j])) ? 1u : 0u;
    double acc = 0.0;
    for (uint32_t j = 0; j < n_levels; ++j) {
        if (level_sum[j] > 0.0 && std::isfinite(level_sum[j])) acc += 1.0 / (double(used) * level_sum[j]);
        cell.level_weight[j] = acc;
    }
    std::vector<double> cdf(cand.size());
    double sum = 0.0;
    for (size_t i = 0; i < cand.size(); ++i) {
        sum += double(cand[i].first) * cell.level_weight[lvl[i]];
        cdf[i] = sum;
    }
    // Stored in float; pmf() reads the same steps, so it is what sample() draws.
    float* out = m_cdf.data() + cell.first;
    if (sum > 0.0 && std::isfinite(sum)) {
        cell.inv_sum = 1.0 / sum;
        for (uint32_t i = 0; i < cell.count; ++i) out[i] = float(cdf[i] * cell.inv_sum);
    } else {
        cell.inv_sum = 0.0;  // no usable target: uniform over the kept lights
        for (uint32_t i = 0; i < cell.count; ++i) out[i] = float(double(i + 1) / double(cell.count));
    }
    if (cell.count > 0) out[cell.count - 1] = 1.f;
    if (cell.count == 0) cell.valid = false;
}

// ---- The session's use: per-scene lights, per-frame cells from the G-buffer ---------------------

void RestirSession::ensure_cell_lights() {
    if (m_params.presampling.local_light_sampling != LocalLightSampling::Cells) return;
    if (m_cell_lights_for == m_scene.get()) return;
    m_light_cells.set_lights(m_scene->lights(), m_scene->scene_radius(), m_local_lights, m_local_pmf);
    m_cell_lights_for = m_scene.get();
}

void RestirSession::build_light_cells() {
    const PresamplingParams& pp = m_params.presampling;
    if (pp.local_light_sampling != LocalLightSampling::Cells || m_local_lights.empty()) {
        m_light_cells.clear();
        return;
    }
    const uint32_t cs = pp.cell_size;
    const uint32_t cx = (m_width + cs - 1) / cs, cy = (m_height + cs - 1) / cs;
    std::vector<LightCells::Bounds> bounds(uint64_t(cx) * cy);
    for (uint32_t y = 0; y < m_height; ++y)
        for (uint32_t x = 0; x < m_width; ++x) {
            const GPixel& g = m_g[uint64_t(y) * m_width + x];
            if (g.valid) bounds[uint64_t(y / cs) * cx + x / cs].add(g.p);
        }
    m_light_cells.build(cx, cy, bounds, pp, resolve_thread_count(m_params.frame.threads));
}

CellShares RestirSession::cell_shares(const LightCells::Cell& cell) const {
    const PresamplingParams& pp = m_params.presampling;
    CellShares s;
    s.table = cell.count > 0 ? pp.cell_share : 0.f;
    // The power distribution keeps at least 5 %: it alone reaches a light outside the octree.
    s.far = cell.far_valid ? std::min(pp.cell_far_share, std::max(0.f, 0.95f - s.table)) : 0.f;
    return s;
}

double RestirSession::cell_light_pmf(const LightCells::Cell& cell, uint32_t light) const {
    const CellShares s = cell_shares(cell);
    return (1.0 - double(s.table) - double(s.far)) * double(m_local_pmf[light]) +
           double(s.table) * m_light_cells.pmf(cell, light) + double(s.far) * m_light_cells.far_pmf(cell, light);
}

}  // namespace restir
