"""USD meshes as terrain: a ``UsdGeom.Mesh`` from a .usd/.usda/.usdc/.usdz stage.

This is how Isaac Sim and Omniverse users hold their terrain. The mesh is chosen by prim
path (default: the first Mesh in the stage's traversal order), its local-to-world
transform is applied, then the stage's units and up axis: points are scaled by
``metersPerUnit`` (USD's fallback, when the stage does not author it, is 0.01: a stage
in centimetres) and a Y-up stage is turned Z-up by +90° about x, (x, y, z) -> (x, -z, y).
The polygons are fanned into triangles and sampled by the same Warp ray casts as the
``mesh`` source (:func:`~warp_rover.terrain.sources.mesh.sample_mesh`).

A ``friction`` primvar (float, any interpolation: constant, uniform, vertex, varying,
faceVarying; indexed or not), when the mesh has one, gives μ at every grid node from the
top-most triangle (:mod:`~warp_rover.terrain.sources.raster`); the scene's
``[[friction]]`` patches are then painted over it (later entries win), and the scene's
``default_mu`` is not used.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SceneError
from .mesh import fill_misses, sample_mesh
from .raster import sample_corner_values

__all__ = ["EXTENSIONS", "MU_RANGE", "read_usd_mesh", "usd_heightfield"]

#: File suffixes the ``usd`` source reads.
EXTENSIONS = (".usd", ".usda", ".usdc", ".usdz")
#: Valid friction coefficients, as for ``default_mu`` and ``[[friction]]`` patches.
MU_RANGE = (0.0, 3.0)


def _err(where: str, key: str, expected: str, got=None) -> SceneError:
    return SceneError(where, key, expected, got)


def _open(path: Path, where: str, key: str):
    from pxr import Tf, Usd

    if not path.is_file():
        raise _err(where, f"{key}.path", "an existing USD file", str(path))
    if path.suffix.lower() not in EXTENSIONS:
        raise _err(
            where, f"{key}.path", "a USD file ending in .usd, .usda, .usdc or .usdz", str(path)
        )
    try:
        stage = Usd.Stage.Open(str(path), Usd.Stage.LoadAll)
    except Tf.ErrorException as exc:
        msg = " ".join(str(exc).split())[:300]
        raise _err(where, f"{key}.path", f"a readable USD stage in {path}", msg) from None
    if stage is None:
        raise _err(where, f"{key}.path", f"a readable USD stage in {path}")
    return stage


def _mesh_prim(stage, path: Path, prim_path: str | None, where: str, key: str):
    from pxr import Sdf, Usd, UsdGeom

    meshes = [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.IsA(UsdGeom.Mesh)]
    listed = ", ".join(str(p.GetPath()) for p in meshes[:8]) or "none"
    if prim_path is None:
        if not meshes:
            raise _err(where, f"{key}.path", f"a UsdGeom.Mesh in {path}", "no Mesh prim")
        return meshes[0]
    if not Sdf.Path.IsValidPathString(prim_path) or not Sdf.Path(prim_path).IsAbsolutePath():
        raise _err(where, f"{key}.prim", "an absolute prim path like /World/Terrain", prim_path)
    prim = stage.GetPrimAtPath(prim_path)
    if not prim or not prim.IsValid():
        raise _err(
            where, f"{key}.prim", f"the path of a prim in {path} (meshes: {listed})", prim_path
        )
    if not prim.IsA(UsdGeom.Mesh):
        raise _err(
            where,
            f"{key}.prim",
            f"a UsdGeom.Mesh prim in {path} (meshes: {listed})",
            f"{prim_path} is a {prim.GetTypeName() or 'typeless prim'}",
        )
    return prim


def _attr(attr, time):
    v = attr.Get(time)
    if v is None:
        samples = attr.GetTimeSamples()
        if samples:
            v = attr.Get(samples[0])
    return v


def read_usd_mesh(
    path: str | Path, *, prim: str | None = None, scene_file: str = "", key: str = "terrain.usd"
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, str]:
    """Read a terrain mesh from a USD stage, in metres, Z up.

    Args:
        path: the .usd/.usda/.usdc/.usdz file.
        prim: absolute path of the Mesh prim; None: the first Mesh.
        scene_file: scene file named in errors (the USD file when empty).
        key: dotted key of the source's table; errors name ``{key}.path`` or ``{key}.prim``.

    Returns:
        (vertices, triangles, friction, prim_path): vertex positions [m] in the stage's
        world frame turned Z up, shape (V, 3); vertex indices, shape (T, 3); μ at each
        triangle's corners, shape (T, 3), or None without a ``friction`` primvar; and the
        mesh's prim path.

    Raises:
        SceneError: missing, unreadable or non-USD file; no mesh, a wrong prim path or a
            prim that is not a Mesh; a mesh without faces, with bad indices or non-finite
            points; a non-manifold mesh (an edge shared by more than two faces); a
            malformed or out-of-range friction primvar.
    """
    from pxr import Usd, UsdGeom

    path = Path(path)
    where = scene_file or str(path)
    stage = _open(path, where, key)
    mesh_prim = _mesh_prim(stage, path, prim, where, key)
    name = str(mesh_prim.GetPath())
    mesh = UsdGeom.Mesh(mesh_prim)
    t = Usd.TimeCode.Default()
    bad = f"{key}.prim" if prim is not None else f"{key}.path"
    points = _attr(mesh.GetPointsAttr(), t)
    counts = _attr(mesh.GetFaceVertexCountsAttr(), t)
    indices = _attr(mesh.GetFaceVertexIndicesAttr(), t)
    if not points or not counts or not indices:
        raise _err(where, bad, f"a mesh with points and faces at {name} in {path}")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if counts.min() < 3 or counts.sum() != len(indices):
        raise _err(where, bad, f"faceVertexCounts >= 3 summing to len(faceVertexIndices) at {name}")
    if indices.min() < 0 or indices.max() >= len(pts):
        raise _err(where, bad, f"faceVertexIndices within the {len(pts)} points at {name}")
    if not np.isfinite(pts).all():
        raise _err(where, bad, f"finite points at {name} in {path}")

    # Row-vector convention: p_world = [p, 1] · M.
    m = np.asarray(UsdGeom.Xformable(mesh_prim).ComputeLocalToWorldTransform(t), dtype=np.float64)
    world = pts @ m[:3, :3] + m[3, :3]
    world *= UsdGeom.GetStageMetersPerUnit(stage)
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y:
        world = np.column_stack([world[:, 0], -world[:, 2], world[:, 1]])

    _check_manifold(counts, indices, where, bad, name, path)

    # Fan each polygon into triangles: (c0, ck, ck+1) for k = 1 .. n-2, as positions in
    # faceVertexIndices (so faceVarying values can follow the same corners).
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face = np.repeat(np.arange(len(counts)), counts - 2)
    first = np.repeat(starts, counts - 2)
    k = np.arange(len(face)) - np.repeat(np.cumsum(counts - 2) - (counts - 2), counts - 2) + 1
    corners = np.stack([first, first + k, first + k + 1], axis=-1)
    triangles = indices[corners]

    friction = _friction(mesh_prim, t, len(pts), counts, indices, face, corners, triangles)
    if isinstance(friction, str):
        raise _err(where, bad, f"a float 'friction' primvar at {name}: {friction}")
    if friction is not None:
        if (
            not np.isfinite(friction).all()
            or friction.min() < MU_RANGE[0]
            or friction.max() > MU_RANGE[1]
        ):
            raise _err(
                where,
                bad,
                f"friction primvar values in [{MU_RANGE[0]:g}, {MU_RANGE[1]:g}] at {name}",
                f"[{np.nanmin(friction):g}, {np.nanmax(friction):g}]",
            )
    return world, triangles, friction, name


def _check_manifold(counts, indices, where, key, name, path) -> None:
    """Refuse an edge shared by more than two faces: the top surface is ambiguous there."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    nxt = np.arange(len(indices)) + 1
    ends = starts + counts  # position after each face's last corner
    nxt[ends - 1] = starts  # close each polygon
    edges = np.sort(np.stack([indices, indices[nxt]], axis=-1), axis=-1)
    _, shared = np.unique(edges, axis=0, return_counts=True)
    over = int(np.count_nonzero(shared > 2))
    if over:
        raise _err(
            where,
            key,
            f"a manifold mesh (each edge shared by at most two faces) at {name} in {path}",
            f"{over} edges shared by three or more faces",
        )


