"""Precomputed radiance transfer (PRT): per-vertex SH transfer of a PlantModel (Embree)."""

from __future__ import annotations

from lumifolia.lazy_exports import lazy_exports

# imported on first use: every CLI command imports this package, and ``lumifolia --help``
# must not load the renderer, Numba or Mitsuba
__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "TransferRun": "compute",
        "compute_transfer": "compute",
        "run_transfer": "compute",
        "load_transfer": "store",
        "save_transfer": "store",
        "Transfer": "types",
    },
)


__all__ = [
    "Transfer",
    "TransferRun",
    "compute_transfer",
    "run_transfer",
    "load_transfer",
    "save_transfer",
]
