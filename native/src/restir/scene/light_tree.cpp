// Light tree (see light_tree.h for the method, the paper and the deviations from Cycles).
#include "restir/scene/light_tree.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>

#include "restir/core/sanitize.h"
#include "restir/scene/scene.h"

namespace restir {

namespace {

constexpr int k_bins = 12;            // per axis, as Cycles
constexpr uint32_t k_max_depth = 64;  // beyond this, median splits (bounded depth for pmf())
constexpr double k_big = 1e300;       // stands in for an infinite or NaN importance
constexpr double k_defensive = 1e-3;  // least probability of a child that may contribute

// Angular safety margins: float rounding must never turn a contributing light invisible.
constexpr float k_cone_margin = 1e-5f;   // rad added to merged / derived cone angles
constexpr float k_cos_u_margin = 4e-6f;  // subtracted from cos(theta_u)

float safe_acos(float c) { return std::acos(clampf(c, -1.f, 1.f)); }

}  // namespace

// Angle between unit vectors, accurate near 0 and pi (acos of a rounded dot product is off by
// ~3e-4 rad there, more than the margins below).
float angle_between(Vec3 a, Vec3 b) { return 2.f * std::atan2(length(a - b), length(a + b)); }

namespace {

// A unit vector perpendicular to n.
Vec3 any_perpendicular(Vec3 n) { return Frame::from_normal(n).t; }

}  // namespace

OrientationCone merge_cones(const OrientationCone& in_a, const OrientationCone& in_b) {
    // Estevez & Kulla §4.1 (Algorithm 1): the smallest cone around both, spread by theta_o.
    const bool swap = in_a.theta_o < in_b.theta_o;
    const OrientationCone& a = swap ? in_b : in_a;
    const OrientationCone& b = swap ? in_a : in_b;
    OrientationCone r;
    r.theta_e = std::max(a.theta_e, b.theta_e);
    r.axis = a.axis;
    if (a.theta_o >= k_pi) {
        r.theta_o = k_pi;
        r.cos_o = -1.f;
        return r;
    }
    const bool same_axis = a.axis.x == b.axis.x && a.axis.y == b.axis.y && a.axis.z == b.axis.z;
    // Fast path (no trigonometry), the common case inside large clusters: a single direction
    // clearly inside a's cone (the 1e-6 keeps rounding of the dot product on the safe side).
    if (b.theta_o == 0.f && !same_axis && dot(a.axis, b.axis) >= a.cos_o + 1e-6f) {
        r.theta_o = a.theta_o;
        r.cos_o = a.cos_o;
        return r;
    }
    const float cos_d = clampf(dot(a.axis, b.axis), -1.f, 1.f);
    const float theta_d = same_axis ? 0.f : angle_between(a.axis, b.axis);
    if (std::min(theta_d + b.theta_o, k_pi) <= a.theta_o) {
        r.theta_o = a.theta_o;
        r.cos_o = a.cos_o;
        return r;
    }
    const float theta_o = 0.5f * (a.theta_o + theta_d + b.theta_o);
    if (theta_o >= k_pi) {
        r.theta_o = k_pi;
        r.cos_o = -1.f;
        return r;
    }
    // Rotate a's axis towards b's by theta_o - a.theta_o.
    const float theta_r = theta_o - a.theta_o;
    Vec3 ortho = b.axis - a.axis * cos_d;
    const float lo = length(ortho);
    ortho = lo > 1e-6f ? ortho / lo : any_perpendicular(a.axis);
    r.axis = safe_normalize(a.axis * std::cos(theta_r) + ortho * std::sin(theta_r), a.axis);
    r.theta_o = std::min(k_pi, theta_o + k_cone_margin);
    r.cos_o = std::cos(r.theta_o);
    return r;
}

float cone_measure(const OrientationCone& c) {
    const float theta_w = std::min(c.theta_o + c.theta_e, k_pi);
    const float co = std::cos(c.theta_o), so = std::sin(c.theta_o);
    return k_two_pi * (1.f - co) +
           0.5f * k_pi * (2.f * theta_w * so - std::cos(c.theta_o - 2.f * theta_w) - 2.f * c.theta_o * so + co);
}

EmitterBounds emitter_bounds(const LightDesc& l, float scene_radius) {
    EmitterBounds b;
    if (!l.enabled || light_is_infinite(l)) return b;
    const double power = light_power(l, scene_radius);
    if (!(power > 0.0)) return b;
    b.energy = float(std::min(power, double(std::numeric_limits<float>::max())));
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            b.bmin = l.position - Vec3(l.radius);
            b.bmax = l.position + Vec3(l.radius);
            if (l.type == LightType::Point) {
                b.cone = {l.direction, k_pi, 0.5f * k_pi, -1.f};
                break;
            }
            // The cone is evaluated in the light's scaled frame (light.cpp spot_attenuation): a
            // world angle's tangent is at most max(|u|, |v|) times the local one when the axes are
            // orthogonal; square spots reach sqrt(2) further at the corners. Sheared frames get
            // the whole sphere (a valid, if loose, bound).
            const float half = safe_acos(l.cos_spot);
            const float lu = length(l.axis_u), lv = length(l.axis_v);
            float scale = 1.f;
            bool bounded = true;
            if (lu > 0.f && lv > 0.f) {
                const float tol = 1e-4f;
                bounded = std::fabs(dot(l.axis_u, l.axis_v)) <= tol * lu * lv &&
                          std::fabs(dot(l.axis_u, l.direction)) <= tol * lu &&
                          std::fabs(dot(l.axis_v, l.direction)) <= tol * lv;
                scale = std::max(lu, lv) * (1.f + 2.f * tol);
            }
            if (l.spot_square) scale *= 1.41421356f;
            const float theta_e =
                bounded ? std::atan(scale * std::tan(std::min(half, 0.5f * k_pi))) * (1.f + 1e-5f) + k_cone_margin
                        : k_pi;
            b.cone = {l.direction, 0.f, std::min(theta_e, k_pi), 1.f};
            break;
        }
        case LightType::Rect: {
            Vec3 lo(3e38f), hi(-3e38f);
            for (int su = -1; su <= 1; su += 2)
                for (int sv = -1; sv <= 1; sv += 2) {
                    const Vec3 p = l.position + l.axis_u * float(su) + l.axis_v * float(sv);
                    lo = vmin(lo, p);
                    hi = vmax(hi, p);
                }
            b.bmin = lo;
            b.bmax = hi;
            b.cone = {l.direction, 0.f, 0.5f * k_pi, 1.f};
            break;
        }
        case LightType::Disk: {
            // Ellipse p + u cos t + v sin t: per-axis half extent sqrt(u_i^2 + v_i^2).
            const Vec3 e(std::sqrt(sqr(l.axis_u.x) + sqr(l.axis_v.x)), std::sqrt(sqr(l.axis_u.y) + sqr(l.axis_v.y)),
                         std::sqrt(sqr(l.axis_u.z) + sqr(l.axis_v.z)));
            b.bmin = l.position - e;
            b.bmax = l.position + e;
            b.cone = {l.direction, 0.f, 0.5f * k_pi, 1.f};
            break;
        }
        case LightType::Triangle: {
            const Vec3 p1 = l.position + l.axis_u, p2 = l.position + l.axis_v;
            b.bmin = vmin(l.position, vmin(p1, p2));
            b.bmax = vmax(l.position, vmax(p1, p2));
            b.cone = {l.direction, k_pi, 0.5f * k_pi, -1.f};  // two-sided
            break;
        }
        default:
            return b;
    }
    b.valid = is_finite(b.bmin) && is_finite(b.bmax) && is_finite(b.cone.axis);
    return b;
}

