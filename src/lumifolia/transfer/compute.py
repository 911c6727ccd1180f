"""The PRT precompute: trace every vertex's rays once, project the shadowed term, then bounce.

Pipeline (see docs/prt.md for the maths and the measurements):

1. Flatten the plant (all parts, part order) and build one Embree scene, cut-out faces cropped
   to their opaque texels (raycast.py, alpha_crop.py).
2. Vertices in chunks; per chunk and thread (the per-ray loops are kernels.py):
   S directions per vertex (Fibonacci set turned by the vertex's own random rotation), the
   rays each side needs (bark: its normal's hemisphere only; leaves: the whole sphere, split
   by side), closest hits through cut-outs, then
   - shadowed: Σ_k (4π/S)|n·ω_k| [escaped] y(ω_k), projected in the base frame with one
     matrix product and rotated to the vertex frame with lumifolia.sh.rotate;
   - hit records: the sparse row of the bounce operator (see bounce.py).
   Each finished chunk is saved (atomically) in a per-hash partial folder, so an
   interrupted run resumes from the chunks it finished.
3. Bounces: W @ O, repeated; the sum over bounces is the interreflected term.
"""

from __future__ import annotations

import sys
import threading
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia import sh
from lumifolia.cache import atomic_save_npz, load_npz_or_heal
from lumifolia.errors import LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.transfer import bounce, guard, kernels, store
from lumifolia.transfer.directions import fibonacci_sphere, random_rotations
from lumifolia.transfer.geometry import FlatMesh, flatten, is_two_sided
from lumifolia.transfer.raycast import RayCaster, caster_for_mesh
from lumifolia.transfer.types import Transfer

# Ray origins move off the surface by this fraction of the bounding-box diagonal.
OFFSET_FRACTION = 1e-4
INTERPOLATIONS = ("stochastic", "barycentric")
CHUNK_DIRECTIONS = 1 << 21
RAW_KEYS = ("raw_cpu", "raw_wall", "raw_input_cpu", "raw_input_wall")  # see _time_raw


class CacheWarning(UserWarning):
    """A damaged transfer cache entry was found, removed and is being recomputed."""


@dataclass
class TransferRun:
    """A Transfer plus how it was obtained (for the CLI and the benchmark)."""

    transfer: Transfer
    cache_path: Path | None
    cached: bool
    seconds: float
    rays: int = 0
    alpha_recasts: int = 0
    hits: int = 0
    resumed_chunks: int = 0
    raw_rays_per_second: float | None = None
    timings: dict = field(default_factory=dict)
    # CPU time (all threads) of the run, and plain Embree's rays per CPU-second on the sample:
    # a comparison that holds when other processes share the cores.
    cpu_seconds: float = 0.0
    raw_rays_per_cpu_second: float | None = None
    # The same on the input triangles, transparent texels stopping rays (no cropping, no alpha).
    raw_input_rays_per_second: float | None = None
    raw_input_rays_per_cpu_second: float | None = None
    crop: dict | None = None


@dataclass
class _Context:
    mesh: FlatMesh
    caster: RayCaster
    order: int
    samples: int
    seed: int
    interpolation: str
    base: np.ndarray  # (S, 3) float32
    ybase: np.ndarray  # (S, n²) float32
    rotations: np.ndarray  # (V, 3, 3) float64
    rotations32: np.ndarray  # the same, float32 (ray directions)
    eps: float


def _make_context(
    model: PlantModel, order: int, samples: int, seed: int, interpolation: str, **caster_options
) -> _Context:
    """Flatten the plant, build its ray caster, the direction set and the per-vertex rotations."""
    mesh = flatten(model)
    base = fibonacci_sphere(int(samples))
    rotations = random_rotations(mesh.n_vertices, seed)
    return _Context(
        mesh=mesh,
        caster=caster_for_mesh(mesh, **caster_options),
        order=int(order),
        samples=int(samples),
        seed=int(seed),
        interpolation=interpolation,
        base=base.astype(np.float32),
        ybase=sh.eval_basis(base, int(order)).astype(np.float32),
        rotations=rotations,
        rotations32=rotations.astype(np.float32),
        eps=OFFSET_FRACTION * mesh.scale,
    )


