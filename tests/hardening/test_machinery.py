"""The shared machinery of issue 16: durable atomic writes, writable-folder checks, healing
cache reads, the CLI's error and --json discipline, option types and memory estimates."""

from __future__ import annotations

import argparse
import errno
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

from lumifolia import cache, cli, limits
from lumifolia.errors import EnvironmentFault, LumifoliaError, describe_os_error


def test_atomic_path_fsyncs_file_before_rename_and_folder_after(tmp_path, monkeypatch):
    events: list[str] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        events.append("dir" if os.path.isdir(f"/proc/self/fd/{fd}") else "file")
        real_fsync(fd)

    def replace(a, b):
        events.append("rename")
        real_replace(a, b)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    cache.atomic_save_npz(tmp_path / "a.npz", x=np.arange(3))
    assert events == ["file", "rename", "dir"]
    assert np.array_equal(cache.load_npz(tmp_path / "a.npz")["x"], [0, 1, 2])


def test_atomic_path_onto_a_folder_is_a_user_error(tmp_path):
    (tmp_path / "out.png").mkdir()
    with pytest.raises(EnvironmentFault, match="out.png: is a folder"):
        with cache.atomic_path(tmp_path / "out.png") as tmp:
            tmp.write_bytes(b"x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.png"]


def test_ensure_writable_dir_creates_and_leaves_nothing(tmp_path):
    d = cache.ensure_writable_dir(tmp_path / "a" / "b", "cache folder")
    assert d.is_dir() and list(d.iterdir()) == []


