"""The interactive browser viewer: a local web server, a WebGL2 page and a static export.

The page (``static/``, plain ES modules, no third-party code) renders a material with the same
GLSL files as the headless renderer (``render/shaders``), from a *render package*
(:mod:`.package`): the textures, uniforms and ``#define`` values of a
:class:`~btfquilt.render.material.RenderMaterial`, written as JSON plus one raw binary file per
texture, and the meshes' vertex and index buffers. :mod:`.site` lays out the files the page
needs, :mod:`.server` serves them on 127.0.0.1 (``btfquilt view``), :mod:`.export` writes them
as a folder for any static web server (``btfquilt export --html``). See ``docs/viewer.md``.
"""
