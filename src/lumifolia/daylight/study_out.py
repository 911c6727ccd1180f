"""A shadow study's files: a colour map with a colour bar (matplotlib) and a GeoTIFF
(rasterio) of the hours when the terrain is georeferenced. Both written atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lumifolia.cache import atomic_path
from lumifolia.daylight.place import Place
from lumifolia.daylight.shadow_study import ShadowStudy

CMAP = "inferno"  # perceptually uniform, dark = little sun, light = much


def _extent(study: ShadowStudy, geo) -> tuple[list[float], str, str]:
    """imshow extent (left, right, bottom, top) and axis labels: map metres when georeferenced
    (easting/northing), else world metres (x east, z south: north is up either way)."""
    h = study.cell / 2
    x0, x1 = study.x[0] - h, study.x[-1] + h
    z0, z1 = study.z[0] - h, study.z[-1] + h
    if geo is not None:
        (e0, e1), (n0, n1) = geo.to_map(np.array([x0, x1]), np.array([z0, z1]))
        return [e0, e1, n1, n0], f"easting (m, {geo.crs})", "northing (m)"
    return [x0, x1, z1, z0], "x (m, east)", "z (m, south)"


def write_png(path: str | Path, study: ShadowStudy, place: Place, geo=None, title=None) -> Path:
    """The hours as a colour map, north up, with a colour bar in hours (0 … sun-up hours)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    # the Figure API without pyplot: no global backend state, nothing opens a window
    rows, cols = study.hours.shape
    aspect = rows / max(cols, 1)
    fig = Figure(figsize=(7.0, max(3.0, 6.0 * aspect) + 0.8), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    extent, xlabel, ylabel = _extent(study, geo)
    vmax = max(study.sun_up_hours, 1e-3)
    im = ax.imshow(
        study.hours,
        cmap=CMAP,
        vmin=0.0,
        vmax=vmax,
        extent=extent,
        origin="upper",
        interpolation="nearest",
    )
    bar = fig.colorbar(im, ax=ax, shrink=0.85)
    bar.set_label("hours of direct sun")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    h0, h1 = study.window
    step_min = float(np.median(study.weights_h)) * 60.0
    ax.set_title(
        title
        or (
            f"{study.day.isoformat()}  {_hm(h0)}–{_hm(h1)} {place.timezone}, "
            f"step {step_min:.0f} min\n"
            f"{place.latitude:.4f}°, {place.longitude:.4f}°   sun up {study.sun_up_hours:.2f} h "
            f"of the window   occluders: {study.occluders}"
        ),
        fontsize=9,
    )
    ax.ticklabel_format(useOffset=False, style="plain")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def _hm(h: float) -> str:
    m = int(round(h * 60))
    return f"{m // 60:02d}:{m % 60:02d}"


def write_geotiff(path: str | Path, study: ShadowStudy, geo) -> Path:
    """Float32 GeoTIFF of the hours in the terrain's CRS (row 0 = north), nodata NaN."""
    import rasterio
    from affine import Affine

    h = study.cell / 2
    (e0,), (n0,) = geo.to_map(np.array([study.x[0] - h]), np.array([study.z[0] - h]))
    transform = Affine(study.cell, 0.0, float(e0), 0.0, -study.cell, float(n0))  # north-up
    rows, cols = study.hours.shape
    path = Path(path)
    with atomic_path(path) as tmp:
        with rasterio.open(
            tmp,
            "w",
            driver="GTiff",
            width=cols,
            height=rows,
            count=1,
            dtype="float32",
            crs=geo.crs,
            transform=transform,
            nodata=float("nan"),
            compress="deflate",
        ) as dst:
            dst.write(study.hours.astype(np.float32), 1)
            dst.update_tags(
                units="hours of direct sun",
                date=study.day.isoformat(),
                window=f"{_hm(study.window[0])}-{_hm(study.window[1])}",
                occluders=study.occluders,
            )
    return path