namespace {

struct Bounds {
    Vec3 bmin{3e38f}, bmax{-3e38f};
    OrientationCone cone;
    double energy = 0.0;
    bool empty = true;
    void add(const EmitterBounds& e) {
        bmin = vmin(bmin, e.bmin);
        bmax = vmax(bmax, e.bmax);
        cone = empty ? e.cone : merge_cones(cone, e.cone);
        energy += e.energy;
        empty = false;
    }
    void add(const Bounds& o) {
        if (o.empty) return;
        bmin = vmin(bmin, o.bmin);
        bmax = vmax(bmax, o.bmax);
        cone = empty ? o.cone : merge_cones(cone, o.cone);
        energy += o.energy;
        empty = false;
    }
    double area() const {
        if (empty) return 0.0;
        const Vec3 d = bmax - bmin;
        return 2.0 * (double(d.x) * d.y + double(d.y) * d.z + double(d.z) * d.x);
    }
};

}  // namespace

// One emitter as the builder moves it: records are partitioned in place, so every pass over a
// node's range reads memory in order.
struct LightTree::Prim {
    EmitterBounds b;
    Vec3 centroid;
    uint32_t id;
    // A whole emissive object (Cycles' mesh-light subtree): its triangles are members
    // [group_begin, group_end) of the member array, split below this prim's leaf.
    uint32_t group_begin = 0, group_end = 0;
};

