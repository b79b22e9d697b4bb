import math
# Plain-Python scene description produced by the exporter (numpy arrays, no bpy references).
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np

from ..utils import Warnings

Vec3 = Tuple[float, float, float]


class ExportError(Exception):
    """A problem the user must fix before rendering (e.g. no camera)."""


class ExportCancelled(Exception):
    """The export stopped because should_cancel() said so (Esc): not a problem to report."""


class CancelCheck:
    """Polls a should_cancel() callable during the export and raises ExportCancelled.

    tick() is called per object instance and polls every `every` ticks (an RNA test_break()
    per light instance would cost more than the light); check() polls now, before and
    between the phases of each mesh extraction (the slow part of an export).
    """

    def __init__(self, should_cancel=None, every=64):
        self.should_cancel = should_cancel
        self.every = int(every)
        self.polls = 0
        self._ticks = 0

    def check(self):
        if self.should_cancel is None:
            return
        self._ticks = 0
        self.polls += 1
        if self.should_cancel():
            raise ExportCancelled("export cancelled")

    def tick(self):
        self._ticks += 1
        if self._ticks >= self.every:
            self.check()


@dataclass
class MeshData:
    name: str
    positions: np.ndarray                  # float32 [V, 3], object space
    indices: np.ndarray                    # int32 [T, 3]
    corner_normals: Optional[np.ndarray]   # float32 [T*3, 3] or None (flat)
    corner_uvs: Optional[np.ndarray]       # float32 [T*3, 2] or None
    material_indices: Optional[np.ndarray]  # int32 [T] slot per triangle, or None (all 0)
    # float32 [T*3, 4]: MikkTSpace tangent (object space) and bitangent sign per corner, for
    # tangent-space normal maps; None when no material of the mesh has one, or no UV map.
    corner_tangents: Optional[np.ndarray] = None
    tangent_error: str = ""                # why tangents could not be made (warned)
    num_slots: int = 1                     # material slots the indices refer to (>= 1)
    dropped_nonfinite: int = 0             # triangles dropped for a NaN/Inf vertex

    @property
    def num_triangles(self):
        return int(self.indices.shape[0])

    @classmethod
    def empty(cls, name, dropped_nonfinite=0):
        """A mesh left with no triangles (all dropped): reported, never rendered."""
        return cls(name=name, positions=np.zeros((0, 3), np.float32),
                   indices=np.zeros((0, 3), np.int32), corner_normals=None, corner_uvs=None,
                   material_indices=None, dropped_nonfinite=dropped_nonfinite)


@dataclass
class InstanceData:
    name: str
    mesh: int                    # index into SceneData.meshes
    world_from_object: np.ndarray  # float32 [4, 4], row-major
    materials: List[int]         # slot -> index into SceneData.materials (len >= 1)
    key: int                     # stable 63-bit identity
    # Object.shadow_terminator_geometry_offset: the cosine range over which shadow rays of its
    # smooth-shaded triangles are lifted off the flat facets (Cycles' default 0.1; 0 = off).
    terminator_offset: float = 0.1
    lightgroup: str = ""          # Object.lightgroup: the light group of its emission
    # Light and shadow linking (export/linking.py): the object's receiver and blocker sets (0-63)
    # and the memberships of its emission (all bits: not linked).
    receiver_set: int = 0
    blocker_set: int = 0
    light_sets: int = (1 << 64) - 1
    shadow_sets: int = (1 << 64) - 1


@dataclass
class MaterialData:
    name: str
    # PRINCIPLED | DIFFUSE | EMISSION | GLOSSY (Glossy BSDF node) | DIFFUSE_GLOSSY (a Mix or Add
    # Shader of a Diffuse and a Glossy node: base_color and diffuse_roughness are the Diffuse's,
    # glossy_color, roughness and distribution the Glossy's)
    kind: str = "PRINCIPLED"
    base_color: Vec3 = (0.8, 0.8, 0.8)
    metallic: float = 0.0
    roughness: float = 0.5        # GGX roughness (Principled, Glossy)
    # Oren-Nayar roughness of the diffuse lobe: Diffuse BSDF "Roughness", Principled "Diffuse
    # Roughness" (0 = Lambert).
    diffuse_roughness: float = 0.0
    ior: float = 1.5
    specular_ior_level: float = 0.5
    specular_tint: Vec3 = (1.0, 1.0, 1.0)
    emission: Vec3 = (0.0, 0.0, 0.0)
    # DIFFUSE_GLOSSY: the Mix Shader's weights (1 - Fac, Fac; 1 and 1 for an Add Shader) and the
    # Glossy node's colour (constant: a texture there uses the socket value, with a warning).
    diffuse_weight: float = 1.0
    glossy_weight: float = 0.0
    glossy_color: Vec3 = (1.0, 1.0, 1.0)
    # Principled / Glossy "Distribution": MULTI_GGX (Blender 4.x default, energy-compensated) | GGX (single
    # scattering, the default of Blender 2.8-3.x files); native MaterialDesc.microfacet.
    distribution: str = "MULTI_GGX"
    # Image textures on inputs (export/texture.py TextureSlot), None = the constant above.
    base_color_tex: Optional[object] = None
    roughness_tex: Optional[object] = None
    metallic_tex: Optional[object] = None
    # Multiplies `emission`, which then holds the strength (times any Mix weight).
    emission_tex: Optional[object] = None
    # Tangent-space normal map (a Normal Map node's image) and its strength (times Normal Map
    # Scale); the meshes using it export MikkTSpace tangents (MeshData.corner_tangents).
    normal_tex: Optional[object] = None
    normal_strength: float = 1.0
    # Principled Alpha: constant, or an image (TextureSlot; channel 3 = the image's alpha).
    alpha: float = 1.0
    alpha_tex: Optional[object] = None


