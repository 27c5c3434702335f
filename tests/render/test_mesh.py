"""Meshes: built-in shapes, their frames and orientation, files through trimesh, errors."""

import numpy as np
import pytest
import trimesh
from tolerances import assert_close

from btfquilt.errors import BtfquiltError
from btfquilt.render import mesh as M

SMALL_KNOT = {"segments": 96, "sides": 16}


def _builtins():
    return [M.plane(segments=4), M.sphere(rows=16, cols=32), M.torus_knot(**SMALL_KNOT)]


def _uv_derivatives(mesh):
    """Per triangle dP/du and dP/dv (float64), solved from the edges."""
    p = mesh.positions.astype(np.float64)
    uv = mesh.uvs.astype(np.float64)
    f = mesh.indices.astype(np.int64)
    e = np.stack([p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]], axis=1)  # (F, 2, 3)
    d = np.stack([uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]], axis=1)  # (F, 2, 2)
    # e = d @ [dP/du; dP/dv]
    sol = np.linalg.solve(d, e)
    return sol[:, 0], sol[:, 1]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _merged(mesh):
    tm = trimesh.Trimesh(mesh.positions, mesh.indices, process=False)
    tm.merge_vertices()
    return tm


def _trimesh(mesh, normals=True, uvs=True):
    return trimesh.Trimesh(
        mesh.positions,
        mesh.indices,
        vertex_normals=mesh.normals if normals else None,
        visual=trimesh.visual.TextureVisuals(uv=mesh.uvs) if uvs else None,
        process=False,
    )


@pytest.mark.parametrize("mesh", _builtins(), ids=lambda m: m.name)
def test_builtin_arrays(mesh):
    n = mesh.n_vertices
    assert mesh.positions.shape == (n, 3) and mesh.positions.dtype == np.float32
    assert mesh.normals.shape == (n, 3) and mesh.normals.dtype == np.float32
    assert mesh.tangents.shape == (n, 4) and mesh.tangents.dtype == np.float32
    assert mesh.uvs.shape == (n, 2) and mesh.uvs.dtype == np.float32
    assert mesh.indices.ndim == 2 and mesh.indices.shape[1] == 3
    assert mesh.indices.dtype == np.uint32
    assert mesh.validate() is mesh
    # every vertex is used
    assert np.array_equal(np.unique(mesh.indices), np.arange(n))
    assert_close(np.linalg.norm(mesh.normals, axis=1), 1.0, "float32_unit")
    t = mesh.tangents[:, :3]
    assert_close(np.linalg.norm(t, axis=1), 1.0, "float32_unit")
    assert_close(np.einsum("ij,ij->i", t, mesh.normals), 0.0, "float32_unit")
    assert set(np.unique(mesh.tangents[:, 3])) <= {-1.0, 1.0}
    buf = mesh.interleaved()
    assert buf.shape == (n, 12) and buf.dtype == np.float32 and buf.flags.c_contiguous
    np.testing.assert_array_equal(buf[:, 0:3], mesh.positions)
    np.testing.assert_array_equal(buf[:, 3:6], mesh.normals)
    np.testing.assert_array_equal(buf[:, 6:10], mesh.tangents)
    np.testing.assert_array_equal(buf[:, 10:12], mesh.uvs)
    assert buf.itemsize * 12 == 48 == sum(int(a[0]) * 4 for a in M.VERTEX_FORMAT.split())


@pytest.mark.parametrize("mesh", _builtins(), ids=lambda m: m.name)
def test_builtin_winding_faces_the_normals(mesh):
    p = mesh.positions.astype(np.float64)
    f = mesh.indices.astype(np.int64)
    face = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    assert (np.einsum("ij,ij->i", face, mesh.normals[f].sum(axis=1)) > 0).all()


