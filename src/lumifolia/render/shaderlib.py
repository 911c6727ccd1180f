"""GLSL sources shipped in ``lumifolia/render/shaders``, with a tiny ``#include`` preprocessor.

Shaders are plain ``.glsl``/``.vert``/``.frag`` files loaded with importlib.resources.
``#include "name.glsl"`` pastes a file once per program (later includes of the same
file are dropped, so helpers can include what they need). The ``#version`` line and
``#define`` lines for compile-time options are prepended here, so one source can be
compiled in variants (e.g. ``TERRAIN``, ``SH_N``).
"""

from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

import moderngl

from lumifolia.errors import LumifoliaError

GLSL_VERSION = "#version 330 core"
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')


@lru_cache(maxsize=64)
def read_source(name: str) -> str:
    """Raw text of one shader file in the package."""
    path = resources.files("lumifolia.render") / "shaders" / name
    if not path.is_file():
        raise LumifoliaError(f"shader file missing from the package: shaders/{name}")
    return path.read_text(encoding="utf-8")


def expand(name: str, seen: set[str] | None = None) -> str:
    """Source of ``name`` with its ``#include`` lines replaced (each file at most once)."""
    seen = set() if seen is None else seen
    if name in seen:
        return ""
    seen.add(name)
    out = []
    for line in read_source(name).splitlines():
        m = _INCLUDE.match(line)
        if m:
            out.append(f"// --- begin {m.group(1)}")
            out.append(expand(m.group(1), seen))
            out.append(f"// --- end {m.group(1)}")
        else:
            out.append(line)
    return "\n".join(out)


def preprocess(
    name: str, defines: dict[str, object] | None = None, version: str = GLSL_VERSION
) -> str:
    """Complete compilable source: version line, defines, expanded body."""
    lines = [version]
    for key, value in (defines or {}).items():
        lines.append(f"#define {key} {'' if value is True else value}".rstrip())
    lines.append(expand(name))
    return "\n".join(lines) + "\n"


def build_program(
    ctx: moderngl.Context,
    vertex: str,
    fragment: str,
    defines: dict[str, object] | None = None,
    version: str = GLSL_VERSION,
) -> moderngl.Program:
    """Compile and link a program from two shader files (with the same defines)."""
    vs = preprocess(vertex, defines, version)
    fs = preprocess(fragment, defines, version)
    try:
        return ctx.program(vertex_shader=vs, fragment_shader=fs)
    except moderngl.Error as exc:  # compile errors are bugs, but say where
        raise RuntimeError(
            f"GLSL program {vertex} + {fragment} {defines or {}} failed:\n{exc}"
        ) from exc


def set_uniform(prog: moderngl.Program, name: str, value) -> None:
    """Set a uniform if the linker kept it (unused uniforms are optimised away)."""
    member = prog.get(name, None)
    if member is None:
        return
    if isinstance(value, bool):
        value = int(value)
    member.value = value


def set_uniform_bytes(prog: moderngl.Program, name: str, data: bytes) -> None:
    member = prog.get(name, None)
    if member is not None:
        member.write(data)
