"""Caster culling per cascade slice (cascades.slice_casters): conservative — every caster whose
shadow volume reaches the slice is kept — and it drops what cannot shadow the slice."""

from __future__ import annotations

import numpy as np

from lumifolia.render.camera import look_at
from lumifolia.render.cascades import fit_cascades, slice_casters

SUN = np.array([0.3, 0.6, -0.74])
SUN = SUN / np.linalg.norm(SUN)
FOV, ASPECT = 50.0, 4 / 3
BOX = np.array([[-200.0, 0.0, -200.0], [200.0, 30.0, 200.0]])


def _setup():
    eye = np.array([0.0, 2.0, 0.0])
    view = look_at(eye, np.array([0.0, 1.5, -10.0]), np.array([0.0, 1.0, 0.0]))
    cascades = fit_cascades(view, FOV, ASPECT, 0.1, 250.0, SUN, BOX, 4, 512)
    return view, cascades


def _inside_slice(view, c, pts, pad):
    """Brute force: points (M, 3) inside the slice grown by ``pad`` (sphere radius)."""
    v = pts @ view[:3, :3].T + view[:3, 3]
    depth = -v[:, 2]
    ty = np.tan(np.radians(FOV) / 2)
    tx = ty * ASPECT
    return (
        (depth >= c.split_near - pad)
        & (depth <= c.split_far + pad)
        & (np.abs(v[:, 0]) <= depth * tx + pad * np.hypot(1, tx))
        & (np.abs(v[:, 1]) <= depth * ty + pad * np.hypot(1, ty))
    )


def test_slice_culling_is_conservative_and_culls():
    """20 000 random spheres: any whose swept sphere (sampled densely along the sun) touches a
    slice is kept; most of those far outside are dropped."""
    rng = np.random.default_rng(3)
    view, cascades = _setup()
    n = 20000
    centers = rng.uniform([-200, 0.5, -200], [200, 25, 200], (n, 3))
    radii = rng.uniform(0.3, 8.0, n)
    for c in cascades:
        keep = slice_casters(view, FOV, ASPECT, c, SUN, centers, radii, 0.0, pad_texels=0.0)
        # sample each shadow volume's axis to the ground; a sample inside the slice (grown
        # by the radius, which the sphere's points reach) needs the caster
        t = np.linspace(0.0, 1.0, 64)
        length = centers[:, 1] / SUN[1]
        needed = np.zeros(n, bool)
        for tk in t:
            pts = centers - SUN * (length * tk)[:, None]
            needed |= _inside_slice(view, c, pts, 0.0)
        assert not (needed & ~keep).any(), "a caster whose shadow reaches the slice was culled"
        # the ortho box around the slice's bounding sphere keeps far more; here most go
        assert keep.mean() < 0.5
        assert keep[needed].all() and needed.sum() > 20


def test_caster_outside_the_view_whose_shadow_falls_in_it_is_kept():
    """A tree up the sun's ray from a point in view (outside every slice itself): its shadow
    reaches slice 0, so cascade 0 keeps it; a tree 30 m behind the camera, its shadow thrown
    further back (the sun is ahead), is dropped."""
    view, cascades = _setup()
    c0 = cascades[0]
    eye = np.array([0.0, 2.0, 0.0])
    fwd = np.array([0.0, -0.5, -10.0]) / np.linalg.norm([0.0, -0.5, -10.0])
    receiver = eye + fwd * 0.5 * (c0.split_near + c0.split_far)
    assert _inside_slice(view, c0, receiver[None], 0.0)[0]
    crown = receiver + SUN * 15.0
    assert not _inside_slice(view, c0, crown[None], 1.0)[0]
    keep = slice_casters(view, FOV, ASPECT, c0, SUN, crown[None], np.array([1.0]), 0.0)
    assert keep[0]
    behind = np.array([0.0, 5.0, 30.0])
    for c in cascades:
        keep = slice_casters(view, FOV, ASPECT, c, SUN, behind[None], np.array([3.0]), 0.0)
        assert not keep[0]