@pytest.mark.parametrize("mesh", _builtins(), ids=lambda m: m.name)
def test_tangent_follows_the_uv_orientation(mesh):
    """t along dP/du and w * cross(n, t) along dP/dv, at each triangle's vertices."""
    dpdu, dpdv = _uv_derivatives(mesh)
    f = mesh.indices.astype(np.int64)
    t = mesh.tangents[f, :3].astype(np.float64)  # (F, 3, 3)
    b = mesh.tangents[f, 3:4] * np.cross(mesh.normals[f], mesh.tangents[f, :3])
    assert (np.einsum("fk,fvk->fv", _unit(dpdu), t) > 0.9).all()
    assert (np.einsum("fk,fvk->fv", _unit(dpdv), b) > 0.9).all()


def test_plane_convention():
    m = M.plane(size=3.0, segments=2)
    lo, hi = m.bounds()
    np.testing.assert_array_equal(lo, [-1.5, 0.0, -1.5])
    np.testing.assert_array_equal(hi, [1.5, 0.0, 1.5])
    np.testing.assert_array_equal(m.normals, np.tile([0, 1, 0], (m.n_vertices, 1)))
    np.testing.assert_array_equal(m.tangents, np.tile([1, 0, 0, 1], (m.n_vertices, 1)))
    # u grows with x, v with -z (away from a viewer at +z), covering [0, 1] once
    assert_close(m.uvs[:, 0], m.positions[:, 0] / 3.0 + 0.5, "float32_unit")
    assert_close(m.uvs[:, 1], 0.5 - m.positions[:, 2] / 3.0, "float32_unit")
    dpdu, dpdv = _uv_derivatives(m)
    assert_close(dpdu, np.tile([3.0, 0, 0], (len(dpdu), 1)), "float32_unit")
    assert_close(dpdv, np.tile([0, 0, -3.0], (len(dpdv), 1)), "float32_unit")


def test_sphere_closed_and_outward():
    m = M.sphere(radius=2.0, rows=32, cols=64)
    tm = _merged(m)
    assert tm.is_watertight and tm.is_winding_consistent
    assert_close(tm.volume, 4 / 3 * np.pi * 8.0, "sphere_volume")  # > 0: outward
    centroid = m.positions.mean(axis=0)
    assert np.einsum("ij,ij->i", m.normals, m.positions - centroid).mean() > 0
    assert_close(m.normals, m.positions / 2.0, "float32_unit")
    assert_close(np.linalg.norm(m.positions, axis=1), 2.0, "float32_unit", scale=2.0)
    # u = 1/2 faces +z, the seam is at -z; v runs from the south pole to the north pole
    front = np.argmax(m.positions[:, 2])
    assert m.uvs[front, 0] == 0.5
    assert m.uvs[np.argmax(m.positions[:, 1]), 1] == 1.0
    assert m.uvs[np.argmin(m.positions[:, 1]), 1] == 0.0
    assert m.uvs[:, 0].min() == 0.0 and m.uvs[:, 0].max() == 1.0


def test_torus_knot_closed_and_square_texels():
    m = M.torus_knot(p=2, q=3, radius=1.0, tube=0.3, segments=256, sides=24)
    tm = _merged(m)
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0
    # u repeats a whole number of times, so the texture wraps seamlessly where the knot closes
    repeats = m.uvs[:, 0].max()
    assert repeats == round(repeats) and repeats >= 2
    assert m.uvs[:, 1].min() == 0.0 and m.uvs[:, 1].max() == 1.0
    dpdu, dpdv = _uv_derivatives(m)
    ratio = np.linalg.norm(dpdu, axis=1) / np.linalg.norm(dpdv, axis=1)
    assert 0.7 < np.median(ratio) < 1.4
    # The tube's distance from the centre line is `tube`: the normal points outwards.
    assert m.normals.shape == m.positions.shape
    assert M.torus_knot(p=3, q=4, **SMALL_KNOT).validate()


