# Operators: one-click quality presets (the RTXDI sample app's Fast/Medium/.../Reference).
# (Denoising is the scene.restir.use_denoising checkbox: restir_addon/compositor.py.)
#
# QUALITY_PRESETS is the single source of truth for the presets: restir.apply_preset applies it,
# and the files in presets/restir/quality/ (the Blender preset menu) only call that operator.
import os

import bpy
from bl_operators.presets import AddPresetBase
from bpy.props import EnumProperty

from . import properties

ADDON_DIR = os.path.dirname(os.path.abspath(__file__))
PRESET_SUBDIR = "restir/quality"
PRESET_MENU = "RESTIR_PT_quality_presets"

# Settings a quality preset defines: the render mode, the frame-level ReSTIR switches and every
# field of the native pass structs. Not included: the render budget (samples, frames, warm-up), the
# seed/threads, scene overrides, passes and the debug view.
_TOP_LEVEL = ("render_mode", "resampling_mode", "checkerboard", "pixel_jitter")
_GROUPS = {
    "presampling": properties.RestirPresamplingSettings,
    "initial": properties.RestirInitialSettings,
    "temporal": properties.RestirTemporalSettings,
    "spatial": properties.RestirSpatialSettings,
    "shading": properties.RestirShadingSettings,
}


def quality_paths():
    """Paths below scene.restir that a preset sets, e.g. "initial.num_brdf_samples"."""
    paths = list(_TOP_LEVEL)
    for group, cls in _GROUPS.items():
        paths += [f"{group}.{name}" for name in properties.property_names(cls)]
    return paths


# Differences from the property defaults (= Medium), after the RTXDI sample app's presets
# (docs/rtxdi-notes.md, Sample app presets); the sample's ReGIR rows use light cells (the default,
# docs/light-cells.md), its Power RIS rows power light tiles.
QUALITY_PRESETS = {
    # Half the pixels per frame, 4 light candidates, no BSDF candidates, fastest normalisation.
    "FAST": {
        "checkerboard": "BLACK",
        "presampling.local_light_sampling": "POWER_TILES",
        "initial.num_local_light_samples": 4,
        "initial.num_brdf_samples": 0,
        "initial.num_infinite_light_samples": 1,
        "temporal.bias_correction": "OFF",
        "temporal.enable_boiling_filter": True,
        "temporal.boiling_filter_strength": 0.2,
        "spatial.bias_correction": "OFF",
        "spatial.num_samples": 1,
        "spatial.num_disocclusion_boost_samples": 2,
        "shading.discard_invisible_samples": True,
        "shading.reuse_final_visibility": True,
    },
    # The properties' defaults: the RTXDI SDK's, except Ray traced bias correction (the sample app's
    # Medium), no final-visibility reuse, and the settings RTXDI lacks (docs/settings.md).
    "MEDIUM": {},
    # The sample's Unbiased/Ultra: ray-traced bias correction, more candidates and neighbours, no
    # biased shortcuts (boiling filter, discard, visibility reuse).
    "HIGH": {
        "initial.num_local_light_samples": 16,
        "initial.num_infinite_light_samples": 16,
        "initial.num_brdf_samples": 1,
        "temporal.bias_correction": "RAY_TRACED",
        "temporal.enable_boiling_filter": False,
        # Permutation sampling stays on: it decorrelates the passes an F12 averages (turning it
        # off raised High's error 1.5x on the emissive Cornell box, docs/settings.md).
        "spatial.bias_correction": "RAY_TRACED",
        "spatial.num_samples": 4,
        "spatial.num_disocclusion_boost_samples": 16,
        "shading.discard_invisible_samples": False,
        "shading.reuse_final_visibility": False,
    },
    # Our brute-force reference integrator. The ReSTIR fields get the sample's Reference row (RIS,
    # no resampling, 16 uniform + 16 infinite + 1 BRDF candidates), so switching Mode to RIS gives
    # the sample's reference.
    "REFERENCE": {
        "render_mode": "REFERENCE",
        "resampling_mode": "NONE",
        "presampling.local_light_sampling": "UNIFORM",
        "initial.num_local_light_samples": 16,
        "initial.num_infinite_light_samples": 16,
        "initial.num_brdf_samples": 1,
        "temporal.bias_correction": "RAY_TRACED",
        "temporal.enable_boiling_filter": False,
        "spatial.bias_correction": "RAY_TRACED",
        "shading.discard_invisible_samples": False,
        "shading.reuse_final_visibility": False,
    },
}
# The viewport's passes while the view moves (scene.restir.viewport_navigation = FAST): the Fast
# preset without emission samples. Orbiting the 100k-emitter park at 480x270 on 2 cores
# (bench/viewport_bench.py): Medium 304 ms per step, Fast 128 ms, this 98 ms (2026-12-25).
NAVIGATION_OVERRIDES = dict(QUALITY_PRESETS["FAST"], emission_samples=0)