namespace {

void fill_node(LightTree::Node& n, Vec3 bmin, Vec3 bmax, const OrientationCone& c, double energy) {
    n.bmin = bmin;
    n.bmax = bmax;
    n.axis = c.axis;
    n.energy = float(std::min(energy, double(std::numeric_limits<float>::max())));
    n.omni = c.theta_o >= k_pi;
    n.cos_o = std::cos(c.theta_o);
    n.sin_o = std::sin(c.theta_o);
    n.cos_oe = c.theta_o + c.theta_e >= k_pi ? -1.f : std::cos(c.theta_o + c.theta_e);
    n.e_below_o = c.theta_e < c.theta_o;
    n.cos_e_minus_o = n.e_below_o ? 1.f : std::cos(c.theta_e - c.theta_o);
}

struct Importance {
    double max = 0.0, min = 0.0;
};

// Estevez & Kulla eq. 3 with Cycles' lower bound (light_tree_importance): upper bound from the
// smallest incidence and emission angles over the node's box, lower bound from the largest.
Importance node_importance(const LightSampleContext& ctx, const LightTree::Node& nd) {
    Importance r;
    if (!(nd.energy > 0.f)) return r;
    const Vec3 c = 0.5f * (nd.bmin + nd.bmax);
    const Vec3 ext = nd.bmax - c;
    const Vec3 to_c = c - ctx.p;
    const float n_len2 = length_sq(ctx.n);
    const bool has_n = n_len2 > 0.f;
    Vec3 n = ctx.n;
    if (has_n) {
        n = n / std::sqrt(n_len2);
        // The whole box below the receiver's tangent plane: nothing there reaches a reflective
        // surface (Bsdf::eval needs wi above the shading normal). Margin: rounding only.
        const Vec3 an(std::fabs(n.x), std::fabs(n.y), std::fabs(n.z));
        const float margin = 1e-5f * (max_abs(to_c) + max_abs(ext)) + 1e-30f;
        if (!(dot(n, to_c) + dot(an, ext) > -margin)) return r;
    }
    const float d2 = length_sq(to_c);
    const float d = std::sqrt(d2);
    const Vec3 p = ctx.p;
    const bool inside = (p.x > nd.bmin.x && p.y > nd.bmin.y && p.z > nd.bmin.z && p.x < nd.bmax.x && p.y < nd.bmax.y &&
                         p.z < nd.bmax.z) ||
                        !(d > 0.f);
    Vec3 dir(0.f, 0.f, 1.f);
    float cos_u = -1.f;
    if (!inside) {
        dir = to_c / d;
        cos_u = 1.f;
        for (int i = 0; i < 8; ++i) {
            const Vec3 corner((i & 1) ? nd.bmax.x : nd.bmin.x, (i & 2) ? nd.bmax.y : nd.bmin.y,
                              (i & 4) ? nd.bmax.z : nd.bmin.z);
            const Vec3 pc = corner - p;
            const float l2 = length_sq(pc);
            if (l2 > 0.f) cos_u = std::min(cos_u, dot(dir, pc) / std::sqrt(l2));
        }
        cos_u = std::max(-1.f, cos_u - k_cos_u_margin);
    }
    const float sin_u = safe_sqrt(1.f - cos_u * cos_u);

    float cos_min_inc = 1.f, cos_max_inc = 1.f;
    if (has_n) {
        const float cos_i = clampf(dot(dir, n), -1.f, 1.f);
        const float sin_i = safe_sqrt(1.f - cos_i * cos_i);
        cos_min_inc = cos_i >= cos_u ? 1.f : cos_i * cos_u + sin_i * sin_u;  // cos(max(theta_i - theta_u, 0))
        if (cos_min_inc < 0.f) return r;
        cos_max_inc = std::max(cos_i * cos_u - sin_i * sin_u, 0.f);  // cos(min(theta_i + theta_u, pi))
    }

    // Omnidirectional clusters: no emission-angle bound, and (as Cycles, theta_e < theta_o) no
    // lower bound at all, so their splits lean half-way to uniform. That is what finds a near,
    // dim light among far, bright ones when those are occluded (the tree cannot see occlusion).
    float cos_min_out = 1.f, cos_max_out = 0.f;
    if (!nd.omni) {
        const float cos_t = clampf(dot(nd.axis, -dir), -1.f, 1.f);
        const float sin_t = safe_sqrt(1.f - cos_t * cos_t);
        const float cos_tmu = cos_t * cos_u + sin_t * sin_u;  // cos(theta - theta_u)
        if (inside || cos_t >= cos_u || cos_tmu >= nd.cos_o) {
            cos_min_out = 1.f;
        } else if (nd.cos_oe <= -1.f || cos_tmu > nd.cos_oe) {
            const float sin_tmu = safe_sqrt(1.f - cos_tmu * cos_tmu);
            // cos(theta - theta_u - theta_o); floored: visible clusters keep a positive weight.
            cos_min_out = std::max(cos_tmu * nd.cos_o + sin_tmu * nd.sin_o, 1e-4f);
        } else {
            return r;  // every emitter faces away (theta - theta_o - theta_u > theta_e)
        }
        const float cos_tpu = cos_t * cos_u - sin_t * sin_u;  // cos(theta + theta_u)
        if (nd.e_below_o || cos_t < 0.f || cos_u < 0.f || cos_tpu < nd.cos_e_minus_o) {
            cos_max_out = 0.f;
        } else {
            const float sin_tpu = safe_sqrt(1.f - cos_tpu * cos_tpu);
            cos_max_out = std::max(cos_tpu * nd.cos_o - sin_tpu * nd.sin_o, 0.f);
        }
    }
    // Distance clamped to a quarter of the box diagonal, as Cycles: inside or next to a large
    // cluster 1/d^2 says nothing.
    const double dist = std::max(double(d), 0.5 * double(length(ext)));
    const double inv_d2 = 1.0 / std::max(dist * dist, 1e-300);
    r.max = double(nd.energy) * cos_min_inc * cos_min_out * inv_d2;
    r.min = std::min(r.max, double(nd.energy) * cos_max_inc * cos_max_out * inv_d2);
    if (!(r.max <= k_big)) r.max = k_big;  // +Inf or NaN: treat as most important
    if (!(r.min >= 0.0)) r.min = 0.0;
    return r;
}

}  // namespace

