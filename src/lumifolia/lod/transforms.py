"""Camera matrices for the LOD stage: the renderer's (one place for them), plus GLSL upload."""

from __future__ import annotations

import numpy as np

from lumifolia.render.camera import look_at, orthographic, perspective

__all__ = ["gl_bytes", "look_at", "orthographic", "perspective"]


def gl_bytes(m: np.ndarray) -> bytes:
    """A matrix as GLSL expects it (column-major float32)."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()
