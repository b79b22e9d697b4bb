"""The settings table of `make bench`: which setting is varied how, and why the others are not.

bench/measure.py renders every variation below as a full F12 (the same path and reference as the
preset table of docs/benchmarks.md), with the unchanged defaults measured three times (start,
middle, end of the table); bench/run.py writes the result into the generated section of
docs/settings.md (between the BEGIN/END markers that carry this file's name).

Settings that act only when lights move are measured on the scene's animation (MOVING_VARIANTS);
settings the scene cannot exercise are listed in NOT_VARIED with the reason, never with a number.
"""

# Variations of one setting each, from the defaults (= the Medium preset). (label, {path: value});
# paths are below scene.restir, as the add-on names them.
_VARIED = [
    ("presampling.local_light_sampling", ("UNIFORM", "POWER", "POWER_TILES")),
    ("presampling.cell_size", (8, 32)),
    ("presampling.cell_min_lights", (32,)),
    ("presampling.cell_max_lights", (256,)),
    ("presampling.cell_share", (0.15, 0.5)),
    ("presampling.cell_far_share", (0.0, 0.35)),
    ("initial.num_local_light_samples", (4, 16, 32)),
    ("initial.num_brdf_samples", (0, 2)),
    ("initial.brdf_cutoff", (0.0,)),
    ("initial.enable_initial_visibility", (False,)),
    ("temporal.max_history_length", (5, 50)),
    ("temporal.enable_permutation_sampling", (False,)),
    ("temporal.bias_correction", ("OFF", "BASIC")),
    ("temporal.accumulation_history_length", (0, 8)),
    ("temporal.enable_boiling_filter", (False,)),
    ("temporal.boiling_filter_strength", (0.5,)),
    ("temporal.depth_threshold", (0.01,)),
    ("temporal.normal_threshold", (0.9,)),
    ("spatial.num_samples", (2, 4)),
    ("spatial.num_disocclusion_boost_samples", (1, 16)),
    ("spatial.bias_correction", ("OFF", "BASIC", "PAIRWISE")),
    ("spatial.enable_material_similarity_test", (False,)),
    ("spatial.discount_naive_samples", (True,)),
    ("spatial.depth_threshold", (0.01,)),
    ("spatial.normal_threshold", (0.9,)),
    ("shading.enable_final_visibility", (False,)),
    ("shading.discard_invisible_samples", (False,)),
    ("shading.reuse_final_visibility", (True,)),
    ("shading.final_visibility_max_distance", (4.0,)),
    ("shading.final_visibility_max_age", (1,)),
    ("shading.decoupled_shading", (True,)),
    ("checkerboard", ("BLACK",)),
    ("seed", (1,)),
    ("pixel_jitter", (False,)),
    ("emission_samples", (0, 8)),
    ("freeze_random", (True,)),
    ("resampling_mode", ("NONE", "TEMPORAL", "SPATIAL", "FUSED")),
    ("render_mode", ("RIS", "BRDF")),
    ("frames", (4, 64)),
    ("warmup_frames", (4, 16)),
    ("threads", (1,)),
    ("use_denoising_passes", (False,)),
    ("time_limit", (1.0,)),
]

# Reference mode: `samples` is its budget (the ReSTIR modes ignore it).
# The light-tile settings act only with Power (Light Tiles) sampling: varied with it.
_TILE_ROWS = [(f"`presampling.local_light_sampling` = POWER_TILES, `{path}` = {v}",
               {"presampling.local_light_sampling": "POWER_TILES", path: v})
              for path, v in (("presampling.tile_count", 16), ("presampling.tile_size", 128),
                              ("presampling.tile_block_size", 8))]

# The radius is scaled to the image width (radius_reference_width): on the 240 px wide settings
# scene any radius up to 32 px becomes 4 px, so the radius is varied unscaled (width 0) or with a
# reference width that gives it 8 px.
_RADIUS_ROWS = [("`spatial.radius_reference_width` = 0 (the 32 px radius unscaled)",
                 {"spatial.radius_reference_width": 0.0}),
                ("`spatial.radius_reference_width` = 0, `spatial.sampling_radius` = 8.0",
                 {"spatial.radius_reference_width": 0.0, "spatial.sampling_radius": 8.0}),
                ("`spatial.radius_reference_width` = 960 (8 px at 240 px wide)",
                 {"spatial.radius_reference_width": 960.0})]