class SettingsOverlay:
    """scene.restir as seen with some settings replaced ({"initial.num_brdf_samples": 0, ...}),
    read-only, for building native parameters without touching the scene."""

    def __init__(self, settings, overrides):
        self._settings = settings
        self._own = {k: v for k, v in overrides.items() if "." not in k}
        self._groups = {}
        for k, v in overrides.items():
            if "." in k:
                group, rest = k.split(".", 1)
                self._groups.setdefault(group, {})[rest] = v

    def __getattr__(self, name):
        if name in self._own:
            return self._own[name]
        value = getattr(self._settings, name)
        if name in self._groups:
            return SettingsOverlay(value, self._groups[name])
        return value


PRESET_LABELS = {"FAST": "Fast", "MEDIUM": "Medium", "HIGH": "High", "REFERENCE": "Reference"}
PRESET_ITEMS = (
    ("FAST", "Fast", "Half the pixels per pass, 4 light candidates, no BSDF candidates, no bias "
     "correction: about half the time per pass, more noise and bias", 0),
    ("MEDIUM", "Medium", "The defaults: Ray Traced bias correction, 8 light + 1 BSDF candidates, "
     "boiling filter, short history while averaging, 4 emission samples", 1),
    ("HIGH", "High", "Ray Traced bias correction, 16 light candidates, 4 spatial neighbours, no "
     "boiling filter or shadow reuse: unbiased, about twice the rays", 2),
    ("REFERENCE", "Reference", "The brute-force reference integrator (Mode = Reference): ground "
     "truth, slowest", 3),
)


def _get(settings, path):
    obj = settings
    *parents, name = path.split(".")
    for p in parents:
        obj = getattr(obj, p)
    return obj, name


def default_values():
    """{path: default} from the registered properties (the SDK defaults)."""
    out = {}
    for path in quality_paths():
        *parents, name = path.split(".")
        cls = _GROUPS[parents[0]] if parents else properties.RestirRenderSettings
        out[path] = cls.bl_rna.properties[name].default
    return out


def preset_values(preset):
    """Every quality setting of `preset` (FAST, MEDIUM, HIGH, REFERENCE)."""
    values = default_values()
    values.update(QUALITY_PRESETS[preset])
    return values


def apply_preset(settings, preset):
    for path, value in preset_values(preset).items():
        obj, name = _get(settings, path)
        setattr(obj, name, value)


def preset_file_text(preset):
    """Content of the shipped preset file for `preset` (see write_preset_files)."""
    return (f"# RESTIR quality preset \"{PRESET_LABELS[preset]}\". The values live in one place:\n"
            "# restir_addon/operators.py QUALITY_PRESETS (this file only applies them).\n"
            "import bpy\n\n"
            f"bpy.ops.restir.apply_preset(preset={preset!r})\n")


def preset_dir():
    return os.path.join(ADDON_DIR, "presets", *PRESET_SUBDIR.split("/"))


def write_preset_files(directory=None):
    """(Re)generate presets/restir/quality/*.py from QUALITY_PRESETS."""
    directory = directory or preset_dir()
    os.makedirs(directory, exist_ok=True)
    for preset, label in PRESET_LABELS.items():
        with open(os.path.join(directory, f"{label}.py"), "w", encoding="utf-8") as f:
            f.write(preset_file_text(preset))


def _tag_update(context):
    # Add-on properties do not trigger a depsgraph update on their own (Cycles' post_cb trick):
    # touch a built-in scene property so the viewport re-renders.
    rd = context.scene.render
    rd.filter_size = rd.filter_size


class RESTIR_OT_apply_preset(bpy.types.Operator):
    """Apply a RESTIR quality preset (like the RTXDI sample app's quality presets)"""
    bl_idname = "restir.apply_preset"
    bl_label = "Apply RESTIR Quality Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=PRESET_ITEMS, default="MEDIUM")

    @classmethod
    def poll(cls, context):
        return getattr(context, "scene", None) is not None and hasattr(context.scene, "restir")

    def execute(self, context):
        apply_preset(context.scene.restir, self.preset)
        menu = getattr(bpy.types, PRESET_MENU, None)
        if menu is not None:
            menu.bl_label = PRESET_LABELS[self.preset]
        _tag_update(context)
        return {"FINISHED"}


class RESTIR_OT_quality_preset_add(AddPresetBase, bpy.types.Operator):
    """Add or remove a RESTIR quality preset"""
    bl_idname = "restir.quality_preset_add"
    bl_label = "Add Quality Preset"
    preset_menu = PRESET_MENU
    preset_defines = ["restir = bpy.context.scene.restir"]
    preset_values = [f"restir.{p}" for p in quality_paths()]
    preset_subdir = PRESET_SUBDIR


classes = (RESTIR_OT_apply_preset, RESTIR_OT_quality_preset_add)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    # ADDON_DIR contains presets/restir/quality (register_preset_path wants the parent of presets/).
    bpy.utils.register_preset_path(ADDON_DIR)


def unregister():
    bpy.utils.unregister_preset_path(ADDON_DIR)
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