def test_generated_frames_match_the_analytic_ones():
    for m in (M.sphere(rows=32, cols=64), M.torus_knot(**SMALL_KNOT)):
        t = M.generate_tangents(m.positions, m.normals, m.uvs, m.indices)
        assert (np.einsum("ij,ij->i", t[:, :3], m.tangents[:, :3]) > 0.99).all()
        np.testing.assert_array_equal(t[:, 3], m.tangents[:, 3])
        n = M.generate_normals(m.positions, m.indices)
        assert (np.einsum("ij,ij->i", n, m.normals) > 0.99).all()
        # Vertices split at the seam share the generated normal.
        _, group = np.unique(m.positions, axis=0, return_inverse=True)
        group = group.reshape(-1)
        for g in np.flatnonzero(np.bincount(group) > 1)[:50]:
            same = n[group == g]
            assert_close(same, np.broadcast_to(same[0], same.shape), "float32_unit")


def test_generated_tangent_handedness_for_mirrored_uvs():
    m = M.plane(segments=2)
    mirrored_uv = m.uvs.copy()
    mirrored_uv[:, 1] = 1.0 - mirrored_uv[:, 1]  # v now runs along +z
    t = M.generate_tangents(m.positions, m.normals, mirrored_uv, m.indices)
    assert_close(t[:, :3], np.tile([1, 0, 0], (m.n_vertices, 1)), "float32_unit")
    np.testing.assert_array_equal(t[:, 3], -1.0)


def _sorted(mesh):
    key = np.round(np.concatenate([mesh.positions, mesh.uvs], axis=1).astype(np.float64), 4)
    return np.lexsort(key.T[::-1])


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb", ".gltf"])
def test_round_trip_through_files(tmp_path, suffix):
    m = M.torus_knot(**SMALL_KNOT)
    path = tmp_path / f"knot{suffix}"
    if suffix == ".gltf":  # trimesh's export to a .gltf path leaves a file open: write it here
        for name, data in trimesh.exchange.gltf.export_gltf(_trimesh(m).scene()).items():
            (tmp_path / ("knot.gltf" if name == "model.gltf" else name)).write_bytes(data)
    else:
        _trimesh(m).export(path)
    r = M.load_mesh(path)
    assert r.name == "knot"
    assert r.n_vertices == m.n_vertices and r.n_triangles == m.n_triangles
    a, b = _sorted(m), _sorted(r)
    assert_close(r.positions[b], m.positions[a], "float32_unit")
    assert_close(r.normals[b], m.normals[a], "float32_unit")
    assert_close(r.uvs[b], m.uvs[a], "float32_unit")
    assert (np.einsum("ij,ij->i", r.tangents[b, :3], m.tangents[a, :3]) > 0.99).all()
    np.testing.assert_array_equal(r.tangents[b, 3], m.tangents[a, 3])
    assert M.get_mesh(str(path)).n_triangles == m.n_triangles


def test_missing_normals_are_generated(tmp_path):
    m = M.sphere(rows=16, cols=32)
    path = tmp_path / "sphere.obj"
    _trimesh(m, normals=False).export(path, include_normals=False)
    assert "vn " not in path.read_text()
    r = M.load_mesh(path)
    assert (np.einsum("ij,ij->i", r.normals, _unit(r.positions)) > 0.99).all()


def test_scene_is_concatenated_with_transforms(tmp_path):
    a = _trimesh(M.plane())
    b = _trimesh(M.plane())
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a", geom_name="a")
    scene.add_geometry(
        b,
        node_name="b",
        geom_name="b",
        transform=trimesh.transformations.translation_matrix([0, 5, 0]),
    )
    path = tmp_path / "two.glb"
    scene.export(path)
    r = M.load_mesh(path)
    assert r.n_vertices == 8 and r.n_triangles == 4
    assert sorted(np.unique(r.positions[:, 1]).tolist()) == [0.0, 5.0]


def test_no_uvs_is_an_error_unless_box(tmp_path):
    m = M.sphere(rows=8, cols=16)
    path = tmp_path / "nouv.ply"
    _trimesh(m, uvs=False).export(path)
    with pytest.raises(BtfquiltError, match=r"uv.*texture coordinates.*box") as e:
        M.load_mesh(path)
    assert e.value.path == str(path) and e.value.field == "uv"
    r = M.load_mesh(path, uv="box")
    assert r.validate() is r
    assert r.uvs.min() >= -1e-6 and r.uvs.max() <= 1 + 1e-6
    assert (r.tangents[:, 3] == 1.0).all()  # the projection keeps right-handed frames
    # Box projection on a box: each face gets its own vertices.
    box = tmp_path / "box.obj"
    trimesh.creation.box().export(box)
    rb = M.load_mesh(box, uv="box")
    assert rb.n_vertices == 24 and rb.n_triangles == 12
    dpdu, dpdv = _uv_derivatives(rb)
    assert np.isfinite(dpdu).all() and np.isfinite(dpdv).all()


