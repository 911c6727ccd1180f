"""The PRT precompute's per-ray loops, compiled with Numba.

Why compiled loops: between Embree calls every ray needs a little bookkeeping (its
direction and origin, a texel look-up where it hits a cut-out, its weight in the shadowed
sum or its entry in the bounce operator). Written as numpy passes that cost ~0.27 µs a ray —
gathers and temporaries, a third of Embree's own time on the broadleaf; fused loops cost a
few tens of ns. The kernels release the GIL (``nogil``), so the worker threads run side by
side, and are cached on disk after the first compile.

Conventions as in compute.py and raycast.py: rays of a chunk in (vertex, direction) order,
``flat`` = local vertex · S + direction, side 0 = front (n·ω > 0), barycentrics (u, v) of
Embree (hit = (1-u-v)·v0 + u·v1 + v·v2).
"""

from __future__ import annotations

import warnings

import numpy as np
from numba import njit as _numba_njit


def njit(**options):
    """numba.njit with ``cache=True`` that still compiles where no cache folder can be written.

    Numba picks a cache folder when a function is decorated (next to this file, else the user's
    cache or NUMBA_CACHE_DIR) and raises RuntimeError at *import* when none is writable — a
    read-only install with an unwritable HOME would then break every command. Without a cache
    the kernels compile in each process (a few seconds) instead.
    """

    def wrap(fn):
        try:
            return _numba_njit(**options)(fn)
        except RuntimeError as exc:
            if not options.get("cache"):
                raise
            warnings.warn(
                f"Numba cannot cache {fn.__name__} ({exc}); compiling it in each process",
                RuntimeWarning,
                stacklevel=2,
            )
            return _numba_njit(**{**options, "cache": False})(fn)

    return wrap


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(nogil=True, cache=True)
def _splitmix_uniform(key, seed_mix):
    """Uniform [0, 1) from a uint64 key (splitmix64): a choice independent of chunking."""
    z = key + seed_mix + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


def seed_mix(seed: int) -> np.uint64:
    return np.uint64((int(seed) * 0x9E3779B97F4A7C15) % 2**64)


@njit(nogil=True, cache=True)
def make_rays(rot, base, normals, start, two_sided, half_eps, o, d, row, direction, cosabs):
    """Rays of a chunk into preallocated (Vc·S)-long arrays; returns how many were made.

    rot (Vc, 3, 3): each vertex's rotation of the base directions (S, 3); normals (Vc, 3);
    start (Vc, 2, 3): the offset start point of each side. Bark (one-sided) vertices get the
    directions of their normal's hemisphere, leaves all of them. Origin = start of the ray's
    side minus half_eps along the ray (see compute._chunk_rays). Per ray also: ``row`` =
    2·local vertex + side (side 1 = back, n·ω < 0), ``direction`` = k of the base set, and
    ``cosabs`` = |n·ω|. (Rows and directions are stored, not a flat index, because dividing
    it back costs more than the stores.)
    """
    vc, s = rot.shape[0], base.shape[0]
    n = 0
    for vtx in range(vc):
        # The rotation and the side starts as scalars: the compiler keeps them in registers.
        r00, r01, r02 = rot[vtx, 0, 0], rot[vtx, 0, 1], rot[vtx, 0, 2]
        r10, r11, r12 = rot[vtx, 1, 0], rot[vtx, 1, 1], rot[vtx, 1, 2]
        r20, r21, r22 = rot[vtx, 2, 0], rot[vtx, 2, 1], rot[vtx, 2, 2]
        nx, ny, nz = normals[vtx, 0], normals[vtx, 1], normals[vtx, 2]
        # (R d)·n = d·(Rᵀ n)
        m0 = r00 * nx + r10 * ny + r20 * nz
        m1 = r01 * nx + r11 * ny + r21 * nz
        m2 = r02 * nx + r12 * ny + r22 * nz
        f0, f1, f2 = start[vtx, 0, 0], start[vtx, 0, 1], start[vtx, 0, 2]
        k0, k1, k2 = start[vtx, 1, 0], start[vtx, 1, 1], start[vtx, 1, 2]
        both = two_sided[vtx]
        for k in range(s):
            bx, by, bz = base[k, 0], base[k, 1], base[k, 2]
            c = bx * m0 + by * m1 + bz * m2
            back = c < 0.0
            if not (c > 0.0 or (both and back)):
                continue
            dx = r00 * bx + r01 * by + r02 * bz
            dy = r10 * bx + r11 * by + r12 * bz
            dz = r20 * bx + r21 * by + r22 * bz
            d[n, 0], d[n, 1], d[n, 2] = dx, dy, dz
            sx, sy, sz = (k0, k1, k2) if back else (f0, f1, f2)
            o[n, 0], o[n, 1], o[n, 2] = sx - half_eps * dx, sy - half_eps * dy, sz - half_eps * dz
            row[n] = 2 * vtx + (1 if back else 0)
            direction[n] = k
            cosabs[n] = abs(c)
            n += 1
    return n


@njit(nogil=True, cache=True)
def transparent(prim, u, v, face_cut, face_texel, face_tex, mask_flat, out):
    """out[i] = hit i lands on a transparent texel of a cut-out face (nearest texel, repeat).

    face_texel (F, 6): x0, x1-x0, x2-x0, y0, y1-y0, y2-y0 in texel units; face_tex (F, 3):
    width, height, offset into mask_flat (True = opaque). Returns the count.
    """
    count = 0
    for i in range(prim.shape[0]):
        f = prim[i]
        if f < 0 or not face_cut[f]:
            out[i] = False
            continue
        x = face_texel[f, 0] + u[i] * face_texel[f, 1] + v[i] * face_texel[f, 2]
        y = face_texel[f, 3] + u[i] * face_texel[f, 4] + v[i] * face_texel[f, 5]
        w, h = face_tex[f, 0], face_tex[f, 1]
        col = np.int64(np.floor(x))
        row = np.int64(np.floor(y))
        if col < 0 or col >= w:  # wrap-around (repeat); the modulo is slow, so only here
            col %= w
        if row < 0 or row >= h:
            row %= h
        t = not mask_flat[face_tex[f, 2] + row * w + col]
        out[i] = t
        count += t
    return count


