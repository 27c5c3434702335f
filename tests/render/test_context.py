"""The headless GL context (EGL): creation, what it reports, a render read back, errors."""

import moderngl
import numpy as np
import pytest

from btfquilt.errors import BtfquiltError
from btfquilt.render import context as C

VERTEX = """
#version 330
in vec2 a_position;
void main() { gl_Position = vec4(a_position, 0.0, 1.0); }
"""
FRAGMENT = """
#version 330
uniform vec4 u_color;
out vec4 frag_color;
void main() { frag_color = u_color; }
"""


def test_create_context():
    ctx = C.create_context(require=330)
    try:
        assert ctx.version_code >= 330
        C.check_gl_error(ctx, "creating the context")
    finally:
        ctx.release()


def test_shared_context_is_kept(gl_ctx):
    assert C.shared_context() is gl_ctx


def test_gl_info(gl_ctx):
    info = C.gl_info(gl_ctx)
    for key in ("vendor", "renderer", "version"):
        assert isinstance(info[key], str) and info[key]
    assert info["version_code"] >= 330
    assert info["max_texture_size"] >= 1024
    assert info["max_array_layers"] >= 256
    assert info["max_uniform_block_size"] >= 16384
    assert info["max_samples"] >= 0


@pytest.mark.parametrize("dtype", ["f4", "f1"])
def test_renders_a_known_colour(gl_ctx, dtype):
    ctx = gl_ctx
    color = (0.25, 0.5, 0.75, 1.0)
    prog = ctx.program(vertex_shader=VERTEX, fragment_shader=FRAGMENT)
    # one triangle that covers the viewport
    vbo = ctx.buffer(np.array([[-1, -1], [3, -1], [-1, 3]], dtype="f4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "2f", "a_position")])
    tex = ctx.texture((8, 6), 4, dtype=dtype)
    fbo = ctx.framebuffer(color_attachments=[tex])
    try:
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0)
        prog["u_color"].value = color
        vao.render(moderngl.TRIANGLES)
        C.check_gl_error(ctx, "rendering")
        if dtype == "f4":
            img = np.frombuffer(fbo.read(components=4, dtype="f4"), "f4").reshape(6, 8, 4)
            np.testing.assert_array_equal(img, np.broadcast_to(color, img.shape))
        else:
            img = np.frombuffer(fbo.read(components=4), np.uint8).reshape(6, 8, 4)
            expected = np.round(np.array(color) * 255)
            assert np.abs(img.astype(int) - expected).max() <= 1
    finally:
        C.unbind_framebuffer(ctx)
        for obj in (fbo, tex, vao, vbo, prog):
            obj.release()
    C.check_gl_error(ctx, "releasing")
    other = ctx.framebuffer(color_attachments=[ctx.texture((2, 2), 4)])
    C.check_gl_error(ctx, "a new framebuffer after releasing the one in use")
    C.unbind_framebuffer(ctx)
    other.color_attachments[0].release()
    other.release()


def test_check_gl_error(gl_ctx):
    C.check_gl_error(gl_ctx, "nothing")
    gl_ctx.enable_direct(0xDEAD)  # glEnable of an invalid enum
    with pytest.raises(BtfquiltError, match=r"^OpenGL: enabling a bogus cap: GL_INVALID_ENUM$"):
        C.check_gl_error(gl_ctx, "enabling a bogus cap")
    C.check_gl_error(gl_ctx, "after the flag was read")  # reading clears it


def test_create_context_failure_explains(monkeypatch):
    def fail(**kwargs):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_context", fail)
    with pytest.raises(BtfquiltError, match=r"OpenGL 4.6.*eglGetDisplay failed.*libegl1") as e:
        C.create_context(require=460)
    assert e.value.field == "OpenGL"
