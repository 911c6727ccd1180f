"""The ground material against the path tracer: a flat terrain patch under each shipped sky
(issue 14 "Measure": ground luminance within 10 %).

The patch is open flat ground (no plants) of the grass class's mean albedo, seen straight
down from 10 m so that every pixel is ground. Ours: the forward renderer with the ground
material on (detail albedo relative to the class mean, detail normals), sun + shadows,
the terrain's open-sky SH irradiance; no aerial perspective, skirt or ground cover (the
reference has none, and none of them is the ground's light). Reference: Mitsuba 3 through
:func:`lumifolia.reference.render_reference` (the terrain a Lambertian mesh of that
albedo under the same sky map and sun). The number compared is the mean luminance of the
frame; the material keeps its mean albedo by construction, so this measures the light.

    .venv/bin/python -m lumifolia.reference.ground_patch [--spp 64] [--size 48] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from lumifolia.ground.classes import GROUND_CLASSES
from lumifolia.scene.types import Camera, Scene
from lumifolia.sky.types import SkyLight

LUM = np.array([0.2126, 0.7152, 0.0722])
GRASS = np.asarray(GROUND_CLASSES[0].mean_albedo, np.float32)


def patch_scene(sky: SkyLight, albedo: np.ndarray = GRASS, half: float = 40.0) -> Scene:
    """Open flat ground of ``albedo`` (200 m wide would change nothing: no occluder) and a
    camera 10 m up looking straight down (north up in the image)."""
    from lumifolia.render.stage import ground_plane

    cam = Camera(
        "down",
        eye=np.array([0.0, 10.0, 0.0]),
        target=np.array([0.0, 0.0, 0.0]),
        up=np.array([0.0, 0.0, -1.0]),
        fov_y_deg=40.0,
        near=0.1,
        far=100.0,
    )
    return Scene("ground-patch", sky, ground_plane(half, 16, albedo), [], {"down": cam})


def ours(scene: Scene, width: int, height: int, ctx=None) -> np.ndarray:
    from lumifolia.baked import BakedScene, BakeSettings
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.settings import RenderSettings

    order = int(scene.sky.sh_order)
    baked = BakedScene(scene, BakeSettings(sh_order=order, terrain_prt=False, lod=False), {})
    r = FrameRenderer(ctx)
    try:
        rs = RenderSettings(msaa=1, lod=None, ground_detail=True)
        return r.render(baked, scene.cameras["down"], width, height, rs)
    finally:
        r.release()


def compare_patch(
    sky_path: str | Path, size: int = 48, spp: int = 64, progress: bool = False, ctx=None
) -> dict:
    """Mean ground luminance, ours and the path-traced reference's, for one sky file."""
    from lumifolia.reference.pathtrace import render_reference
    from lumifolia.sky import load_skylight

    sky = load_skylight(sky_path)
    scene = patch_scene(sky)
    ref = render_reference(scene, "down", size, size, spp, progress=progress)
    mine = ours(scene, size, size, ctx)
    l_ours = float((mine[..., :3] @ LUM).mean())
    l_ref = float((np.asarray(ref.image)[..., :3] @ LUM).mean())
    return {
        "sky": Path(sky_path).name,
        "sun": sky.sun is not None,
        "ours": l_ours,
        "reference": l_ref,
        "ratio": l_ours / l_ref,
        "spp": int(ref.spp),
        "reference_seconds": float(ref.seconds),
    }


def shipped_skies() -> list[Path]:
    """The package's sky and the shared test skies (where the data folder is present)."""
    from lumifolia.plants.species_file import default_data_root
    from lumifolia.sky import default_sky_path

    skies = [Path(default_sky_path())]
    root = default_data_root()
    shared = Path(root) / "skies" if root is not None else None
    if shared is not None and shared.is_dir():
        skies += [p for p in sorted(shared.glob("*.hdr")) if p.name != skies[0].name]
    return skies


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=48)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = []
    for sky in shipped_skies():
        print(f"ground patch: {sky.name}", file=sys.stderr)
        rows.append(compare_patch(sky, a.size, a.spp, progress=True))
    out = {"size": a.size, "spp": a.spp, "rows": rows}
    if a.json:
        print(json.dumps(out))
    else:
        for r in rows:
            print(
                f"{r['sky']:48s} ours {r['ours']:.4f}  ref {r['reference']:.4f}  {r['ratio']:.3f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
