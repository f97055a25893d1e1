"""USD scenes both ways: ``warp-rover scene`` writes scene.usd, and the ``usd`` terrain
source reads a UsdGeom.Mesh back (transforms, units, up axis, friction primvar), with bad
files refused by a SceneError naming the key."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdValidation, Vt

from warp_rover.cli import main
from warp_rover.errors import SceneError
from warp_rover.scene import load_scene
from warp_rover.terrain import build_heightfield, build_terrain
from warp_rover.terrain.sources.usd import read_usd_mesh, usd_heightfield

# Hills, a friction patch over them, a keep-out zone: a scene with something of each.
SCENE = """\
name = "usd-hills"

[terrain]
source = "procedural"
size = [12.0, 8.0]
spacing = 0.1
seed = 4
default_mu = 0.7
  [terrain.procedural]
  hill_amplitude = 0.6
  hill_wavelength = 6.0

[[friction]]
shape = "circle"
center = [6.0, 4.0]
radius = 1.5
mu = 0.15

[[keep_out]]
shape = "polygon"
points = [[9.0, 1.0], [10.5, 1.0], [10.0, 2.5]]

[start]
pose = [2.0, 4.0, 0.0]
[goal]
pose = [10.0, 5.5, 30.0]
tolerance = [0.6, 25.0]

[planner]
max_wall_s = 30.0

[simulation]
settle_s = 0.2
"""


def hard_errors(stage) -> list[str]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [
        e.GetErrorAsString()
        for e in errors
        if e.GetType() == UsdValidation.ValidationErrorType.Error
    ]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The scene file and its scene.usd written by ``warp-rover scene``."""
    folder = tmp_path_factory.mktemp("usd-scene")
    scene = folder / "hills.toml"
    scene.write_text(SCENE, encoding="utf-8")
    assert main(["scene", str(scene), "--out", str(folder / "out"), "--quiet"]) == 0
    return scene, folder / "out" / "scene.usd"


