"""`lumifolia prt` and run_transfer on bad settings and a bad environment (issue 16).

Every case: exit code 2, one line on stderr naming the problem, no traceback, no file left.
"""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from meshes import leaf, model, quad

from lumifolia.cli import main
from lumifolia.errors import LumifoliaError
from lumifolia.limits import LimitError
from lumifolia.transfer import compute, guard, run_transfer

ROOT = Path(__file__).resolve().parents[2]


def _one_line_error(capsys, *words):
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(lines) == 1, cap.err
    assert "Traceback" not in cap.err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert cap.out == ""
    return lines[0]


def _cli(args) -> int:
    try:
        return main(args)
    except SystemExit as exc:  # argparse errors exit from inside main
        return int(exc.code)


@pytest.mark.parametrize(
    "option, value, words",
    [
        ("--samples", "1e8", ("LUMIFOLIA_MAX_PRT_SAMPLES", "100,000,000")),
        ("--samples", "nan", ("--samples", "nan")),
        ("--samples", "8", ("--samples", "minimum")),
        ("--seed", "-1", ("--seed", "-1")),
        ("--seed", "1.5", ("--seed", "whole")),
        ("--order", "0", ("--order", "0")),
        ("--order", "50", ("--order", "50")),
        ("--order", "inf", ("--order", "inf")),
        ("--bounces", "-1", ("--bounces",)),
        ("--bounces", "17", ("--bounces", "17")),
        ("--bounces", "nan", ("--bounces", "nan")),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path, capsys, option, value, words):
    code = _cli(["prt", "grass", option, value, "--cache-dir", str(tmp_path), "--json"])
    assert code == 2
    _one_line_error(capsys, *words)
    assert list(tmp_path.iterdir()) == []


def test_library_refuses_the_same_settings():
    m = model([quad((0, 0, 0), 1.0, "+y", leaf())])
    for kw, word in (
        ({"order": 0}, "order"),
        ({"order": 50}, "order"),
        ({"order": float("nan")}, "order"),
        ({"samples": 8}, "samples"),
        ({"bounces": 17}, "bounces"),
        ({"seed": -1}, "seed"),
        ({"seed": 2.5}, "seed"),
    ):
        with pytest.raises(LumifoliaError, match=word):
            run_transfer(m, use_cache=False, progress=False, **kw)
    with pytest.raises(LimitError, match="LUMIFOLIA_MAX_PRT_SAMPLES"):
        run_transfer(m, samples=10**8, use_cache=False, progress=False)


def test_memory_estimate_refuses_before_allocating(tmp_path, monkeypatch, capsys):
    """The grass's run needs a few MiB; with a 1 MiB allowance it is refused up front, naming the
    limit, and nothing is traced (no chunk) or written."""
    calls = []
    monkeypatch.setattr(compute, "_trace_chunk", lambda *a, **k: calls.append(a))
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "1")
    code = _cli(["prt", "grass", "--samples", "64", "--cache-dir", str(tmp_path), "--json"])
    assert code == 2
    line = _one_line_error(capsys, "LUMIFOLIA_MAX_MEMORY_MB", "MiB of memory", "PRT of")
    assert "over the limit of 1 MiB" in line
    assert calls == [] and list(tmp_path.iterdir()) == []
    # More than this machine has available is refused too (a huge model, made up by its sizes).
    with pytest.raises(LimitError, match="available|limit"):
        guard.check_resources(guard.estimate(10**8, 10**8, 16384, 8, 2, 3, 1 << 21, 2), "PRT")
    # The estimate grows with the directions: the operator (one entry a hit) dominates.
    small = guard.estimate(1000, 500, 256, 4, 2, 1, 1 << 21, 2)["bytes"]
    big = guard.estimate(1000, 500, 1024, 4, 2, 1, 1 << 21, 2)["bytes"]
    assert 3.5 < big / small < 4.1


def test_ray_limit_counts_vertices_times_samples(monkeypatch):
    monkeypatch.setenv("LUMIFOLIA_MAX_PRT_RAYS", "1000")
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=4)])  # 25 two-sided vertices
    with pytest.raises(LimitError, match="LUMIFOLIA_MAX_PRT_RAYS"):
        run_transfer(m, samples=64, use_cache=False, progress=False)  # 1600 rays


def test_cache_path_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "cache"
    f.write_text("not a folder")
    assert _cli(["prt", "grass", "--samples", "32", "--cache-dir", str(f), "--json"]) == 2
    _one_line_error(capsys, str(f), "is a file")
    assert f.read_text() == "not a folder"
    under = f / "sub"  # a folder below a file cannot be made (even for root)
    assert _cli(["prt", "grass", "--samples", "32", "--cache-dir", str(under), "--json"]) == 2
    _one_line_error(capsys, str(under), "is a file, not a folder")
    # The library says the same without the CLI.
    m = model([quad((0, 0, 0), 1.0, "+y", leaf())])
    with pytest.raises(LumifoliaError, match="is a file"):
        run_transfer(m, samples=32, cache_dir=under, progress=False)


