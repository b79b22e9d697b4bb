// Host-side scene description: meshes, instances, materials, lights, camera, world.
// Everything is in physical units and world space (units: docs/units.md); the core knows nothing
// about Blender. commit() validates the input (non-finite / degenerate triangles are dropped as
// Embree would, bad lights disabled), builds the emissive-triangle lights and the light
// distribution, and hands the geometry to accel/.
#pragma once

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/sampling.h"
#include "restir/scene/bsdf.h"
#include "restir/scene/environment.h"
#include "restir/scene/light.h"
#include "restir/scene/texture.h"

namespace restir {

class EmbreeScene;
struct MeshAccel;

struct Mesh {
    std::vector<Vec3> positions;       // object space
    std::vector<uint32_t> indices;     // 3 per triangle
    std::vector<Vec3> corner_normals;  // 3 per triangle, or empty (flat shading)
    std::vector<Vec2> corner_uvs;      // 3 per triangle, or empty
    // MikkTSpace tangents of the UV map (object space, 3 per triangle; Blender's
    // Mesh.calc_tangents) and their bitangent signs, or empty: for tangent-space normal maps.
    std::vector<Vec3> corner_tangents;
    std::vector<float> corner_tangent_signs;
    std::vector<uint32_t> material_slot;  // per triangle, or empty (slot 0)
    // Filled by the first commit() of a Scene holding the mesh, never changed after: a mesh
    // shared into later Scenes (Scene::add_shared_mesh) keeps its validation and its BVH.
    std::vector<uint8_t> tri_valid;  // 1 = finite and non-degenerate
    bool validated = false;
    uint64_t dropped_nonfinite = 0;          // triangles with NaN/Inf/huge vertices or bad indices
    uint64_t dropped_degenerate = 0;         // zero-area triangles
    std::shared_ptr<const MeshAccel> accel;  // accel/: this mesh's BVH
    uint32_t num_triangles() const { return uint32_t(indices.size() / 3); }
};

struct Instance {
    uint32_t mesh = 0;
    Transform world_from_object;
    Transform object_from_world;         // filled by commit()
    std::vector<uint32_t> material_ids;  // slot -> material id
    int64_t key = 0;                     // stable identity across frames
    // Emissive triangle lights of this instance: prim -> light index, or -1. Filled by commit().
    std::vector<int32_t> prim_light;
    bool flip_normals = false;  // negative determinant (mirrored)
    // Object > Shading > Shadow Terminator > Geometry Offset (Cycles' default 0.1): the cosine
    // range over which shadow rays of smooth-shaded triangles are lifted (render/surface.h).
    float terminator_offset = 0.1f;
    int32_t group = -1;  // light group of its emission (Object.lightgroup), -1 none
    // Light and shadow linking (scene/light.h, LightDesc::light_sets): the object's receiver and
    // blocker sets (0-63), and the memberships of its emissive triangles as an emitter.
    uint8_t receiver_set = 0;
    uint8_t blocker_set = 0;
    uint64_t light_sets = ~uint64_t(0);
    uint64_t shadow_sets = ~uint64_t(0);
    bool enabled = true;  // false: singular/non-finite transform, not rendered
};

enum class CameraType : uint32_t { Perspective = 0, Orthographic = 1 };

struct Camera {
    CameraType type = CameraType::Perspective;
    Transform world_from_camera;  // camera looks down -Z with +Y up (Blender)
    float half_width = 0.5f;      // perspective: tan(fov_x / 2); orthographic: world half extent
    float half_height = 0.5f;
    float shift_x = 0.f;  // image-centre offset, same units as half_width
    float shift_y = 0.f;
    float clip_start = 0.1f;  // planes along the view axis
    float clip_end = 1000.f;
};

// Throws std::invalid_argument for a camera that cannot make rays: a non-finite or singular
// matrix, non-finite or non-positive extents, a non-finite shift. (Bad clipping distances are
// repaired when rays are made: they do not stop the camera from working.)
void validate_camera(const Camera& c);

// Commit-time report (returned to Python and shown in Blender's stats).
struct SceneReport {
    uint64_t triangles = 0;
    uint64_t emissive_triangles = 0;
    uint64_t lights = 0;              // all light entries, incl. emissive triangles
    uint64_t dropped_nonfinite = 0;   // triangles with NaN/Inf/huge vertices
    uint64_t dropped_degenerate = 0;  // zero-area triangles
    uint64_t disabled_lights = 0;
    uint64_t textures = 0;         // image textures in the texture table
    uint64_t texture_bytes = 0;    // their texel memory
    bool world_light = false;      // a world light was built (counted in `lights`)
    uint64_t world_map_bytes = 0;  // the world map's pixels and sampler
    std::vector<std::string> warnings;
};

class Scene {
  public:
    Scene();
    ~Scene();
    Scene(const Scene&) = delete;
    Scene& operator=(const Scene&) = delete;