_REFERENCE_ROWS = [("`render_mode` = REFERENCE, `samples` = 16", {"render_mode": "REFERENCE", "samples": 16}),
                   ("`render_mode` = REFERENCE, `samples` = 64", {"render_mode": "REFERENCE", "samples": 64}),
                   ("`render_mode` = REFERENCE, `samples` = 16, `use_light_tree` = False",
                    {"render_mode": "REFERENCE", "samples": 16, "use_light_tree": False})]

# Act only where lights change between frames: measured on the animation (1 ReSTIR frame per
# output frame, camera and lights moving), errors of the evaluated frames.
MOVING_VARIANTS = [
    ("(defaults)", {}),
    ("`temporal.light_change_sensitivity` = 0 (RTXDI)", {"temporal.light_change_sensitivity": 0.0}),
    ("`temporal.light_change_sensitivity` = 50", {"temporal.light_change_sensitivity": 50.0}),
    ("`temporal.changed_light_history_length` = 0", {"temporal.changed_light_history_length": 0}),
    ("`temporal.changed_light_history_length` = 10", {"temporal.changed_light_history_length": 10}),
]

# Properties with no measured row on the settings scene (the park), and why.
NOT_VARIED = [
    ("initial.num_infinite_light_samples", "the park has no sun: no candidates are drawn"),
    ("initial.num_environment_samples", "the park's world is black: the core builds no world light"),
    ("debug_view", "replaces the image by a view of the reservoirs or G-buffer (no error to measure)"),
    ("enable_textures", "the park has no textures"),
    ("normal_map_scale", "the park has no normal or bump maps"),
    ("use_roughness_override", "changes the scene's materials, so the reference no longer applies"),
    ("roughness_override", "see `use_roughness_override`"),
    ("use_metalness_override", "changes the scene's materials, so the reference no longer applies"),
    ("metalness_override", "see `use_metalness_override`"),
    ("use_denoising", "the benchmark scores the raw render with compositing off (bench/measure.py); "
                      "the denoiser's effect on error is measured by tests/addon/test_denoising.py "
                      "(docs/settings.md, Denoising)"),
    ("use_viewport_denoising", "viewport only; F12 renders do not use it (docs/viewport.md, Denoising)"),
    ("viewport_denoising_start_frame", "viewport only, see `use_viewport_denoising`"),
    ("viewport_navigation", "viewport only: the settings of passes while the view moves (docs/viewport.md, "
                            "Navigation)"),
]

# Render budget settings that the presets leave alone; a benchmark F12 uses their defaults.
BUDGET = ("frames", "warmup_frames", "samples", "threads", "use_denoising_passes", "time_limit")


def budget_defaults():
    """The shipped defaults of the render budget (a property the add-on does not have is left out)."""
    from restir_addon import properties
    props = properties.RestirRenderSettings.bl_rna.properties
    return {k: props[k].default for k in BUDGET if k in props}


def set_path(settings, path, value):
    obj = settings
    *parents, name = path.split(".")
    for p in parents:
        obj = getattr(obj, p)
    setattr(obj, name, value)


def still_variations():
    """[(label, {path: value}, kind)] for the F12 rows of the table."""
    out = []
    for path, values in _VARIED:
        for v in values:
            out.append((f"`{path}` = {v}", {path: v}, "setting"))
    out += [(label, dict(ch), "setting") for label, ch in _TILE_ROWS + _RADIUS_ROWS + _REFERENCE_ROWS]
    return out


def covered_paths():
    """Every path that has a row or a reason (the docs test wants each property in the section)."""
    paths = {p for p, _ in _VARIED} | {"samples", "render_mode"}
    paths |= {p for _, ch in _TILE_ROWS + _RADIUS_ROWS + _REFERENCE_ROWS for p in ch}
    paths |= {p for _, ch in MOVING_VARIANTS for p in ch}
    paths |= {p for p, _ in NOT_VARIED}
    return paths


def all_property_paths():
    from restir_addon import operators, properties
    paths = set(operators.quality_paths())
    paths |= {n for n in properties.property_names(properties.RestirRenderSettings)
              if n not in ("presampling", "initial", "temporal", "spatial", "shading")}
    return paths
