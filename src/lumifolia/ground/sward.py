"""The sward BRDF: the grass ground class shaded with the ground cover's own light (issue 14).

The dense cover (:mod:`lumifolia.ground.cover`) is standing blades; the ground material is a
Lambertian plane. At a low sun the blades catch the light the plane does not (their mean
irradiance hardly depends on the sun's elevation, a plane's goes with sin e), so where the
cover dissolves into the plane a band showed. The grass class therefore gets the cover's
*measured* mean reflectance, tabulated against a Lambertian plane of the same albedo:

    L_grass = ρ/π · (g_sun(e_s, e_v, φ) · E_sun μ_s V + g_sky(e_v) · E_sky)

``e_s``, ``e_v``: sun and view elevation over the local surface, ``φ``: the angle between the
horizontal directions towards the sun and towards the eye (0 = sun behind the viewer, the
hot spot; 180 = looking into the sun). The gains are the ratio of the cover's mean blade
radiance (our own renderer, every cover pixel of frames over a flat plane, binned per pixel
by its angles) to the plane's: ``render.ground_cover.measure_sward`` measures them; the table
ships as ``shaders/ground_sward_table.glsl`` (GLSL constants: nothing to bind), which this
module writes and reads back (the trilinear lookup in numpy mirrors the GLSL one).
Tabulated, not fitted: a Hapke/Lommel–Seeliger form ∝ 1/(μ_s + μ_v) missed the measured
gains by up to 28 % (the blades transmit, and their azimuths are not isotropic in a quarter-
turned patch); a 9 × 9 × 5 table interpolates them within the measurement noise.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.errors import LumifoliaError

SUN_E = (2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0, 90.0)  # degrees over the surface
VIEW_E = (2.0, 5.0, 9.0, 14.0, 20.0, 30.0, 45.0, 60.0, 85.0)
PHI = (0.0, 45.0, 90.0, 135.0, 180.0)
GLSL_FILE = "ground_sward_table.glsl"


@dataclass(frozen=True)
class SwardTable:
    """sun: (len(SUN_E), len(VIEW_E), len(PHI)) gains of the sun term; sky: (len(VIEW_E),)
    of the sky term; both against a Lambertian plane of the same albedo."""

    sun: np.ndarray
    sky: np.ndarray

    def __post_init__(self):
        if self.sun.shape != (len(SUN_E), len(VIEW_E), len(PHI)) or self.sky.shape != (
            len(VIEW_E),
        ):
            raise LumifoliaError(
                f"sward table: shapes {self.sun.shape}, {self.sky.shape} do not fit the axes"
            )


def load_table(path: Path | None = None) -> SwardTable:
    """The shipped table, read from the shader file that carries it (or from ``path``): one
    copy of the numbers for GLSL and numpy. Missing or unreadable → LumifoliaError."""
    path = path or glsl_path()
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise LumifoliaError(f"sward table {path}: unreadable ({exc})") from exc

    def arr(name, n):
        m = re.search(rf"const float {name}\[(\d+)\] = float\[\d+\]\(([^)]*)\);", text)
        if m is None or int(m.group(1)) != n:
            raise LumifoliaError(f"sward table {path}: no {name}[{n}] (rewrite it: write_glsl)")
        return np.array([float(x) for x in m.group(2).split(",")], np.float64)

    for name, axis in (("SWARD_SUN_E", SUN_E), ("SWARD_VIEW_E", VIEW_E), ("SWARD_PHI", PHI)):
        if not np.allclose(arr(name, len(axis)), axis):
            raise LumifoliaError(f"sward table {path}: {name} is not this module's axis")
    shape = (len(SUN_E), len(VIEW_E), len(PHI))
    return SwardTable(
        sun=arr("SWARD_SUN", int(np.prod(shape))).reshape(shape),
        sky=arr("SWARD_SKY", len(VIEW_E)),
    )


@lru_cache(maxsize=1)
def shipped_table() -> SwardTable:
    """The shipped table, read once a process."""
    return load_table()


def _axis(nodes, x):
    """Index and weight of linear interpolation on non-uniform ``nodes`` (clamped)."""
    nodes = np.asarray(nodes)
    x = np.clip(np.asarray(x, np.float64), nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
    w = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, w


def angles(n, l, v):
    """(e_s, e_v, φ) in degrees from unit surface normal, towards-sun and towards-eye vectors
    (arrays (..., 3)): elevations over the surface, φ between their tangent-plane projections."""
    n, l, v = (np.asarray(a, np.float64) for a in (n, l, v))
    mu_s = np.clip(np.sum(n * l, -1), -1.0, 1.0)
    mu_v = np.clip(np.sum(n * v, -1), -1.0, 1.0)
    lt = l - n * mu_s[..., None]
    vt = v - n * mu_v[..., None]
    den = np.linalg.norm(lt, axis=-1) * np.linalg.norm(vt, axis=-1)
    cos_phi = np.where(den > 1e-9, np.sum(lt * vt, -1) / np.maximum(den, 1e-12), 1.0)
    return (
        np.degrees(np.arcsin(mu_s)),
        np.degrees(np.arcsin(mu_v)),
        np.degrees(np.arccos(np.clip(cos_phi, -1.0, 1.0))),
    )


def sun_gain(table: SwardTable, e_s, e_v, phi) -> np.ndarray:
    """Trilinear lookup of the sun term's gain (the GLSL ``sward_sun_gain`` in numpy)."""
    i, wi = _axis(SUN_E, e_s)
    j, wj = _axis(VIEW_E, e_v)
    k, wk = _axis(PHI, phi)
    t = table.sun
    out = 0.0
    for di, fi in ((0, 1 - wi), (1, wi)):
        for dj, fj in ((0, 1 - wj), (1, wj)):
            for dk, fk in ((0, 1 - wk), (1, wk)):
                out = out + fi * fj * fk * t[i + di, j + dj, k + dk]
    return np.asarray(out)