    uint32_t add_mesh(Mesh mesh);
    // A mesh of a committed Scene (shared_mesh()), with its validation and BVH: the viewport
    // builds a new Scene per edit and reuses every unchanged mesh instead of copying and
    // re-building it. Throws for a mesh that no commit has seen.
    uint32_t add_shared_mesh(std::shared_ptr<const Mesh> mesh);
    uint32_t add_instance(Instance inst);
    uint32_t add_material(const MaterialDesc& m);
    // Analytic lights (not emissive triangles). A light's ies_profile must name an add_ies()
    // profile (or be -1); throws std::invalid_argument otherwise.
    uint32_t add_light(const LightDesc& l);
    // An IES profile for lights' ies_profile (scene/ies.h; throws as IesProfile does). Its index.
    uint32_t add_ies(std::vector<float> h_angles, std::vector<float> v_angles, std::vector<float> values);
    // Image texture for materials' TextureRefs (texture.h); throws for inconsistent sizes,
    // zeroes non-finite float texels. Returns its index.
    uint32_t add_texture(Texture tex);
    // A texture of another Scene (shared_texture()), without copying its texels.
    uint32_t add_shared_texture(std::shared_ptr<const Texture> tex);
    std::shared_ptr<const Texture> shared_texture(uint32_t i) const;
    // Constant world radiance, or with a world map the scale of the map's radiance (Background
    // strength x colour factor).
    void set_world(Vec3 radiance) { m_world = radiance; }
    // The world light's light group (World.lightgroup), -1 = none.
    void set_world_group(int32_t group) { m_world_group = group; }
    // World radiance = set_world() x the map (copied; `d.pixels` need not outlive the call).
    // An empty map clears it. Bad pixels are repaired and counted in the commit warnings.
    void set_world_map(const EnvironmentMapDesc& d);
    // The world map of another Scene, with its importance sampler and repair report (no rebuild:
    // an 8k map takes over a second to build).
    void share_world_map_of(const Scene& other);
    const EnvironmentMap* world_map() const { return m_world_map.get(); }
    // Cycles' "Is Camera Ray" split of the world (a Mix Shader whose factor is Light Path > Is
    // Camera Ray): camera rays that escape see this radiance (times its map, when one is set)
    // instead of the world light, which still lights the scene. Negative or non-finite: black.
    void set_camera_world(Vec3 radiance);
    void set_camera_world_map(const EnvironmentMapDesc& d);
    bool has_camera_world() const { return m_has_camera_world; }
    Vec3 camera_world(Vec3 dir) const {
        return m_camera_world_map ? m_camera_world * m_camera_world_map->eval(dir) : m_camera_world;
    }
    int32_t world_group() const { return m_world_group; }
    // Principled Alpha of the surface at a hit (instance, triangle, barycentrics of vertices 1
    // and 2): 1 for opaque materials. What the accel's stochastic alpha filter reads.
    float surface_alpha(uint32_t instance, uint32_t prim, float u, float v) const;
    // Throws as validate_camera() does. A camera may also be set on the session instead
    // (RestirSession::set_camera), which needs no new Scene when only the view moves.
    void set_camera(const Camera& c);