double LightTree::left_probability(const LightSampleContext& ctx, const Node& parent) const {
    const Importance l = node_importance(ctx, m_nodes[size_t(parent.child)]);
    const Importance r = node_importance(ctx, m_nodes[size_t(parent.child) + 1]);
    const double total_max = l.max + r.max;
    if (!(total_max > 0.0)) return -1.0;
    // Cycles' get_left_probability: the mean of the upper- and lower-bound probabilities; with no
    // lower bound, 1/2 for each child that may contribute.
    const double p_max = l.max / total_max;
    const double total_min = l.min + r.min;
    const double p_min = total_min > 0.0 ? l.min / total_min : 0.5 * (double(l.max > 0.0) + double(r.max == 0.0));
    const double p = 0.5 * (p_max + p_min);
    // Defensive floor, as the power distribution's mixture (reliability S11): a child that may
    // contribute keeps at least k_defensive of its parent's probability, so a 1e-9 light next to a
    // 1e9 one is still found when the bright one is occluded (the tree cannot know it is).
    if (l.max > 0.0 && r.max > 0.0) return std::min(std::max(p, k_defensive), 1.0 - k_defensive);
    return p;
}

LightTree::LightTree(const std::vector<LightDesc>& lights, float scene_radius) {
    const auto t0 = std::chrono::steady_clock::now();
    m_light_leaf.assign(lights.size(), -1);
    m_infinite_slot.assign(lights.size(), -1);
    std::vector<Prim> prims;
    std::vector<int64_t> group_of;  // per prim: the instance of an emissive triangle, else unique
    double local_power = 0.0, infinite_power = 0.0;
    std::vector<double> inf_w;
    for (uint32_t i = 0; i < lights.size(); ++i) {
        const LightDesc& l = lights[i];
        if (light_is_infinite(l)) {
            const double w = l.enabled ? light_power(l, scene_radius) : 0.0;
            if (w > 0.0 && std::isfinite(w)) {
                m_infinite_slot[i] = int32_t(m_infinite.size());
                m_infinite.push_back(i);
                inf_w.push_back(w);
                infinite_power += w;
            }
            continue;
        }
        const EmitterBounds b = emitter_bounds(l, scene_radius);
        if (b.valid) {
            prims.push_back({b, 0.5f * (b.bmin + b.bmax), i});
            local_power += b.energy;
            group_of.push_back(l.type == LightType::Triangle ? int64_t(l.instance) : -1 - int64_t(i));
        }
    }
    m_num_local = uint32_t(prims.size());
    if (!m_infinite.empty()) {
        double acc = 0.0;
        for (size_t k = 0; k < inf_w.size(); ++k) {
            acc += inf_w[k];
            m_infinite_cdf.push_back(acc / infinite_power);
            m_infinite_pmf.push_back(float(inf_w[k] / infinite_power));
        }
        m_infinite_cdf.back() = 1.0;
        // The share of the infinite lights from their power against the local lights' is a guess
        // that does not look at the receiver (the world's power grows with the scene's radius
        // squared: one far-away triangle makes it swamp every lamp). Neither side gets less than
        // k_min_share, so a wrong guess costs at most 1 / (1 - k_min_share) in variance on one
        // side instead of starving the other (a defensive mixture; the pmf stays exact).
        constexpr double k_min_share = 0.05;
        const double share = infinite_power / (infinite_power + local_power);
        m_p_infinite =
            prims.empty() ? 1.f : float(std::clamp(std::isfinite(share) ? share : 0.5, k_min_share, 1.0 - k_min_share));
    }
    if (!prims.empty()) {
        // Emissive triangles of one instance form one object: the top of the tree splits objects
        // (analytic lights are objects of their own), each object's subtree its triangles. As in
        // Cycles, every object then gets a fair share near the root, whatever its triangle count:
        // that is what finds a lamp among thousands of bright triangles it cannot see.
        std::vector<uint32_t> order(prims.size());
        for (uint32_t k = 0; k < order.size(); ++k) order[k] = k;
        std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return group_of[a] < group_of[b]; });
        std::vector<Prim> members, top;
        members.reserve(prims.size());
        for (uint32_t k = 0; k < order.size();) {
            uint32_t e = k + 1;
            while (e < order.size() && group_of[order[e]] == group_of[order[k]]) ++e;
            if (e - k == 1) {
                top.push_back(prims[order[k]]);
            } else {
                Bounds g;
                Prim gp = prims[order[k]];
                gp.group_begin = uint32_t(members.size());
                for (uint32_t j = k; j < e; ++j) {
                    members.push_back(prims[order[j]]);
                    g.add(prims[order[j]].b);
                }
                gp.group_end = uint32_t(members.size());
                gp.b.bmin = g.bmin;
                gp.b.bmax = g.bmax;
                gp.b.cone = g.cone;
                gp.b.energy = float(std::min(g.energy, double(std::numeric_limits<float>::max())));
                gp.centroid = 0.5f * (g.bmin + g.bmax);
                top.push_back(gp);
            }
            k = e;
        }
        build(top, members);
    }
    m_build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LightTree::build(std::vector<Prim>& top, std::vector<Prim>& members) {
    struct Task {
        int32_t node;
        uint32_t begin, end, depth;
        Bounds b;      // the range's bounds (computed by the parent's split)
        bool members;  // range of the member array (one object's triangles), else of `top`
    };
    m_nodes.reserve(2 * (top.size() + members.size()));
    m_nodes.emplace_back();
    Bounds root;
    for (const Prim& pr : top) root.add(pr.b);
    std::vector<Task> stack;
    stack.push_back({0, 0, uint32_t(top.size()), 0, root, false});

    while (!stack.empty()) {
        Task t = std::move(stack.back());
        stack.pop_back();
        m_depth = std::max(m_depth, t.depth);
        std::vector<Prim>& prims = t.members ? members : top;
        if (t.end - t.begin == 1 && prims[t.begin].group_end > prims[t.begin].group_begin) {
            // An object: its triangles continue the tree from this node.
            const Prim& g = prims[t.begin];
            Bounds b;
            b.bmin = g.b.bmin;
            b.bmax = g.b.bmax;
            b.cone = g.b.cone;
            b.energy = g.b.energy;
            b.empty = false;
            stack.push_back({t.node, g.group_begin, g.group_end, t.depth, b, true});
            continue;
        }
        if (t.end - t.begin == 1) {
            const uint32_t id = prims[t.begin].id;
            const EmitterBounds& e = prims[t.begin].b;
            Node& n = m_nodes[size_t(t.node)];
            fill_node(n, e.bmin, e.bmax, e.cone, e.energy);
            n.light = int32_t(id);
            m_light_leaf[id] = t.node;
            continue;
        }
        fill_node(m_nodes[size_t(t.node)], t.b.bmin, t.b.bmax, t.b.cone, t.b.energy);

        Vec3 cmin(3e38f), cmax(-3e38f);
        for (uint32_t k = t.begin; k < t.end; ++k) {
            const Vec3 c = prims[k].centroid;
            cmin = vmin(cmin, c);
            cmax = vmax(cmax, c);
        }
        const Vec3 cext = cmax - cmin;
        const float max_ext = max_comp(cext);

        // Binned SAOH (Estevez & Kulla §4.4): cost = energy x M_Omega x area, times Cycles'
        // aspect regulariser max_extent / extent_axis.
        int best_axis = -1, best_bin = -1;
        Bounds best_left, best_right;
        if (max_ext > 0.f && t.depth < k_max_depth) {
            Bounds bins[3][k_bins];
            for (uint32_t k = t.begin; k < t.end; ++k) {
                const Vec3 c = prims[k].centroid;
                for (int a = 0; a < 3; ++a) {
                    if (!(cext[a] > 0.f)) continue;
                    const int bi = std::min(int(float(k_bins) * (c[a] - cmin[a]) / cext[a]), k_bins - 1);
                    bins[a][std::max(bi, 0)].add(prims[k].b);
                }
            }
            double best_cost = std::numeric_limits<double>::infinity();
            for (int a = 0; a < 3; ++a) {
                if (!(cext[a] > 0.f)) continue;
                Bounds right_acc[k_bins];
                Bounds acc;
                for (int i = k_bins - 1; i > 0; --i) {
                    acc.add(bins[a][i]);
                    right_acc[i] = acc;
                }
                const double kr = double(max_ext) / double(cext[a]);
                Bounds left;
                for (int i = 0; i < k_bins - 1; ++i) {
                    // An empty bin repeats the previous candidate's partition: skip it (small
                    // nodes, i.e. most nodes, then cost a few candidates instead of 33).
                    if (bins[a][i].empty) continue;
                    left.add(bins[a][i]);
                    const Bounds& right = right_acc[i + 1];
                    if (right.empty) break;
                    const double cost = kr * (left.energy * cone_measure(left.cone) * left.area() +
                                              right.energy * cone_measure(right.cone) * right.area());
                    if (cost < best_cost) {
                        best_cost = cost;
                        best_axis = a;
                        best_bin = i;
                        best_left = left;
                        best_right = right;
                    }
                }
            }
        }
        uint32_t mid;
        if (best_axis >= 0) {
            const int a = best_axis;
            auto it = std::partition(prims.begin() + t.begin, prims.begin() + t.end, [&](const Prim& pr) {
                const int bi = std::min(int(float(k_bins) * (pr.centroid[a] - cmin[a]) / cext[a]), k_bins - 1);
                return std::max(bi, 0) <= best_bin;
            });
            mid = uint32_t(it - prims.begin());
        } else {
            // Coincident centroids or a deep chain: split in the middle (by the longest axis).
            mid = t.begin + (t.end - t.begin) / 2;
            int a = 0;
            if (cext.y > cext[a]) a = 1;
            if (cext.z > cext[a]) a = 2;
            std::nth_element(prims.begin() + t.begin, prims.begin() + mid, prims.begin() + t.end,
                             [&](const Prim& x, const Prim& y) { return x.centroid[a] < y.centroid[a]; });
            best_left = Bounds();
            best_right = Bounds();
            for (uint32_t k = t.begin; k < mid; ++k) best_left.add(prims[k].b);
            for (uint32_t k = mid; k < t.end; ++k) best_right.add(prims[k].b);
        }
        const int32_t child = int32_t(m_nodes.size());
        m_nodes.emplace_back();
        m_nodes.emplace_back();
        m_nodes[size_t(t.node)].child = child;
        m_nodes[size_t(child)].parent = t.node;
        m_nodes[size_t(child) + 1].parent = t.node;
        stack.push_back({child + 1, mid, t.end, t.depth + 1, best_right, t.members});
        stack.push_back({child, t.begin, mid, t.depth + 1, best_left, t.members});
    }
}

