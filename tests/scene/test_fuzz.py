"""Property-based fuzz of the scene-side loaders (Hypothesis, a fixed number of examples):
whatever the bytes of a table, a scene file, a DEM or a survey CSV, loading either succeeds
or raises LumifoliaError naming the file — never another exception."""

from __future__ import annotations

import tempfile
import warnings
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from envlight.standins import model_loader
from lumifolia.errors import LumifoliaError
from lumifolia.scene.loader import load_scene
from lumifolia.terrain import read_heightmap

SCENE = """[sky]
uniform = [1.0, 1.0, 1.0]

[terrain]
flat = { size = 100.0, spacing = 10.0 }

[species.oak]
procedural = "broadleaf"

[instances]
table = "t.csv"
"""
FUZZ = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
csv_text = st.one_of(
    st.binary(max_size=400),
    st.lists(
        st.lists(
            st.one_of(
                st.sampled_from(["oak", "x", "z", "species", "nan", "inf", "-1e308", "", '"']),
                st.floats(allow_nan=True).map(repr),
                st.text(max_size=6),
            ),
            max_size=6,
        ),
        max_size=8,
    ).map(lambda rows: "\n".join(",".join(r) for r in rows).encode("utf-8", "replace")),
)


def _loads_or_names(path: Path, fn) -> None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn()
    except LumifoliaError as exc:
        assert path.name in str(exc), str(exc)


@FUZZ
@given(data=csv_text)
def test_fuzz_csv_table(data):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "t.csv").write_bytes(data)
        (d / "s.toml").write_text(SCENE)
        # errors name the table (or the scene file, for a row off the terrain)
        try:
            load_scene(d / "s.toml", model_loader=model_loader)
        except LumifoliaError as exc:
            assert "t.csv" in str(exc) or "s.toml" in str(exc), str(exc)


@FUZZ
@given(
    data=st.text(alphabet=st.sampled_from(list('[]{}=".,0123456789abcdefgnirt _\n')), max_size=300)
)
def test_fuzz_scene_text(data):
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "t.csv").write_text("species,x,z\noak,1,2\n")
        # a valid scene with fuzz appended (keys, tables, values)
        (d / "s.toml").write_text(SCENE + data)
        _loads_or_names(d / "s.toml", lambda: load_scene(d / "s.toml", model_loader=model_loader))


@FUZZ
@given(cut=st.integers(min_value=0, max_value=4000), flip=st.integers(min_value=0, max_value=4000))
def test_fuzz_damaged_geotiff(cut, flip):
    import numpy as np

    from scene.gis_fixtures import write_geotiff

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        h = np.arange(900, dtype=np.float32).reshape(30, 30)
        p = write_geotiff(d / "dem.tif", h, 480000.0, 5470000.0, 5.0, "EPSG:32632")
        b = bytearray(p.read_bytes())
        if flip < len(b):
            b[flip] ^= 0xFF
        p.write_bytes(bytes(b[: max(len(b) - cut, 0)]))
        _loads_or_names(p, lambda: read_heightmap(p))