def _chunk_rays(ctx: _Context, a: int, b: int):
    """Rays of vertices a..b: row (2·local vertex + side), direction index, origins, dirs, |cos|.

    Rays come in (vertex, direction) order; leaves trace the whole sphere, bark its normal's
    hemisphere only. Each start lies off the surface along the side's normal, then half that
    distance back along the ray: strictly inside the side's half-space (a thin leaf never hits
    its own plane), and a face meeting the vertex at a concave crease (box edge, leaf on a
    twig) is still hit.
    """
    vc, s = b - a, ctx.samples
    n = ctx.mesh.normals[a:b]
    off = np.array([ctx.eps, -ctx.eps], np.float32)
    start = (ctx.mesh.positions[a:b] + ctx.mesh.inset[a:b])[:, None, :] + off[None, :, None] * n[
        :, None, :
    ]
    m = vc * s
    o, d = np.empty((m, 3), np.float32), np.empty((m, 3), np.float32)
    row, direction = np.empty(m, np.int32), np.empty(m, np.int32)
    cos = np.empty(m, np.float32)
    k = kernels.make_rays(
        ctx.rotations32[a:b],
        ctx.base,
        n,
        start.astype(np.float32),
        ctx.mesh.two_sided[a:b],
        np.float32(0.5 * ctx.eps),
        o,
        d,
        row,
        direction,
        cos,
    )
    return row[:k], direction[:k], o[:k], d[:k], cos[:k]


def _time_raw(ctx: _Context, o: np.ndarray, d: np.ndarray) -> dict:
    """Plain Embree on a chunk's own rays, timed on this thread: the traced scene (cut-out faces
    cropped), then the input triangles as given (whose transparent texels stop rays early, a
    cheaper but wrong answer)."""
    out = {}
    for key, input_mesh in (("raw", False), ("raw_input", True)):
        c0, t0 = time.thread_time(), time.perf_counter()
        ctx.caster.intersect_raw(o, d, threads=1, input_mesh=input_mesh)
        out[key + "_cpu"] = np.array(time.thread_time() - c0)
        out[key + "_wall"] = np.array(time.perf_counter() - t0)
    return out


def _trace_chunk(ctx: _Context, a: int, b: int, measure_raw: bool = False) -> dict:
    """All the work for vertices a..b (in a worker thread; Embree and the kernels drop the GIL)."""
    row, direction, o, d, cos = _chunk_rays(ctx, a, b)
    hits = ctx.caster.intersect(o, d, threads=1)
    raw = _time_raw(ctx, o, d) if measure_raw else {}
    vc = b - a
    tb = np.zeros((2 * vc, ctx.ybase.shape[1]), np.float64)  # base-frame coefficients
    per_hit = 1 if ctx.interpolation == "stochastic" else 3
    cap = per_hit * int(o.shape[0])
    row_counts = np.empty(2 * vc, np.int32)
    cols, vals = np.empty(cap, np.int32), np.empty(cap, np.float32)
    n = kernels.shadow_and_records(
        row,
        direction,
        cos,
        d,
        hits.prim,
        hits.u,
        hits.v,
        ctx.ybase,
        a,
        ctx.mesh.face_normals,
        ctx.mesh.faces,
        kernels.seed_mix(ctx.seed),
        ctx.interpolation == "stochastic",
        tb,
        row_counts,
        cols,
        vals,
    )
    # Vertex v's directions are R_v d_k, so its coefficients are D(R_v) · (base-frame ones).
    shadowed = sh.rotate(tb.reshape(vc, 2, -1).transpose(0, 2, 1), ctx.rotations[a:b])
    shadowed = shadowed.transpose(0, 2, 1)
    shadowed[~ctx.mesh.two_sided[a:b], 1] = 0.0
    return {
        "shadowed": shadowed.astype(np.float32),
        "row_counts": row_counts,
        "cols": cols[:n].copy(),
        "vals": vals[:n].copy(),
        "rays": np.array(o.shape[0], np.int64),
        "hits": np.array(int(np.count_nonzero(hits.prim >= 0)), np.int64),
        **raw,
    }


CHUNK_KEYS = ("shadowed", "row_counts", "cols", "vals", "rays", "hits")


def _operator_from_chunks(parts: list[dict], n_vertices: int):
    """The bounce operator W from the chunks' hit records (chunks in vertex order: each chunk's
    entries are its rows' entries in row order, so they concatenate into CSR as they are)."""
    return bounce.operator_from_rows(
        np.concatenate([p["row_counts"] for p in parts]),
        np.concatenate([p["cols"] for p in parts]),
        np.concatenate([p["vals"] for p in parts]),
        n_vertices,
    )


