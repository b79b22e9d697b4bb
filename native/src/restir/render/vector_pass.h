// Blender's Vector pass (the "speed" input of the compositor's Vector Blur node), as Cycles
// writes it (docs/passes.md, Vector): for the surface seen in a pixel, its film position in the
// previous frame minus its position now (x, y), and its position now minus the next frame's
// (z, w), in pixels with y up. Motion comes from the camera and from each object's transform;
// deforming meshes (armatures, shape keys) contribute only their object's motion. Deviation from
// Cycles: Cycles averages the vectors of all camera samples of the whole render; this pass traces
// its own `samples` stratified camera rays per pixel through the same pixel filter (the vectors do
// not depend on lighting, so a few rays give the average up to edge pixels).
#pragma once

#include <cstdint>
#include <unordered_map>

#include "restir/core/math.h"
#include "restir/core/sampling.h"
#include "restir/scene/scene.h"

namespace restir {

// The camera and the object transforms at the previous or the next frame. An instance whose
// key is missing did not exist then (or is not known): it keeps its current transform.
struct MotionStep {
    Camera camera;
    std::unordered_map<int64_t, Transform> world_from_object;  // instance key -> transform
};

struct VectorPassParams {
    uint32_t samples = 4;       // camera rays per pixel (stratified over the pixel filter)
    float filter_width = 1.5f;  // the render's pixel filter (px), Cycles' semantics
    FilterType filter_type = FilterType::BlackmanHarris;
    uint32_t seed = 0;  // jitter of the stratified positions
    int threads = 0;    // 0 = all cores; the result does not depend on it
};

// Writes width * height * 4 floats (row 0 = bottom, Blender's order) to out: the mean over the
// pixel's rays that hit geometry; 0 where none did (as Cycles: the background does not move).
// `pre` / `post` may be null (no previous / next frame): that half of the vector is 0. Vectors
// of points behind a camera, or non-finite, are dropped from the mean of their half.
void render_vector_pass(const Scene& scene, const Camera& camera, const MotionStep* pre, const MotionStep* post,
                        uint32_t width, uint32_t height, const VectorPassParams& params, float* out);

}  // namespace restir
