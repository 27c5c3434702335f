"""The headless GL renderer: a material on a mesh, under point lights and an environment,
through ``shaders/``.

moderngl on EGL (:mod:`.context`): Mesa's llvmpipe where there is no GPU, the GPU where there is.
Textures and uniforms come from :class:`~.material.RenderMaterial`; the same files drive the
browser viewer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import moderngl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BtfquiltError
from .camera import Camera, PointLight
from .context import check_gl_error, create_context, unbind_framebuffer
from .environment import EnvironmentTable, background_map, env_defines, environment_frame
from .glsl import shader_source
from .material import MAX_LIGHTS, RenderMaterial, Texture
from .mesh import Mesh
from .reference import FILTERS, TONEMAPS

__all__ = ["OUTPUTS", "OVERLAYS", "Renderer"]

OUTPUTS = {"display": 0, "linear": 1, "st": 2, "view": 3, "light": 4, "env": 5}
OVERLAYS = {"none": 0, "quilting-map": 1, "seams": 2}
_DTYPES = {"rgba8": ("f1", 4), "rgba16f": ("f2", 4), "rgb16f": ("f2", 3), "rg16ui": ("u2", 2),
           "rgba16ui": ("u2", 4)}  # fmt: skip


def _upload(ctx: moderngl.Context, t: Texture) -> Any:
    dtype, comps = _DTYPES[t.format]
    base = np.ascontiguousarray(t.levels[0])
    tex: Any
    if t.volume:
        depth, h, w, _ = base.shape
        tex = ctx.texture3d((w, h, depth), comps, base.tobytes(), dtype=dtype)
    elif t.array:
        layers, h, w, _ = base.shape
        tex = ctx.texture_array((w, h, layers), comps, base.tobytes(), dtype=dtype)
    else:
        h, w = base.shape[:2]
        tex = ctx.texture((w, h), comps, base.tobytes(), dtype=dtype)
    if t.filter == "trilinear":
        # GL box-filters the chain from the base level as material._mip_chain does.
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    elif t.filter == "linear":
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    else:
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = t.wrap == "repeat"
    if t.volume:
        tex.repeat_z = t.wrap == "repeat"
    return tex


def _set(prog: moderngl.Program, name: str, value: Any) -> None:
    """Set a uniform the linker kept (unused ones are optimized away, and arrays cut after the
    last element used)."""
    u: Any = prog.get(name, None)
    if u is None:
        return
    if isinstance(value, np.ndarray):
        if value.ndim == 2 and value.shape[1] == u.dimension and len(value) > u.array_length:
            value = value[: u.array_length]
        u.write(np.ascontiguousarray(value, dtype=value.dtype).tobytes())
    else:
        u.value = value


class Renderer:
    """Renders one material; reuse it for many frames.

    Parameters
    ----------
    material : RenderMaterial
    size : (width, height)
    ctx : moderngl.Context, optional
        Default: a new EGL context.
    """

    def __init__(
        self,
        material: RenderMaterial,
        size: tuple[int, int] = (512, 512),
        ctx: moderngl.Context | None = None,
    ) -> None:
        w, h = size
        if w < 1 or h < 1 or w > 16384 or h > 16384:
            raise BtfquiltError(
                f"expected a size from 1x1 to 16384x16384, got {w}x{h}", field="size"
            )
        self.ctx = ctx or create_context()
        self.material = material
        self.size = (w, h)
        defines = {**material.defines, **env_defines(material.defines)}
        try:
            self.program = self.ctx.program(
                vertex_shader=shader_source("btf.vert", defines),
                fragment_shader=shader_source("btf.frag", defines),
            )
        except moderngl.Error as e:
            raise BtfquiltError(f"the BTF shaders did not compile or link: {e}") from e
        self.textures = {}
        for unit, (name, t) in enumerate(material.textures.items()):
            tex = _upload(self.ctx, t)
            tex.use(location=unit)
            self.textures[name] = (tex, unit)
            _set(self.program, name, unit)
        for name, value in material.uniforms.items():
            _set(self.program, name, value)
        self._env_unit = len(self.textures)
        self.environment: EnvironmentTable | None = None
        self._env_texture: Any = None
        self._background: tuple[Any, Any, Any] | None = None  # program, vao, map texture
        self._env_rotation = 0.0
        self.set_environment(None)
        self._fbos: dict[str, moderngl.Framebuffer] = {}
        self._vaos: dict[int, tuple[Mesh, moderngl.VertexArray]] = {}
        check_gl_error(self.ctx, "setting up the renderer")

    # -- resources -----------------------------------------------------------------------
    def _fbo(self, kind: str) -> moderngl.Framebuffer:
        if kind not in self._fbos:
            dtype = "f1" if kind == "display" else "f4"
            color = self.ctx.renderbuffer(self.size, 4, dtype=dtype)
            depth = self.ctx.depth_renderbuffer(self.size)
            self._fbos[kind] = self.ctx.framebuffer([color], depth)
        return self._fbos[kind]

    def _vao(self, mesh: Mesh) -> moderngl.VertexArray:
        key = id(mesh)
        if key not in self._vaos:
            vbo = self.ctx.buffer(mesh.interleaved().tobytes())
            ibo = self.ctx.buffer(np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes())
            names = ("a_position", "a_normal", "a_tangent", "a_uv")
            kept = [n for n in names if n in self.program]
            fmt = " ".join(
                f if n in kept else f"{f[0]}x4"
                for f, n in zip(("3f", "3f", "4f", "2f"), names, strict=True)
            )
            vao = self.ctx.vertex_array(self.program, [(vbo, fmt, *kept)], ibo)
            self._vaos[key] = (mesh, vao)  # keep the mesh alive: ids are reused
        return self._vaos[key][1]

    def set_environment(self, table: EnvironmentTable | None, rotation_deg: float = 0.0) -> None:
        """Light the following frames by ``table`` (built for this material) turned by
        ``rotation_deg`` about +y, besides the point lights; None: the point lights alone."""
        if not np.isfinite(rotation_deg):
            raise BtfquiltError(f"expected degrees, got {rotation_deg!r}", field="--env-rotation")
        if table is not self.environment or self._env_texture is None:
            if self._env_texture is not None:
                self._env_texture.release()
            volume = np.zeros((1, 1, 1, 4), np.uint8) if table is None else table.texture.levels[0]
            tex = _upload(self.ctx, Texture([volume], "rgba8", False, "linear", volume=True))
            self._env_texture, self.environment = tex, table
            _set(self.program, "u_env", self._env_unit)
            if table is not None:
                for name, value in table.uniforms.items():
                    _set(self.program, name, value)
        _set(self.program, "u_env_on", int(table is not None))
        _set(self.program, "u_env_frame", environment_frame(rotation_deg).T.copy())
        self._env_rotation = float(rotation_deg)

    def _draw_background(self, vp: NDArray[Any], exposure: float, tonemap: int) -> None:
        """The environment behind the object (``background.frag``), at its rotation."""
        assert self.environment is not None
        if self._background is None or self._background[2][1] is not self.environment:
            if self._background is not None:
                self._background[2][0].release()
            else:
                prog = self.ctx.program(
                    vertex_shader=shader_source("background.vert"),
                    fragment_shader=shader_source("background.frag"),
                )
                self._background = (prog, self.ctx.vertex_array(prog, []), (None, None))
            img = background_map(self.environment.environment, self.environment.intensity)
            h, w = img.shape[:2]
            tex = self.ctx.texture((w, h), 4, img.tobytes(), dtype="f2")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x, tex.repeat_y = True, False
            self._background = (self._background[0], self._background[1], (tex, self.environment))
        prog, vao, (tex, _) = self._background
        tex.use(location=self._env_unit + 1)
        _set(prog, "u_env_map", self._env_unit + 1)
        _set(prog, "u_inv_view_proj", np.linalg.inv(vp).T.astype(np.float32))
        _set(prog, "u_env_frame", environment_frame(self._env_rotation).T.copy())
        _set(prog, "u_exposure", exposure)
        _set(prog, "u_tonemap", tonemap)
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        if self._env_texture is not None:
            self._env_texture.release()
        if self._background is not None:
            prog, vao, (tex, _) = self._background
            for obj in (tex, vao, prog):
                obj.release()
        for tex, _ in self.textures.values():
            tex.release()
        for _, vao in self._vaos.values():
            vao.release()
        unbind_framebuffer(self.ctx)  # moderngl would rebind a released one later
        for fbo in self._fbos.values():
            fbo.release()
        self.program.release()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    # -- drawing -------------------------------------------------------------------------
    def draw(
        self,
        mesh: Mesh,
        camera: Camera,
        lights: Sequence[PointLight],
        *,
        exposure: float = 1.0,
        tonemap: str = "aces",
        filter: str = "full",
        overlay: str = "none",
        output: str = "display",
        uv_scale: float | tuple[float, float] = 1.0,
        model: ArrayLike | None = None,
        background: tuple[float, float, float] | str = (0.06, 0.06, 0.07),
    ) -> moderngl.Framebuffer:
        """Draw one frame into the renderer's framebuffer (not read back; see :meth:`render`).
        ``background``: an RGB colour, or ``"environment"`` (the environment set, behind)."""
        for name, value, table in (
            ("filter", filter, FILTERS),
            ("tonemap", tonemap, TONEMAPS),
            ("overlay", overlay, OVERLAYS),
            ("output", output, OUTPUTS),
        ):
            if value not in table:
                raise BtfquiltError(f"expected one of {sorted(table)}, got {value!r}", field=name)
        least = 0 if self.environment is not None else 1
        if not least <= len(lights) <= MAX_LIGHTS:
            raise BtfquiltError(
                f"expected {least} to {MAX_LIGHTS} point lights, got {len(lights)}", field="light"
            )
        w, h = self.size
        m = np.eye(4) if model is None else np.asarray(model, dtype=np.float64)
        vp = camera.projection_matrix(w / h) @ camera.view_matrix()
        p = self.program
        _set(p, "u_model", m.T.astype(np.float32))
        _set(p, "u_view_proj", vp.T.astype(np.float32))
        normal = np.linalg.inv(m[:3, :3]).astype(np.float32)  # transpose(inverse) column-major
        _set(p, "u_normal_matrix", normal)
        _set(p, "u_camera", tuple(float(x) for x in camera.eye))
        pos = np.zeros((MAX_LIGHTS, 3), np.float32)
        col = np.zeros((MAX_LIGHTS, 3), np.float32)
        for i, light in enumerate(lights):
            pos[i] = light.position
            col[i] = np.asarray(light.color, np.float32) * light.intensity
        _set(p, "u_light_pos", pos)
        _set(p, "u_light_color", col)
        _set(p, "u_light_count", len(lights))
        scale = np.broadcast_to(np.asarray(uv_scale, dtype=np.float64), (2,))
        if not (np.all(scale > 0) and np.all(scale <= 1e6)):  # NaN fails too
            raise BtfquiltError(f"expected > 0 and <= 1e6, got {uv_scale!r}", field="uv_scale")
        if not 0 < exposure <= 1e12:
            raise BtfquiltError(f"expected > 0 and <= 1e12, got {exposure!r}", field="exposure")
        _set(p, "u_uv_scale", (float(scale[0]), float(scale[1])))
        _set(p, "u_exposure", float(exposure))
        _set(p, "u_tonemap", TONEMAPS[tonemap])
        _set(p, "u_filter", FILTERS[filter])
        _set(p, "u_overlay", OVERLAYS[overlay])
        _set(p, "u_output", OUTPUTS[output])
        for tex, unit in self.textures.values():
            tex.use(location=unit)
        self._env_texture.use(location=self._env_unit)
        fbo = self._fbo("display" if output == "display" else "float")
        fbo.use()
        if output == "display" and background == "environment":
            if self.environment is None:
                raise BtfquiltError("the background shows the environment: give one", field="--env")
            fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
            self._draw_background(vp, float(exposure), TONEMAPS[tonemap])
        elif output == "display":
            red, green, blue = (float(x) for x in background)
            fbo.clear(red, green, blue, 1.0, depth=1.0)
        else:  # data: zero where nothing is drawn
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        # Back faces culled: the BTF is defined for views above the surface (and a closed
        # mesh's far side would only cost fragments).
        self.ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self._vao(mesh).render(moderngl.TRIANGLES)
        check_gl_error(self.ctx, "drawing")
        return fbo

    def render(
        self, mesh: Mesh, camera: Camera, lights: Sequence[PointLight], **kw: Any
    ) -> NDArray[Any]:
        """One frame, read back: (H, W, 3) uint8 sRGB for ``output='display'``, else (H, W, 4)
        float32 (alpha 0 where nothing was drawn). Row 0 is the top of the image."""
        fbo = self.draw(mesh, camera, lights, **kw)
        w, h = self.size
        if kw.get("output", "display") == "display":
            img = np.frombuffer(fbo.read(components=3), np.uint8).reshape(h, w, 3)
            return np.ascontiguousarray(img[::-1])
        data = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)
        return np.ascontiguousarray(data[::-1])

    def finish(self) -> None:
        """Wait for the GL to finish (benchmarks time the frame inside this)."""
        self.ctx.finish()
