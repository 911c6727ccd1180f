"""Property-based fuzz of every loader (issue 16): random byte mutations of a valid small file.

A mutated file either loads or is refused with a LumifoliaError — never another exception
(a traceback for the user), never a multi-GB allocation (the address space is capped while a
loader runs, so one shows up as a MemoryError failure here, not as a swapping machine).
Fixed example counts and ``derandomize=True``: the same inputs on every run, short in CI.
"""

from __future__ import annotations

import contextlib
import importlib.util
import resource
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lumifolia.errors import LumifoliaError

ROOT = Path(__file__).resolve().parents[2]
HEADROOM = 2 * 2**30  # address space a loader may add while it runs


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_bad_inputs", ROOT / "scripts" / "make_bad_inputs.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_bad_inputs"] = module
    spec.loader.exec_module(module)
    return module


GEN = _generator()


def _vm_bytes() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


@contextlib.contextmanager
def _capped_memory():
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (_vm_bytes() + HEADROOM, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _loads_or_refuses(load, path: Path) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            with _capped_memory():
                load(path)
        except LumifoliaError as exc:
            assert str(exc).strip(), "a LumifoliaError needs a message"
            return "refused"
    return "loaded"


mutations = st.tuples(
    st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(0, 255)), max_size=8),
    st.one_of(st.none(), st.floats(0, 1)),  # truncate at this fraction
    st.one_of(st.none(), st.tuples(st.floats(0, 1), st.binary(min_size=1, max_size=16))),
)


def _mutate(data: bytes, mutation) -> bytes:
    flips, cut, insert = mutation
    buf = bytearray(data)
    for where, byte in flips:
        buf[int(where * len(buf))] = byte
    if insert is not None:
        at = int(insert[0] * len(buf))
        buf[at:at] = insert[1]
    if cut is not None:
        buf = buf[: int(cut * len(buf))]
    return bytes(buf)


FUZZ = settings(
    max_examples=25,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    """One folder per loader holding a valid file and what it refers to."""
    root = tmp_path_factory.mktemp("fuzz")
    out = {}
    d = root / "sky"
    d.mkdir()
    out["hdr"] = GEN._write_sky(d / "base.hdr")
    from lumifolia.sky import write_hdr

    out["exr"] = write_hdr(d / "base.exr", np.full((16, 32, 3), 0.5, np.float32))
    d = root / "obj"
    d.mkdir()
    GEN._leaf_png(d / "leaf.png")
    out["mtl"] = GEN._write_mtl(d)
    out["obj"] = GEN._write_obj(d)
    d = root / "gltf"
    d.mkdir()
    GEN._leaf_png(d / "leaf.png")
    out["gltf"] = GEN._write_gltf(d / "base.gltf")
    out["glb"] = GEN._write_glb(d / "base.glb", image_uri=None)
    d = root / "species"
    d.mkdir()
    GEN._leaf_png(d / "leaf.png")
    GEN._write_mtl(d)
    GEN._write_obj(d)
    out["species"] = d / "base.toml"
    out["species"].write_text(
        'name = "fuzz_tree"\nkind = "tree"\nmodel = "tree.obj"\nscale = 1.0\n\n'
        '[materials.Leaves]\nkind = "leaf"\ncolor_texture = "leaf.png"\nalpha_mode = "MASK"\n'
    )
    d = root / "scene"
    d.mkdir()
    (d / "plants.csv").write_text(GEN.CSV)
    out["csv"] = d / "plants.csv"
    out["scene"] = GEN._scene(d / "base.toml")
    out["tif"] = GEN._write_tif(
        d / "dem.tif", np.linspace(100, 120, 256, dtype=np.float32).reshape(16, 16)
    )
    return out


def _fuzz_copy(base: Path, tmp: Path, mutation) -> Path:
    """A copy of base's folder in tmp with base mutated; returns the mutated file's path."""
    folder = tmp / base.parent.name
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(base.parent, folder)
    target = folder / base.name
    target.write_bytes(_mutate(base.read_bytes(), mutation))
    return target


def _plant(path):
    from lumifolia.plants import load_plant

    return load_plant(path)


def _sky(path):
    from lumifolia.sky import load_hdr

    return load_hdr(path)


def _scene(path):
    from lumifolia.scene import load_scene

    return load_scene(path)


def _heightmap(path):
    from lumifolia.terrain import read_heightmap

    return read_heightmap(path)


# kind → (the loader to call, which file of the base folder it is given)
LOADERS = {
    "hdr": (_sky, "hdr"),
    "exr": (_sky, "exr"),
    "obj": (_plant, "obj"),
    "mtl": (_plant, "obj"),
    "gltf": (_plant, "gltf"),
    "glb": (_plant, "glb"),
    "species": (_plant, "species"),
    "scene": (_scene, "scene"),
    "csv": (_scene, "scene"),
    "tif": (_heightmap, "tif"),
}


def test_the_unmutated_bases_load(bases):
    for load, entry in LOADERS.values():
        load(bases[entry])  # a base that does not load would make the fuzz meaningless


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_mutated_files_load_or_are_refused(kind, bases, tmp_path):
    load, entry = LOADERS[kind]
    outcomes: list[str] = []

    @FUZZ
    @given(mutation=mutations)
    def check(mutation):
        mutated = _fuzz_copy(bases[kind], tmp_path, mutation)
        outcomes.append(_loads_or_refuses(load, mutated.parent / bases[entry].name))

    check()
    # the mutations reach the parser: some files still load, some are refused
    assert {"loaded", "refused"} <= set(outcomes), outcomes
