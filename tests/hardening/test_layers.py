"""Layering (issue 12 item 8): low-level modules import nothing above them, and optional
dependencies go through lumifolia.optional.require."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import lumifolia
from lumifolia import equirect, optional
from lumifolia.sky import mapping

SRC = Path(lumifolia.__file__).parent

# module → the only lumifolia modules it may import
LOW_LEVEL = {
    "errors": set(),
    "limits": {"lumifolia.errors"},
    "cache": {"lumifolia.errors"},
    "equirect": set(),
    "optional": {"lumifolia.errors"},
    "sh": {"lumifolia.equirect"},
}


def _lumifolia_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("lumifolia"):
            if node.module == "lumifolia":
                found |= {f"lumifolia.{a.name}" for a in node.names}
            else:
                found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("lumifolia")}
    return found


@pytest.mark.parametrize("name", sorted(LOW_LEVEL))
def test_low_level_modules_import_nothing_above_them(name):
    # the package itself and the module's own name (``python -m`` entry points) are not above
    found = _lumifolia_imports(SRC / f"{name}.py") - {"lumifolia", f"lumifolia.{name}"}
    assert found <= LOW_LEVEL[name]


def test_importing_sh_does_not_load_the_sky_package():
    code = (
        "import json, sys, lumifolia.sh; "
        "print(json.dumps(sorted(m for m in sys.modules if 'lumifolia' in m)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = json.loads(out.stdout)
    assert "lumifolia.sky" not in loaded and "lumifolia.equirect" in loaded


def test_sky_mapping_is_the_same_functions():
    for name in mapping.__all__:
        assert getattr(mapping, name) is getattr(equirect, name)
    # the mapping itself: image centre looks north (-z), u = 0.75 east (+x), top row zenith
    d = equirect.uv_to_direction([0.5, 0.75, 0.3], [0.5, 0.5, 0.0])
    assert d[0] == pytest.approx([0, 0, -1], abs=1e-12)
    assert d[1] == pytest.approx([1, 0, 0], abs=1e-12)
    assert d[2] == pytest.approx([0, 1, 0], abs=1e-12)
    assert equirect.pixel_solid_angles(64, 32).sum() * 64 == pytest.approx(4 * 3.141592653589793)


def test_require_names_the_package_the_purpose_and_the_extra():
    assert optional.require("json", "none", "testing") is __import__("json")
    with pytest.raises(optional.MissingDependency) as e:
        optional.require("lumifolia_no_such_pkg.sub", "ray", "distributed baking")
    msg = str(e.value)
    assert "distributed baking" in msg and "'lumifolia_no_such_pkg'" in msg
    assert "pip install 'lumifolia[ray]'" in msg
    assert optional.available("json") and not optional.available("lumifolia_no_such_pkg")


def test_require_lets_a_broken_installed_package_fail_loudly(tmp_path, monkeypatch):
    pkg = tmp_path / "brokenpkg_h16"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("import brokenpkg_h16_missing_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ModuleNotFoundError, match="brokenpkg_h16_missing_dependency"):
        optional.require("brokenpkg_h16", "x", "y")


def test_building_the_cli_loads_no_renderer_kernels_or_path_tracer():
    """`lumifolia --help` builds every area's parser: it must not import the renderer (moderngl),
    the Numba kernels or Mitsuba's Dr.Jit (packages export lazily, lumifolia.lazy_exports)."""
    code = (
        "import sys, json; from lumifolia.cli import build_parser; build_parser(); "
        "print(json.dumps(sorted(m for m in ('moderngl', 'numba', 'drjit', 'mitsuba', 'embreex') "
        "if m in sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []


def test_lazy_package_exports_are_the_modules_objects():
    import lumifolia.bake
    import lumifolia.reference
    import lumifolia.render
    import lumifolia.transfer
    from lumifolia.bake.run import bake
    from lumifolia.reference.pathtrace import render_reference
    from lumifolia.render.frame import FrameRenderer
    from lumifolia.render.tonemap import tonemap
    from lumifolia.transfer.compute import run_transfer

    assert lumifolia.bake.bake is bake
    assert lumifolia.reference.render_reference is render_reference
    assert lumifolia.render.FrameRenderer is FrameRenderer
    assert callable(lumifolia.render.tonemap) and lumifolia.render.tonemap is tonemap
    assert lumifolia.transfer.run_transfer is run_transfer
    assert "RenderSettings" in dir(lumifolia.render)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        lumifolia.render.nonexistent  # noqa: B018
