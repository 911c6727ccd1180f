"""Any lumifolia Scene → a Mitsuba 3 scene dict (for ``mi.load_dict``).

What maps to what (docs/reference.md has the full table):

- camera → ``perspective`` with ``fov_axis='y'`` and ``look_at(eye, target, up)``
  (Mitsuba's camera looks along +z in its local frame; look_at handles it), box filter;
- sun → ``directional`` with ``direction = −sun.direction`` (Mitsuba's is the direction the
  light travels) and ``irradiance`` = our irradiance on a plane facing the sun;
- residual sky → ``envmap`` resampled onto Mitsuba's grid (:mod:`lumifolia.reference.envmap`);
- plant parts → ``mi.Mesh`` built from the numpy arrays, one ``shapegroup`` per species and one
  ``instance`` per placed plant;
- materials → our Schlick two-layer + translucency BSDF (:mod:`lumifolia.reference.bsdf`);
  alpha-tested (MASK) leaves are wrapped in ``mask`` with the alpha map binarised at the
  cutoff (after a 2× bilinear upsampling, which is what a GPU's bilinear fetch + alpha test
  sees), looked up with nearest filtering — Mitsuba's mask is fractional opacity otherwise;
- terrain → a mesh with its per-vertex albedo as a mesh attribute, Lambertian (``diffuse``).

Every mesh carries a per-vertex attribute ``vertex_kind`` (see :data:`REGION_CODES`) so the
region masks of :mod:`lumifolia.reference.regions` come from the same geometry.
Normal maps are not exported (geometric/interpolated normals only).
"""

from __future__ import annotations

import cv2
import numpy as np

from lumifolia.errors import LumifoliaError
from lumifolia.materials import Material
from lumifolia.plants.model import MeshPart
from lumifolia.reference import envmap as envmap_mod
from lumifolia.reference.bsdf import PLUGIN_NAME
from lumifolia.reference.variant import ensure_variant
from lumifolia.scene.types import Camera, Scene, Terrain

# Region codes of the ID buffer (0 = nothing hit: sky).
REGION_CODES = {"sky": 0, "leaf": 1, "bark": 2, "ground": 3, "other": 4}
_KIND_CODE = {"leaf": 1, "bark": 2, "other": 4}


def _check_finite(name: str, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a)
    if not np.all(np.isfinite(a)):
        raise LumifoliaError(f"cannot export {name}: it holds NaN or Inf values")
    return a


def build_mesh(
    name: str,
    positions: np.ndarray,
    faces: np.ndarray,
    normals: np.ndarray | None = None,
    uvs: np.ndarray | None = None,
    attributes: dict[str, np.ndarray] | None = None,
):
    """A ``mi.Mesh`` from numpy arrays: positions (V,3), faces (F,3), normals/uvs/attributes."""
    import mitsuba as mi

    positions = _check_finite(f"{name} positions", positions).astype(np.float32)
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or positions.ndim != 2 or positions.shape[1] != 3:
        raise LumifoliaError(f"cannot export {name}: positions must be (V,3) and faces (F,3)")
    if faces.size and (faces.min() < 0 or faces.max() >= positions.shape[0]):
        raise LumifoliaError(f"cannot export {name}: face indices out of range")
    mesh = mi.Mesh(
        name,
        vertex_count=positions.shape[0],
        face_count=faces.shape[0],
        has_vertex_normals=normals is not None,
        has_vertex_texcoords=uvs is not None,
    )
    params = mi.traverse(mesh)
    params["vertex_positions"] = positions.ravel()
    params["faces"] = faces.astype(np.uint32).ravel()
    if normals is not None:
        n = _check_finite(f"{name} normals", normals).astype(np.float32)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 1e-12, n / np.maximum(length, 1e-12), np.array([0, 1, 0], np.float32))
        params["vertex_normals"] = n.astype(np.float32).ravel()
    if uvs is not None:
        params["vertex_texcoords"] = _check_finite(f"{name} uvs", uvs).astype(np.float32).ravel()
    params.update()
    for key, values in (attributes or {}).items():
        v = np.asarray(values, np.float32)
        channels = 1 if v.ndim == 1 else v.shape[1]
        mesh.add_attribute(key, channels, v.ravel())
    return mesh


def _rgb(value) -> dict:
    return {"type": "rgb", "value": [float(x) for x in np.asarray(value, np.float64).reshape(3)]}


