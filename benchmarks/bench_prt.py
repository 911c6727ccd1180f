"""PRT benchmark: the ~100k-vertex procedural broadleaf, order 5, 1024 directions, 2 bounces.

Measures total seconds, whole-run rays/s against plain Embree on a sample of the same
rays in the same run, peak memory; then the SH-order study (irradiance error vs
storage on real skies) and the compression errors (float16, clustered PCA).

``models``: the speed table over models (opaque 34k-vertex conifer at order 4 / 256
directions, the broadleaf cut-out at order 5 / 1024, Quaternius Birch_1 and Tree_3, the
euro beech). Each (model, code version) runs in a fresh subprocess: the whole
``run_transfer`` call (cold: the first in the process, Numba's one-time kernel load included;
warm: a second call), then plain Embree (``EmbreeScene.run``, 2 threads) on the same rays in
the same process. ``--old SRC`` adds the code at SRC (e.g. a ``git worktree`` of an older
commit, its ``src`` folder) side by side, alternating old/new per model.

    python benchmarks/bench_prt.py [main|orders|compression|models|all] [--out results.json]
    python benchmarks/bench_prt.py models --old /tmp/prt_old/src [--models conifer_opaque,...]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SKIES = ROOT / ".." / "shared" / "data" / "skies"


LEAF_DENSITY = 0.4  # ≈ 118k vertices: the "~100k-vertex tree" (default density: 206k)


def _load():
    from lumifolia.plants import build_species

    return build_species("broadleaf", leaf_density=LEAF_DENSITY)


def _sky(name: str, order: int):
    from lumifolia import sh
    from lumifolia.sky import load_skylight

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sky = load_skylight(SKIES / name, sh_order=order)
    sun = np.zeros_like(sky.sh)
    if sky.sun is not None:
        sun = sh.delta_coeffs(sky.sun.direction, sky.sun.irradiance, order)
    return sky.sh, sun


def bench_main(
    interpolation: str = "stochastic",
    keep: Path | None = None,
    samples: int = 1024,
    alpha_crop: bool = True,
) -> dict:
    from lumifolia.transfer import run_transfer, save_transfer

    model = _load()
    load0 = os.getloadavg()[0]
    cpu0 = time.process_time()
    run = run_transfer(
        model,
        order=5,
        samples=samples,
        bounces=2,
        use_cache=False,
        progress=True,
        measure_raw=True,
        interpolation=interpolation,
        alpha_crop=alpha_crop,
    )
    cpu = time.process_time() - cpu0
    if keep is not None:
        save_transfer(keep, run.transfer)
    rate = run.rays / run.seconds
    calls = (run.rays + run.alpha_recasts) / run.seconds
    return {
        "plant": f"broadleaf (leaf_density={LEAF_DENSITY})",
        "vertices": model.n_vertices,
        "triangles": model.n_triangles,
        "order": 5,
        "samples": samples,
        "bounces": 2,
        "interpolation": interpolation,
        "alpha_crop": alpha_crop,
        "crop": run.crop,
        "seconds": run.seconds,
        "cpu_seconds": cpu,
        "rays": run.rays,
        "alpha_recasts": run.alpha_recasts,
        "hits": run.hits,
        "rays_per_second": rate,
        "embree_calls_per_second": calls,
        "raw_embree_rays_per_second": run.raw_rays_per_second,
        "ratio_primary": rate / run.raw_rays_per_second,
        "ratio_with_recasts": calls / run.raw_rays_per_second,
        "cpu_seconds_run": run.cpu_seconds,
        "raw_embree_rays_per_cpu_second": run.raw_rays_per_cpu_second,
        "cpu_ratio_primary": run.rays / run.cpu_seconds / run.raw_rays_per_cpu_second,
        "cpu_ratio_with_recasts": (run.rays + run.alpha_recasts)
        / run.cpu_seconds
        / run.raw_rays_per_cpu_second,
        # The same rays in plain Embree on the input triangles (transparent texels stop them).
        "raw_embree_input_rays_per_second": run.raw_input_rays_per_second,
        "ratio_primary_input": rate / run.raw_input_rays_per_second,
        "raw_embree_input_rays_per_cpu_second": run.raw_input_rays_per_cpu_second,
        "cpu_ratio_primary_input": run.rays / run.cpu_seconds / run.raw_input_rays_per_cpu_second,
        "timings": run.timings,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_average_start": load0,
        "load_average_end": os.getloadavg()[0],
    }


def bench_orders(max_order: int = 8, blocks: int = 8, block: int = 256) -> dict:
    """Truncation error of E = T·L at orders 3..7 against order 8 (and 6) on real residual skies.

    The order-n transfer is exactly the first n² coefficients of the order-8 one (same rays),
    so one order-8 pass over a sample of vertices gives every order.
    """
    from lumifolia.transfer import compute as C

    ctx = C._make_context(_load(), max_order, 1024, 0, "stochastic")
    mesh = ctx.mesh
    starts = np.linspace(0, mesh.n_vertices - block, blocks).astype(int)
    t = np.concatenate([C._trace_chunk(ctx, a, a + block)["shadowed"] for a in starts])
    sides = np.concatenate(
        [
            np.ones(len(starts) * block, bool)[:, None],
            np.repeat(
                mesh.two_sided[np.concatenate([np.arange(a, a + block) for a in starts])][:, None],
                1,
                1,
            ),
        ],
        axis=1,
    )
    lum = np.array([0.2126, 0.7152, 0.0722])
    out: dict = {"vertices": int(len(starts) * block), "skies": {}}
    for name in (
        "kloofendal_48d_partly_cloudy_puresky_1k.hdr",
        "rustig_koppie_puresky_1k.hdr",
        "quarry_01_1k.hdr",
    ):
        res, sun = _sky(name, max_order)
        rows = {}
        for label, light in (("residual sky", res), ("sky + sun", res + sun)):
            lum_l = light @ lum  # (n²,)
            e = {
                n: np.einsum("vsj,j->vs", t[:, :, : n * n], lum_l[: n * n])[sides]
                for n in range(3, 9)
            }
            mean = np.mean(np.abs(e[max_order]))
            rows[label] = {
                str(n): {
                    "rel_rms_vs_8": float(np.sqrt(np.mean((e[n] - e[8]) ** 2)) / mean),
                    "rel_rms_vs_6": float(np.sqrt(np.mean((e[n] - e[6]) ** 2)) / mean),
                }
                for n in range(3, 8)
            }
        out["skies"][name] = rows
    out["floats_per_vertex"] = {str(n): 8 * n * n for n in range(3, 9)}
    return out


def bench_compression(path: Path) -> dict:
    from lumifolia.transfer import load_transfer
    from lumifolia.transfer.compress import cpca_fit, from_vectors, to_float16, transfer_vectors

    t = load_transfer(path)
    res, sun = _sky("kloofendal_48d_partly_cloudy_puresky_1k.hdr", t.order)
    lum = np.array([0.2126, 0.7152, 0.0722])
    two = np.zeros(t.shadowed.shape[:2], bool)
    two[:, 0] = True
    two[:, 1] = np.abs(t.shadowed[:, 1]).sum(axis=1) > 0

    def irr(tr):
        e = np.einsum("vsj,jc->vsc", tr.shadowed, res) + np.einsum(
            "vsjc,jc->vsc", tr.interreflected, res + sun
        )
        return (e @ lum)[two]

    ref = irr(t)
    mean = np.mean(np.abs(ref))
    x = transfer_vectors(t)
    out = {"order": t.order, "floats_per_vertex": int(x.shape[1] * 2), "methods": {}}
    f16 = irr(to_float16(t))
    out["methods"]["float16"] = {
        "rel_rms": float(np.sqrt(np.mean((f16 - ref) ** 2)) / mean),
        "bytes_ratio": 0.5,
    }
    keep = two.reshape(-1)
    for k, m, refine in ((64, 8, 0), (64, 8, 1), (256, 8, 0)):
        t0 = time.perf_counter()
        c = cpca_fit(x[keep], clusters=k, components=m, refine=refine)
        xr = x.copy()
        xr[keep] = c.reconstruct()
        e = irr(from_vectors(xr, t))
        out["methods"][f"cpca K={k} M={m} refine={refine}"] = {
            "rel_rms": float(np.sqrt(np.mean((e - ref) ** 2)) / mean),
            "bytes_ratio": float(c.floats() / x[keep].size),
            "fit_seconds": time.perf_counter() - t0,
        }
    return out


# name → (how to load it, order, directions); bounces 2, stochastic interpolation everywhere.
MODELS = {
    "conifer_opaque": ("conifer, leaves opaque", 4, 256),
    "broadleaf_cutout": (f"broadleaf (leaf_density={LEAF_DENSITY}), cut-out leaves", 5, 1024),
    "quaternius_birch_1": ("quaternius_birch_1", 5, 1024),
    "quaternius_tree_3": ("quaternius_tree_3", 5, 1024),
    "euro_beech": ("euro_beech", 5, 1024),
}


def load_bench_model(name: str):
    """The benchmark's models, built with the current code (children get them pickled)."""
    import dataclasses

    from lumifolia.plants import build_species, load_plant

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if name == "conifer_opaque":
            m = build_species("conifer")
            opaque = [dataclasses.replace(p.material, alpha_mode="OPAQUE") for p in m.parts]
            parts = [dataclasses.replace(p, material=q) for p, q in zip(m.parts, opaque)]
            return dataclasses.replace(m, name="conifer_opaque", parts=parts)
        if name == "broadleaf_cutout":
            return _load()
        return load_plant(name)