    // Validates, builds emissive lights, the light distribution and the BVH. Throws
    // BuildCancelled (accel/embree_scene.h) once cancel_commit() was called; the Scene is then
    // unusable (a second commit() throws std::logic_error) and only good for destruction.
    const SceneReport& commit();
    // Thread-safe: stops a commit() running on another thread (or the next one) within
    // milliseconds, also inside Embree's BVH builds.
    void cancel_commit() { m_cancel_commit.store(true); }
    bool committed() const { return m_committed; }

    // ---- read access for the renderers ----
    const Camera& camera() const { return m_camera; }
    bool has_camera() const { return m_has_camera; }
    Vec3 world() const { return m_world; }
    uint32_t mesh_count() const { return uint32_t(m_meshes.size()); }
    const Mesh& mesh(uint32_t i) const { return *m_meshes[i]; }
    // For add_shared_mesh() into another Scene; only after commit() (throws before).
    std::shared_ptr<const Mesh> shared_mesh(uint32_t i) const;
    const std::vector<Instance>& instances() const { return m_instances; }
    // Light linking: the receiver-set bit of a surface on instance `instance` (LightSampleContext).
    uint64_t receiver_bit(uint32_t instance) const {
        return instance < m_instances.size() ? uint64_t(1) << m_instances[instance].receiver_set : uint64_t(1);
    }
    const std::vector<Material>& materials() const { return m_materials; }
    uint32_t texture_count() const { return uint32_t(m_textures.size()); }
    const Texture& texture(uint32_t i) const { return *m_textures[i]; }
    const std::vector<LightDesc>& lights() const { return m_lights; }
    const LightDesc& light(uint32_t i) const { return m_lights[i]; }
    // Power-based selection over every light (local, emissive and infinite).
    const DiscreteDistribution& light_distribution() const { return m_light_distribution; }
    const EmbreeScene& accel() const { return *m_accel; }
    const SceneReport& report() const { return m_report; }
    Vec3 bounds_min() const { return m_bounds_min; }
    Vec3 bounds_max() const { return m_bounds_max; }
    float scene_radius() const { return m_scene_radius; }

  private:
    const SceneReport& commit_impl();
    void validate_geometry();
    void validate_textures();
    void build_emissive_lights();
    void build_light_distribution();

    std::vector<std::shared_ptr<const Mesh>> m_meshes;
    // Meshes this Scene validates and builds at commit (the rest came in validated and built).
    std::vector<std::shared_ptr<Mesh>> m_own_meshes;
    std::vector<Instance> m_instances;
    std::vector<Material> m_materials;
    std::vector<std::shared_ptr<const Texture>> m_textures;
    std::vector<LightDesc> m_analytic_lights;     // as given
    std::vector<LightDesc> m_lights;              // analytic + emissive triangles + world
    std::deque<TriangleEmission> m_tri_emission;  // textured emissive triangles (stable addresses)
    std::vector<std::shared_ptr<const IesProfile>> m_ies;
    Vec3 m_world{0.f, 0.f, 0.f};
    int32_t m_world_group = -1;
    std::shared_ptr<const EnvironmentMap> m_world_map;  // null: constant world
    EnvironmentMapReport m_world_map_report;
    bool m_has_camera_world = false;
    Vec3 m_camera_world{0.f};
    std::shared_ptr<const EnvironmentMap> m_camera_world_map;
    Camera m_camera;
    bool m_has_camera = false;
    bool m_committed = false;
    bool m_commit_cancelled = false;
    std::atomic<bool> m_cancel_commit{false};
    DiscreteDistribution m_light_distribution;
    std::unique_ptr<EmbreeScene> m_accel;
    SceneReport m_report;
    Vec3 m_bounds_min{0.f}, m_bounds_max{0.f};
    float m_scene_radius = 1.f;
};

}  // namespace restir