def test_ensure_writable_dir_refuses_a_file_in_the_path(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(EnvironmentFault) as e:
        cache.ensure_writable_dir(tmp_path / "f" / "sub", "cache folder")
    msg = str(e.value)
    assert "\n" not in msg and "cache folder" in msg and "is a file" in msg and str(tmp_path) in msg


@pytest.mark.parametrize(
    "code, words", [(errno.ENOSPC, "disk is full"), (errno.EROFS, "read-only"), (errno.EACCES, "")]
)
def test_ensure_writable_dir_reports_the_cause(tmp_path, monkeypatch, code, words):
    def write(fd, data):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(os, "write", write)
    with pytest.raises(EnvironmentFault) as e:
        cache.ensure_writable_dir(tmp_path / "out", "output folder")
    msg = str(e.value)
    assert msg.startswith(str(tmp_path / "out")) and "output folder is not writable" in msg
    assert errno.errorcode[code] in msg and words in msg and "\n" not in msg
    assert not any(p.name.endswith(".tmp") for p in (tmp_path / "out").iterdir())


def test_ensure_writable_dir_compares_free_space(tmp_path, monkeypatch):
    usage = type("U", (), {"free": 10 * 2**20, "total": 0, "used": 0})
    monkeypatch.setattr(cache.shutil, "disk_usage", lambda p: usage)
    cache.ensure_writable_dir(tmp_path, "cache folder", need_bytes=5 * 2**20)
    with pytest.raises(EnvironmentFault, match=r"10 MiB free, the work needs about 20 MiB"):
        cache.ensure_writable_dir(tmp_path, "cache folder", need_bytes=20 * 2**20)


def _damaged_npz_files(tmp_path):
    good = tmp_path / "good.npz"
    cache.atomic_save_npz(good, a=np.arange(1000.0))
    raw = good.read_bytes()
    obj = tmp_path / "obj.npz"
    np.savez(obj, a=np.array([{"x": 1}], dtype=object))
    out = {
        "empty": b"",
        "truncated": raw[: len(raw) // 2],
        "not a zip": b"hello world, not an npz",
        "garbage member": raw[:60] + b"\xff" * 40 + raw[100:],
        "object array": obj.read_bytes(),
    }
    # a member whose .npy header is cut short
    bad = tmp_path / "bad_header.npz"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("a.npy", b"\x93NUMPY\x01\x00\x76\x00{'descr': '<f8', 'fortran_order'")
    out["npy header cut"] = bad.read_bytes()
    return out


def test_load_npz_or_heal_removes_every_kind_of_damage(tmp_path, caplog):
    cases = _damaged_npz_files(tmp_path)
    for name, data in cases.items():
        p = tmp_path / "entry.npz"
        p.write_bytes(data)
        caplog.clear()
        assert cache.load_npz_or_heal(p, "test cache entry") is None, name
        assert not p.exists(), name
        assert any("unreadable test cache entry" in r.getMessage() for r in caplog.records), name
    cache.atomic_save_npz(tmp_path / "ok.npz", a=np.arange(4.0))
    assert np.array_equal(cache.load_npz_or_heal(tmp_path / "ok.npz")["a"], np.arange(4.0))


def test_describe_os_error_is_one_line_with_path_and_code():
    exc = OSError(errno.ENOSPC, "No space left on device", "/data/out.npz")
    assert describe_os_error(exc) == (
        "/data/out.npz: No space left on device: the disk is full (ENOSPC)"
    )


# --- option types -------------------------------------------------------------------------


def test_option_types_refuse_nan_inf_range_and_limits(monkeypatch):
    assert cli.finite_float("2.5") == 2.5
    for bad in ("nan", "inf", "-inf", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            cli.finite_float(bad)
    order = cli.int_in_range(1, 10)
    assert order("1e1") == 10
    for bad in ("0", "11", "2.5", "nan"):
        with pytest.raises(argparse.ArgumentTypeError):
            order(bad)
    monkeypatch.setenv("LUMIFOLIA_MAX_PRT_SAMPLES", "100")
    samples = cli.count("prt_samples")
    assert samples("100") == 100
    with pytest.raises(argparse.ArgumentTypeError, match="LUMIFOLIA_MAX_PRT_SAMPLES"):
        samples("101")
    with pytest.raises(argparse.ArgumentTypeError, match="minimum of 1"):
        samples("0")
    with pytest.raises(argparse.ArgumentTypeError, match=r"outside 0–1"):
        cli.float_in_range(0, 1)("1.5")


def test_check_memory_against_the_limit_and_available(monkeypatch):
    limits.check_memory(1 << 20, "small work")
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", "64")
    with pytest.raises(limits.LimitError, match=r"needs about 100 MiB .* limit of 64 MiB"):
        limits.check_memory(100 * 2**20, "render 5000×5000")
    monkeypatch.setenv("LUMIFOLIA_MAX_MEMORY_MB", str(2**40))
    avail = limits.available_memory_bytes()
    assert avail is not None and avail > 0
    with pytest.raises(limits.LimitError, match="only .* MiB is available"):
        limits.check_memory(avail * 2 + 2**30, "huge")


def test_available_memory_follows_rlimit_as():
    code = textwrap.dedent(
        """
        import resource
        from lumifolia import limits
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, resource.RLIM_INFINITY))
        print(limits.available_memory_bytes())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert 0 < int(out.stdout) < 3 << 30


# --- the CLI's error and --json discipline (child processes: real file descriptors) --------

_FAKE = """
import os, sys, errno
from lumifolia import cli
from lumifolia.errors import LumifoliaError

def build():
    p = cli._Parser(prog="lumifolia")
    sub = p.add_subparsers(dest="command")
    t = sub.add_parser("t")
    t.add_argument("what")
    t.add_argument("--n", type=cli.count("prt_samples"), default=1)
    cli.add_json_flag(t)

    def handler(args):
        if args.what == "noise":
            os.write(1, b"C library noise on fd 1\\n")
            print("python print during the command")
            os.write(sys.stdout.fileno(), b"written to sys.stdout's descriptor\\n")
            return {"ok": True}
        if args.what == "own":
            sys.stdout.write('{"own": 1}\\n')
            return None
        code = getattr(errno, args.what)
        raise OSError(code, os.strerror(code), "/some/cache/x.npz")

    cli.set_handler(t, handler)
    return p

cli.build_parser = build
sys.exit(cli.main(sys.argv[1:]))
"""


def _run(*argv):
    return subprocess.run(
        [sys.executable, "-c", _FAKE, *argv], capture_output=True, text=True, timeout=60
    )


def test_json_stdout_holds_only_the_json_object():
    r = _run("t", "noise", "--json")
    assert r.returncode == 0
    assert json.loads(r.stdout) == {"ok": True}
    assert "C library noise" in r.stderr and "python print" in r.stderr
    assert "sys.stdout's descriptor" in r.stderr
    r = _run("t", "own", "--json")  # a handler that prints its own answer still works
    assert r.returncode == 0 and json.loads(r.stdout) == {"own": 1}


@pytest.mark.parametrize("code", ["EACCES", "EROFS", "ENOSPC", "EISDIR", "ENOTDIR"])
def test_environment_oserrors_are_user_errors(code):
    r = _run("t", code, "--json")
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    assert lines[0].startswith("lumifolia: error: /some/cache/x.npz: ") and code in lines[0]


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0", "1e9", "2.5"])
def test_bad_option_values_give_one_line_naming_the_option(value):
    r = _run("t", "noise", "--n", value)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and "argument --n" in lines[0], r.stderr


def test_limit_errors_are_lumifolia_errors():
    assert issubclass(limits.LimitError, LumifoliaError)
    assert issubclass(EnvironmentFault, LumifoliaError)


def test_write_targets_are_checked_before_the_command_runs(tmp_path):
    """--out under a file / --cache-dir that is a file: refused before the handler starts."""
    (tmp_path / "blocker").write_text("x")
    code = _FAKE.replace(
        '    t.add_argument("what")',
        '    t.add_argument("what")\n'
        '    t.add_argument("--out")\n'
        '    t.add_argument("--cache-dir")',
    )
    for opt, value in (
        ("--out", tmp_path / "blocker" / "x.png"),
        ("--cache-dir", tmp_path / "blocker"),
    ):
        r = subprocess.run(
            [sys.executable, "-c", code, "t", "noise", opt, str(value)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and r.stdout == "", r.stderr
        lines = r.stderr.splitlines()
        assert (
            len(lines) == 1 and "is a file, not a folder" in lines[0] and str(tmp_path) in lines[0]
        )
        assert "C library noise" not in r.stderr  # the handler never ran
    out = tmp_path / "new" / "deep" / "x.png"
    r = subprocess.run(
        [sys.executable, "-c", code, "t", "noise", "--out", str(out), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0 and out.parent.is_dir() and list(out.parent.iterdir()) == []