LightTree::Selection LightTree::sample_local(const LightSampleContext& ctx, double u) const {
    Selection s;
    if (m_nodes.empty()) return s;
    double pmf = 1.0;
    int32_t idx = 0;
    constexpr double k_below_one = 1.0 - 0x1p-53;
    while (m_nodes[size_t(idx)].child >= 0) {
        const Node& n = m_nodes[size_t(idx)];
        const double p = left_probability(ctx, n);
        if (p < 0.0) return s;
        if (u < p) {
            u = u / p;
            pmf *= p;
            idx = n.child;
        } else {
            u = (u - p) / (1.0 - p);
            pmf *= 1.0 - p;
            idx = n.child + 1;
        }
        u = std::min(std::max(u, 0.0), k_below_one);
    }
    s.light = m_nodes[size_t(idx)].light;
    s.pmf = float(pmf);
    if (!(s.pmf > 0.f)) s = Selection();  // underflow: cannot be weighted, treat as no sample
    return s;
}

float LightTree::pmf_local(const LightSampleContext& ctx, uint32_t light) const {
    if (light >= m_light_leaf.size() || m_light_leaf[light] < 0) return 0.f;
    // The path root -> leaf, then the same products in the same order as sample_local().
    int32_t path[k_max_depth + 64];
    uint32_t len = 0;
    for (int32_t i = m_light_leaf[light]; i >= 0 && len < k_max_depth + 64; i = m_nodes[size_t(i)].parent)
        path[len++] = i;
    double pmf = 1.0;
    for (uint32_t k = len - 1; k > 0; --k) {
        const Node& n = m_nodes[size_t(path[k])];
        const double p = left_probability(ctx, n);
        if (p < 0.0) return 0.f;
        pmf *= path[k - 1] == n.child ? p : 1.0 - p;
    }
    const float r = float(pmf);
    return r > 0.f ? r : 0.f;
}