def test_scene_usd_stage(exported):
    """scene.usd passes UsdValidation; it is Z up, 1 m per unit, default prim /World; the
    terrain is the first Mesh with a friction primvar equal to the terrain's μ (0.15 on
    the patch, 0.7 elsewhere); the patch is an outline, the keep-out zone a closed prism
    over the ground; start and goal carry their poses and the goal its tolerance; the
    settled rover's wheels rest on the ground; customLayerData holds the datum."""
    scene_file, path = exported
    stage = Usd.Stage.Open(str(path))
    assert hard_errors(stage) == []
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    meshes = [p.GetPath() for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert meshes[0] == "/World/Terrain" and "/World/KeepOut/zone_0" in meshes

    terrain = build_terrain(load_scene(scene_file))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Terrain"))
    mu = np.asarray(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("friction").Get())
    np.testing.assert_allclose(mu, terrain.mu, atol=1e-6)
    assert set(np.round(mu.astype(float), 4).tolist()) == {0.15, 0.7}
    pts = np.asarray(mesh.GetPointsAttr().Get())
    np.testing.assert_allclose(pts[:, 2], terrain.heightfield.heights.ravel(), atol=1e-5)

    outline = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Friction/patch_0"))
    ring = np.asarray(outline.GetPointsAttr().Get())
    np.testing.assert_allclose(np.hypot(ring[:, 0] - 6.0, ring[:, 1] - 4.0), 1.5, atol=1e-5)
    assert stage.GetPrimAtPath("/World/Friction/patch_0").GetAttribute("warp_rover:mu").Get() == (
        pytest.approx(0.15)
    )
    zone = UsdGeom.Mesh(stage.GetPrimAtPath("/World/KeepOut/zone_0"))
    zp = np.asarray(zone.GetPointsAttr().Get())
    assert len(zp) == 6 and list(zone.GetFaceVertexCountsAttr().Get()) == [4, 4, 4, 3, 3]
    ground = terrain.heightfield.height_at(zp[:, 0], zp[:, 1])[0]
    assert (zp[:3, 2] < ground[:3]).all() and (zp[3:, 2] > ground[3:] + 0.5).all()

    goal = stage.GetPrimAtPath("/World/Goal")
    assert tuple(goal.GetAttribute("warp_rover:pose").Get()) == pytest.approx((10.0, 5.5, 30.0))
    assert tuple(goal.GetAttribute("warp_rover:tolerance").Get()) == pytest.approx((0.6, 25.0))
    start = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Start"))
    m = start.ComputeLocalToWorldTransform(Usd.TimeCode.Default())
    assert tuple(m.ExtractTranslation())[:2] == pytest.approx((2.0, 4.0))

    cache = UsdGeom.XformCache()
    for name in ("wheel_fl", "wheel_rr"):
        pos = cache.GetLocalToWorldTransform(stage.GetPrimAtPath(f"/World/Rover/{name}"))
        x, y, z = pos.ExtractTranslation()
        under = terrain.heightfield.height_at(x, y)[0]
        assert 0.18 < z - under < 0.27, (name, z - under)  # wheel radius 0.25 m, sunk a little
    data = stage.GetRootLayer().customLayerData
    assert data["height_datum_m"] == 0.0 and data["scene"] == "usd-hills"


def test_usd_round_trip_heights_and_friction(exported, tmp_path):
    """A scene whose terrain is the exported scene.usd (source "usd", no prim: the first
    Mesh) rebuilds the same terrain: heights within 1 mm and friction within 1e-5 (the
    mesh's points are float32) at every node; its datum places the mesh's south-west
    corner at (0, 0). Planned with physics off, it finds a plan."""
    scene_file, usd = exported
    original = build_terrain(load_scene(scene_file))
    text = SCENE.replace('source = "procedural"\nsize = [12.0, 8.0]', 'source = "usd"').replace(
        "  [terrain.procedural]", f'  [terrain.usd]\n  path = "{usd}"\n  [terrain.procedural]'
    )
    # The patch's friction is in the mesh's primvar already: drop the patch, keep the zone.
    text = text.replace(
        '[[friction]]\nshape = "circle"\ncenter = [6.0, 4.0]\nradius = 1.5\nmu = 0.15\n', ""
    )
    round_trip = tmp_path / "from-usd.toml"
    round_trip.write_text(text, encoding="utf-8")
    scene = load_scene(round_trip)
    assert scene.terrain.source == "usd" and not scene.friction
    terrain = build_terrain(scene)
    assert terrain.heightfield.shape == original.heightfield.shape
    dz = np.abs(terrain.heightfield.heights - original.heightfield.heights).max()
    assert dz < 1e-3, dz
    np.testing.assert_allclose(terrain.mu, original.mu, atol=1e-5)  # float32 vertices
    assert terrain.heightfield.datum.as_dict() == {
        "height_datum_m": 0.0,
        "source_origin_m": [0.0, 0.0],
    }

    out = tmp_path / "plan"
    rc = main(
        ["plan", str(round_trip), "--physics", "off", "--out", str(out), "--no-plot", "--quiet"]
    )
    doc = json.loads((out / "plan.json").read_text())
    assert rc == 0 and doc["status"] == "found"
    assert doc["height_datum_m"] == 0.0 and doc["source_origin_m"] == [0.0, 0.0]
    layer = Sdf.Layer.FindOrOpen(str(out / "trajectory.usd"))
    assert list(layer.customLayerData["source_origin_m"]) == [0.0, 0.0]


def write_grid_stage(
    path: Path,
    *,
    up: str = "Z",
    meters_per_unit: float = 1.0,
    translate=(0.0, 0.0, 0.0),
    friction: str | None = "vertex",
    n: int = 21,
    size: float = 4.0,
) -> None:
    """A stage with /World/Ground (a Cube, not a mesh) and /World/Terrain/Surface, a grid
    of (n-1)² quads spanning ``size`` units on the stage's ground plane, height
    0.1·(u + 2v) units, under an Xform translated by ``translate`` units. Friction
    varies linearly (0.2 + 0.1·u) with the chosen interpolation."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    UsdGeom.Xform.Define(stage, "/World")
    UsdGeom.Cube.Define(stage, "/World/Ground")
    xf = UsdGeom.Xform.Define(stage, "/World/Terrain")
    xf.AddTranslateOp().Set(Gf.Vec3d(*translate))
    u, v = np.meshgrid(np.linspace(0, size, n), np.linspace(0, size, n))
    h = 0.1 * (u + 2 * v)
    if up == "Y":  # ground plane x-z; Z-up's +y is Y-up's -z
        pts = np.stack([u, h, -v], axis=-1).reshape(-1, 3)
    else:
        pts = np.stack([u, v, h], axis=-1).reshape(-1, 3)
    idx = np.arange(n * n).reshape(n, n)
    quads = np.stack([idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]], -1).reshape(-1)
    mesh = UsdGeom.Mesh.Define(stage, "/World/Terrain/Surface")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([4] * ((n - 1) ** 2)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(quads.astype(np.int32)))
    api = UsdGeom.PrimvarsAPI(mesh)
    if friction == "vertex":
        mu = 0.2 + 0.1 * u.ravel()
        api.CreatePrimvar("friction", Sdf.ValueTypeNames.FloatArray, "vertex").Set(mu.tolist())
    elif friction == "constant":
        api.CreatePrimvar("friction", Sdf.ValueTypeNames.Float, "constant").Set(0.33)
    elif friction == "uniform":
        pv = api.CreatePrimvar("friction", Sdf.ValueTypeNames.FloatArray, "uniform")
        pv.Set([0.4] * ((n - 1) ** 2))
    elif friction == "faceVarying":
        pv = api.CreatePrimvar("friction", Sdf.ValueTypeNames.FloatArray, "faceVarying")
        pv.Set([0.25] * len(quads))
    stage.GetRootLayer().Save()


@pytest.mark.parametrize(
    "up, mpu, translate",
    [("Z", 1.0, (0.0, 0.0, 0.0)), ("Z", 0.01, (500.0, -300.0, 20.0)), ("Y", 1.0, (3.0, 1.0, -2.0))],
    ids=["z-up-metres", "z-up-centimetres-moved", "y-up-moved"],
)
def test_usd_mesh_transforms_units_and_up_axis(tmp_path, up, mpu, translate):
    """A grid mesh under a translated Xform, on a Z-up or Y-up stage in metres or
    centimetres, samples as the plane z = 0.1·(x + 2y)·mpu over its 4-unit box, the box's
    south-west corner moved to (0, 0); the vertex friction primvar 0.2 + 0.1·x/mpu is
    interpolated linearly; the datum gives the corner in the stage's frame [m]."""
    path = tmp_path / "grid.usda"
    write_grid_stage(path, up=up, meters_per_unit=mpu, translate=translate)
    spacing = 0.05 * 4.0 * mpu
    heights, mu, size, corner = usd_heightfield(path, spacing)
    assert size == pytest.approx((4.0 * mpu, 4.0 * mpu))
    ny, nx = heights.shape
    x, y = np.meshgrid(np.arange(nx) * spacing, np.arange(ny) * spacing)
    if up == "Y":
        lift = translate[1] * mpu
        want_corner = (translate[0] * mpu, -translate[2] * mpu)
    else:
        lift = translate[2] * mpu
        want_corner = (translate[0] * mpu, translate[1] * mpu)
    np.testing.assert_allclose(heights, 0.1 * (x + 2 * y) + lift, atol=1e-4 * max(1.0, 4 * mpu))
    np.testing.assert_allclose(mu, 0.2 + 0.1 * x / mpu, atol=1e-5)
    assert corner == pytest.approx(want_corner)


@pytest.mark.parametrize(
    "kind, value", [("constant", 0.33), ("uniform", 0.4), ("faceVarying", 0.25)]
)
def test_usd_friction_interpolations(tmp_path, kind, value):
    """Constant, uniform and faceVarying friction primvars give their value everywhere."""
    path = tmp_path / "grid.usda"
    write_grid_stage(path, friction=kind)
    _, mu, _, _ = usd_heightfield(path, 0.2)
    np.testing.assert_allclose(mu, value, atol=1e-6)


def test_usd_prim_path_and_no_friction(tmp_path):
    """``prim`` selects the mesh; a mesh without a friction primvar leaves μ to the
    scene (None); a scene over it uses default_mu and its patches."""
    path = tmp_path / "grid.usda"
    write_grid_stage(path, friction=None)
    vertices, triangles, friction, name = read_usd_mesh(path, prim="/World/Terrain/Surface")
    assert name == "/World/Terrain/Surface" and friction is None
    assert triangles.shape == (2 * 20 * 20, 3) and vertices.shape == (21 * 21, 3)
    scene = tmp_path / "s.toml"
    scene.write_text(
        f"""name = "grid"
[terrain]
source = "usd"
default_mu = 0.6
  [terrain.usd]
  path = "{path.name}"
  prim = "/World/Terrain/Surface"
[[friction]]
shape = "rectangle"
center = [1.0, 1.0]
size = [1.0, 1.0]
mu = 0.1
[start]
pose = [1.0, 1.0, 0.0]
[goal]
pose = [3.0, 3.0, 0.0]
""",
        encoding="utf-8",
    )
    hf = build_heightfield(load_scene(scene))
    assert hf.friction is None
    terrain = build_terrain(load_scene(scene))
    assert sorted(set(np.round(terrain.mu, 6))) == [0.1, 0.6]


def _non_manifold(path: Path) -> None:
    """Three triangles sharing one edge (a fin standing on a sheet)."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mesh = UsdGeom.Mesh.Define(stage, "/Fin")
    pts = [(0, 0, 0), (4, 0, 0), (2, 3, 0), (2, -3, 0), (2, 0, 2)]
    mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in pts])
    mesh.CreateFaceVertexCountsAttr([3, 3, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 1, 0, 3, 0, 1, 4])
    stage.GetRootLayer().Save()


def _ring_mesh(path: Path) -> None:
    """A square frame with a big hole: the rays through the hole miss."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mesh = UsdGeom.Mesh.Define(stage, "/Frame")
    outer = [(0, 0), (6, 0), (6, 6), (0, 6)]
    inner = [(1, 1), (5, 1), (5, 5), (1, 5)]
    mesh.CreatePointsAttr([Gf.Vec3f(x, y, 0) for x, y in outer + inner])
    mesh.CreateFaceVertexCountsAttr([4, 4, 4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7])
    stage.GetRootLayer().Save()


def _no_mesh(path: Path) -> None:
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/World")
    UsdGeom.Cube.Define(stage, "/World/Box")
    stage.GetRootLayer().Save()


def _bad_friction(path: Path) -> None:
    write_grid_stage(path, friction=None)
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Terrain/Surface"))
    UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "friction", Sdf.ValueTypeNames.FloatArray, "vertex"
    ).Set([5.0] * 441)
    stage.GetRootLayer().Save()


