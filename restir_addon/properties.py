# Render settings stored on the scene (bpy.types.Scene.restir).
import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty, PointerProperty

# Cycles' Integrator::MAX_SAMPLES; counters in the core are wide enough for it.
MAX_SAMPLES = 1 << 24

# Explicit indices keep saved .blend values stable when ReSTIR modes are added later.
RENDER_MODE_ITEMS = (
    ("REFERENCE", "Reference",
     "Unbiased reference integrator: direct light by light and BSDF sampling with MIS", 0),
)


class RestirRenderSettings(bpy.types.PropertyGroup):
    samples: IntProperty(
        name="Samples",
        description="Samples per pixel for final renders",
        default=64, min=1, max=MAX_SAMPLES, soft_max=4096,
    )
    seed: IntProperty(
        name="Seed",
        description="Random seed; the same seed and scene give the same image",
        default=0, min=0,
    )
    threads: IntProperty(
        name="Threads",
        description="Render threads (0 = automatic: all cores, or Blender's fixed thread count)",
        default=0, min=0, max=1024,
    )
    render_mode: EnumProperty(
        name="Mode",
        description="Rendering algorithm",
        items=RENDER_MODE_ITEMS,
        default="REFERENCE",
    )
    # The compositor's Denoise node needs both passes; they are cheap, so they default on.
    use_denoising_passes: BoolProperty(
        name="Denoising Data",
        description="Store the Denoising Normal and Denoising Albedo passes "
                    "(inputs for the compositor's Denoise node)",
        default=True,
    )

    @classmethod
    def register(cls):
        bpy.types.Scene.restir = PointerProperty(
            name="RESTIR Render Settings", description="RESTIR render settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Scene.restir


classes = (RestirRenderSettings,)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
