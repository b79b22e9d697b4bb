// Light cells: a light distribution for each screen block's surfaces (docs/light-cells.md; after
// RTXDI's ReGIR, Boksansky, Jukarainen and Wyman 2021, Ray Tracing Gems II ch. 23).
//
// Per scene, set_lights() records each local light's bounds (light_tree.h EmitterBounds) and
// sorts the lights by the Morton code of their centres: an implicit octree whose voxels are
// ranges of that order. Per frame, build() turns each cell's surface bounds into a sphere and
// finds its neighbourhood: the 3x3x3 voxels around the centre at the finest level that holds
// min_lights lights and whose voxels are no smaller than the sphere's radius (so that the
// neighbourhood holds the whole sphere). Of those it keeps at most max_lights (the largest cell targets), and weighs
// them: each octree level from that neighbourhood down to the finest one that still holds a
// light gets an equal part, shared by its lights in proportion to the cell target (power x
// orientation / distance^2). Nearest lights so keep a fair share however bright the farther
// ones are (the walls between them are not seen).
//
// sample() and pmf() are exact inverses: pmf(cell, light) is the light's step of the stored
// (float) CDF, the probability that sample() with a uniform u returns it, and 0 for every light
// the cell does not hold.
//
// The far field gives the lights beyond the table a share that falls with distance, as a light
// tree's upper levels do: per scene, the non-empty voxels of one coarse octree level (the finest
// with at most k_far_voxels of them); per cell (per g x g cells at high resolution), a distribution
// over those voxels (voxel energy / (distance^2 + radii^2)); within a voxel, a light in proportion
// to its energy. sample_far() and
// far_pmf() are exact inverses too, and every light in the octree has a positive far_pmf. The
// session mixes table, far field and power distribution (which covers the rest).
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/sampling.h"
#include "restir/restir/params.h"
#include "restir/scene/light.h"

namespace restir {

// How a pixel's local-light candidates are split between its cell's table, its far field and
// the power distribution (the rest, at least 5 %).
struct CellShares {
    float table = 0.f;
    float far = 0.f;
};

class LightCells {
  public:
    // Surfaces of one cell: the bounding box of its valid G-buffer positions.
    struct Bounds {
        Vec3 lo{3e38f}, hi{-3e38f};
        bool valid = false;
        void add(Vec3 p) {
            lo = vmin(lo, p);
            hi = vmax(hi, p);
            valid = true;
        }
    };
    struct Cell {
        Vec3 center;                         // centre of the surfaces' bounding box
        float radius = 0.f;                  // its half diagonal
        uint32_t q[3] = {0, 0, 0};           // the centre, quantised as the lights' centres
        uint32_t level = 0, level_fine = 0;  // widest and finest neighbourhood levels
        uint32_t first = 0, count = 0;       // its lights in entries() / the CDF
        // Weight of a light = cell target x level_weight[finest level of the light - level].
        double level_weight[22] = {};
        double inv_sum = 0.0;    // 1 / sum of the weights (0: uniform over the lights)
        uint32_t far_first = 0;  // its far-field CDF in m_far_cdf (shared by g x g cells)
        bool far_valid = false;  // the far field can be sampled for this cell
        bool valid = false;      // the cell has surfaces and lights
    };

    // Per scene: the local lights (scene indices) and their power pmf; a light with pmf 0 or
    // unbounded extent enters no cell.
    void set_lights(const std::vector<LightDesc>& lights, float scene_radius, const std::vector<uint32_t>& local,
                    const std::vector<float>& local_pmf);
    // Per frame: one cell per entry of `bounds` (cells_x x cells_y of them).
    void build(uint32_t cells_x, uint32_t cells_y, const std::vector<Bounds>& bounds, const PresamplingParams& pp,
               unsigned threads);
    void clear();

    bool empty() const { return m_cells.empty(); }
    uint32_t cells_x() const { return m_cells_x; }
    uint32_t cells_y() const { return m_cells_y; }
    const Cell& cell(uint64_t c) const { return m_cells[c]; }
    size_t num_lights() const { return m_morton_light.size(); }
    const uint32_t* entries(const Cell& c) const { return m_entry.data() + c.first; }

