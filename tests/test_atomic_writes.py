"""Atomic writes: all or nothing, with ordinary file permissions."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest

from lumifolia.cache import Hasher, atomic_path, atomic_save_npz, load_npz


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half-written")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_atomic_write_has_umask_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "frame.png") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "frame.png").stat().st_mode) == 0o644


def test_npz_round_trip_and_hash(tmp_path):
    a = np.arange(12, dtype=np.float32).reshape(3, 4)
    atomic_save_npz(tmp_path / "c.npz", a=a)
    np.testing.assert_array_equal(load_npz(tmp_path / "c.npz")["a"], a)
    h1 = Hasher().add_array(a).add_json({"order": 5}).hexdigest()
    h2 = Hasher().add_array(a).add_json({"order": 6}).hexdigest()
    assert h1 != h2 and len(h1) == 64
