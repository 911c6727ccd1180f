"""The PRT precompute: trace every vertex's rays once, project the shadowed term, then bounce.

Pipeline (see docs/prt.md for the maths):

1. Flatten the plant (all parts, part order) and build one Embree scene (alpha cut-outs on).
2. Vertices in chunks; per chunk and thread: S directions per vertex (Fibonacci set
   turned by the vertex's own random rotation), the rays each side needs (bark: its
   normal's hemisphere only; leaves: the whole sphere, split by side), closest hits
   through cut-outs, then
   - shadowed: Σ_k (4π/S)|n·ω_k| [escaped] y(ω_k), projected in the base frame with one
     matrix product and rotated to the vertex frame with lumifolia.sh.rotate;
   - hit records: the sparse row of the bounce operator (see bounce.py).
   Each finished chunk is saved (atomically) in a per-hash partial folder, so an
   interrupted run resumes from the chunks it finished.
3. Bounces: W @ O, repeated; the sum over bounces is the interreflected term.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lumifolia import sh
from lumifolia.cache import atomic_save_npz, load_npz
from lumifolia.errors import LumifoliaError
from lumifolia.plants.model import PlantModel
from lumifolia.transfer import bounce, store
from lumifolia.transfer.directions import fibonacci_sphere, hash_uniform, random_rotations
from lumifolia.transfer.geometry import FlatMesh, flatten
from lumifolia.transfer.raycast import RayCaster, caster_for_mesh
from lumifolia.transfer.types import Transfer

# Ray origins move off the surface by this fraction of the bounding-box diagonal.
OFFSET_FRACTION = 1e-4
INTERPOLATIONS = ("stochastic", "barycentric")
# Cut-out faces can be split into k² sub-triangles for the ray caster, dropping those over only
# transparent texels (raycast.RayCaster._subdivide). Off (0) by default: on the broadleaf k = 4
# halves the re-casts but the larger scene slows every Embree ray by ~40%, no net gain
# (docs/prt.md, Performance).
ALPHA_SUBDIVIDE = 0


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
    eps: float


def _chunk_rays(ctx: _Context, a: int, b: int):
    """Rays of vertices a..b: which (vertex, direction), side, origins, directions, cosines."""
    rot = ctx.rotations[a:b].astype(np.float32)
    vc = b - a
    # dirs[v, k] = R_v d_k as one GEMM: (S, 3) @ (3, Vc·3) → (S, Vc, 3).
    dirs = (ctx.base @ rot.transpose(2, 0, 1).reshape(3, vc * 3)).reshape(-1, vc, 3)
    n = ctx.mesh.normals[a:b]
    # cos = (R_v d_k)·n_v = d_k·(R_vᵀ n_v): another small GEMM.
    cosn = np.einsum("vji,vj->vi", rot, n) @ ctx.base.T  # (Vc, S)
    two = ctx.mesh.two_sided[a:b]
    need = (cosn > 0.0) | (two[:, None] & (cosn < 0.0))
    vi, ki = np.nonzero(need)
    c = cosn[vi, ki]
    side = (c < 0.0).astype(np.int64)
    d = np.ascontiguousarray(dirs[ki, vi])
    off = np.array([ctx.eps, -ctx.eps], np.float32)
    # Off the surface along the side's normal, then half that distance back along the ray: the
    # start lies strictly inside the side's half-space (a thin leaf never hits its own plane), and
    # a face meeting the vertex at a concave crease (box edge, leaf on a twig) is still hit.
    # The per-(vertex, side) part is formed once per chunk (Vc×2 points) and gathered once.
    start = (ctx.mesh.positions[a:b] + ctx.mesh.inset[a:b])[:, None, :] + off[None, :, None] * n[
        :, None, :
    ]
    o = start[vi, side]
    o -= np.float32(0.5 * ctx.eps) * d
    return vi, ki, side, o, d, np.abs(c)


def _trace_chunk(ctx: _Context, a: int, b: int) -> dict:
    """All the work for vertices a..b (in a worker thread; numpy and Embree release the GIL)."""
    vi, ki, side, o, d, cos = _chunk_rays(ctx, a, b)
    hits = ctx.caster.intersect(o, d, threads=1)
    s = ctx.samples
    w = (4.0 * np.pi / s) * cos
    miss = hits.prim < 0
    vc = b - a
    acc = np.zeros((vc, 2, s), np.float32)
    acc[vi[miss], side[miss], ki[miss]] = w[miss]
    tb = (acc.reshape(vc * 2, s) @ ctx.ybase).reshape(vc, 2, -1)  # base-frame coefficients
    tb = tb.astype(np.float64)
    # Vertex v's directions are R_v d_k, so its coefficients are D(R_v) · (base-frame ones).
    shadowed = sh.rotate(tb.transpose(0, 2, 1), ctx.rotations[a:b]).transpose(0, 2, 1)
    shadowed[~ctx.mesh.two_sided[a:b], 1] = 0.0

    h = np.nonzero(~miss)[0]
    prim = hits.prim[h]
    row = 2 * (a + vi[h]) + side[h]
    # Side of q the ray arrives at: front (0) when it travels against q's normal.
    sq = (np.einsum("hj,hj->h", ctx.mesh.face_normals[prim], d[h]) > 0.0).astype(np.int64)
    u = hits.u[h].astype(np.float64)
    v = hits.v[h].astype(np.float64)
    corners = ctx.mesh.faces[prim]  # (H, 3)
    if ctx.interpolation == "stochastic":
        r = hash_uniform(
            (a + vi[h]).astype(np.uint64) * np.uint64(s) + ki[h].astype(np.uint64), ctx.seed
        )
        j = np.where(r < 1.0 - u - v, 0, np.where(r < 1.0 - v, 1, 2))
        cols = 2 * corners[np.arange(h.size), j].astype(np.int64) + sq
        vals = w[h]
        rows = row
    else:
        cols = (2 * corners.astype(np.int64) + sq[:, None]).reshape(-1)
        vals = (w[h, None] * np.stack([1.0 - u - v, u, v], axis=1)).reshape(-1)
        rows = np.repeat(row, 3)
    order = np.argsort(rows, kind="stable")
    return {
        "shadowed": shadowed.astype(np.float32),
        "rows": rows[order].astype(np.int32),
        "cols": cols[order].astype(np.int32),
        "vals": vals[order].astype(np.float32),
        "rays": np.array(o.shape[0], np.int64),
        "hits": np.array(h.size, np.int64),
    }


def _validate(order: int, samples: int, bounces: int, interpolation: str) -> None:
    if not 1 <= int(order) <= 8:
        raise LumifoliaError(f"SH order must be 1..8 (3–6 recommended), got {order}")
    if int(samples) < 16:
        raise LumifoliaError(f"samples must be ≥ 16 directions per vertex, got {samples}")
    if not 0 <= int(bounces) <= 16:
        raise LumifoliaError(f"bounces must be 0..16, got {bounces}")
    if interpolation not in INTERPOLATIONS:
        raise LumifoliaError(
            f"interpolation must be one of {INTERPOLATIONS}, got {interpolation!r}"
        )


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
    alpha_subdivide: int = ALPHA_SUBDIVIDE,
) -> TransferRun:
    """compute_transfer with a report: timings, ray counts, cache use, raw Embree rate."""
    _validate(order, samples, bounces, interpolation)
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
    }
    digest = store.input_hash(model, settings)
    cdir = store.resolve_cache_dir(cache_dir)
    path = store.cache_file(cdir, model, digest)
    if use_cache and reuse and path.is_file():
        try:
            tr = store.load_transfer(path)
            if tr.input_hash == digest:
                return TransferRun(tr, path, True, time.perf_counter() - t_start)
        except LumifoliaError:
            pass  # unreadable cache: recompute and overwrite it

    timings: dict = {}
    t0 = time.perf_counter()
    mesh = flatten(model)
    caster = caster_for_mesh(mesh, threads=threads, robust=robust, alpha_subdivide=alpha_subdivide)
    base = fibonacci_sphere(int(samples))
    ctx = _Context(
        mesh=mesh,
        caster=caster,
        order=int(order),
        samples=int(samples),
        seed=int(seed),
        interpolation=interpolation,
        base=base.astype(np.float32),
        ybase=sh.eval_basis(base, int(order)).astype(np.float32),
        rotations=random_rotations(mesh.n_vertices, seed),
        eps=OFFSET_FRACTION * mesh.scale,
    )
    timings["setup"] = time.perf_counter() - t0

    nv = mesh.n_vertices
    # ~2M rays a chunk, and at least 4 chunks a thread so both cores stay busy on small plants.
    cv = (
        int(chunk_vertices)
        if chunk_vertices
        else max(1, min((1 << 21) // int(samples), -(-nv // (4 * max(1, threads)))))
    )
    chunks = [(a, min(a + cv, nv)) for a in range(0, nv, cv)]
    pdir = store.partial_dir(cdir, digest) if use_cache else None
    results: dict[int, dict] = {}
    if pdir is not None and pdir.is_dir():
        for i, (a, b) in enumerate(chunks):
            f = pdir / f"chunk_{i:05d}_{a}_{b}.npz"
            if f.is_file():
                try:
                    results[i] = load_npz(f)
                except Exception:
                    f.unlink(missing_ok=True)  # damaged: trace it again
    resumed = len(results)

    def work(i: int) -> dict:
        a, b = chunks[i]
        res = _trace_chunk(ctx, a, b)
        if pdir is not None:
            atomic_save_npz(pdir / f"chunk_{i:05d}_{a}_{b}.npz", **res)
        return res

    from tqdm import tqdm

    t0 = time.perf_counter()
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

    t0 = time.perf_counter()
    shadowed = np.concatenate([results[i]["shadowed"] for i in range(len(chunks))])
    rays = int(sum(int(results[i]["rays"]) for i in results))
    nhits = int(sum(int(results[i]["hits"]) for i in results))
    inter = np.zeros(shadowed.shape + (3,), np.float32)
    if bounces > 0:
        w = bounce.operator(
            np.concatenate([results[i]["rows"] for i in range(len(chunks))]),
            np.concatenate([results[i]["cols"] for i in range(len(chunks))]),
            np.concatenate([results[i]["vals"] for i in range(len(chunks))]),
            nv,
        )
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

    raw = raw_cpu = None
    if measure_raw:
        # The plain Embree rate on a sample of the same rays (middle chunks, ≥ 1M rays).
        t0, c0 = time.perf_counter(), time.process_time()
        os_, ds_, n = [], [], 0
        mid = len(chunks) // 2
        for a, b in chunks[mid:] + chunks[:mid]:
            _, _, _, o, d, _ = _chunk_rays(ctx, a, b)
            os_.append(o)
            ds_.append(d)
            n += o.shape[0]
            if n >= 1 << 20:
                break
        o, d = np.concatenate(os_), np.concatenate(ds_)
        t1, c1 = time.perf_counter(), time.process_time()
        caster.intersect_raw(o, d, threads=threads)
        raw = o.shape[0] / max(time.perf_counter() - t1, 1e-9)
        raw_cpu = o.shape[0] / max(time.process_time() - c1, 1e-9)
        timings["raw_sample"] = time.perf_counter() - t0
        timings["raw_sample_cpu"] = time.process_time() - c0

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
    )


def bounce_operator(
    model: PlantModel,
    samples: int = 1024,
    seed: int = 0,
    *,
    interpolation: str = "stochastic",
    threads: int = 2,
    robust: bool = False,
    alpha_subdivide: int = ALPHA_SUBDIVIDE,
):
    """Trace a plant once (no cache) → (W, FlatMesh).

    Returns the sparse bounce operator W (2V × 2V, rows/cols 2·vertex + side) and the flattened
    mesh; for tests and for other stages that want to push their own light through the plant.
    """
    _validate(1, samples, 0, interpolation)
    mesh = flatten(model)
    base = fibonacci_sphere(int(samples))
    ctx = _Context(
        mesh=mesh,
        caster=caster_for_mesh(
            mesh, threads=threads, robust=robust, alpha_subdivide=alpha_subdivide
        ),
        order=1,
        samples=int(samples),
        seed=int(seed),
        interpolation=interpolation,
        base=base.astype(np.float32),
        ybase=sh.eval_basis(base, 1).astype(np.float32),
        rotations=random_rotations(mesh.n_vertices, seed),
        eps=OFFSET_FRACTION * mesh.scale,
    )
    cv = max(1, (1 << 21) // int(samples))
    parts = [
        _trace_chunk(ctx, a, min(a + cv, mesh.n_vertices)) for a in range(0, mesh.n_vertices, cv)
    ]
    w = bounce.operator(
        np.concatenate([p["rows"] for p in parts]),
        np.concatenate([p["cols"] for p in parts]),
        np.concatenate([p["vals"] for p in parts]),
        mesh.n_vertices,
    )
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
