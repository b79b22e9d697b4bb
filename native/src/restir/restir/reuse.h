// Screen-space helpers of the reuse passes (docs/rtxdi-notes.md): the low-discrepancy
// neighbour offset table, permutation sampling, border mirroring, checkerboard fields and the
// boiling filter. Pure functions, unit-tested in reuse_test.cpp.
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"
#include "restir/restir/params.h"
#include "restir/restir/reservoir.h"

namespace restir {

// 8192 offsets in the unit disc from the R2 sequence (RTXDI FillNeighborOffsetBuffer), in float
// (the SDK quantises to int8; we keep full precision).
const std::vector<Vec2>& neighbor_offsets();

// Mirrors a pixel coordinate into [0, size) (RTXDI reflects rather than clamps).
int mirror_coord(int v, int size);

// RTXDI_ApplyPermutationSampling: per-frame mirror permutation inside 4x4 pixel groups.
void apply_permutation(int& x, int& y, uint32_t frame_random);

// True when pixel (x, y) is rendered this frame under the checkerboard mode.
bool checkerboard_active(CheckerboardMode mode, uint32_t frame_index, int x, int y);

// Boiling filter over one group of reservoirs (RTXDI_BoilingFilter): reservoirs whose W exceeds
// (10 / strength - 9) times the group mean of non-zero W are emptied (M = 0). Returns the number
// of reservoirs removed.
uint32_t boiling_filter(Reservoir* const* group, uint32_t count, float strength);

}  // namespace restir
