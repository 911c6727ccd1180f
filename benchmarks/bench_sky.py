"""Benchmark: sky loading, sun extraction, SH projection/rotation, physical sky generation.

    python benchmarks/bench_sky.py [--repeats 5]

Prints a Markdown table (median of the repeats, wall-clock seconds) for the
"Spherical harmonics and skies" section of docs/benchmarks.md. Measures, asserts nothing.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from lumifolia import sh
from lumifolia.sky import extract_sun, load_hdr, mapping, physical_sky

SKIES = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "skies"
NAMES = [
    "kloofendal_48d_partly_cloudy_puresky_1k.hdr",
    "rustig_koppie_puresky_1k.hdr",
    "quarry_01_1k.hdr",
    "noon_grass_1k.hdr",
]


CPU: list[float] = []  # process CPU seconds of the last timed() call (median)


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time of ``repeats`` calls (process CPU time of the same calls goes to CPU)."""
    times, cpus, out = [], [], None
    for _ in range(repeats):
        c = time.process_time()
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    CPU[:] = [statistics.median(cpus)]
    return statistics.median(times), out


def ms(t: float) -> str:
    return f"{t * 1e3:.0f} ms ({CPU[0] * 1e3:.0f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    r = args.repeats
    # warm-up: imports (cv2, scipy, pvlib) and the cached pixel geometry are one-off costs
    t0 = time.perf_counter()
    img = load_hdr(SKIES / NAMES[0])
    extract_sun(img)
    sh.project_equirect(img, 5)
    physical_sky(sun_elevation_deg=45.0, width=1024)
    print(f"first call incl. imports and caches: {time.perf_counter() - t0:.2f} s\n")

    print("wall-clock median, (process CPU ms) in brackets\n")
    print("| sky | load | extract sun | SH order 5 | total (wall) | sun elevation |")
    print("|---|---|---|---|---|---|")
    for name in NAMES:
        t_load, img = timed(lambda n=name: load_hdr(SKIES / n), r)
        c_load = ms(t_load)
        t_ext, (sun, res) = timed(lambda im=img: extract_sun(im), r)
        c_ext = ms(t_ext)
        t_sh, _ = timed(lambda rs=res: sh.project_equirect(rs, 5), r)
        c_sh = ms(t_sh)
        el = np.degrees(mapping.azimuth_elevation(sun.direction)[1])
        total = t_load + t_ext + t_sh
        print(f"| {name} | {c_load} | {c_ext} | {c_sh} | {total * 1e3:.0f} ms | {el:.2f}° |")

    print("\n| operation | time |")
    print("|---|---|")
    physical_sky(sun_elevation_deg=45.0, width=256, model="hosek")  # Mitsuba variant + JIT
    for model, label in (
        ("hosek", "Hosek–Wilkie via Mitsuba sunsky"),
        ("preetham", "Preetham + Bird"),
    ):
        t, _ = timed(
            lambda m=model: physical_sky(
                sun_elevation_deg=45.0, turbidity=3.0, width=1024, model=m
            ),
            r,
        )
        print(f"| physical sky 1024×512 ({label} + sun disk) | {ms(t)} |")
    t, _ = timed(lambda: physical_sky(sun_elevation_deg=-3.0, width=1024), r)
    print(f"| physical sky 1024×512, twilight −3° (Hosek–Wilkie horizon sky) | {ms(t)} |")
    t, _ = timed(
        lambda: physical_sky(
            when="2024-06-21T12:00+02:00", latitude=49.4, longitude=8.7, width=1024
        ),
        r,
    )
    print(f"| physical sky 1024×512 from place and time (pvlib SPA) | {ms(t)} |")
    res8 = load_hdr(SKIES / NAMES[0])
    t, _ = timed(lambda: sh.project_equirect(res8, 8), r)
    print(f"| SH projection 1024×512, order 8 | {ms(t)} |")
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    for n in (10_000, 100_000):
        c = rng.normal(size=(n, 25, 3))
        rots = Rotation.random(n, random_state=1).as_matrix()
        t, _ = timed(lambda c=c, rots=rots: sh.rotate(c, rots), max(1, r // 2))
        print(f"| SH rotation, order 5 RGB, {n:,} vectors (one rotation each) | {ms(t)} |")
    normals = rng.normal(size=(100_000, 3))
    coeffs = sh.project_equirect(res8, 5)
    t, _ = timed(lambda: sh.irradiance(coeffs, normals), r)
    print(f"| SH irradiance, order 5, 100,000 normals | {ms(t)} |")
    magnitudes()
    print(f"\npython {platform.python_version()}, numpy {np.__version__}")


def magnitudes() -> None:
    """Hosek–Wilkie's sun and sky irradiance against pvlib's Bird, and the twilight values
    (our W/m² units; lx = 683 · 106.857 / BROADBAND_PER_MITSUBA × the luminance channel)."""
    from lumifolia.sky import hosek

    lux = 683.0 * hosek.MITSUBA_CIE_Y_INTEGRAL / hosek.BROADBAND_PER_MITSUBA
    print(
        "\nT = 3, ground albedo 0.2; W/m² (luminance channel); Bird = pvlib Bird for the same sun\n"
    )
    print("| sun elevation | regime | HW DNI | Bird DNI | HW DHI | Bird DHI | HW GHI | GHI in lx |")
    print("|---|---|---|---|---|---|---|---|")
    for el in (80, 60, 45, 30, 20, 10, 5, 2, 0.5, 0.01, -0.01, -1, -3, -6, -12, -18):
        info: dict = {}
        physical_sky(sun_elevation_deg=el, width=256, details=info)
        bd = "–" if info["bird_dni"] is None else f"{info['bird_dni']:.1f}"
        bh = "–" if info["bird_dhi"] is None else f"{info['bird_dhi']:.1f}"
        print(
            f"| {el}° | {info['regime']} | {info['dni']:.1f} | {bd} | {info['dhi']:.3g} | {bh} "
            f"| {info['ghi']:.3g} | {info['ghi'] * lux:.3g} |"
        )


if __name__ == "__main__":
    main()
