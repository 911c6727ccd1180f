"""A short property-based fuzz of the plant loaders: whatever the bytes, the answer is a
model or a LumifoliaError naming the file — never another exception (issue 16)."""

from __future__ import annotations

import json
import warnings

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lumifolia.errors import LumifoliaError
from lumifolia.plants import load_plant

from .gltf_build import QUAD_IDX, QUAD_POS, QUAD_UV, GltfBuilder, half_alpha_rgba

FUZZ = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _load_or_clean_error(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            m = load_plant(path, normal_maps=False)
        except LumifoliaError as exc:
            assert str(path) in str(exc) or path.name in str(exc), str(exc)
            return None
    assert m.n_triangles > 0
    return m


def _base_doc():
    b = GltfBuilder()
    tex = b.image(half_alpha_rgba(), embed="data")
    mi = b.material(
        name="Leaf", alphaMode="MASK", pbrMetallicRoughness={"baseColorTexture": {"index": tex}}
    )
    b.mesh(QUAD_POS, QUAD_IDX, uv0=QUAD_UV, material=mi)
    return b


JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 1 << 33),
    st.floats(allow_nan=True),
    st.text(max_size=6),
    st.lists(st.integers(-2, 5), max_size=4),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@FUZZ
@given(data=st.data())
def test_fuzz_gltf_fields(tmp_path_factory, data):
    b = _base_doc()
    doc = b._finish(
        uri="data:application/octet-stream;base64,"
        + __import__("base64").b64encode(bytes(b.blob)).decode()
    )
    # replace one field somewhere in the document with junk
    paths = []

    def walk(o, at):
        if isinstance(o, dict):
            for k, v in o.items():
                paths.append(at + [k])
                walk(v, at + [k])
        elif isinstance(o, list):
            for i, v in enumerate(o):
                paths.append(at + [i])
                walk(v, at + [i])

    walk(doc, [])
    at = data.draw(st.sampled_from(paths))
    o = doc
    for k in at[:-1]:
        o = o[k]
    o[at[-1]] = data.draw(JUNK)
    p = tmp_path_factory.mktemp("f") / "fuzz.gltf"
    p.write_text(json.dumps(doc))
    _load_or_clean_error(p)


OBJ = (
    "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "vn 0 0 1\nusemtl Leaves\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
)


@FUZZ
@given(cut=st.integers(0, len(OBJ)), junk=st.text(max_size=12), at=st.integers(0, len(OBJ)))
def test_fuzz_obj_bytes(tmp_path_factory, cut, junk, at):
    d = tmp_path_factory.mktemp("o")
    (d / "m.mtl").write_text("newmtl Leaves\nKd 0.1 0.3 0.1\n")
    text = OBJ[:at] + junk + OBJ[at:]
    p = d / "fuzz.obj"
    p.write_text(text[: cut + len(junk)])
    _load_or_clean_error(p)
