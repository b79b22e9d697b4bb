# Depsgraph -> SceneData (plain numpy data); nothing here touches the native core.
from .camera import crop_camera, export_camera
from .data import (CameraData, ExportCancelled, ExportError, InstanceData, LightData,
                   MaterialData, MeshData, MotionStepData, SceneData)
from .depsgraph import collect_objects, instance_transforms
from .material import MaterialOptions, apply_overrides, use_material_options
from .memory import check_pixel_memory, check_render_memory
from .texture import use_texture_cache
from .world import export_world, export_world_data, export_world_split

__all__ = [
    "CameraData", "ExportCancelled", "ExportError", "InstanceData", "LightData", "MaterialData",
    "MeshData", "MotionStepData", "SceneData", "crop_camera", "export_camera", "export_motion_step",
    "export_scene", "instance_transforms",
]


def _evaluated(obj, depsgraph):
    if obj is None:
        return None
    try:
        return obj.evaluated_get(depsgraph)
    except (RuntimeError, ReferenceError):
        return obj


def export_scene(depsgraph, width, height, camera_object=None, should_cancel=None):
    """Export the evaluated depsgraph for a width x height render.

    camera_object overrides scene.camera (RenderEngine.camera_override). Raises ExportError
    for problems the user must fix; everything else becomes a warning in SceneData.warnings.
    should_cancel: optional callable (RenderEngine.test_break) polled between objects and mesh
    extraction phases; ExportCancelled (not an ExportError) is raised when it returns True.
    A render whose estimated memory (export/memory.py) exceeds the machine's available memory is
    an ExportError, raised before the objects are exported when the pixels alone exceed it.
    """
    scene = depsgraph.scene_eval
    if width < 1 or height < 1:
        raise ExportError(f"Invalid resolution {width}x{height}")
    settings = getattr(scene, "restir", None)
    check_pixel_memory(int(width), int(height), settings)
    sd = SceneData(width=int(width), height=int(height))
    cam = camera_object if camera_object is not None else scene.camera
    rd = scene.render
    sd.camera = export_camera(_evaluated(cam, depsgraph), width, height,
                              float(rd.pixel_aspect_x), float(rd.pixel_aspect_y), sd.warnings)
    sd.world, sd.world_map, sd.world_camera = export_world_split(scene.world, sd.warnings)
    sd.world_lightgroup = str(getattr(scene.world, "lightgroup", "") or "") if scene.world else ""
    sd.lightgroups = [lg.name for lg in getattr(depsgraph.view_layer, "lightgroups", ())]
    if rd.use_motion_blur:
        sd.warnings.add("Motion blur not supported (ignored: the frame's instant, no blur)",
                        key="motion-blur")
    # Scene overrides of the sample app's panel (scene.restir, docs/settings.md).
    options = MaterialOptions.from_settings(settings)
    with use_material_options(options), use_texture_cache():
        collect_objects(depsgraph, sd, should_cancel=should_cancel)
    sd.materials = apply_overrides(sd.materials, options)
    check_render_memory(sd, settings, sd.warnings)
    return sd


def export_motion_step(depsgraph, frame, width, height, camera_object=None, should_cancel=None):
    """The camera and the mesh instances' transforms of the depsgraph as evaluated now (the
    caller has set it to `frame`): one side of the Vector pass. Raises ExportError as
    export_scene does for a camera that cannot render."""
    scene = depsgraph.scene_eval
    cam = camera_object if camera_object is not None else scene.camera
    rd = scene.render
    camera = export_camera(_evaluated(cam, depsgraph), width, height,
                           float(rd.pixel_aspect_x), float(rd.pixel_aspect_y))
    keys, mats = instance_transforms(depsgraph, should_cancel)
    return MotionStepData(frame=int(frame), camera=camera, keys=keys, world_from_object=mats)