@dataclass
class LightData:
    name: str
    type: str                    # POINT | SPOT | RECT | DISK | SUN
    position: Vec3 = (0.0, 0.0, 0.0)
    direction: Vec3 = (0.0, 0.0, -1.0)
    axis_u: Vec3 = (1.0, 0.0, 0.0)
    axis_v: Vec3 = (0.0, 1.0, 0.0)
    emission: Vec3 = (0.0, 0.0, 0.0)  # units per native/API.md (W/sr, W/(m^2 sr), W/m^2)
    radius: float = 0.0
    soft_falloff: bool = True
    spot_half_angle: float = 0.0
    spot_blend: float = 0.0
    spot_square: bool = False
    sun_half_angle: float = 0.0
    spread: float = math.pi           # RECT / DISK: Light > Spread (radians); pi = no attenuation
    visible_camera: bool = True
    cast_shadow: bool = True
    diffuse_factor: float = 1.0
    specular_factor: float = 1.0
    key: int = 0
    lightgroup: str = ""          # Object.lightgroup ("" = none)
    light_sets: int = (1 << 64) - 1   # light linking membership (export/linking.py)
    shadow_sets: int = (1 << 64) - 1  # shadow linking membership
    # POINT / SPOT: an IES profile (export/ies.py: h and v angles in radians, rows[h][v]) that
    # scales the light by direction, read in the object space of the light's world axes below.
    ies: Optional[tuple] = None
    ies_x: Vec3 = (1.0, 0.0, 0.0)
    ies_y: Vec3 = (0.0, 1.0, 0.0)
    ies_z: Vec3 = (0.0, 0.0, 1.0)


@dataclass
class CameraData:
    type: str                    # PERSPECTIVE | ORTHOGRAPHIC
    world_from_camera: np.ndarray  # float32 [4, 4], scale removed
    half_width: float
    half_height: float
    shift_x: float = 0.0
    shift_y: float = 0.0
    clip_start: float = 0.1
    clip_end: float = 100.0


@dataclass
class MotionStepData:
    """The camera and the mesh instances' transforms at the previous or next frame (Vector pass)."""
    frame: int
    camera: CameraData
    keys: np.ndarray               # int64 [n], InstanceData.key of each instance
    world_from_object: np.ndarray  # float32 [n, 4, 4]


@dataclass
class WorldMapData:
    """The image of a world Environment Texture (export/world.py); radiance = SceneData.world x it."""
    pixels: np.ndarray        # float32 [H, W, C] (C = 3 or 4, alpha ignored), row 0 = bottom, as read
    projection: str           # "EQUIRECTANGULAR" | "MIRROR_BALL"
    interpolation: str        # "CLOSEST" | "LINEAR"
    transfer: str             # "LINEAR" (already scene-linear) | "SRGB" (the core applies the sRGB curve)
    rotation: np.ndarray      # float32 [3, 3], orthonormal: map direction = rotation @ world direction
    key: tuple = ()           # identity of image + settings (viewport change detection)


@dataclass
class SceneData:
    width: int
    height: int
    camera: Optional[CameraData] = None
    meshes: List[MeshData] = field(default_factory=list)
    instances: List[InstanceData] = field(default_factory=list)
    materials: List[MaterialData] = field(default_factory=list)
    lights: List[LightData] = field(default_factory=list)
    world: Vec3 = (0.0, 0.0, 0.0)          # constant world radiance, or the scale of world_map
    world_map: Optional[WorldMapData] = None
    # Cycles' "Is Camera Ray" split: (radiance, WorldMapData or None) escaping camera rays see
    # instead of the world light; None = they see the world light (export/world.py).
    world_camera: Optional[tuple] = None
    world_lightgroup: str = ""             # World.lightgroup
    # The view layer's light groups, in order: a group's index is its pass's index; an object or
    # world naming a group not in this list is in no group (Cycles: not rendered into any).
    lightgroups: List[str] = field(default_factory=list)
    warnings: Warnings = field(default_factory=Warnings)

    @property
    def num_triangles(self):
        return sum(self.meshes[i.mesh].num_triangles for i in self.instances)
