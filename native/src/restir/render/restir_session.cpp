// ReSTIR DI render session (see restir_session.h for the pipeline and the deviations from RTXDI).
#include "restir/render/session_internal.h"

#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "restir/core/memory.h"

namespace restir {

using namespace session_detail;

RestirSession::RestirSession(uint32_t width, uint32_t height, const RestirParams& params)
    : m_width(width),
      m_height(height),
      m_params(params),
      m_filter(params.frame.filter_width, params.frame.filter_type) {
    if (width == 0 || height == 0) throw std::invalid_argument("image size must be at least 1x1");
    if (uint64_t(width) * height > (uint64_t(1) << 31)) throw std::invalid_argument("resolution too large");
    sanitize_params(m_params);
    const uint64_t n = uint64_t(width) * height;
    // Everything below is allocated now, before the first byte: refuse what cannot fit.
    const uint64_t need = n * bytes_per_pixel();
    const uint64_t have = available_memory_bytes();
    if (have > 0 && need > have) {
        char msg[200];
        std::snprintf(msg, sizeof msg,
                      "%ux%u needs %.1f GB for the ReSTIR buffers (%llu B per pixel); %.1f GB available", width, height,
                      double(need) / 1e9, static_cast<unsigned long long>(bytes_per_pixel()), double(have) / 1e9);
        throw std::length_error(msg);
    }
    m_g.resize(n);
    m_g_prev.resize(n);
    m_emission.resize(n);
    m_lamp_seen.assign(n, k_lamp_unknown);
    m_lamp_seen_prev.assign(n, k_lamp_unknown);  // first frame: everywhere
    m_albedo.resize(n);
    m_normal_pass.resize(n);
    m_alpha.assign(n, 1.f);
    m_depth.assign(n, k_background_depth);
    m_motion.resize(n);
    m_prev_depth.resize(n);
    m_res_a.resize(n);
    m_res_b.resize(n);
    m_res_prev.resize(n);
    m_res_next.resize(n);
    m_from_history.assign(n, 0);
    m_color.assign(n * 4, 0.f);
    m_accum.assign(n * 4, 0.0);
}

RestirSession::~RestirSession() = default;

uint64_t RestirSession::bytes_per_pixel() {
    return 2 * sizeof(GPixel) + 3 * sizeof(Vec3) + 3 * sizeof(float) + sizeof(Vec2) + 4 * sizeof(Reservoir) +
           3 * sizeof(uint8_t) + 4 * sizeof(float) + 4 * sizeof(double);
}

void RestirSession::check_idle(const char* what) const {
    if (m_busy.load()) throw std::logic_error(std::string(what) + ": the session is rendering a frame");
}

void RestirSession::set_params(const RestirParams& params) {
    check_idle("set_params");
    const float old_filter = m_params.frame.filter_width;
    const FilterType old_type = m_params.frame.filter_type;
    m_params = params;
    sanitize_params(m_params);
    if (m_params.frame.filter_width != old_filter || m_params.frame.filter_type != old_type)
        m_filter = FilterSampler(m_params.frame.filter_width, m_params.frame.filter_type);
    if (m_params.frame.mode == RenderMode::Reference) m_reference.reset();
}

void RestirSession::set_scene(std::shared_ptr<const Scene> scene) {
    check_idle("set_scene");
    if (!scene || !scene->committed()) throw std::invalid_argument("set_scene needs a committed Scene");
    if (!scene->has_camera() && !m_has_camera) throw std::invalid_argument("scene has no camera");
    if (scene->has_camera()) {
        m_camera = scene->camera();
        m_has_camera = true;
    }
    m_scene = std::move(scene);
    m_reference.reset();
}

void RestirSession::set_camera(const Camera& camera) {
    check_idle("set_camera");
    validate_camera(camera);
    m_camera = camera;
    m_has_camera = true;
    m_reference.reset();  // Reference mode accumulates per view
}

void RestirSession::reset_history() {
    check_idle("reset_history");
    m_history_valid = false;
    std::fill(m_res_prev.begin(), m_res_prev.end(), empty_reservoir());
}

void RestirSession::reset_accumulation() {
    check_idle("reset_accumulation");
    std::fill(m_accum.begin(), m_accum.end(), 0.0);
    m_accum_count = 0;
    m_pass_film.clear();
    m_group_film.clear();
}

void RestirSession::enable_light_groups(uint32_t count) {
    check_idle("enable_light_groups");
    if (count == m_num_groups) return;
    const uint64_t n = uint64_t(m_width) * m_height;
    if (count > 0) {
        const uint64_t need = n * (count * (sizeof(Vec3) + 3 * sizeof(float)) + sizeof(GroupSample));
        const uint64_t have = available_memory_bytes();
        if (count > 4096 || (have > 0 && need > have))
            throw std::length_error("the light group passes do not fit in the available memory");
    }
    m_num_groups = count;
    m_group_emit.assign(n * count, Vec3(0.f));
    m_group_emit.shrink_to_fit();
    m_group_refl.assign(count ? n : 0, GroupSample{});
    m_group_refl.shrink_to_fit();
    m_group_film.resize(n, count);
    std::fill(m_accum.begin(), m_accum.end(), 0.0);
    m_accum_count = 0;
    m_pass_film.clear();
    m_reference.reset();
}

void RestirSession::read_light_group(uint32_t group, float* rgb) const {
    const uint64_t n = uint64_t(m_width) * m_height;
    if (m_params.frame.mode == RenderMode::Reference && m_reference) {
        m_reference->film().read_light_group(group, rgb);
        return;
    }
    if (group >= m_num_groups)
        std::fill(rgb, rgb + 3 * n, 0.f);
    else
        m_group_film.read(group, nullptr, m_accum_count, rgb);
}

void RestirSession::enable_light_passes(bool on) {
    check_idle("enable_light_passes");
    if (on == m_pass_film.enabled()) return;
    const uint64_t n = uint64_t(m_width) * m_height;
    if (on) {
        const uint64_t need = n * 2 * sizeof(LightPassSample), have = available_memory_bytes();
        if (have > 0 && need > have) throw std::length_error("the light passes do not fit in the available memory");
    }
    m_pass_frame.assign(on ? n : 0, LightPassSample{});
    m_pass_frame.shrink_to_fit();
    m_pass_film.resize(on ? n : 0);
    // The running mean restarts so that every pass averages the same frames as Combined.
    std::fill(m_accum.begin(), m_accum.end(), 0.0);
    m_accum_count = 0;
    m_reference.reset();
}

void RestirSession::read_light_pass(LightPass pass, float* rgb) const {
    const uint64_t n = uint64_t(m_width) * m_height;
    if (m_params.frame.mode == RenderMode::Reference && m_reference && m_reference->film().light_passes_enabled()) {
        m_reference->film().read_light_pass(pass, rgb);
    } else if (m_pass_film.enabled()) {
        m_pass_film.read(pass, nullptr, m_accum_count, rgb);
    } else {
        std::fill(rgb, rgb + 3 * n, pass == LightPass::Shadow ? 1.f : 0.f);
    }
}

// ---- Frame --------------------------------------------------------------------------------------

uint32_t RestirSession::history_cap() const {
    const TemporalResamplingParams& tp = m_params.temporal;
    if (m_accum_count > 0 && tp.accumulation_history_length > 0)
        return std::min(tp.max_history_length, tp.accumulation_history_length);
    return tp.max_history_length;
}

FrameStats RestirSession::render_frame() {
    if (m_busy.exchange(true)) throw std::logic_error("render_frame: the session is already rendering a frame");
    struct Idle {
        std::atomic<bool>& busy;
        ~Idle() { busy.store(false); }
    } idle{m_busy};
    FrameStats st = render_frame_impl();
    if (st.cancelled) m_cancel.store(false);  // the request is consumed by the frame it stopped
    return st;
}

FrameStats RestirSession::render_frame_impl() {
    if (!m_scene) throw std::runtime_error("render_frame: no scene set");
    const auto t_frame = std::chrono::steady_clock::now();
    if (!m_camera.world_from_camera.inverse(m_camera_from_world)) m_camera_from_world = Transform();
    if (!m_prev_scene) {
        m_prev_scene = m_scene;
        m_prev_camera = m_camera;
        m_prev_camera_from_world = m_camera_from_world;
    }
    auto t_tables = std::chrono::steady_clock::now();
    ensure_scene_tables();
    ensure_cell_lights();
    const double ms_tables = ms_since(t_tables);
    t_tables = std::chrono::steady_clock::now();
    update_light_changes();
    const double ms_light_changes = ms_since(t_tables);
    const unsigned threads = resolve_thread_count(m_params.frame.threads);
    std::vector<Counters> counters(threads);
    FrameStats total;
    total.ms_tables = ms_tables;
    total.ms_light_changes = ms_light_changes;
    total.frame_index = m_frame;
    const uint64_t invalid_before = m_scene->accel().invalid_rays();
    const RenderMode mode = m_params.frame.mode;
    // A cancel that arrived before the frame started (or while the tables were built) stops it
    // here, before any buffer changes: the history stays as it was.
    if (m_cancel.load()) {
        total.cancelled = true;
        total.ms_total = ms_since(t_frame);
        return total;
    }

    if (mode == RenderMode::Reference) {
        auto t0 = std::chrono::steady_clock::now();
        pass_reference(counters.data());
        total.ms_shading = ms_since(t0);
        total.cancelled = m_cancel.load();
        // Reference mode accumulates internally; expose its running mean directly.
        m_accum_count = m_reference->film().min_samples();
        const uint64_t n = uint64_t(m_width) * m_height * 4;
        for (uint64_t i = 0; i < n; ++i) m_accum[i] = double(m_color[i]) * m_accum_count;
    } else {
        auto t0 = std::chrono::steady_clock::now();
        presample_tiles(counters[0]);
        total.ms_presample = ms_since(t0);
        t0 = std::chrono::steady_clock::now();
        std::swap(m_g, m_g_prev);
        pass_gbuffer(counters.data());
        total.ms_gbuffer = ms_since(t0);
        t0 = std::chrono::steady_clock::now();
        build_light_cells();
        total.ms_presample += ms_since(t0);
        t0 = std::chrono::steady_clock::now();
        pass_initial(counters.data());
        total.ms_initial = ms_since(t0);
        const bool restir = mode == RenderMode::Restir;
        const ResamplingMode rm = m_params.frame.resampling;
        const bool temporal = restir && m_history_valid && m_params.temporal.max_history_length > 0 &&
                              (rm == ResamplingMode::Temporal || rm == ResamplingMode::TemporalAndSpatial);
        const bool spatial = restir && (rm == ResamplingMode::Spatial || rm == ResamplingMode::TemporalAndSpatial);
        const bool fused = restir && rm == ResamplingMode::FusedSpatiotemporal;
        if (temporal) {
            t0 = std::chrono::steady_clock::now();
            pass_temporal(counters.data());
            total.ms_temporal = ms_since(t0);
        } else {
            std::fill(m_from_history.begin(), m_from_history.end(), 0);
        }
        if (spatial) {
            t0 = std::chrono::steady_clock::now();
            pass_spatial(counters.data());
            total.ms_spatial = ms_since(t0);
        }
        if (fused) {
            t0 = std::chrono::steady_clock::now();
            pass_fused(counters.data());
            total.ms_temporal = ms_since(t0);
        }
        t0 = std::chrono::steady_clock::now();
        pass_shading(counters.data());
        total.ms_shading = ms_since(t0);
        if (m_cancel.load()) {
            total.cancelled = true;
            m_history_valid = false;
        } else {
            m_history_valid = true;
            const uint64_t n = uint64_t(m_width) * m_height * 4;
            for (uint64_t i = 0; i < n; ++i) m_accum[i] += m_color[i];
            if (m_pass_film.enabled())
                for (uint64_t p = 0; p < n / 4; ++p) m_pass_film.add(p, m_pass_frame[p]);
            if (m_num_groups > 0)
                for (uint64_t p = 0; p < n / 4; ++p) {
                    m_group_film.add_all(p, &m_group_emit[p * m_num_groups]);
                    const GroupSample& r = m_group_refl[p];
                    if (r.group >= 0) m_group_film.add(p, uint32_t(r.group), r.rgb);
                }
            ++m_accum_count;
        }
    }
    for (const Counters& c : counters) total.add_counters(c.s);
    total.invalid_rays = m_scene->accel().invalid_rays() - invalid_before;
    m_prev_scene = m_scene;
    m_prev_camera = m_camera;
    m_prev_camera_from_world = m_camera_from_world;
    ++m_frame;
    total.ms_total = ms_since(t_frame);
    return total;
}

// ---- Outputs ------------------------------------------------------------------------------------

void RestirSession::read_frame(float* rgba) const { std::memcpy(rgba, m_color.data(), m_color.size() * sizeof(float)); }

void RestirSession::read_accumulated(float* rgba) const {
    const double inv = m_accum_count > 0 ? 1.0 / m_accum_count : 0.0;
    for (size_t i = 0; i < m_accum.size(); ++i) {
        const double v = m_accum[i] * inv;
        rgba[i] = is_finite(v) ? float(std::min(v, 3.0e38)) : 0.f;
    }
}

void RestirSession::read_depth(float* z) const { std::memcpy(z, m_depth.data(), m_depth.size() * sizeof(float)); }

void RestirSession::read_normal(float* xyz) const {
    for (size_t i = 0; i < m_normal_pass.size(); ++i) {
        xyz[3 * i] = m_normal_pass[i].x;
        xyz[3 * i + 1] = m_normal_pass[i].y;
        xyz[3 * i + 2] = m_normal_pass[i].z;
    }
}

void RestirSession::read_albedo(float* rgb) const {
    for (size_t i = 0; i < m_albedo.size(); ++i) {
        rgb[3 * i] = m_albedo[i].x;
        rgb[3 * i + 1] = m_albedo[i].y;
        rgb[3 * i + 2] = m_albedo[i].z;
    }
}

void RestirSession::read_motion(float* xy) const {
    for (uint32_t y = 0; y < m_height; ++y) {
        for (uint32_t x = 0; x < m_width; ++x) {
            const uint64_t i = uint64_t(y) * m_width + x;
            const bool ok = m_g[i].valid && m_motion[i].x > -1e8f;
            xy[2 * i] = ok ? m_motion[i].x - (x + 0.5f) : 0.f;
            xy[2 * i + 1] = ok ? m_motion[i].y - (y + 0.5f) : 0.f;
        }
    }
}

void RestirSession::read_debug(DebugView view, float* rgba) const {
    const uint64_t n = uint64_t(m_width) * m_height;
    for (uint64_t i = 0; i < n; ++i) {
        const Reservoir& r = m_res_prev[i];
        Vec3 c(0.f);
        switch (view) {
            case DebugView::ReservoirWeight:
                c = Vec3(r.ucw * r.target_pdf);
                break;
            case DebugView::ReservoirM:
                c = Vec3(r.m / std::max(1.f, float(m_params.temporal.max_history_length)));
                break;
            case DebugView::Age:
                c = Vec3(float(r.age) / 16.f);
                break;
            case DebugView::Visibility:
                c = Vec3(r.valid() ? float(r.visible) : 0.f);
                break;
            case DebugView::LightIndex:
                if (r.light != k_invalid_light) {
                    const uint32_t h = hash_u32(r.light);
                    c = Vec3(float(h & 255) / 255.f, float((h >> 8) & 255) / 255.f, float((h >> 16) & 255) / 255.f);
                }
                break;
            case DebugView::Albedo:
                c = m_albedo[i];
                break;
            case DebugView::Normal:
                c = m_normal_pass[i] * 0.5f + Vec3(0.5f);
                break;
            case DebugView::MotionVectors: {
                const bool ok = m_g[i].valid && m_motion[i].x > -1e8f;
                const float mx = ok ? m_motion[i].x - (float(i % m_width) + 0.5f) : 0.f;
                const float my = ok ? m_motion[i].y - (float(i / m_width) + 0.5f) : 0.f;
                c = Vec3(0.5f + mx / 32.f, 0.5f + my / 32.f, 0.f);
                break;
            }
            case DebugView::Depth:
                c = Vec3(m_depth[i] < k_background_depth ? 1.f / (1.f + m_depth[i]) : 0.f);
                break;
        }
        c = ensure_finite(c);
        rgba[4 * i] = c.x;
        rgba[4 * i + 1] = c.y;
        rgba[4 * i + 2] = c.z;
        rgba[4 * i + 3] = 1.f;
    }
}

}  // namespace restir
