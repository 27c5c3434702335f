"""The GLSL library against its Python mirror, function by function, on a float framebuffer.

A probe fragment shader evaluates one library function per column (the input from a texture)
and writes up to four outputs per row; every library function is called, so this is also the
compile test of the library.
"""

from __future__ import annotations

import moderngl
import numpy as np
import pytest
from tolerances import assert_close

from btfquilt.compress.basis import Basis
from btfquilt.directions import hemisphere_to_square
from btfquilt.render import reference
from btfquilt.render.context import unbind_framebuffer
from btfquilt.render.environment import env_defines
from btfquilt.render.glsl import shader_names, shader_source

PROBE = """
#include "views.glsl"
#include "basis.glsl"
#include "decode.glsl"
#include "tonemap.glsl"
uniform sampler2D u_input;
uniform int u_probe;
out vec4 frag_color;
void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 x = texelFetch(u_input, ivec2(p.x, 0), 0);
    if (u_probe == 0) {
        float y[BASIS_COUNT];
        basis_eval(x.xyz, y);
        ivec4 k = min(4 * p.y + ivec4(0, 1, 2, 3), BASIS_COUNT - 1);
        frag_color = vec4(y[k.x], y[k.y], y[k.z], y[k.w]);
    } else if (u_probe == 1) {
        frag_color = vec4(hemisphere_to_square(x.xyz), 0.0, 0.0);
    } else if (u_probe == 2) {
        ivec3 i;
        vec3 w;
        view_weights(x.xyz, i, w);
        frag_color = p.y == 0 ? vec4(vec3(i), 0.0) : vec4(w, 0.0);
    } else if (u_probe == 3) {
        frag_color = vec4(srgb_to_linear(x.xyz), 0.0);
    } else {
        frag_color = vec4(tonemap(x.xyz), 0.0);
    }
}
"""

QUAD = """
in vec2 a_pos;
void main() { gl_Position = vec4(a_pos, 0.0, 1.0); }
"""


class Probe:
    def __init__(self, ctx, defines, setup=None):
        self.ctx = ctx
        self.prog = ctx.program(
            vertex_shader=shader_source("", text=QUAD),
            fragment_shader=shader_source("", {**defines, **env_defines(defines)}, text=PROBE),
        )
        quad = np.array([-1, -1, 1, -1, -1, 1, 1, 1], np.float32)
        self.vao = ctx.vertex_array(self.prog, [(ctx.buffer(quad.tobytes()), "2f", "a_pos")])
        self.setup = setup

    def __call__(self, probe: int, x: np.ndarray, rows: int = 1, **uniforms) -> np.ndarray:
        n = len(x)
        data = np.zeros((1, n, 4), np.float32)
        data[0, :, : x.shape[1]] = x
        tex = self.ctx.texture((n, 1), 4, data.tobytes(), dtype="f4")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.use(location=15)
        self.prog["u_input"] = 15
        self.prog["u_probe"] = probe
        for k, v in uniforms.items():
            if k in self.prog:
                self.prog[k].value = v
        if self.setup:
            self.setup(self.prog)
        fbo = self.ctx.framebuffer([self.ctx.renderbuffer((n, rows), 4, dtype="f4")])
        fbo.use()
        fbo.clear()
        self.vao.render(mode=self.ctx.TRIANGLE_STRIP)
        out = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(rows, n, 4)
        unbind_framebuffer(self.ctx)  # before releasing the bound framebuffer
        fbo.release()
        tex.release()
        return out


def _dirs(rng, n=257, upper=True):
    d = rng.normal(size=(n, 3))
    if upper:
        d[:, 2] = np.abs(d[:, 2])
    d = np.vstack([d, [[0, 0, 1], [1, 0, 0], [0, 1, 1e-3], [0.3, -0.2, 1]]])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_every_shader_file_compiles_into_the_probe_or_the_program(gl_ctx, materials):
    names = set(shader_names())
    assert {"basis.glsl", "views.glsl", "decode.glsl", "tonemap.glsl", "btf.frag"} <= names
    for mat in materials.values():
        Probe(gl_ctx, {**mat.defines, "LIGHT_ORDER": 3, "BASIS_HSH": 0, "DECODE_PCA": 0})


@pytest.mark.parametrize("kind", ["sh", "hsh"])
@pytest.mark.parametrize("order", [1, 2, 4, 6, 8])
def test_basis_matches_python(gl_ctx, materials, rng, kind, order):
    mat = materials["paper"]
    defines = {**mat.defines, "LIGHT_ORDER": order, "BASIS_HSH": int(kind == "hsh")}
    d = _dirs(rng, upper=kind == "hsh")
    k = order * order
    out = Probe(gl_ctx, defines)(0, d, rows=-(-k // 4))  # (rows, n, 4)
    gl = out.transpose(1, 0, 2).reshape(len(d), -1)[:, :k]
    py = Basis(kind, order)(d)
    scale = np.abs(py).max()
    assert_close(gl, py, "glsl_basis", scale=scale)


def test_hemisphere_to_square_matches_python(gl_ctx, materials, rng):
    d = _dirs(rng)
    out = Probe(gl_ctx, materials["paper"].defines)(1, d)[0, :, :2]
    assert_close(out, hemisphere_to_square(d), "glsl")


def test_view_weights_match_the_reference(gl_ctx, materials, rng):
    mat = materials["balanced"]

    def setup(prog):
        tex = gl_ctx.texture(
            (128, 128), 4, mat.textures["u_view_faces"].levels[0].tobytes(), dtype="u2"
        )
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.use(location=14)
        prog["u_view_faces"] = 14
        prog["u_view_dirs"].write(mat.uniforms["u_view_dirs"].tobytes())

    d = _dirs(rng)
    out = Probe(gl_ctx, mat.defines, setup)(2, d, rows=2)
    idx, w = reference.view_weights(mat, d)
    gl_idx, gl_w = out[0, :, :3].round().astype(int), out[1, :, :3]
    # Where a weight is 0 the index does not matter.
    np.testing.assert_array_equal(np.where(w > 1e-6, gl_idx, 0), np.where(w > 1e-6, idx, 0))
    assert_close(gl_w, w, "glsl")
    assert_close(gl_w.sum(axis=1), 1.0, "glsl")


def test_transfer_and_tonemap_match_the_reference(gl_ctx, materials, rng):
    x = np.vstack([rng.random((200, 3)) * 1.2, [[0, 0.04045, 0.0031308]]]).astype(np.float32)
    probe = Probe(gl_ctx, materials["balanced"].defines)
    lin = probe(3, x)[0, :, :3]
    assert_close(lin, reference._decode_transfer(materials["balanced"], x), "float32")
    for i, name in enumerate(reference.TONEMAPS):
        out = probe(4, x * 3, u_exposure=0.7, u_tonemap=i)[0, :, :3]
        assert_close(out, reference.display(x * 3, 0.7, name), "glsl_display")
