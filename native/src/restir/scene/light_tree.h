// Light tree: light selection that respects distance and orientation.
//
// Implements the light BVH of Estevez & Kulla, "Importance Sampling of Many Lights with Adaptive
// Tree Splitting" (HPG 2018), in the form Cycles ships (no splitting, one light per sample):
// - every node bounds its emitters' positions (box), emission directions (orientation cone with
//   axis, theta_o = spread of the normals, theta_e = emission spread around each normal) and
//   total power (light_power(): mean over RGB);
// - the tree is built top-down with binned SAOH (paper §4.4: cost = power x orientation measure
//   M_Omega x box area, 12 bins per axis, regularised by the box's aspect);
// - a sample descends from the root choosing a child with probability proportional to its
//   importance for the receiver (paper §4.1 eq. 3: power x cos of the smallest incidence angle x
//   cos of the smallest emission angle / distance^2). As Cycles does, the probability is the
//   mean of the one from this upper-bound importance and one from a lower-bound importance
//   (largest angles), which keeps a child from being starved when its box is large.
//
// As in Cycles, the emissive triangles of one instance are one object at the top of the tree,
// their own subtree below it (Cycles does this for instancing; here it gives every object a fair
// share near the root).
//
// Deviations from Cycles, on purpose:
// - one emitter per leaf, so pmf(light) is the product of the child probabilities on the light's
//   path (kept as parent links) and is recomputed exactly, bit for bit, for MIS;
// - the infinite lights (sun, world) are not in the tree: they are chosen first with their share
//   of the scene's power, as the power distribution does, then by power among themselves;
// - two-sided emissive triangles get theta_o = pi around their normal (Cycles: an in-plane axis
//   with theta_o = pi/2): the same bound, and cone merges of such triangles need no trigonometry;
// - each split gives a child that may contribute at least 1e-3 (a defensive floor, as the power
//   distribution's mixture): importance knows nothing of occlusion;
// - every angle test carries a small margin: a light the importance calls invisible must truly
//   contribute nothing (importance 0 is a pmf of 0, the only way the tree could be biased).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "restir/core/math.h"
#include "restir/scene/light.h"

namespace restir {

class Scene;

// Bounds of a set of emission directions: every emitter normal lies within theta_o of `axis`,
// and each emits within theta_e of its normal (Estevez & Kulla §4.1).
struct OrientationCone {
    Vec3 axis{0.f, 0.f, 1.f};
    float theta_o = 0.f;
    float theta_e = 0.f;
    float cos_o = 1.f;  // cos(theta_o), kept in step by merge_cones (its containment test)
};
float angle_between(Vec3 a, Vec3 b);  // unit vectors, accurate near 0 and pi
OrientationCone merge_cones(const OrientationCone& a, const OrientationCone& b);
// M_Omega of the paper (eq. 1): the measure of the cone of directions the cluster can emit into.
float cone_measure(const OrientationCone& c);

// Bounds of one emitter as the tree sees them. `valid` is false for lights the tree leaves out
// (infinite lights, disabled or zero-power ones).
struct EmitterBounds {
    Vec3 bmin, bmax;
    OrientationCone cone;
    float energy = 0.f;
    bool valid = false;
};
EmitterBounds emitter_bounds(const LightDesc& l, float scene_radius);

class LightTree {
  public:
    struct Node {
        Vec3 bmin, bmax;
        Vec3 axis;
        float energy = 0.f;
        // Cone terms needed at query time, precomputed at build time.
        float cos_o = 1.f, sin_o = 0.f;
        float cos_oe = 1.f;         // cos(theta_o + theta_e), -1 if the sum reaches pi
        float cos_e_minus_o = 1.f;  // cos(theta_e - theta_o) if theta_e >= theta_o
        bool e_below_o = false;     // theta_e < theta_o (lower bound on emission is then 0)
        bool omni = false;          // theta_o >= pi: every direction
        int32_t child = -1;         // inner: left child (right = child + 1); leaf: -1
        int32_t light = -1;         // leaf: scene light index
        int32_t parent = -1;
    };

    struct Selection {
        int32_t light = -1;  // scene light index, -1 = nothing to sample
        float pmf = 0.f;
    };

    // Builds over `lights` (the scene's list: local lights enter the tree, infinite ones the
    // separate power table). O(N log N).
    LightTree(const std::vector<LightDesc>& lights, float scene_radius);

    // Selects a light for the receiver (ctx.n may be zero: no incidence term). `u` in [0, 1)
    // should carry more than 24 bits: each level rescales it (48 bits from two floats suffice).
    Selection sample(const LightSampleContext& ctx, double u) const;
    // Exactly the probability sample() would have chosen `light` with (0 if it never would).
    float pmf(const LightSampleContext& ctx, uint32_t light) const;

    // The same restricted to the local lights (no infinite-light share): ReSTIR's local
    // candidates would use these.
    Selection sample_local(const LightSampleContext& ctx, double u) const;
    float pmf_local(const LightSampleContext& ctx, uint32_t light) const;

    bool empty() const { return m_nodes.empty() && m_infinite.empty(); }
    uint32_t num_nodes() const { return uint32_t(m_nodes.size()); }
    uint32_t num_local() const { return m_num_local; }
    uint32_t depth() const { return m_depth; }
    double build_ms() const { return m_build_ms; }
    float infinite_share() const { return m_p_infinite; }
    const std::vector<Node>& nodes() const { return m_nodes; }

    // Probability of descending to the first child (in [0, 1]), or a negative number if neither
    // child can contribute. Public for the tests.
    double left_probability(const LightSampleContext& ctx, const Node& parent) const;

  private:
    struct Prim;
    void build(std::vector<Prim>& top, std::vector<Prim>& members);

    std::vector<Node> m_nodes;             // [0] = root
    std::vector<int32_t> m_light_leaf;     // scene light -> leaf node, -1 = not in the tree
    std::vector<uint32_t> m_infinite;      // scene indices of the infinite lights
    std::vector<double> m_infinite_cdf;    // their power CDF, normalised
    std::vector<float> m_infinite_pmf;     // per entry of m_infinite
    std::vector<int32_t> m_infinite_slot;  // scene light -> entry of m_infinite, -1
    float m_p_infinite = 0.f;              // probability of choosing an infinite light
    uint32_t m_num_local = 0;
    uint32_t m_depth = 0;
    double m_build_ms = 0.0;
};

// The tree of a committed scene, built on first use and shared by every caller while the scene
// lives (thread-safe; a few scenes are cached, keyed by identity and checked through weak_ptr,
// so an address reused by a new scene never returns a stale tree).
std::shared_ptr<const LightTree> light_tree_for(const std::shared_ptr<const Scene>& scene);

}  // namespace restir