@njit(nogil=True, cache=True)
def map_to_parent(prim, u, v, parent, bary_map):
    """Scene-face hits → input-face hits, in place (see alpha_crop.CroppedScene)."""
    for i in range(prim.shape[0]):
        f = prim[i]
        if f < 0:
            continue
        uu, vv = u[i], v[i]
        u[i] = bary_map[f, 0] + uu * bary_map[f, 2] + vv * bary_map[f, 4]
        v[i] = bary_map[f, 1] + uu * bary_map[f, 3] + vv * bary_map[f, 5]
        prim[i] = parent[f]


@njit(nogil=True, cache=True)
def shadow_and_records(
    row,
    direction,
    cosabs,
    d,
    prim,
    u,
    v,
    ybase,
    first_vertex,
    face_normals,
    faces,
    seed_mix,
    stochastic,
    shadow,
    row_counts,
    cols,
    vals,
):
    """One pass over a chunk's traced rays.

    Escaped rays add (4π/S)|n·ω| y(ω_k) to shadow[2·vertex + side] (the shadowed term in the
    base frame, float64; ybase (S, n²) holds y of the base directions). Summing here instead
    of scattering the weights into a (2Vc × S) table and projecting it with a BLAS product
    does n² adds per escaped ray only, and keeps multithreaded OpenBLAS (whose idle threads
    spin after every call) out of the worker threads.

    Hit rays become entries of the bounce operator: column 2·q + side of q the ray arrives at,
    value the weight — one corner q picked with probability β (stochastic) or all three
    weighted by β. Entries come out sorted by row (a counting sort over the chunk's rows);
    row_counts[r] receives the number of entries of local row r (the CSR row lengths).
    Returns the entry count.
    """
    s = ybase.shape[0]
    nc = ybase.shape[1]
    weight = 4.0 * np.pi / s
    n_rows = shadow.shape[0]
    counts = np.zeros(n_rows + 1, np.int64)
    per_hit = 1 if stochastic else 3
    for i in range(row.shape[0]):
        r = row[i]
        if prim[i] < 0:
            w = weight * cosabs[i]
            k = direction[i]
            for j in range(nc):
                shadow[r, j] += w * ybase[k, j]
        else:
            counts[r + 1] += per_hit
    for r in range(n_rows):
        row_counts[r] = counts[r + 1]
        counts[r + 1] += counts[r]
    # counts[r] is now where row r's entries start; counts[n_rows] the total (kept to the end).
    for i in range(row.shape[0]):
        f = prim[i]
        if f < 0:
            continue
        lr = row[i]
        at = counts[lr]
        sq = (
            1
            if face_normals[f, 0] * d[i, 0]
            + face_normals[f, 1] * d[i, 1]
            + face_normals[f, 2] * d[i, 2]
            > 0.0
            else 0
        )
        w = weight * cosabs[i]
        if stochastic:
            key = np.uint64(first_vertex + (lr >> 1)) * np.uint64(s) + np.uint64(direction[i])
            rr = _splitmix_uniform(key, seed_mix)
            b0 = 1.0 - u[i] - v[i]
            j = 0 if rr < b0 else (1 if rr < b0 + u[i] else 2)
            cols[at] = 2 * faces[f, j] + sq
            vals[at] = w
        else:
            b1, b2 = np.float64(u[i]), np.float64(v[i])
            for j in range(3):
                cols[at + j] = 2 * faces[f, j] + sq
                vals[at + j] = w * (1.0 - b1 - b2 if j == 0 else (b1 if j == 1 else b2))
        counts[lr] = at + per_hit
    return counts[n_rows]


_warm = False


def warm_up() -> None:
    """Call every kernel once on one-element arrays: loads them from Numba's cache (or compiles).

    The first call of the first kernel in a process costs ~0.5 s (Numba builds its typing and
    target registries; most of it imports). run_transfer does this in a thread beside its own
    setup (hashing, cropping, the Embree BVH), so a small plant does not pay it after.
    """
    global _warm
    if _warm:
        return
    i1, f1 = np.zeros(1, np.int32), np.zeros(1, np.float32)
    f3, f33 = np.zeros((1, 3), np.float32), np.zeros((1, 3, 3), np.float32)
    make_rays(
        f33,
        f3,
        f3,
        np.zeros((1, 2, 3), np.float32),
        np.zeros(1, bool),
        np.float32(0),
        f3.copy(),
        f3.copy(),
        i1.copy(),
        i1.copy(),
        f1.copy(),
    )
    miss = np.full(1, -1, np.int32)
    transparent(
        miss,
        f1,
        f1,
        np.zeros(1, bool),
        np.zeros((1, 6), np.float32),
        np.ones((1, 3), np.int32),
        np.ones(1, bool),
        np.zeros(1, bool),
    )
    map_to_parent(miss, f1.copy(), f1.copy(), i1, np.zeros((1, 6), np.float32))
    for stochastic in (True, False):
        shadow_and_records(
            i1,
            i1,
            f1,
            f3,
            miss,
            f1,
            f1,
            np.zeros((1, 1), np.float32),
            0,
            f3,
            np.zeros((1, 3), np.int32),
            seed_mix(0),
            stochastic,
            np.zeros((2, 1)),
            np.zeros(2, np.int32),
            i1.copy(),
            f1.copy(),
        )
    _warm = True