def _save_chunk(path: Path, res: dict) -> None:
    """Save a finished chunk for resuming. Another run on the same cache removes the partial
    folder when it finishes (its result is the same file): the save then meets a vanished
    folder (ENOENT) and is made again into a fresh one; should that vanish too, the run goes on
    without the file — the chunk is in memory, only a resume would have read it."""
    for _ in range(2):
        try:
            atomic_save_npz(path, **res)
            return
        except FileNotFoundError:
            continue


def _chunks(
    mesh: FlatMesh, samples: int, threads: int, chunk_vertices: int | None = None
) -> list[tuple[int, int]]:
    """Vertex ranges of about equal ray counts (bark traces half a sphere, leaves all of it).

    At most ~2M rays a chunk (measured: 0.5M chunks cost ~20 % more CPU on the broadleaf, per-
    chunk work), and at least 8 chunks a thread, so both cores stay busy to the end on small
    plants and a slow chunk (another process on the core) does not leave the other idle long.
    """
    nv = mesh.n_vertices
    if chunk_vertices:
        cv = max(1, int(chunk_vertices))
        return [(a, min(a + cv, nv)) for a in range(0, nv, cv)]
    per_vertex = np.where(mesh.two_sided, 2, 1).astype(np.int64)  # in half-spheres
    cum = np.cumsum(per_vertex)
    total = int(cum[-1])
    half = max(1, samples // 2)
    target = min(CHUNK_DIRECTIONS // half, -(-total // (8 * max(1, threads))))
    target = max(1, target, (1 << 16) // half)  # ≥ 64k rays: per-chunk costs stay small
    cuts = np.searchsorted(cum, np.arange(target, total, target), side="left") + 1
    bounds = np.unique(np.concatenate([[0], cuts, [nv]]))
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]


def _validate(order, samples, bounces, interpolation, seed=0) -> tuple:
    return guard.validate_settings(order, samples, bounces, seed, interpolation, INTERPOLATIONS)


def run_transfer(
    model: PlantModel,
    order: int = 5,
    samples: int = 1024,
    bounces: int = 2,
    seed: int = 0,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    *,
    interpolation: str = "stochastic",
    chunk_vertices: int | None = None,
    threads: int = 2,
    use_cache: bool = True,
    reuse: bool = True,
    measure_raw: bool = False,
    robust: bool = False,
    alpha_crop: bool = True,
) -> TransferRun:
    """compute_transfer with a report: timings, ray counts, cache use, raw Embree rate."""
    order, samples, bounces, seed = _validate(order, samples, bounces, interpolation, seed)
    # Sizes first: a run that cannot fit (rays, memory, cache room) is refused before anything
    # big is allocated or traced.
    nv_model = int(model.n_vertices)
    n_two = sum(p.n_vertices for p in model.parts if is_two_sided(p.material))
    est = guard.estimate(
        nv_model,
        n_two,
        samples,
        order,
        bounces,
        1 if interpolation == "stochastic" else 3,
        CHUNK_DIRECTIONS,
        threads,
    )
    guard.check_resources(est, f"PRT of {model.name!r} ({nv_model:,} vertices × {samples})")
    t_start = time.perf_counter()
    c_start = time.process_time()
    settings = {
        "order": int(order),
        "samples": int(samples),
        "bounces": int(bounces),
        "seed": int(seed),
        "interpolation": interpolation,
        "offset_fraction": OFFSET_FRACTION,
        "directions": "fibonacci+per-vertex-random-rotation",
        "robust": bool(robust),
        # 2: cut-out faces cropped for ray casting, (vertex, direction)-ordered rays.
        "tracer": 2,
    }
    digest = store.input_hash(model, settings)
    cdir = store.resolve_cache_dir(cache_dir)
    path = store.cache_file(cdir, model, digest)
    if use_cache and reuse and path.is_file():
        try:
            tr = store.load_transfer(path)
            if tr.input_hash == digest:
                return TransferRun(tr, path, True, time.perf_counter() - t_start)
        except LumifoliaError as exc:  # damaged cache entry: say so, remove it, recompute
            warnings.warn(f"{exc}: removed, recomputing", CacheWarning, stacklevel=2)
            path.unlink(missing_ok=True)
    if use_cache:
        guard.check_cache_dir(cdir, est["output_bytes"])

    timings: dict = {}
    t0, c0 = time.perf_counter(), time.process_time()
    # Load the compiled kernels beside the setup below (Embree's BVH build and numpy release the
    # GIL): their one-time ~0.5 s otherwise dominates a small plant's run.
    warm = threading.Thread(target=kernels.warm_up, daemon=True)
    warm.start()
    ctx = _make_context(
        model,
        order,
        samples,
        seed,
        interpolation,
        threads=threads,
        robust=robust,
        alpha_crop=alpha_crop,
    )
    mesh, caster = ctx.mesh, ctx.caster
    caster.intersect_raw(ctx.base[:1], ctx.base[:1])  # Embree builds the BVH on the first ray
    warm.join()
    timings["setup"] = time.perf_counter() - t0
    timings["setup_cpu"] = time.process_time() - c0

    nv = mesh.n_vertices
    chunks = _chunks(mesh, int(samples), threads, chunk_vertices)
    pdir = store.partial_dir(cdir, digest) if use_cache else None
    results: dict[int, dict] = {}
    if pdir is not None and pdir.is_dir():
        for i, (a, b) in enumerate(chunks):
            f = pdir / f"chunk_{i:05d}_{a}_{b}.npz"
            if f.is_file():
                got = load_npz_or_heal(f, "transfer chunk")  # damaged: warned and removed
                if got is not None and all(k in got for k in CHUNK_KEYS):
                    results[i] = got
                elif got is not None:
                    warnings.warn(
                        f"{f}: transfer chunk of another layout: removed, recomputing",
                        CacheWarning,
                        stacklevel=2,
                    )
                    f.unlink(missing_ok=True)
    resumed = len(results)

    # The raw Embree rate is taken on the rays of ~1 chunk in 16, spread over the run (the same
    # rays, under the same load as the rest), each traced once more without our layer.
    raw_chunks: set[int] = set()
    results_raw: dict[int, tuple[int, dict]] = {}
    if measure_raw and len(results) < len(chunks):
        n_sample = min(len(chunks), max(2, len(chunks) // 16))
        raw_chunks = {int(round(x)) for x in np.linspace(0, len(chunks) - 1, n_sample + 2)[1:-1]}
        caster.intersect_raw(ctx.base[:1], ctx.base[:1], input_mesh=True)  # build its BVH now

    def work(i: int) -> dict:
        a, b = chunks[i]
        res = _trace_chunk(ctx, a, b, measure_raw=i in raw_chunks)
        # The raw timings belong to this process's run, not to the chunk's saved result.
        timed = {k: float(res.pop(k)) for k in RAW_KEYS if k in res}
        if timed:
            results_raw[i] = (int(res["rays"]), timed)
        if pdir is not None:
            _save_chunk(pdir / f"chunk_{i:05d}_{a}_{b}.npz", res)
        return res

    from tqdm import tqdm

    t0, c0 = time.perf_counter(), time.process_time()
    done_v = sum(chunks[i][1] - chunks[i][0] for i in results)
    bar = tqdm(
        total=nv,
        initial=done_v,
        unit="vtx",
        desc=f"PRT {model.name}",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    pending = [i for i in range(len(chunks)) if i not in results]
    ex = ThreadPoolExecutor(max(1, threads))
    try:
        it = iter(pending)
        running = {}
        for _ in range(2 * max(1, threads)):  # keep a short queue: memory stays bounded
            i = next(it, None)
            if i is not None:
                running[ex.submit(work, i)] = i
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = running.pop(fut)
                results[i] = fut.result()
                bar.update(chunks[i][1] - chunks[i][0])
                nxt = next(it, None)
                if nxt is not None:
                    running[ex.submit(work, nxt)] = nxt
    finally:
        ex.shutdown(wait=True, cancel_futures=True)
        bar.close()
    timings["trace"] = time.perf_counter() - t0
    timings["trace_cpu"] = time.process_time() - c0

    t0, c0 = time.perf_counter(), time.process_time()
    shadowed = np.concatenate([results[i]["shadowed"] for i in range(len(chunks))])
    rays = int(sum(int(results[i]["rays"]) for i in results))
    nhits = int(sum(int(results[i]["hits"]) for i in results))
    inter = np.zeros(shadowed.shape + (3,), np.float32)
    if bounces > 0:
        w = _operator_from_chunks([results[i] for i in range(len(chunks))], nv)
        results.clear()
        albedo = np.stack([np.asarray(m.mean_albedo, np.float32) for m in mesh.materials])
        trans = np.stack([np.asarray(m.transmittance, np.float32) for m in mesh.materials])
        for tb in bounce.apply_bounces(
            w, shadowed, albedo[mesh.vertex_material], trans[mesh.vertex_material], bounces, threads
        ):
            inter += tb
        del w
    results.clear()
    timings["bounces"] = time.perf_counter() - t0
    timings["bounces_cpu"] = time.process_time() - c0

    raw = raw_cpu = raw_input = raw_input_cpu = None
    sampled = [results_raw[i] for i in sorted(results_raw)]
    if sampled:
        n_raw = sum(r[0] for r in sampled)
        tot = {k: sum(r[1][k] for r in sampled) for k in sampled[0][1]}
        k_threads = max(1, min(int(threads), len(chunks)))
        # Each raw slice ran on one thread beside the other workers: its per-thread wall rate
        # times the thread count is the throughput plain Embree would have had on all of them.
        raw = k_threads * n_raw / max(tot["raw_wall"], 1e-9)
        raw_cpu = n_raw / max(tot["raw_cpu"], 1e-9)
        raw_input = k_threads * n_raw / max(tot["raw_input_wall"], 1e-9)
        raw_input_cpu = n_raw / max(tot["raw_input_cpu"], 1e-9)
        timings["raw_sample"] = (tot["raw_wall"] + tot["raw_input_wall"]) / k_threads
        timings["raw_sample_cpu"] = tot["raw_cpu"] + tot["raw_input_cpu"]
        timings["raw_sample_rays"] = n_raw

    tr = Transfer(
        order=int(order),
        shadowed=shadowed,
        interreflected=inter,
        part_offsets=model.vertex_offsets(),
        settings=settings,
        input_hash=digest,
    )
    seconds = time.perf_counter() - t_start - timings.get("raw_sample", 0.0)
    cpu_seconds = time.process_time() - c_start - timings.get("raw_sample_cpu", 0.0)
    if use_cache:
        store.save_transfer(path, tr)
        store.remove_partial(cdir, digest)
    return TransferRun(
        tr,
        path if use_cache else None,
        False,
        seconds,
        rays=rays,
        alpha_recasts=caster.alpha_recasts,
        hits=nhits,
        resumed_chunks=resumed,
        raw_rays_per_second=raw,
        timings=timings,
        cpu_seconds=cpu_seconds,
        raw_rays_per_cpu_second=raw_cpu,
        raw_input_rays_per_second=raw_input,
        raw_input_rays_per_cpu_second=raw_input_cpu,
        crop=caster.crop_stats,
    )


def bounce_operator(
    model: PlantModel,
    samples: int = 1024,
    seed: int = 0,
    *,
    interpolation: str = "stochastic",
    threads: int = 2,
    robust: bool = False,
    alpha_crop: bool = True,
):
    """Trace a plant once (no cache) → (W, FlatMesh).

    Returns the sparse bounce operator W (2V × 2V, rows/cols 2·vertex + side) and the flattened
    mesh; for tests and for other stages that want to push their own light through the plant.
    """
    _, samples, _, seed = _validate(1, samples, 0, interpolation, seed)
    ctx = _make_context(
        model,
        1,
        samples,
        seed,
        interpolation,
        threads=threads,
        robust=robust,
        alpha_crop=alpha_crop,
    )
    mesh = ctx.mesh
    cv = max(1, CHUNK_DIRECTIONS // int(samples))
    parts = [
        _trace_chunk(ctx, a, min(a + cv, mesh.n_vertices)) for a in range(0, mesh.n_vertices, cv)
    ]
    w = _operator_from_chunks(parts, mesh.n_vertices)
    return w, mesh


def compute_transfer(
    model: PlantModel,
    order: int = 5,
    samples: int = 1024,
    bounces: int = 2,
    seed: int = 0,
    cache_dir: str | Path | None = None,
    progress: bool = True,
    **options,
) -> Transfer:
    """Per-vertex PRT of a plant (cached by content hash, resumable). See :class:`Transfer`.

    order: SH order (n² coefficients; 3–6 recommended, 5 default — docs/prt.md says why).
    samples: directions per vertex over the whole sphere (each side uses its hemisphere's share).
    bounces: interreflection bounces summed into ``interreflected`` (0 = none).
    seed: fixes the per-vertex rotations of the direction set (deterministic).
    cache_dir: default ``lumifolia.cache.default_cache_dir() / "transfer"``.
    options: interpolation ('stochastic' | 'barycentric'), robust (Embree's watertight mode;
    default False, ~25% faster: the ray inset already keeps hits off shared edges and
    vertices), chunk_vertices, threads, use_cache
    (False: no cache files at all), reuse (False: recompute and overwrite the cached file).
    """
    return run_transfer(
        model, order, samples, bounces, seed, cache_dir, progress, **options
    ).transfer
