"""Load this area's .glsl files (importlib.resources), resolve #include, inject #defines."""

from __future__ import annotations

import re
from functools import cache
from importlib import resources

import moderngl

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.M)


@cache
def _raw(name: str) -> str:
    """A file of this area, or with the prefix ``render:`` one of the renderer's shaders
    (e.g. its PRT evaluation), whose own includes then resolve among the renderer's files."""
    if name.startswith("render:"):
        base = name[len("render:") :]
        text = (resources.files("lumifolia.render") / "shaders" / base).read_text(encoding="utf-8")
        return _INCLUDE.sub(lambda m: f'#include "render:{m.group(1)}"', text)
    return (resources.files("lumifolia.lod") / "shaders" / name).read_text(encoding="utf-8")


def source(name: str, defines: tuple[str, ...] = ()) -> str:
    """Shader text with includes expanded (each file once) and ``#define``s after #version."""
    seen: set[str] = set()

    def expand(text: str) -> str:
        def sub(m: re.Match) -> str:
            inc = m.group(1)
            if inc in seen:
                return ""
            seen.add(inc)
            return expand(_raw(inc))

        return _INCLUDE.sub(sub, text)

    text = expand(_raw(name))
    head, _, rest = text.partition("\n")
    assert head.startswith("#version"), f"{name}: first line must be #version"
    return head + "\n" + "".join(f"#define {d}\n" for d in defines) + rest


def program(
    ctx: moderngl.Context, vert: str, frag: str, defines: tuple[str, ...] = ()
) -> moderngl.Program:
    return ctx.program(vertex_shader=source(vert, defines), fragment_shader=source(frag, defines))