def sky_gain(table: SwardTable, e_v) -> np.ndarray:
    j, wj = _axis(VIEW_E, e_v)
    return (1 - wj) * table.sky[j] + wj * table.sky[j + 1]


def glsl_source(table: SwardTable) -> str:
    """GLSL constants + lookups of ``table`` (written to shaders/ground_sward_table.glsl)."""

    def arr(name, values):
        body = ", ".join(f"{float(x):.5f}" for x in np.ravel(values))
        return f"const float {name}[{np.size(values)}] = float[{np.size(values)}]({body});"

    ns, nv, nph = len(SUN_E), len(VIEW_E), len(PHI)
    lines = [
        "// Generated by lumifolia.ground.sward.write_glsl (render.ground_cover.measure_sward's",
        "// table): do not edit; lumifolia.ground.sward.load_table reads the numbers back.",
        "// The ground cover's measured mean reflectance over a Lambertian plane's (docs/look.md",
        "// §11): sun term per (sun elevation, view elevation, azimuth between them), sky term",
        "// per view elevation, all in degrees. Trilinear, clamped to the nodes.",
        f"#define SWARD_NS {ns}",
        f"#define SWARD_NV {nv}",
        f"#define SWARD_NP {nph}",
        arr("SWARD_SUN_E", SUN_E),
        arr("SWARD_VIEW_E", VIEW_E),
        arr("SWARD_PHI", PHI),
        arr("SWARD_SUN", table.sun),
        arr("SWARD_SKY", table.sky),
        "",
        "void sward_axis_s(float x, out int i, out float w) {",
        "    x = clamp(x, SWARD_SUN_E[0], SWARD_SUN_E[SWARD_NS - 1]);",
        "    i = 0;",
        "    for (int k = 0; k < SWARD_NS - 2; ++k) if (x >= SWARD_SUN_E[k + 1]) i = k + 1;",
        "    w = (x - SWARD_SUN_E[i]) / (SWARD_SUN_E[i + 1] - SWARD_SUN_E[i]);",
        "}",
        "void sward_axis_v(float x, out int i, out float w) {",
        "    x = clamp(x, SWARD_VIEW_E[0], SWARD_VIEW_E[SWARD_NV - 1]);",
        "    i = 0;",
        "    for (int k = 0; k < SWARD_NV - 2; ++k) if (x >= SWARD_VIEW_E[k + 1]) i = k + 1;",
        "    w = (x - SWARD_VIEW_E[i]) / (SWARD_VIEW_E[i + 1] - SWARD_VIEW_E[i]);",
        "}",
        "void sward_axis_p(float x, out int i, out float w) {",
        "    x = clamp(x, SWARD_PHI[0], SWARD_PHI[SWARD_NP - 1]);",
        "    i = 0;",
        "    for (int k = 0; k < SWARD_NP - 2; ++k) if (x >= SWARD_PHI[k + 1]) i = k + 1;",
        "    w = (x - SWARD_PHI[i]) / (SWARD_PHI[i + 1] - SWARD_PHI[i]);",
        "}",
        "float sward_sun_gain(float e_s, float e_v, float phi) {",
        "    int i, j, k; float wi, wj, wk;",
        "    sward_axis_s(e_s, i, wi); sward_axis_v(e_v, j, wj); sward_axis_p(phi, k, wk);",
        "    float g = 0.0;",
        "    for (int a = 0; a < 2; ++a) for (int b = 0; b < 2; ++b) for (int c = 0; c < 2; ++c) {",
        "        float f = (a == 0 ? 1.0 - wi : wi) * (b == 0 ? 1.0 - wj : wj)",
        "                * (c == 0 ? 1.0 - wk : wk);",
        "        g += f * SWARD_SUN[((i + a) * SWARD_NV + (j + b)) * SWARD_NP + (k + c)];",
        "    }",
        "    return g;",
        "}",
        "float sward_sky_gain(float e_v) {",
        "    int j; float wj;",
        "    sward_axis_v(e_v, j, wj);",
        "    return mix(SWARD_SKY[j], SWARD_SKY[j + 1], wj);",
        "}",
        "",
    ]
    return "\n".join(lines)


def glsl_path() -> Path:
    return Path(str(resources.files("lumifolia.render") / "shaders" / GLSL_FILE))


def write_glsl(table: SwardTable) -> Path:
    """(Re)write shaders/ground_sward_table.glsl (the shipped table) from ``table``."""
    path = glsl_path()
    text = glsl_source(table)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path
