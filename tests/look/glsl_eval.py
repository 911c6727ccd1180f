"""Evaluate a GLSL expression per texel on the GPU: the GLSL = numpy checks of tests/look.

Inputs are (N, 4) float32 arrays uploaded as RGBA32F textures ``u_in0``, ``u_in1`` … of one
row; the expression (a ``vec4``) may read ``in0`` … and is written to an RGBA32F target, read
back as (N, 4) float32. The snippet files are expanded with the renderer's own ``#include``
preprocessor, so the test compiles exactly the text the forward pass would include.
"""

from __future__ import annotations

import moderngl
import numpy as np

from lumifolia.render.context import park
from lumifolia.render.shaderlib import GLSL_VERSION, expand

_VERT = """
const vec2 P[3] = vec2[3](vec2(-1.0, -1.0), vec2(3.0, -1.0), vec2(-1.0, 3.0));
void main() { gl_Position = vec4(P[gl_VertexID], 0.0, 1.0); }
"""


def evaluate(
    ctx: moderngl.Context,
    includes: list[str],
    expression: str,
    inputs: list[np.ndarray],
    defines: dict[str, object] | None = None,
    uniforms: dict[str, object] | None = None,
    textures: dict[str, moderngl.Texture] | None = None,
    prelude: str = "",
) -> np.ndarray:
    n = int(inputs[0].shape[0])
    head = [GLSL_VERSION] + [f"#define {k} {v}" for k, v in (defines or {}).items()]
    seen: set[str] = set()
    body = "\n".join(expand(name, seen) for name in includes)
    decl = "\n".join(f"uniform sampler2D u_in{i};" for i in range(len(inputs)))
    reads = "\n".join(
        f"    vec4 in{i} = texelFetch(u_in{i}, ivec2(gl_FragCoord.xy), 0);"
        for i in range(len(inputs))
    )
    frag = (
        "\n".join(head)
        + "\n"
        + body
        + f"\n{decl}\n{prelude}\nout vec4 f_out;\nvoid main() {{\n{reads}\n"
        + f"    f_out = {expression};\n}}\n"
    )
    prog = ctx.program(vertex_shader="\n".join(head) + _VERT, fragment_shader=frag)
    texs = []
    for i, a in enumerate(inputs):
        a = np.ascontiguousarray(a, np.float32).reshape(n, 4)
        t = ctx.texture((n, 1), 4, a.tobytes(), dtype="f4")
        t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        t.use(i)
        prog[f"u_in{i}"].value = i
        texs.append(t)
    unit = len(inputs)
    for name, tex in (textures or {}).items():
        tex.use(unit)
        if name in prog:
            prog[name].value = unit
        unit += 1
    for name, value in (uniforms or {}).items():
        if name in prog:
            prog[name].value = value
    out = ctx.texture((n, 1), 4, dtype="f4")
    fbo = ctx.framebuffer(color_attachments=[out])
    fbo.use()
    fbo.viewport = (0, 0, n, 1)
    ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
    vao = ctx.vertex_array(prog, [])
    vao.render(moderngl.TRIANGLES, vertices=3)
    res = np.frombuffer(out.read(), np.float32).reshape(n, 4).copy()
    park(ctx)  # never release the bound framebuffer (render/context.py)
    for obj in (vao, fbo, out, *texs, prog):
        obj.release()
    return res
