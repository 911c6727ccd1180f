"""Physical sky models against captured skies: radiance profiles and their log-ratio error.

For a captured equirect sky we find its sun (:func:`lumifolia.sky.extract_sun`), build each
physical model for the same sun elevation and azimuth (sun disk left out, the captured
sky's disk cut out), and compare two luminance profiles over the upper hemisphere:

- against the angle γ from the sun (2° bins, 4°–150°, directions ≥ 3° above the horizon),
- against the zenith angle θ (4° bins, 0°–86°, directions ≥ 30° from the sun so the
  circumsolar region does not dominate),

each the *median* luminance of its bin (robust to clouds and the odd hot pixel). Captured
skies have arbitrary units, so every profile is divided by its own median luminance at
γ = 45° ± 2°. The error of a model is the root mean square of ln(model/captured) over the
bins of a profile (0 = same shape; 0.69 ≈ a factor of 2 everywhere).

``python -m lumifolia.sky.model_compare --out docs/figures --json`` writes one figure per
sky (``sky_model_<name>.png``) and prints the table (one JSON object on stdout).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from lumifolia.sky import mapping
from lumifolia.sky.measure import luminance

GAMMA_BINS = np.arange(4.0, 152.0, 2.0)
THETA_BINS = np.arange(0.0, 90.0, 4.0)
MIN_ELEVATION_DEG = 3.0
ZENITH_PROFILE_MIN_GAMMA = 30.0
NORM_GAMMA = (43.0, 47.0)


def _medians(values: np.ndarray, key: np.ndarray, edges: np.ndarray) -> np.ndarray:
    idx = np.digitize(key, edges) - 1
    out = np.full(len(edges) - 1, np.nan)
    order = np.argsort(idx, kind="stable")
    idx_s, val_s = idx[order], values[order]
    starts = np.searchsorted(idx_s, np.arange(len(edges) - 1), side="left")
    ends = np.searchsorted(idx_s, np.arange(len(edges) - 1), side="right")
    for i, (a, b) in enumerate(zip(starts, ends, strict=True)):
        if b - a >= 8:  # a bin needs a few pixels for a median to mean anything
            out[i] = float(np.median(val_s[a:b]))
    return out


def profiles(
    img: np.ndarray, sun: np.ndarray, min_elevation_deg: float = MIN_ELEVATION_DEG
) -> dict[str, np.ndarray]:
    """Normalised median-luminance profiles of an equirect sky about a sun direction, over
    directions at least ``min_elevation_deg`` above the horizon."""
    h, w = img.shape[:2]
    dirs = mapping.pixel_directions(w, h).reshape(-1, 3)
    lum = luminance(np.asarray(img, dtype=np.float64)).reshape(-1)
    el = np.degrees(np.arcsin(np.clip(dirs[:, 1], -1.0, 1.0)))
    gamma = np.degrees(np.arccos(np.clip(dirs @ sun, -1.0, 1.0)))
    theta = 90.0 - el
    sky = el >= min_elevation_deg
    norm_sel = sky & (gamma >= NORM_GAMMA[0]) & (gamma <= NORM_GAMMA[1])
    norm = float(np.median(lum[norm_sel])) if norm_sel.sum() >= 8 else np.nan
    g_prof = _medians(lum[sky], gamma[sky], GAMMA_BINS) / norm
    zsel = sky & (gamma >= ZENITH_PROFILE_MIN_GAMMA)
    t_prof = _medians(lum[zsel], theta[zsel], THETA_BINS) / norm
    return {
        "gamma_deg": 0.5 * (GAMMA_BINS[1:] + GAMMA_BINS[:-1]),
        "vs_sun": g_prof,
        "theta_deg": 0.5 * (THETA_BINS[1:] + THETA_BINS[:-1]),
        "vs_zenith": t_prof,
    }


def rms_log_ratio(model: np.ndarray, captured: np.ndarray) -> float:
    """RMS of ln(model/captured) over the bins both have (positive, finite)."""
    ok = np.isfinite(model) & np.isfinite(captured) & (model > 0) & (captured > 0)
    if not ok.any():
        return float("nan")
    return float(np.sqrt(np.mean(np.log(model[ok] / captured[ok]) ** 2)))


# captured skies whose horizon is not sky: noon_grass has trees up to ≈ 12° elevation all
# round (its profiles drop by 5× there), so it is compared above 15°
OBSTRUCTED_BELOW_DEG = {"noon_grass": 15.0}


def compare_sky(
    img: np.ndarray,
    models=("hosek", "preetham"),
    turbidity: float = 3.0,
    width: int = 512,
    min_elevation_deg: float = MIN_ELEVATION_DEG,
) -> dict:
    """Profiles and errors of each model against one captured sky (sun found in the image)."""
    from lumifolia.sky import extract_sun, physical_sky

    sun, residual = extract_sun(img)
    if sun is None:
        raise ValueError("no sun found in the captured sky")
    az, el = (float(np.degrees(a)) for a in mapping.azimuth_elevation(sun.direction))
    out = {
        "sun_elevation_deg": el,
        "sun_azimuth_deg": az,
        "captured": profiles(residual, sun.direction, min_elevation_deg),
        "min_elevation_deg": float(min_elevation_deg),
    }
    cut = float(np.degrees(sun.cut_radius))
    for m in models:
        sky = physical_sky(
            sun_direction=sun.direction,
            turbidity=turbidity,
            width=width,
            include_sun=False,
            model=m,
        )
        p = profiles(sky, sun.direction, min_elevation_deg)
        keep = p["gamma_deg"] > cut + 1.0  # the captured disk's cut region is a fill
        out[m] = p
        out[f"{m}_rms_vs_sun"] = rms_log_ratio(p["vs_sun"][keep], out["captured"]["vs_sun"][keep])
        out[f"{m}_rms_vs_zenith"] = rms_log_ratio(p["vs_zenith"], out["captured"]["vs_zenith"])
    return out


def plot(result: dict, name: str, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lumifolia.cache import atomic_path

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    t0 = result["turbidity"]
    styles = {"captured": ("k", "-", "captured", 1.8)}
    styles["hosek"] = ("C0", "--", f"Hosek–Wilkie T={t0:g}", 1.5)
    styles["preetham"] = ("C3", ":", f"Preetham + Bird T={t0:g}", 1.5)
    best = result.get("best", {})
    for m, colour, label in (("hosek", "C0", "Hosek–Wilkie"), ("preetham", "C3", "Preetham")):
        if m in best and best[m]["turbidity"] != t0:
            result[f"best_{m}"] = best[m]["profiles"]
            result[f"best_{m}_rms_vs_sun"] = best[m]["rms_vs_sun"]
            result[f"best_{m}_rms_vs_zenith"] = best[m]["rms_vs_zenith"]
            styles[f"best_{m}"] = (colour, "-", f"{label} best T={best[m]['turbidity']:g}", 0.7)
    for key, (colour, ls, label, lw) in styles.items():
        if key not in result:
            continue
        p = result[key]
        extra = ""
        if key != "captured":
            extra = (
                f" (RMS ln {result[f'{key}_rms_vs_sun']:.2f} / "
                f"{result[f'{key}_rms_vs_zenith']:.2f})"
            )
        axes[0].semilogy(
            p["gamma_deg"], p["vs_sun"], color=colour, ls=ls, lw=lw, label=label + extra
        )
        axes[1].semilogy(p["theta_deg"], p["vs_zenith"], color=colour, ls=ls, lw=lw, label=label)
    axes[0].set_xlabel("angle from the sun γ (°)")
    axes[0].set_ylabel("median luminance / value at γ = 45°")
    axes[0].set_title(
        f"against the angle from the sun (≥ {result['min_elevation_deg']:g}° above the horizon)"
    )
    axes[1].set_xlabel("zenith angle θ (°)")
    axes[1].set_title("against the zenith angle (≥ 30° from the sun)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        f"{name}: sun elevation {result['sun_elevation_deg']:.1f}°, "
        f"azimuth {result['sun_azimuth_deg']:.1f}° (RMS of ln model/captured: vs sun / vs zenith)"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def plot_twilight(path: Path, azimuth_deg: float = 270.0) -> Path:
    """Horizontal illuminance from day through night (Hosek–Wilkie + twilight, Preetham for
    the day), the AMS Glossary anchors, and the sky (upper half, sun in the west) at six
    elevations,
    each exposed to its own median so the colour shift shows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lumifolia.cache import atomic_path
    from lumifolia.sky import hosek, physical_sky, twilight

    lux = 683.0 * hosek.MITSUBA_CIE_Y_INTEGRAL / hosek.BROADBAND_PER_MITSUBA
    els = np.concatenate([np.linspace(20, 0.5, 25), [0.05, -0.05], np.linspace(-0.5, -20, 40)])
    ghi, ghi_p = [], []
    for el in els:
        info: dict = {}
        physical_sky(sun_elevation_deg=float(el), width=64, details=info)
        ghi.append(info["ghi"] * lux)
        if el > 0:
            info = {}
            physical_sky(sun_elevation_deg=float(el), width=64, details=info, model="preetham")
            ghi_p.append(info["ghi"] * lux)
    fig = plt.figure(figsize=(11, 5.2), constrained_layout=True)
    gs = fig.add_gridspec(3, 3, width_ratios=[1.3, 1, 1])
    ax = fig.add_subplot(gs[:, 0])
    ax.semilogy(els, ghi, "C0-", label="Hosek–Wilkie + twilight (T = 3)")
    ax.semilogy(els[els > 0], ghi_p, "C3:", label="Preetham + Bird (daylight only)")
    a = np.array(twilight.ANCHORS)
    ax.semilogy(a[:, 0], a[:, 1], "ko", label="AMS Glossary, clear sky")
    for x, lo, hi in ((0.0, 410, 585), (-6.0, 2.0, 3.5)):
        ax.vlines(x, lo, hi, colors="k", lw=3)
    ax.axvline(-6.0, color="0.6", ls="--", lw=0.8)
    ax.axvline(0.0, color="0.6", ls="--", lw=0.8)
    ax.set_xlabel("sun elevation (°)")
    ax.set_ylabel("horizontal illuminance (lx)")
    ax.set_title("day → civil twilight (−6°) → night")
    ax.invert_xaxis()
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    for k, el in enumerate((20.0, 5.0, 0.5, -1.0, -3.0, -6.0)):
        img = physical_sky(
            sun_elevation_deg=el, sun_azimuth_deg=azimuth_deg, width=256, include_sun=False
        )[:64]
        exposed = img / (4.0 * np.median(luminance(img)))
        srgb = np.where(exposed <= 0.0031308, 12.92 * exposed, 1.055 * exposed ** (1 / 2.4) - 0.055)
        sub = fig.add_subplot(gs[k % 3, 1 + k // 3])
        sub.imshow(np.clip(srgb, 0, 1), extent=(-180, 180, 0, 90), aspect="auto")
        sub.set_title(f"sun {el:g}°, own exposure", fontsize=8)
        sub.set_yticks([0, 45, 90])
        sub.set_xticks([-180, -90, 0, 90, 180], ["S", "W", "N", "E", "S"])
        sub.tick_params(labelsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from lumifolia.sky import load_hdr

    ap = argparse.ArgumentParser(prog="python -m lumifolia.sky.model_compare")
    ap.add_argument("--skies", default="/work/shared/data/skies", help="folder of .hdr skies")
    ap.add_argument("--out", default="docs/figures", help="folder for sky_model_<name>.png")
    ap.add_argument("--turbidity", type=float, default=3.0)
    ap.add_argument(
        "--scan",
        default="2,3,4,6,8",
        help="turbidities tried for each model's best fit (mean of the two RMS)",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    scan = [float(t) for t in args.scan.split(",")]
    table = {}
    for f in sorted(Path(args.skies).glob("*.hdr")):
        name = f.stem.replace("_1k", "")
        print(f"comparing {name} …", file=sys.stderr)
        img = load_hdr(f)
        min_el = OBSTRUCTED_BELOW_DEG.get(name, MIN_ELEVATION_DEG)
        res = compare_sky(img, turbidity=args.turbidity, min_elevation_deg=min_el)
        res["turbidity"] = args.turbidity
        res["best"] = {}
        for m in ("hosek", "preetham"):
            fits = []
            for t in scan:
                r = res if t == args.turbidity else compare_sky(img, (m,), t, 512, min_el)
                err = 0.5 * (r[f"{m}_rms_vs_sun"] + r[f"{m}_rms_vs_zenith"])
                fits.append((err, t, r))
            err, t, r = min(fits, key=lambda x: x[0])
            res["best"][m] = {
                "turbidity": t,
                "profiles": r[m],
                "rms_vs_sun": r[f"{m}_rms_vs_sun"],
                "rms_vs_zenith": r[f"{m}_rms_vs_zenith"],
            }
        fig = plot(res, name, Path(args.out) / f"sky_model_{name}.png")
        row = {k: v for k, v in res.items() if isinstance(v, float) and not k.startswith("best")}
        for m, b in res["best"].items():
            row[f"{m}_best_turbidity"] = b["turbidity"]
            row[f"{m}_best_rms_vs_sun"] = b["rms_vs_sun"]
            row[f"{m}_best_rms_vs_zenith"] = b["rms_vs_zenith"]
        row["figure"] = str(fig)
        table[name] = row
    table["twilight_figure"] = str(plot_twilight(Path(args.out) / "sky_twilight.png"))
    if args.json:
        print(json.dumps(table))
    else:
        for name, row in table.items():
            print(name, row)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