def _raw_embree(model, order: int, samples: int, max_rays: int = 12_000_000) -> dict:
    """Plain Embree closest hit on the run's own rays (or an even sample of its chunks), with
    two threads over 262k-ray batches, as ``RayCaster.intersect_raw`` does: the reference rate.
    The rays come from the code version under test (``compute._chunk_rays``)."""
    from lumifolia.transfer import compute as C

    ctx = C._make_context(model, order, samples, 0, "stochastic")
    nv = ctx.mesh.n_vertices
    cv = max(1, C.CHUNK_DIRECTIONS // samples)
    chunks = [(a, min(a + cv, nv)) for a in range(0, nv, cv)]
    est = nv * samples
    step = max(1, int(np.ceil(est / max_rays)))
    ctx.caster.intersect_raw(ctx.base[:1], ctx.base[:1])  # BVH built before the clock
    rays = 0
    wall = cpu = 0.0
    for a, b in chunks[::step]:
        _, _, o, d, _ = C._chunk_rays(ctx, a, b)
        c0, t0 = time.process_time(), time.perf_counter()
        ctx.caster.intersect_raw(o, d, threads=2)
        wall += time.perf_counter() - t0
        cpu += time.process_time() - c0
        rays += o.shape[0]
    return {"rays": rays, "wall": wall, "cpu": cpu, "sampled_chunks": f"1 in {step}"}


def bench_one(pickled: Path, order: int, samples: int) -> dict:
    """One model with the code on sys.path (run in a fresh subprocess by bench_models).

    A second (warm) run only where it is short (under ~40M rays): on big runs the one-time
    costs do not count."""
    import pickle

    from lumifolia.transfer import run_transfer

    # the parent wrote this file a moment ago in its own temporary folder (one model built by
    # the current code, so old and new code trace the same geometry): never a user's file
    model = pickle.loads(pickled.read_bytes())
    warm = model.n_vertices * samples < 40_000_000
    out: dict = {"vertices": model.n_vertices, "triangles": model.n_triangles}
    runs = ("cold", "warm") if warm else ("cold",)
    for label in runs:
        load0 = os.getloadavg()[0]
        c0, t0 = time.process_time(), time.perf_counter()
        run = run_transfer(
            model, order=order, samples=samples, bounces=2, use_cache=False, progress=False
        )
        out[label] = {
            "wall": time.perf_counter() - t0,
            "cpu": time.process_time() - c0,
            "rays": run.rays,
            "timings": {k: float(v) for k, v in run.timings.items()},
            "load": load0,
        }
        keep = run.transfer
    raw = _raw_embree(model, order, samples)
    out["raw"] = raw
    raw_wall_rate, raw_cpu_rate = raw["rays"] / raw["wall"], raw["rays"] / raw["cpu"]
    for label in runs:
        r = out[label]
        r["ratio_wall"] = r["rays"] / r["wall"] / raw_wall_rate
        r["ratio_cpu"] = r["rays"] / r["cpu"] / raw_cpu_rate
    out["raw_rays_per_second"] = raw_wall_rate
    out["checksum"] = [
        float(np.abs(keep.shadowed).astype(np.float64).sum()),
        float(np.abs(keep.interreflected).astype(np.float64).sum()),
    ]
    out["load_end"] = os.getloadavg()[0]
    return out


def bench_models(names: list[str], old_src: str | None) -> dict:
    import pickle
    import subprocess
    import tempfile

    versions = [("new", str(ROOT / "src"))] + ([("old", old_src)] if old_src else [])
    tmp = Path(tempfile.mkdtemp(prefix="bench_prt_"))
    # Compile each version's kernels once (a cached load is what a user's run sees).
    for _, src in versions:
        subprocess.run(
            [
                sys.executable,
                "-c",
                "import numpy as np; from lumifolia.transfer import kernels;"
                "kernels.map_to_parent(np.zeros(1, np.int32) - 1, np.zeros(1, np.float32),"
                "np.zeros(1, np.float32), np.zeros(1, np.int32), np.zeros((1, 6), np.float32))",
            ],
            env={**os.environ, "PYTHONPATH": src},
            check=True,
        )
    table: dict = {}
    for name in names:
        what, order, samples = MODELS[name]
        f = tmp / f"{name}.pkl"
        f.write_bytes(pickle.dumps(load_bench_model(name)))
        table[name] = {"model": what, "order": order, "samples": samples}
        # Alternate the version order per model, so a load change between runs hits both.
        order_v = versions if len(table) % 2 else versions[::-1]
        for label, src in order_v:
            print(f"{name}: {label} code ...", file=sys.stderr)
            res = subprocess.run(
                [sys.executable, __file__, "_one", str(f), str(order), str(samples)],
                env={**os.environ, "PYTHONPATH": src},
                capture_output=True,
                text=True,
            )
            if res.returncode != 0:
                raise SystemExit(f"{name} ({label}): {res.stderr[-2000:]}")
            table[name][label] = json.loads(res.stdout)
            r = table[name][label]
            print(
                f"  cold {r['cold']['wall']:.2f} s wall, ratio {r['cold']['ratio_wall']:.3f} wall "
                f"{r['cold']['ratio_cpu']:.3f} cpu"
                + (
                    f"; warm {r['warm']['wall']:.2f} s, ratio {r['warm']['ratio_wall']:.3f} / "
                    f"{r['warm']['ratio_cpu']:.3f}"
                    if "warm" in r
                    else ""
                ),
                file=sys.stderr,
            )
        f.unlink()
    return table


LEVEL_MODELS = ("quaternius_birch_1", "quaternius_tree_3", "euro_beech", "conifer", "shrub")
SKY_FILES = (
    "kloofendal_48d_partly_cloudy_puresky_1k.hdr",
    "rustig_koppie_puresky_1k.hdr",
    "quarry_01_1k.hdr",
    "noon_grass_1k.hdr",
)


def bench_levels(names=LEVEL_MODELS, samples: int = 1024, order: int = 5) -> dict:
    """Level-1 transfer two ways against level 0 (the truth) under the four shipped skies:
    reprojected from level 0 (transfer_for_level) and recomputed on level 1's own mesh."""
    from lumifolia.plants import simplify
    from lumifolia.transfer import run_transfer
    from lumifolia.transfer.measure import crown_means, irradiance_luminance, sky_coefficients
    from lumifolia.transfer.reproject import _flat, neighbour_weights, transfer_for_level

    skies = {n: sky_coefficients(SKIES / n, order) for n in SKY_FILES}
    out: dict = {"samples": samples, "order": order, "load_start": os.getloadavg()[0]}
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m0 = load_bench_model(name) if name in MODELS else _plain(name)
            m1 = simplify(m0, 1)
        row: dict = {"vertices": [m0.n_vertices, m1.n_vertices]}
        row["triangles"] = [m0.n_triangles, m1.n_triangles]
        kw = dict(order=order, samples=samples, bounces=2, use_cache=False, progress=False)
        t = time.perf_counter()
        r0 = run_transfer(m0, **kw)
        row["seconds_level0"] = time.perf_counter() - t
        t = time.perf_counter()
        rep = transfer_for_level(m0, r0.transfer, m1)
        row["seconds_reproject"] = time.perf_counter() - t
        gat = transfer_for_level(m0, r0.transfer, m1, match_mean=False)
        t = time.perf_counter()
        rec = run_transfer(m1, **kw).transfer
        row["seconds_recompute"] = time.perf_counter() - t
        sp, sn, st = _flat(m0)
        dp, dn, dt = _flat(m1)
        idx, _, flip = neighbour_weights(sp, sn, st, dp, dn, dt, k=1)
        idx, flip = idx[:, 0], flip[:, 0]
        row["skies"] = {}
        for sky, (res, sun) in skies.items():
            e0 = irradiance_luminance(r0.transfer, res, sun)
            near = e0[idx].copy()
            near[flip] = near[flip][:, ::-1]
            ref = dict(zip(("leaf_mean", "bark_mean"), crown_means(m0, e0)))
            d = {"level0": ref}
            for label, tr in (("reproject", rep), ("gather_only", gat), ("recompute", rec)):
                e1 = irradiance_luminance(tr, res, sun)
                st1 = dict(zip(("leaf_mean", "bark_mean"), crown_means(m1, e1)))
                leaf_rms = np.sqrt(np.mean((e1[dt] - near[dt]) ** 2)) / max(ref["leaf_mean"], 1e-30)
                d[label] = {
                    **st1,
                    "leaf_mean_ratio": st1["leaf_mean"] / ref["leaf_mean"],
                    "bark_mean_ratio": st1["bark_mean"] / max(ref["bark_mean"], 1e-30),
                    "leaf_rel_rms_vs_nearest_level0": float(leaf_rms),
                }
            row["skies"][sky] = d
        out[name] = row
        print(name, json.dumps(row, indent=1), file=sys.stderr)
    out["load_end"] = os.getloadavg()[0]
    return out


def _leaf_points(mesh, n: int, rng) -> tuple[np.ndarray, ...]:
    """n random points on opaque texels of the leaf faces (area-weighted): face, barycentrics,
    position, unit face normal (oriented like the vertex normals)."""
    from lumifolia.transfer.geometry import is_two_sided

    two_f = np.array([is_two_sided(m) for m in mesh.materials])[mesh.face_material]
    faces = np.flatnonzero(two_f)
    tri = mesh.positions[mesh.faces[faces]].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    out_f, out_b = [], []
    got = 0
    while got < n:
        f = rng.choice(faces, size=4 * n, p=area / area.sum())
        r1, r2 = rng.random(4 * n), rng.random(4 * n)
        sq = np.sqrt(r1)
        b = np.stack([1 - sq, sq * (1 - r2), sq * r2], 1)
        uv = np.einsum("pk,pkj->pj", b, mesh.uvs[mesh.faces[f]].astype(np.float64))
        keep = np.ones(f.size, bool)
        for i, m in enumerate(mesh.materials):  # the alpha test of the transfer (nearest texel)
            tex = m.color_texture
            sel = mesh.face_material[f] == i
            if m.alpha_mode in ("MASK", "BLEND") and tex is not None and tex.shape[-1] == 4:
                h, w = tex.shape[:2]
                u = uv[sel] - np.floor(uv[sel])
                col = np.minimum((u[:, 0] * w).astype(int), w - 1)
                row = np.minimum((u[:, 1] * h).astype(int), h - 1)
                keep[sel] = tex[row, col, 3] >= m.alpha_cutoff
        out_f.append(f[keep])
        out_b.append(b[keep])
        got += int(keep.sum())
    f, b = np.concatenate(out_f)[:n], np.concatenate(out_b)[:n]
    p = np.einsum("pk,pkj->pj", b, mesh.positions[mesh.faces[f]].astype(np.float64))
    return f, b, p, mesh.face_normals[f].astype(np.float64)


def bench_volume(
    names=("quaternius_birch_1", "quaternius_tree_3", "euro_beech"),
    points: int = 1500,
    rays: int = 1024,
    resolution: int = 32,
) -> dict:
    """Sky irradiance at random leaf points inside real crowns: brute-force Monte Carlo (truth)
    against (a) per-vertex transfer interpolated across the card, (b) the volume alone
    (cosine visibility × open-sky irradiance) and (c) per-vertex × the volume's ratio
    A(p)/A_vertices(p). Residual sky (the sun is the shadow map's), order 5."""  # fmt: skip
    from lumifolia import sh
    from lumifolia.transfer import run_transfer
    from lumifolia.transfer.directions import fibonacci_sphere, random_rotations
    from lumifolia.transfer.geometry import flatten
    from lumifolia.transfer.measure import LUMINANCE, sky_coefficients
    from lumifolia.transfer.raycast import caster_for_mesh
    from lumifolia.transfer.volume import compute_volume

    order = 5
    skies = {n: sky_coefficients(SKIES / n, order)[0] @ LUMINANCE for n in SKY_FILES}
    out: dict = {"points": points, "rays": rays, "resolution": resolution, "skies": SKY_FILES}
    out["load_start"] = os.getloadavg()[0]
    rng = np.random.default_rng(7)
    for name in names:
        m = load_bench_model(name)
        mesh = flatten(m)
        caster = caster_for_mesh(mesh)
        t = time.perf_counter()
        tr = run_transfer(m, order=order, samples=1024, bounces=0, use_cache=False, progress=False)
        t_vertex = time.perf_counter() - t
        t = time.perf_counter()
        vol = compute_volume(m, resolution, order=3, samples=256, use_cache=False, progress=False)
        t_volume = time.perf_counter() - t
        f, b, p, n = _leaf_points(mesh, points, rng)
        base = fibonacci_sphere(rays)
        rot = random_rotations(points, 11)
        d = np.einsum("pij,kj->pki", rot, base)  # (P, K, 3)
        eps = 1e-4 * mesh.scale
        side_rows = {}
        for side, sgn in ((0, 1.0), (1, -1.0)):
            ns = sgn * n
            o = np.repeat(p + eps * ns, rays, axis=0)
            dd = d.reshape(-1, 3)
            cos = np.einsum("pkj,pj->pk", d, ns)
            up = (cos > 0).reshape(-1)
            vis = np.zeros(o.shape[0], bool)
            vis[up] = caster.intersect(o[up], dd[up]).prim < 0
            w = np.where(cos > 0, cos, 0.0) * vis.reshape(points, rays) * (4 * np.pi / rays)
            ao_true = w.sum(axis=1) / np.pi
            y = sh.eval_basis(dd, order).reshape(points, rays, -1)
            proj = np.einsum("pk,pkj->pj", w, y)  # the point's true transfer (shadowed)
            vn = mesh.normals[mesh.faces[f]].astype(np.float64) * sgn  # (P, 3, 3)
            vpos = mesh.positions[mesh.faces[f]].astype(np.float64)
            cell = float(np.min((vol.box[1] - vol.box[0]) / resolution))
            a_p, a_vi = {}, {}
            # Looked up at the point, and half a cell out along the side's normal (into the open
            # space the side faces: the cells behind the leaf are the crown's darker inside).
            for key, shift in (("", 0.0), ("_offset", 0.5 * cell)):
                a_p[key] = np.clip(vol.cosine_visibility(p + shift * ns, ns), 0, None)
                a_v = vol.cosine_visibility(
                    (vpos + shift * vn).reshape(-1, 3), vn.reshape(-1, 3)
                ).reshape(points, 3)
                a_vi[key] = np.einsum("pk,pk->p", b, np.clip(a_v, 0, None))
            # The vertex's side matching this side of the face (vertex normals agree with it).
            t_v = tr.transfer.shadowed[mesh.faces[f], side].astype(np.float64)  # (P, 3, n²)
            t_i = np.einsum("pk,pkj->pj", b, t_v)
            open_c = sh.clamped_cosine_coeffs(ns, order)
            rows = {}
            for sky, lum in skies.items():
                e_true = proj @ lum
                e_vert = t_i @ lum
                e_open = open_c @ lum
                preds = {"vertex": e_vert}
                for key in a_p:
                    preds["volume" + key] = a_p[key] * e_open
                    preds["vertex_x_ratio" + key] = e_vert * a_p[key] / np.maximum(a_vi[key], 0.02)
                groups = {"all": np.ones(points, bool)}
                q1, q2 = np.quantile(ao_true, [1 / 3, 2 / 3])
                groups["shaded (AO lowest third)"] = ao_true <= q1
                groups["sunlit (AO top third)"] = ao_true >= q2
                res = {}
                for g, sel in groups.items():
                    mt = e_true[sel].mean()
                    et = e_true[sel]
                    res[g] = {
                        "true_mean": float(mt),
                        **{
                            k: {
                                "mean_ratio": float(v[sel].mean() / mt),
                                "rel_rms": float(np.sqrt(np.mean((v[sel] - et) ** 2)) / mt),
                            }
                            for k, v in preds.items()
                        },
                    }
                rows[sky] = res
            side_rows[f"side{side}"] = {"ao_true_mean": float(ao_true.mean()), "skies": rows}
        out[name] = {
            "vertices": m.n_vertices,
            "seconds_vertex_transfer_1024": t_vertex,
            "seconds_volume": t_volume,
            "volume_bytes_float16": int(sum(x.nbytes for x in vol.texture_slices())),
            **side_rows,
        }
        print(name, json.dumps(out[name])[:3000], file=sys.stderr)
    out["load_end"] = os.getloadavg()[0]
    return out


def _plain(name: str):
    from lumifolia.plants import build_species

    return build_species(name)


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "_one":
        p, order, samples = Path(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
        print(json.dumps(bench_one(p, order, samples)))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "part",
        nargs="?",
        default="all",
        choices=("main", "orders", "compression", "models", "levels", "volume", "all"),
    )
    ap.add_argument("--models", default=",".join(MODELS), help="models: comma-separated names")
    ap.add_argument("--levels-models", action="store_true", help="levels: use --models")
    ap.add_argument("--old", default=None, help="models: src folder of the code to compare with")
    ap.add_argument("--interpolation", default="stochastic")
    ap.add_argument("--keep", default=str(Path(os.environ.get("TMPDIR", "/tmp")) / "bench_prt.npz"))
    ap.add_argument("--out", default=None)
    ap.add_argument("--samples", type=int, default=1024, help="main run: directions per vertex")
    ap.add_argument(
        "--no-crop", action="store_true", help="main run: trace the uncropped cut-out faces"
    )
    args = ap.parse_args()
    res = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count()}
    if args.part in ("main", "all"):
        res["main"] = bench_main(
            args.interpolation, Path(args.keep), args.samples, not args.no_crop
        )
        print(json.dumps(res["main"], indent=1), file=sys.stderr)
    if args.part in ("models", "all"):
        res["models"] = bench_models(args.models.split(","), args.old)
    if args.part in ("volume", "all"):
        res["volume"] = bench_volume(
            args.models.split(",") if args.levels_models else ("quaternius_birch_1",)
        )
    if args.part in ("levels", "all"):
        res["levels"] = bench_levels(
            args.models.split(",") if args.levels_models else LEVEL_MODELS, samples=args.samples
        )
    if args.part in ("orders", "all"):
        res["orders"] = bench_orders()
        print(json.dumps(res["orders"], indent=1), file=sys.stderr)
    if args.part in ("compression", "all"):
        res["compression"] = bench_compression(Path(args.keep))
        print(json.dumps(res["compression"], indent=1), file=sys.stderr)
    text = json.dumps(res, indent=1)
    if args.out:
        Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