def test_read_only_or_full_cache_fails_before_tracing(tmp_path, monkeypatch, capsys):
    import lumifolia.cache as cache_mod

    calls = []
    monkeypatch.setattr(compute, "_trace_chunk", lambda *a, **k: calls.append(a))
    cache = tmp_path / "cache"
    cache.mkdir()

    def read_only(*a, **k):
        raise OSError(errno.EROFS, "Read-only file system", str(cache))

    monkeypatch.setattr(cache_mod.tempfile, "mkstemp", read_only)
    assert _cli(["prt", "grass", "--samples", "32", "--cache-dir", str(cache), "--json"]) == 2
    _one_line_error(capsys, str(cache), "read-only")
    monkeypatch.undo()
    monkeypatch.setattr(compute, "_trace_chunk", lambda *a, **k: calls.append(a))

    class Usage:
        free = 1000

    monkeypatch.setattr(cache_mod.shutil, "disk_usage", lambda p: Usage)
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=8)])
    with pytest.raises(LumifoliaError, match="MiB free"):  # the library's own check, by size
        run_transfer(m, samples=64, cache_dir=cache, progress=False)
    assert calls == [] and list(cache.iterdir()) == []


@pytest.mark.parametrize("damage", ["truncated", "not_zip"])
def test_damaged_cache_file_is_warned_removed_and_recomputed(tmp_path, damage):
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=2)])
    kw = dict(order=2, samples=64, bounces=1, cache_dir=tmp_path, progress=False)
    first = run_transfer(m, **kw)
    path = first.cache_path
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncated" else b"garbage" * 100)
    with pytest.warns(compute.CacheWarning, match="removed, recomputing"):
        again = run_transfer(m, **kw)
    assert not again.cached
    np.testing.assert_array_equal(again.transfer.shadowed, first.transfer.shadowed)
    assert run_transfer(m, **kw).cached  # healed: the next run reuses it


@pytest.mark.parametrize("damage", ["truncated", "not_zip"])
def test_damaged_partial_chunk_is_removed_and_recomputed(tmp_path, monkeypatch, damage):
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=6)])
    kw = dict(order=2, samples=64, bounces=1, cache_dir=tmp_path, progress=False)
    want = run_transfer(m, use_cache=False, chunk_vertices=10, **{**kw, "cache_dir": None})
    real = compute._trace_chunk
    done = []

    def interrupted(ctx, a, b, **k):
        if len(done) == 2:
            raise KeyboardInterrupt
        done.append(a)
        return real(ctx, a, b, **k)

    monkeypatch.setattr(compute, "_trace_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_transfer(m, chunk_vertices=10, threads=1, **kw)
    monkeypatch.setattr(compute, "_trace_chunk", real)
    chunks = sorted((tmp_path / "partial").rglob("chunk_*.npz"))
    assert len(chunks) == 2
    data = chunks[0].read_bytes()
    chunks[0].write_bytes(data[:100] if damage == "truncated" else b"PK\x03\x04junk")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        got = run_transfer(m, chunk_vertices=10, threads=1, **kw)
    assert got.resumed_chunks == 1  # the damaged one was traced again
    np.testing.assert_array_equal(got.transfer.shadowed, want.transfer.shadowed)
    assert not (tmp_path / "partial").exists() or not any((tmp_path / "partial").rglob("*.npz"))


def test_kernels_compile_without_a_writable_numba_cache(tmp_path):
    """HOME a file (so ~/.cache cannot be made), NUMBA_CACHE_DIR below a file, and no
    __pycache__ possible next to the module: the kernels still import, compile and run."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "kern_copy.py").write_text((ROOT / "src/lumifolia/transfer/kernels.py").read_text())
    (pkg / "__pycache__").write_text("a file where Numba wants its folder")
    home = tmp_path / "home"
    home.write_text("a file, not a folder")
    env = {
        **os.environ,
        "HOME": str(home),
        "NUMBA_CACHE_DIR": str(home / "numba"),
        "PYTHONPATH": str(pkg),
    }
    env.pop("XDG_CACHE_HOME", None)
    code = (
        "import numpy as np, kern_copy as k; k.warm_up();"
        "out = np.zeros(2, bool);"
        "n = k.transparent(np.array([0, -1], np.int32), np.zeros(2, np.float32),"
        " np.zeros(2, np.float32), np.ones(1, bool), np.zeros((1, 6), np.float32),"
        " np.array([[1, 1, 0]], np.int32), np.zeros(1, bool), out);"
        "print(n, out.tolist())"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["1", "[True,", "False]"]  # texel 0 of an all-clear mask
    assert "cannot cache" in r.stderr  # said once per kernel, as a warning


def test_partial_folder_removed_by_another_run_does_not_fail(tmp_path, monkeypatch):
    """Two runs on one cache: the first to finish removes the partial folder while the other
    still saves chunks into it (ENOENT). The chunk save retries, then goes on without the file."""
    m = model([quad((0, 0, 0), 1.0, "+y", leaf(), grid=6)])
    kw = dict(order=2, samples=64, bounces=1, progress=False, chunk_vertices=10)
    want = run_transfer(m, use_cache=False, **kw)
    real = compute.atomic_save_npz
    seen = []

    def vanishing(path, **arrays):
        seen.append(path)
        if len(seen) % 2 == 1 or len(seen) > 4:  # the first try of each save fails; later all
            raise FileNotFoundError(2, "No such file or directory", str(path))
        return real(path, **arrays)

    monkeypatch.setattr(compute, "atomic_save_npz", vanishing)
    got = run_transfer(m, cache_dir=tmp_path, threads=1, **kw)
    np.testing.assert_array_equal(got.transfer.shadowed, want.transfer.shadowed)
    np.testing.assert_array_equal(got.transfer.interreflected, want.transfer.interreflected)
    assert len(seen) > 4 and got.cache_path.is_file()