    // A light of the cell for u in [0, 1) (cell.count > 0).
    uint32_t sample(const Cell& c, float u) const;
    // Probability that sample() returns `light`; 0 for a light the cell does not hold.
    double pmf(const Cell& c, uint32_t light) const;
    // Hints the cache that pmf(c, light) will soon be asked (its per-light record).
    void prefetch(uint32_t light) const {
        if (light < m_emitter.size()) __builtin_prefetch(&m_emitter[light]);
    }
    // The cell target of a light: power x orientation factor / (distance^2 + radii^2), positive
    // for every light with power (a light facing away keeps 1e-3 of it).
    float target(const Cell& c, uint32_t light) const;

    // Far field (c.far_valid): a voxel for u_voxel, then one of its lights by energy (an alias
    // table: u_light picks the bucket, v_light the acceptance test).
    uint32_t sample_far(const Cell& c, float u_voxel, float u_light, float v_light) const {
        return far_resolve(far_bucket(c, u_voxel, u_light), v_light);
    }
    // sample_far() in two steps, for callers that overlap the table reads of several draws.
    uint32_t far_bucket(const Cell& c, float u_voxel, float u_light) const;
    void prefetch_far_bucket(uint32_t b) const {
        __builtin_prefetch(&m_far_prob[b]);
        __builtin_prefetch(&m_far_alias[b]);
    }
    uint32_t far_resolve(uint32_t b, float v_light) const {
        return m_morton_light[v_light < m_far_prob[b] ? b : m_far_alias[b]];
    }
    // Probability that sample_far() returns `light` (0 for a light in no voxel).
    double far_pmf(const Cell& c, uint32_t light) const;
    void prefetch_far(uint32_t light) const {
        if (light < m_light_far.size()) __builtin_prefetch(&m_light_far[light]);
    }
    size_t num_far_voxels() const { return m_far.size(); }

  private:
    struct Emitter {
        Vec3 center;
        float radius = 0.f;
        Vec3 axis{0.f, 0.f, 1.f};
        float theta_o = 0.f, theta_e = 0.f;
        float energy = 0.f;         // 0 = in no cell
        uint32_t q[3] = {0, 0, 0};  // centre quantised to 21 bits per axis
    };
    // One voxel of the far field's level: a range of the Morton order and its lights' bounds.
    struct FarVoxel {
        uint32_t b = 0, e = 0;  // m_morton_light[b, e)
        Vec3 center;
        float radius = 0.f;
        double energy = 0.0;  // sum of its lights' energy
    };
    uint32_t light_level(const Cell& c, uint32_t light) const;
    void build_cell(Cell& cell, const Bounds& b, uint32_t room, uint32_t want);
    void build_far_field();
    // The far-field CDF of a sphere into cdf (num_far_voxels() floats); false if none.
    bool build_far_cdf(Vec3 center, float radius, float* cdf) const;

    std::vector<Emitter> m_emitter;        // by scene light index
    std::vector<uint64_t> m_morton_code;   // sorted
    std::vector<uint32_t> m_morton_light;  // scene light index, in Morton order
    Vec3 m_lo;
    float m_scale = 0.f;
    std::vector<Cell> m_cells;
    std::vector<uint32_t> m_entry;       // per cell: its lights, ascending scene index
    std::vector<float> m_cdf;            // and their cumulative weight, normalised
    std::vector<FarVoxel> m_far;         // far-field voxels, in Morton order
    std::vector<uint32_t> m_light_far;   // by scene light index: its far voxel (~0u: none)
    std::vector<float> m_light_far_pmf;  // by scene light index: its pmf within its voxel
    std::vector<float> m_far_prob;       // per Morton position: its voxel's alias table,
    std::vector<uint32_t> m_far_alias;   //   the alias as a Morton position
    std::vector<float> m_far_cdf;        // per cell: cumulative voxel weights, normalised
    uint32_t m_cells_x = 0, m_cells_y = 0;
};

}  // namespace restir