def _friction(prim, t, n_points, counts, indices, face, corners, triangles):
    """μ at each triangle corner (T, 3), None without the primvar, or a message."""
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("friction")
    if not pv or not pv.HasValue():
        return None
    values = pv.ComputeFlattened(t)
    if values is None:
        return "no value"
    try:
        v = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        return f"values of type {pv.GetTypeName()}"
    interp = pv.GetInterpolation()
    need = {
        UsdGeom.Tokens.constant: 1,
        UsdGeom.Tokens.uniform: len(counts),
        UsdGeom.Tokens.vertex: n_points,
        UsdGeom.Tokens.varying: n_points,
        UsdGeom.Tokens.faceVarying: len(indices),
    }.get(interp)
    if need is None:
        return (
            f"an interpolation of constant, uniform, vertex, varying or faceVarying, not {interp}"
        )
    if len(v) != need:
        return f"{need} values for {interp} interpolation, got {len(v)}"
    if interp == UsdGeom.Tokens.constant:
        return np.full(triangles.shape, v[0])
    if interp == UsdGeom.Tokens.uniform:
        return np.repeat(v[face][:, None], 3, axis=1)
    if interp == UsdGeom.Tokens.faceVarying:
        return v[corners]
    return v[triangles]


def usd_heightfield(
    path: str | Path,
    spacing: float,
    *,
    prim: str | None = None,
    scene_file: str = "",
    key: str = "terrain.usd",
    device: str = "cpu",
    budget=None,
) -> tuple[np.ndarray, np.ndarray | None, tuple[float, float], tuple[float, float]]:
    """Sample a USD terrain mesh as a south-up heightfield, with its friction.

    Returns:
        (heights, friction, (width, height), (x_min, y_min)): heights [m] as
        :func:`~warp_rover.terrain.sources.mesh.sample_mesh` returns them; μ at the same
        nodes (None without a ``friction`` primvar; nodes no triangle covers take their
        nearest covered neighbours' values); the sampled extent [m]; and the mesh's
        south-west corner (x_min, y_min) [m] in the stage's frame (metres, Z up).
        ``budget`` is that of :func:`~warp_rover.terrain.sources.mesh.sample_mesh`.

    Raises:
        SceneError: see :func:`read_usd_mesh`, and a mesh that does not cover its XY box
            (more than 0.5 % of the rays miss it).
    """
    path = Path(path)
    where = scene_file or str(path)
    vertices, triangles, friction, name = read_usd_mesh(path, prim=prim, scene_file=where, key=key)
    heights, size, corner = sample_mesh(
        vertices,
        triangles,
        spacing,
        scene_file=where,
        key=key,
        label=f"{name} in {path}",
        device=device,
        budget=budget,
    )
    mu = None
    if friction is not None:
        local = vertices - np.array([corner[0], corner[1], 0.0])
        box = (float(np.ptp(vertices[:, 0])), float(np.ptp(vertices[:, 1])))
        mu, hit = sample_corner_values(
            local, triangles, friction, float(spacing), heights.shape, box
        )
        if not hit.all():
            mu = fill_misses(mu, hit)
        mu = np.clip(mu, *MU_RANGE)  # rounding outside a triangle by 1e-9 must not leave it
    return heights, mu, size, corner