def _bitmap(array: np.ndarray, filter_type: str = "bilinear") -> dict:
    import mitsuba as mi

    arr = np.ascontiguousarray(array, dtype=np.float32)
    return {"type": "bitmap", "bitmap": mi.Bitmap(arr), "raw": True, "filter_type": filter_type}


def binarized_alpha(alpha: np.ndarray, cutoff: float, upsample: int = 2) -> np.ndarray:
    """Alpha → {0, 1} at ``cutoff`` after bilinear upsampling (as a bilinear fetch + alpha test)."""
    a = np.asarray(alpha, np.float32)
    if upsample > 1:
        a = cv2.resize(
            a, (a.shape[1] * upsample, a.shape[0] * upsample), interpolation=cv2.INTER_LINEAR
        )
    return (a >= cutoff).astype(np.float32)


def material_bsdf(mat: Material) -> dict:
    """Our material as a Mitsuba BSDF dict (see module docstring and docs/reference.md)."""
    base = _check_finite(f"material {mat.name} base_color", mat.base_color).astype(np.float32)
    if mat.color_texture is not None:
        tex = _check_finite(f"material {mat.name} colour texture", mat.color_texture)
        reflectance = _bitmap(tex[..., :3] * base[None, None, :])
    else:
        reflectance = _rgb(base)
    tau = np.asarray(mat.transmittance, np.float32)
    has_trans = float(tau.max()) > 0.0  # the renderer transmits whenever τ > 0
    bsdf = {
        "type": PLUGIN_NAME,
        "reflectance": reflectance,
        "transmittance": _rgb(tau if has_trans else np.zeros(3)),
        "f0": float(mat.schlick.f0),
        "roughness": float(mat.schlick.roughness),
        "has_transmission": has_trans,
    }
    if (
        mat.color_texture is not None
        and mat.color_texture.shape[-1] == 4
        and mat.alpha_mode != "OPAQUE"
    ):
        alpha = mat.color_texture[..., 3]
        # MASK and BLEND alike: the renderer draws BLEND leaves as cut-outs too (no sorting).
        opacity = _bitmap(binarized_alpha(alpha, mat.alpha_cutoff)[..., None], "nearest")
        bsdf = {"type": "mask", "opacity": opacity, "bsdf": bsdf}
    return bsdf


def part_mesh(name: str, part: MeshPart):
    kind = _KIND_CODE.get(part.material.kind, REGION_CODES["other"])
    return build_mesh(
        name,
        part.positions,
        part.faces,
        normals=part.normals,
        uvs=part.uvs,
        attributes={"vertex_kind": np.full(part.n_vertices, kind, np.float32)},
    )


def terrain_shape(terrain: Terrain) -> dict:
    albedo = _check_finite("terrain albedo", terrain.albedo).astype(np.float32)
    use_tex = terrain.color_texture is not None and terrain.uvs is not None
    mesh = build_mesh(
        "terrain",
        terrain.positions,
        terrain.faces,
        normals=terrain.normals,
        uvs=terrain.uvs if use_tex else None,
        attributes={
            "vertex_albedo": albedo,
            "vertex_kind": np.full(len(terrain.positions), REGION_CODES["ground"], np.float32),
        },
    )
    if use_tex:
        reflectance = _bitmap(terrain.color_texture[..., :3])
    else:
        reflectance = {"type": "mesh_attribute", "name": "vertex_albedo"}
    mesh_bsdf = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}
    return {"mesh": mesh, "bsdf": mesh_bsdf}


