"""Precomputed radiance transfer (PRT): per-vertex SH transfer of a PlantModel (Embree)."""

from lumifolia.transfer.compute import TransferRun, compute_transfer, run_transfer
from lumifolia.transfer.store import load_transfer, save_transfer
from lumifolia.transfer.types import Transfer

__all__ = [
    "Transfer",
    "TransferRun",
    "compute_transfer",
    "run_transfer",
    "load_transfer",
    "save_transfer",
]
