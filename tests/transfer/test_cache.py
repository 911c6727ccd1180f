"""Cache: bit-identical reload, recompute on changed inputs, resume after Ctrl-C, bad files."""

from __future__ import annotations

import numpy as np
import pytest
from meshes import bark, leaf, model, quad

from lumifolia.errors import InputFileError
from lumifolia.transfer import compute, load_transfer, run_transfer, save_transfer


def _scene(albedo=0.5):
    return model(
        [
            quad((0.0, 0.0, 0.0), 1.0, "+y", bark(albedo), grid=3),
            quad((0.0, 0.6, 0.0), 0.6, "+y", leaf(0.3, 0.2), grid=2),
        ],
        name="cache test",
    )


def test_cached_result_reloads_bit_identical_and_recomputes_on_change(tmp_path):
    kw = dict(order=4, samples=256, bounces=2, cache_dir=tmp_path, progress=False)
    first = run_transfer(_scene(), **kw)
    assert not first.cached and first.cache_path.is_file()
    again = run_transfer(_scene(), **kw)
    assert again.cached and again.cache_path == first.cache_path
    for k in ("shadowed", "interreflected", "part_offsets"):
        assert np.array_equal(getattr(again.transfer, k), getattr(first.transfer, k))
    assert again.transfer.input_hash == first.transfer.input_hash
    assert again.transfer.settings == first.transfer.settings
    assert not (tmp_path / "partial" / first.transfer.input_hash[:20]).exists()

    # A different albedo changes only the bounced light, but it is a different input.
    other = run_transfer(_scene(albedo=0.9), **kw)
    assert not other.cached and other.cache_path != first.cache_path
    assert np.array_equal(other.transfer.shadowed, first.transfer.shadowed)
    assert not np.allclose(other.transfer.interreflected, first.transfer.interreflected)
    # Moved geometry and changed settings are new inputs too.
    moved = _scene()
    moved.parts[1].positions = moved.parts[1].positions + np.float32(0.05)
    assert not run_transfer(moved, **kw).cached
    assert not run_transfer(_scene(), **{**kw, "samples": 128}).cached
    assert not run_transfer(_scene(), **{**kw, "seed": 1}).cached


def test_same_seed_same_result_other_seed_close():
    kw = dict(order=4, samples=512, bounces=1, use_cache=False, progress=False)
    a = run_transfer(_scene(), seed=0, **kw).transfer
    b = run_transfer(_scene(), seed=0, **kw).transfer
    c = run_transfer(_scene(), seed=7, **kw).transfer
    assert np.array_equal(a.shadowed, b.shadowed) and np.array_equal(
        a.interreflected, b.interreflected
    )
    assert not np.array_equal(a.shadowed, c.shadowed)
    np.testing.assert_allclose(a.shadowed, c.shadowed, atol=0.03)
    # Thread count and chunking do not change the numbers beyond float round-off.
    d = run_transfer(_scene(), seed=0, threads=1, chunk_vertices=5, **kw).transfer
    np.testing.assert_allclose(d.shadowed, a.shadowed, atol=1e-6)
    np.testing.assert_allclose(d.interreflected, a.interreflected, atol=1e-6)


def test_interrupted_run_resumes_from_finished_chunks(tmp_path, monkeypatch):
    kw = dict(
        order=4,
        samples=256,
        bounces=2,
        cache_dir=tmp_path,
        progress=False,
        threads=1,
        chunk_vertices=4,
    )
    reference = run_transfer(_scene(), **{**kw, "use_cache": False}).transfer
    n_chunks = -(-_scene().n_vertices // 4)
    real = compute._trace_chunk
    calls = []

    def interrupted(ctx, a, b, **kw):
        calls.append(a)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(ctx, a, b, **kw)

    monkeypatch.setattr(compute, "_trace_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_transfer(_scene(), **kw)
    partial = list((tmp_path / "partial").rglob("chunk_*.npz"))
    # The two chunks finished before Ctrl-C are kept (a third may have been running already).
    kept = len(partial)
    assert 2 <= kept < n_chunks

    calls.clear()
    monkeypatch.setattr(
        compute, "_trace_chunk", lambda ctx, a, b, **kw: (calls.append(a), real(ctx, a, b, **kw))[1]
    )
    resumed = run_transfer(_scene(), **kw)
    assert resumed.resumed_chunks == kept and len(calls) == n_chunks - kept
    assert np.array_equal(resumed.transfer.shadowed, reference.shadowed)
    assert np.array_equal(resumed.transfer.interreflected, reference.interreflected)
    assert not list((tmp_path / "partial").rglob("chunk_*.npz"))  # cleaned up when done


def test_save_load_round_trip_and_bad_files(tmp_path):
    t = run_transfer(
        _scene(), order=3, samples=64, bounces=1, use_cache=False, progress=False
    ).transfer
    path = tmp_path / "t.npz"
    save_transfer(path, t)
    back = load_transfer(path)
    assert np.array_equal(back.shadowed, t.shadowed) and back.order == 3
    with pytest.raises(InputFileError, match="not found"):
        load_transfer(tmp_path / "missing.npz")
    trunc = tmp_path / "trunc.npz"
    trunc.write_bytes(path.read_bytes()[:200])
    with pytest.raises(InputFileError, match="trunc.npz"):
        load_transfer(trunc)
    bad = tmp_path / "nan.npz"
    t.shadowed[0, 0, 0] = np.nan
    save_transfer(bad, t)
    with pytest.raises(InputFileError, match="NaN"):
        load_transfer(bad)


def test_bad_model_and_settings_raise_user_errors():
    from lumifolia.errors import LumifoliaError

    m = _scene()
    with pytest.raises(LumifoliaError, match="order"):
        run_transfer(m, order=0, use_cache=False, progress=False)
    with pytest.raises(LumifoliaError, match="samples"):
        run_transfer(m, samples=4, use_cache=False, progress=False)
    m.parts[0].positions[0, 0] = np.inf
    with pytest.raises(LumifoliaError, match="NaN/Inf"):
        run_transfer(m, samples=64, use_cache=False, progress=False)


def test_compression_float16_and_cpca_errors_are_small():
    from lumifolia.transfer.compress import cpca_fit, from_vectors, to_float16, transfer_vectors

    t = run_transfer(_scene(), order=4, samples=256, bounces=2, use_cache=False, progress=False)
    t = t.transfer
    half = to_float16(t)
    rel = np.abs(half.shadowed - t.shadowed).max() / np.abs(t.shadowed).max()
    assert 0 < rel < 1e-3  # float16 keeps ~3 significant digits
    x = transfer_vectors(t)
    assert np.array_equal(transfer_vectors(from_vectors(x, t)), x)
    full = cpca_fit(x, clusters=4, components=x.shape[1], refine=1)  # lossless with all components
    np.testing.assert_allclose(full.reconstruct(), x, atol=1e-4)
    small = cpca_fit(x, clusters=4, components=2, refine=1)
    err = np.linalg.norm(small.reconstruct() - x) / np.linalg.norm(x)
    assert 0 < err < 0.5 and small.floats() < x.size