@pytest.mark.parametrize(
    "make, prim, key, fragment",
    [
        (_no_mesh, None, "terrain.usd.path", "a UsdGeom.Mesh"),
        (_non_manifold, None, "terrain.usd.path", "manifold"),
        (_ring_mesh, None, "terrain.usd.path", "covering its XY box"),
        (
            lambda p: p.write_text("#usda 1.0\n(\n  this is not usd\n"),
            None,
            "terrain.usd.path",
            "readable USD",
        ),
        (
            lambda p: write_grid_stage(p),
            "/World/Nothing",
            "terrain.usd.prim",
            "/World/Terrain/Surface",
        ),
        (lambda p: write_grid_stage(p), "/World/Ground", "terrain.usd.prim", "is a Cube"),
        (_bad_friction, None, "terrain.usd.path", "friction primvar values in [0, 3]"),
    ],
    ids=[
        "no-mesh",
        "non-manifold",
        "hole",
        "unreadable",
        "wrong-prim",
        "not-a-mesh",
        "friction-range",
    ],
)
def test_bad_usd_terrain_exit_2(tmp_path, capsys, make, prim, key, fragment):
    """A bad USD terrain is refused by ``warp-rover terrain`` with exit code 2, one line
    naming the scene file, the key and what was expected, and nothing written."""
    usd = tmp_path / "terrain.usda"
    make(usd)
    prim_line = f'\n  prim = "{prim}"' if prim else ""
    scene = tmp_path / "scene.toml"
    scene.write_text(
        f"""name = "bad-usd"
[terrain]
source = "usd"
  [terrain.usd]
  path = "terrain.usda"{prim_line}
[start]
pose = [1.0, 1.0, 0.0]
[goal]
pose = [2.0, 2.0, 0.0]
""",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    rc = main(["terrain", str(scene), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert f"{scene}: {key}: expected" in err and fragment in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_usd_scene_keys_checked(tmp_path):
    """[terrain.usd] needs a path; a relative prim path and unknown keys are refused."""
    base = """name = "x"
[terrain]
source = "usd"
  [terrain.usd]
{body}
[start]
pose = [1.0, 1.0, 0.0]
[goal]
pose = [2.0, 2.0, 0.0]
"""
    (tmp_path / "t.usda").write_text("#usda 1.0\n")
    cases = [
        ("", "terrain.usd.path"),
        ('  path = "t.usda"\n  prim = "World/Terrain"', "terrain.usd.prim"),
        ('  path = "t.usda"\n  layer = 2', "terrain.usd.layer"),
        ('  path = "missing.usdc"', "terrain.usd.path"),
    ]
    for body, key in cases:
        scene = tmp_path / "s.toml"
        scene.write_text(base.format(body=body), encoding="utf-8")
        with pytest.raises(SceneError) as err:
            load_scene(scene)
        assert err.value.key == key, (body, err.value)


def test_scene_usd_rotated_rectangle_outline():
    """A rectangle patch's outline has its four corners at the rotated half-sizes,
    counter-clockwise; a clockwise polygon is turned counter-clockwise."""
    from warp_rover.io.scene_usd import patch_outline
    from warp_rover.scene.schema import Patch

    rect = patch_outline(Patch("rectangle", center=(1.0, 2.0), size=(4.0, 2.0), angle_deg=90.0))
    np.testing.assert_allclose(rect, [[2.0, 0.0], [2.0, 4.0], [0.0, 4.0], [0.0, 0.0]], atol=1e-12)
    poly = patch_outline(Patch("polygon", points=((0.0, 0.0), (0.0, 1.0), (1.0, 0.0))))
    x, y = poly[:, 0], poly[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    assert math.isclose(np.linalg.norm(rect[0] - rect[1]), 4.0)


def test_scene_start_outside_the_map_exit_2(tmp_path, capsys):
    """`warp-rover scene` refuses a start outside the map with exit code 2, naming the
    key, and writes nothing."""
    scene = tmp_path / "oob.toml"
    scene.write_text(SCENE.replace("pose = [2.0, 4.0, 0.0]", "pose = [13.0, 4.0, 0.0]"))
    out = tmp_path / "out"
    assert main(["scene", str(scene), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{scene}: start.pose: expected a pose inside the map" in err, err
    assert not out.exists()