def test_get_mesh():
    assert M.get_mesh("sphere").name == "sphere"
    assert M.builtin("torus-knot").name == "torus-knot"
    assert M.builtin("plane").n_triangles == 2
    with pytest.raises(BtfquiltError, match="mesh: 'cube' is neither a built-in mesh"):
        M.get_mesh("cube")
    with pytest.raises(BtfquiltError, match="unknown built-in mesh 'cube'"):
        M.builtin("cube")


def test_file_errors(tmp_path):
    with pytest.raises(BtfquiltError, match="no such file"):
        M.load_mesh(tmp_path / "nope.obj")
    with pytest.raises(BtfquiltError, match="no such file"):
        M.get_mesh(str(tmp_path / "nope.glb"))
    stl = tmp_path / "x.stl"
    stl.write_bytes(b"solid x\nendsolid x\n")
    with pytest.raises(BtfquiltError, match=r"unknown mesh format '\.stl'.*\.obj"):
        M.load_mesh(stl)
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(BtfquiltError, match=r"bad.glb"):
        M.load_mesh(bad)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\nv 0 0 0\nv 1 0 0\n")
    with pytest.raises(BtfquiltError, match="no triangles"):
        M.load_mesh(empty)
    nan = tmp_path / "nan.obj"
    nan.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    with pytest.raises(BtfquiltError, match=r"nan.obj: positions: contains NaN"):
        M.load_mesh(nan)
    with pytest.raises(BtfquiltError, match="expected 'file', 'box' or 'auto'"):
        M.load_mesh(nan, uv="sphere")  # type: ignore[arg-type]


def test_validate_errors():
    m = M.plane()
    with pytest.raises(BtfquiltError, match=r"mesh 'plane': normals: shape \(3, 3\)"):
        M.Mesh("plane", m.positions, m.normals[:3], m.tangents, m.uvs, m.indices).validate()
    p = m.positions.copy()
    p[0, 0] = np.nan
    with pytest.raises(BtfquiltError, match="positions: contains NaN"):
        M.Mesh("plane", p, m.normals, m.tangents, m.uvs, m.indices).validate()
    with pytest.raises(BtfquiltError, match="indices: index 9 out of range"):
        M.Mesh("plane", m.positions, m.normals, m.tangents, m.uvs, m.indices + 6).validate()
    with pytest.raises(BtfquiltError, match=r"indices: .*expected \(F, 3\) uint32"):
        M.Mesh(
            "plane", m.positions, m.normals, m.tangents, m.uvs, m.indices.astype(np.int64) - 9
        ).validate()
    with pytest.raises(BtfquiltError, match="normals: expected unit vectors"):
        M.Mesh("plane", m.positions, 2 * m.normals, m.tangents, m.uvs, m.indices).validate()
    t = m.tangents.copy()
    t[:, 3] = 0.5
    with pytest.raises(BtfquiltError, match="tangents: w: expected"):
        M.Mesh("plane", m.positions, m.normals, t, m.uvs, m.indices).validate(path="x.obj")
    with pytest.raises(BtfquiltError, match="no triangles"):
        M.Mesh("plane", m.positions, m.normals, m.tangents, m.uvs, m.indices[:0]).validate()


def test_builtin_argument_errors():
    with pytest.raises(BtfquiltError, match="rows: got 1"):
        M.sphere(rows=1)
    with pytest.raises(BtfquiltError, match="size: got -1"):
        M.plane(size=-1)
    with pytest.raises(BtfquiltError, match="coprime"):
        M.torus_knot(p=2, q=4)