def camera_sensor(camera: Camera, width: int, height: int, spp: int) -> dict:
    import mitsuba as mi

    eye = np.asarray(camera.eye, np.float64)
    target = np.asarray(camera.target, np.float64)
    up = np.asarray(camera.up, np.float64)
    if not (
        np.all(np.isfinite(eye))
        and np.all(np.isfinite(target))
        and np.linalg.norm(target - eye) > 0
    ):
        raise LumifoliaError(f"camera {camera.name}: eye and target must be finite and distinct")
    view = (target - eye) / np.linalg.norm(target - eye)
    if np.linalg.norm(np.cross(view, up)) < 1e-6 * max(np.linalg.norm(up), 1e-30):
        # looking straight along ``up``: any perpendicular up gives the same picture up to a roll
        up = np.array([0.0, 0.0, -1.0]) if abs(view[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    return {
        "type": "perspective",
        "fov": float(camera.fov_y_deg),
        "fov_axis": "y",
        "near_clip": float(camera.near),
        "far_clip": float(camera.far),
        "to_world": mi.ScalarTransform4f().look_at(
            origin=eye.tolist(), target=target.tolist(), up=up.tolist()
        ),
        "film": {
            "type": "hdrfilm",
            "width": int(width),
            "height": int(height),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": "independent", "sample_count": int(spp)},
    }


def sky_emitters(scene: Scene) -> dict:
    import mitsuba as mi

    out: dict = {}
    sky = scene.sky
    residual = _check_finite("sky residual", sky.residual)
    if residual.ndim != 3 or residual.shape[2] < 3 or residual.shape[0] < 2:
        raise LumifoliaError(f"sky residual must be an (H, W, 3) map, got shape {residual.shape}")
    if float(residual[..., :3].max()) > 0.0:
        out["sky"] = {
            "type": "envmap",
            "bitmap": mi.Bitmap(envmap_mod.to_mitsuba_envmap(residual[..., :3])),
        }
    if sky.sun is not None:
        e = _check_finite("sun irradiance", sky.sun.irradiance)
        d = _check_finite("sun direction", sky.sun.direction).astype(np.float64)
        d = d / np.linalg.norm(d)
        if float(np.max(e)) > 0:
            out["sun"] = {"type": "directional", "direction": (-d).tolist(), "irradiance": _rgb(e)}
    return out


def export_scene(
    scene: Scene,
    camera: Camera | str | None = None,
    width: int = 320,
    height: int = 240,
    spp: int = 64,
    max_depth: int = 16,
    variant: str | None = None,
) -> dict:
    """Mitsuba scene dict of ``scene`` seen from ``camera`` (a Camera, a name, or the first)."""
    import mitsuba as mi

    ensure_variant(variant)
    cam = resolve_camera(scene, camera)
    d: dict = {
        "type": "scene",
        # volpath, not path: path's shadow rays (emitter sampling) stop at a `mask` BSDF's
        # cut-out texels, so the sun (a delta light: emitter sampling only) never shone through
        # a leaf card's transparent part — the reference cast whole cards' shadows
        # (tests/reference/test_cutout_sun.py). volpath traces shadow rays through null
        # interactions; without media it is the same estimator otherwise.
        # rr_depth = max_depth: Russian roulette adds noise in dark foliage; depth is bounded.
        "integrator": {
            "type": "volpath",
            "max_depth": int(max_depth),
            "rr_depth": int(max_depth),
        },  # fmt: skip
        "sensor": camera_sensor(cam, width, height, spp),
    }
    d.update(sky_emitters(scene))
    if scene.terrain is not None:
        t = terrain_shape(scene.terrain)
        d["terrain"] = _mesh_with_bsdf(t["mesh"], t["bsdf"])
    for si, placed in enumerate(scene.species):
        if placed.count == 0:
            continue
        group: dict = {"type": "shapegroup"}
        for pi, part in enumerate(placed.model.parts):
            if part.n_triangles == 0:
                continue
            mesh = part_mesh(f"{placed.name}_{pi}", part)
            group[f"part{pi}"] = _mesh_with_bsdf(mesh, material_bsdf(part.material))
        if len(group) == 1:
            continue
        gid = f"species{si}"
        d[gid] = group
        xf = _check_finite(f"{placed.name} transforms", placed.world_from_object).astype(np.float64)
        for k in range(placed.count):
            d[f"{gid}_inst{k}"] = {
                "type": "instance",
                "shapegroup": {"type": "ref", "id": gid},
                "to_world": mi.ScalarTransform4f(xf[k]),
            }
    return d


def _mesh_with_bsdf(mesh, bsdf_dict: dict):
    """Attach a BSDF (given as a dict) to a Python-built mesh."""
    import mitsuba as mi

    mesh.set_bsdf(mi.load_dict(bsdf_dict))
    return mesh


def resolve_camera(scene: Scene, camera: Camera | str | None) -> Camera:
    if isinstance(camera, Camera):
        return camera
    if not scene.cameras:
        raise LumifoliaError(f"scene {scene.name} has no camera")
    if camera is None:
        return next(iter(scene.cameras.values()))
    if camera not in scene.cameras:
        raise LumifoliaError(
            f"scene {scene.name} has no camera {camera!r} (has: {', '.join(scene.cameras)})"
        )
    return scene.cameras[camera]


def load_mitsuba_scene(
    scene: Scene, camera=None, width: int = 320, height: int = 240, spp: int = 64, **kw
):
    """Export and load in one step; returns the ``mi.Scene``."""
    import mitsuba as mi

    return mi.load_dict(export_scene(scene, camera, width, height, spp, **kw))
