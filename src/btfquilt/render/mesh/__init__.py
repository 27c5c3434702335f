"""Triangle meshes for the renderer: built-in shapes and OBJ / PLY / glTF / GLB files.

Conventions
-----------
World space is right-handed with +y up (as glTF). Every vertex carries a unit normal, a tangent
frame and texture coordinates (u, v), matching the BTF's tangent frame (``docs/architecture.md``):
the tangent ``t`` (``tangents[:, :3]``) points along increasing u (the texture's x, its columns),
the bitangent ``b = w * cross(n, t)`` (``w = tangents[:, 3]``, +1 or -1) along increasing v (the
texture's y, *up* the image), and the normal ``n`` is the texture's z. With ``w = +1`` the frame
(t, b, n) is right-handed. Since row 0 of a BTF image is its top row, v = 1 is the top of the
image: a host that uploads rows top first samples at (u, 1 - v).

Triangles wind counter-clockwise seen from the side the normals point to (OpenGL's default front
face). Texture coordinates may run past [0, 1] (the torus knot repeats its texture along its
length): sample them with a repeating wrap.
"""

from ._files import MESH_SUFFIXES, get_mesh, load_mesh
from ._frames import generate_normals, generate_tangents
from ._mesh import VERTEX_ATTRIBUTES, VERTEX_FORMAT, Mesh
from ._shapes import BUILTIN_MESHES, builtin, plane, sphere, torus_knot

__all__ = [
    "BUILTIN_MESHES",
    "MESH_SUFFIXES",
    "VERTEX_ATTRIBUTES",
    "VERTEX_FORMAT",
    "Mesh",
    "builtin",
    "generate_normals",
    "generate_tangents",
    "get_mesh",
    "load_mesh",
    "plane",
    "sphere",
    "torus_knot",
]