LightTree::Selection LightTree::sample(const LightSampleContext& ctx, double u) const {
    Selection s;
    const double p_inf = double(m_p_infinite);
    if (p_inf > 0.0 && u < p_inf) {
        const double v = u / p_inf;
        size_t k = size_t(std::upper_bound(m_infinite_cdf.begin(), m_infinite_cdf.end(), v) - m_infinite_cdf.begin());
        k = std::min(k, m_infinite.size() - 1);
        s.light = int32_t(m_infinite[k]);
        s.pmf = m_p_infinite * m_infinite_pmf[k];
        return s;
    }
    if (m_nodes.empty()) return s;
    const double v = p_inf > 0.0 ? std::min((u - p_inf) / (1.0 - p_inf), 1.0 - 0x1p-53) : u;
    s = sample_local(ctx, v);
    s.pmf *= 1.f - m_p_infinite;
    if (!(s.pmf > 0.f)) s = Selection();
    return s;
}

float LightTree::pmf(const LightSampleContext& ctx, uint32_t light) const {
    if (light < m_infinite_slot.size() && m_infinite_slot[light] >= 0)
        return m_p_infinite * m_infinite_pmf[size_t(m_infinite_slot[light])];
    const float p = pmf_local(ctx, light) * (1.f - m_p_infinite);
    return p > 0.f ? p : 0.f;
}

std::shared_ptr<const LightTree> light_tree_for(const std::shared_ptr<const Scene>& scene) {
    struct Entry {
        const Scene* key;
        std::weak_ptr<const Scene> scene;
        std::shared_ptr<const LightTree> tree;
    };
    static std::mutex mutex;
    static std::vector<Entry> cache;
    constexpr size_t k_max_entries = 4;
    if (!scene || !scene->committed()) return nullptr;
    std::lock_guard<std::mutex> lock(mutex);
    cache.erase(std::remove_if(cache.begin(), cache.end(), [](const Entry& e) { return e.scene.expired(); }),
                cache.end());
    for (const Entry& e : cache)
        if (e.key == scene.get() && e.scene.lock() == scene) return e.tree;
    // Built under the lock: a second renderer of the same scene waits instead of building twice.
    auto tree = std::make_shared<const LightTree>(scene->lights(), scene->scene_radius());
    if (cache.size() >= k_max_entries) cache.erase(cache.begin());
    cache.push_back({scene.get(), scene, tree});
    return tree;
}

}  // namespace restir
