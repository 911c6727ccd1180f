"""The bad-input corpus (issue 16), run through the CLI.

scripts/make_bad_inputs.py writes small hostile files and the `lumifolia` calls that use them
into tmp_path. Each call runs as its own CLI process (forked from one process that imported
the CLI once: tests/hardening/forkserver.py; a few calls also run as a plain
``python -m lumifolia.cli`` to prove the two are the same), with HOME and LUMIFOLIA_CACHE in
tmp, and must:

- ``error`` cases: exit 2, print exactly one line on stderr naming the file or option (the
  case's ``mention`` words), nothing on stdout, no traceback;
- ``warn`` cases: exit 0 with a warning line naming the file; ``ok`` cases (the valid
  inputs the broken ones are made from): exit 0 — so a failure is the defect, not the base;
- all: peak memory growth under MEMORY_BOUND (and an address-space limit as a guard),
  no file left behind (listing of the corpus, output and cache folders before and after;
  no ``*.tmp*``), and no bytes of a file outside a model's folder in what it exports.

Cases another area has not fixed yet are marked xfail(strict=True) in KNOWN with the area
and what is wrong, so they flip to a failure the day they are fixed.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
MEMORY_BOUND = 600 * 2**20  # peak resident growth of one bad-input call over the CLI's own
ADDRESS_GUARD = 3 * 2**30  # RLIMIT_AS headroom over the CLI's own address space
TIMEOUT_S = 10  # a bad-input call fails in about a second; 10 s means it ran on
TIMEOUT_OK_S = 90  # the valid inputs really do the work (a loaded machine: seconds)


def _load_generator():
    spec = importlib.util.spec_from_file_location(
        "make_bad_inputs", ROOT / "scripts" / "make_bad_inputs.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_bad_inputs"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


GEN = _load_generator()
with tempfile.TemporaryDirectory() as _d:
    CASE_NAMES = [c.name for c in GEN.make_corpus(_d)]

# case → "<area>: <what is still wrong>" (re-checked near the deadline; strict xfail)
KNOWN: dict[str, str] = {}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("corpus")
    cases = {c.name: c for c in GEN.make_corpus(root / "files")}
    home = root / "home"
    cache = root / "cache"
    home.mkdir()
    cache.mkdir()
    env = dict(os.environ)
    env.update(
        HOME=str(home),
        LUMIFOLIA_CACHE=str(cache),
        XDG_CACHE_HOME=str(home / ".cache"),
        MPLCONFIGDIR=str(home / ".mpl"),
        LUMIFOLIA_DATA=str(ROOT.parent / "shared" / "data"),
        PYTHONPATH=str(ROOT / "src"),
    )
    for k in [k for k in env if k.startswith("LUMIFOLIA_MAX_")]:
        del env[k]
    server = subprocess.Popen(
        [sys.executable, str(HERE / "forkserver.py")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        cwd=str(root),
    )
    yield {"root": root, "cases": cases, "server": server, "env": env, "cache": cache, "home": home}
    server.stdin.close()
    server.wait(timeout=30)


def _listing(*folders: Path) -> set[str]:
    out = set()
    for folder in folders:
        for p in folder.rglob("*"):
            if p.is_file():
                out.add(str(p))
    return out


def _run(corpus, case) -> dict:
    root = corpus["root"]
    so, se = root / "stdout.txt", root / "stderr.txt"
    msg = {
        "argv": case.argv,
        "env": case.env,
        "cwd": str(root / "files"),
        "stdout": str(so),
        "stderr": str(se),
        "timeout_s": TIMEOUT_S if case.expect == "error" else TIMEOUT_OK_S,
        "memory_bytes": ADDRESS_GUARD,
    }
    server = corpus["server"]
    server.stdin.write(json.dumps(msg) + "\n")
    server.stdin.flush()
    reply = json.loads(server.stdout.readline())
    reply["stdout"] = so.read_text(errors="replace")
    reply["stderr"] = se.read_text(errors="replace")
    so.unlink()
    se.unlink()
    return reply


def _params():
    for name in CASE_NAMES:
        marks = [pytest.mark.xfail(strict=True, reason=KNOWN[name])] if name in KNOWN else []
        yield pytest.param(name, marks=marks, id=name)


@pytest.mark.parametrize("name", _params())
def test_case(corpus, name):
    case = corpus["cases"][name]
    watched = (corpus["root"] / "files", corpus["cache"])
    out = Path(case.out) if case.out else None
    if out is not None and out.exists():
        out.unlink()
    before = _listing(*watched)
    r = _run(corpus, case)
    after = _listing(*watched)
    err = r["stderr"]
    shown = f"rc={r['rc']}\nstderr:\n{err[-3000:]}\nstdout:\n{r['stdout'][:500]}"
    assert "Traceback" not in err, shown
    assert r["rc"] not in (-14, 124), f"ran past its time limit\n{shown}"  # -14: SIGALRM
    lines = [line for line in err.splitlines() if line.strip()]
    if case.expect == "error":
        assert r["rc"] == 2, shown
        assert r["stdout"] == "", shown
        assert len(lines) == 1, f"want exactly one line on stderr\n{shown}"
        for word in case.mention:
            assert word in lines[0], f"the error line does not name {word!r}\n{shown}"
        new = after - before
        assert not new, f"left behind: {sorted(new)}\n{shown}"
    else:
        assert r["rc"] == 0, shown
        if "--json" in case.argv:
            json.loads(r["stdout"])  # exactly one JSON document on stdout
        if case.expect == "warn":
            warn = [line for line in lines if "warning" in line.lower()]
            assert warn, f"want a warning line\n{shown}"
            for word in case.mention:
                assert any(word in w for w in warn), f"no warning names {word!r}\n{shown}"
    # (only this call's files: a call killed for running on may have left one before)
    assert not [p for p in after - before if ".tmp" in Path(p).name], sorted(after - before)
    if out is not None and out.exists() and case.absent:
        assert case.absent.encode() not in out.read_bytes(), "a file outside the model was embedded"
    growth = (r["maxrss_kb"] - r["base_rss_kb"]) * 1024
    assert growth < MEMORY_BOUND, f"peak memory grew by {growth / 2**20:.0f} MiB\n{shown}"


# --- the same through a plain `python -m lumifolia.cli` (no fork server) --------------------


@pytest.mark.parametrize(
    "name", ["sky/huge header", "sky/all NaN", "option/prt --samples nan", "sky/valid hdr"]
)
def test_plain_cli_process_agrees_with_the_fork_server(corpus, name):
    case = corpus["cases"][name]
    r = subprocess.run(
        [sys.executable, "-m", "lumifolia.cli", *case.argv],
        capture_output=True,
        text=True,
        env={**corpus["env"], **case.env},
        cwd=corpus["root"],
        timeout=120,
    )
    assert "Traceback" not in r.stderr
    if case.expect == "error":
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and r.stdout == "", r.stderr
        assert all(w in lines[0] for w in case.mention)
    else:
        assert r.returncode == 0 and json.loads(r.stdout)["width"] == 64


def test_unwritable_home_does_not_break_plant_list(corpus):
    """HOME is a file: nothing at import time may need to write under it."""
    env = {**corpus["env"], "HOME": str(corpus["root"] / "files" / "blocker")}
    for key in ("XDG_CACHE_HOME", "MPLCONFIGDIR"):
        env.pop(key)
    r = subprocess.run(
        [sys.executable, "-m", "lumifolia.cli", "plant", "list", "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    names = {row["name"] for row in json.loads(r.stdout)}
    assert {"grass", "broadleaf"} <= names
    assert "Traceback" not in r.stderr and r.stderr.strip() == "", r.stderr
    # and an error under that HOME is still exactly one line (no library complaining first)
    missing = corpus["root"] / "files" / "sky" / "nope.hdr"
    r = subprocess.run(
        [sys.executable, "-m", "lumifolia.cli", "sky", "info", str(missing)],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert r.returncode == 2 and r.stderr.splitlines() == [
        f"lumifolia: error: {missing}: file not found"
    ], r.stderr


def test_corpus_is_small_and_covers_every_loader(corpus):
    files = [p for p in (corpus["root"] / "files").rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 2_000_000
    prefixes = {n.split("/")[0] for n in corpus["cases"]}
    assert {"sky", "obj", "gltf", "species", "scene", "csv", "terrain", "option"} <= prefixes
    classes = " ".join(corpus["cases"])
    for word in (
        "missing",
        "empty",
        "truncated",
        "wrong type",
        "NaN",
        "Inf",
        "huge",
        "../",
        "absolute",
        "url",
    ):
        assert word in classes, word
