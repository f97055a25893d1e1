"""Tests of warp_rover.io.usd on a synthetic rover drive (no simulator involved)."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdValidation

from warp_rover.io import atomic
from warp_rover.io import usd as usd_export
from warp_rover.io.usd import OUTCOME_COLORS, friction_colors, terrain_stride, write_usd

RATE_HZ = 30.0
FRAME_COUNT = 150
SPACING = 0.1
ORIGIN = (-1.0, 2.0)
CHASSIS = 0
SAMPLED_FRAME = 77

# chassis, 3 axles, 6 wheels (FL, FR, ML, MR, RL, RR), offsets in chassis coordinates [m]
BODY_NAMES = ["chassis", "axle_front", "axle_middle", "axle_rear"] + [
    f"wheel_{w}" for w in ("FL", "FR", "ML", "MR", "RL", "RR")
]
AXLE_X = (0.5, 0.0, -0.5)
BODY_OFFSETS = np.array(
    [[0.0, 0.0, 0.0]]
    + [[x, 0.0, -0.15] for x in AXLE_X]
    + [[x, side, -0.15] for x in AXLE_X for side in (0.45, -0.45)]
)
BODY_SHAPES = (
    [{"kind": "box", "size": [1.2, 0.7, 0.3]}]
    + [{"kind": "cylinder", "radius": 0.04, "height": 0.9, "axis": "Y"}] * 3
    + [{"kind": "cylinder", "radius": 0.2, "height": 0.12, "axis": "Y"}] * 6
)


def quat_axis_angle(axis, angle) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by ``angle`` (array) about unit ``axis``."""
    angle = np.asarray(angle, dtype=np.float64)
    s = np.sin(angle / 2)[..., None]
    return np.concatenate([s * np.asarray(axis, float), np.cos(angle / 2)[..., None]], axis=-1)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product of quaternions in (x, y, z, w) order."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def quat_rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` by quaternions ``q`` (x, y, z, w)."""
    u, w = q[..., :3], q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def synthetic_terrain():
    """A 10 x 8 m heightfield at 0.1 m with a slippery circular patch."""
    nx, ny = 101, 81
    x = ORIGIN[0] + np.arange(nx) * SPACING
    y = ORIGIN[1] + np.arange(ny) * SPACING
    gx, gy = np.meshgrid(x, y)
    heights = 0.4 * np.sin(gx / 2.0) * np.cos(gy / 3.0) + 0.05 * gx
    mu = np.full((ny, nx), 0.8)
    mu[(gx - 4.0) ** 2 + (gy - 6.0) ** 2 < 1.5**2] = 0.12
    mu += 0.1 * np.sin(gx) * np.sin(gy)  # make every vertex value distinct-ish
    return heights, mu


def synthetic_pose(frame_count: int = FRAME_COUNT) -> np.ndarray:
    """Poses (T, 10, 7) of a rover driving an arc, rocking, axles rolling, wheels spinning."""
    t = np.arange(frame_count) / RATE_HZ
    heading = 0.35 * t
    center = np.stack([1.0 + 2.0 * np.sin(heading), 3.5 + 2.0 * (1 - np.cos(heading))], axis=-1)
    z = 0.5 + 0.05 * np.sin(3.0 * t)
    q_chassis = quat_mul(
        quat_axis_angle([0, 0, 1], heading),
        quat_mul(
            quat_axis_angle([1, 0, 0], 0.1 * np.sin(2 * t)), quat_axis_angle([0, 1, 0], 0.05 * t)
        ),
    )
    pose = np.zeros((frame_count, len(BODY_NAMES), 7))
    chassis_pos = np.concatenate([center, z[:, None]], axis=-1)
    for b, offset in enumerate(BODY_OFFSETS):
        if b == 0:
            q = q_chassis
        elif b < 4:  # axles: passive roll about the chassis x axis
            q = quat_mul(q_chassis, quat_axis_angle([1, 0, 0], 0.2 * np.sin(t + b)))
        else:  # wheels: spin about their Y axle
            q = quat_mul(q_chassis, quat_axis_angle([0, 1, 0], 5.0 * t))
        pose[:, b, :3] = chassis_pos + quat_rotate(
            q_chassis, np.broadcast_to(offset, (frame_count, 3))
        )
        pose[:, b, 3:] = q
    return pose


def synthetic_kwargs(frame_count: int = FRAME_COUNT) -> dict:
    heights, mu = synthetic_terrain()
    pose = synthetic_pose(frame_count)
    executed = pose[:, CHASSIS, :3]
    nominal = executed[::10] + np.array([0.0, 0.05, 0.0])
    rng = np.random.default_rng(0)
    particles = np.concatenate(
        [rng.uniform(0, 8, (30000, 2)), rng.uniform(0, 1, (30000, 1))], axis=-1
    )
    edges = [
        (np.column_stack([np.linspace(0, 2, 8), np.full(8, k * 0.3), np.zeros(8)]), outcome)
        for k, outcome in enumerate(OUTCOME_COLORS)
    ]
    return dict(
        heights=heights,
        spacing=SPACING,
        origin=ORIGIN,
        mu=mu,
        rate_hz=RATE_HZ,
        body_names=BODY_NAMES,
        body_shapes=BODY_SHAPES,
        body_pose=pose,
        nominal_path=nominal,
        executed_path=executed,
        particles=particles,
        particle_radius=0.05,
        max_points=20000,
        explored_edges=edges,
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The synthetic case written once as usdc and once as usda."""
    out = tmp_path_factory.mktemp("usd")
    kwargs = synthetic_kwargs()
    return {
        "kwargs": kwargs,
        "usdc": write_usd(out / "trajectory.usd", **kwargs),
        "usda": write_usd(out / "trajectory_text.usd", usda=True, **kwargs),
    }


@pytest.mark.parametrize("fmt", ["usdc", "usda"])
def test_all_usd_validators_report_no_error(written, fmt):
    """Every registered pxr.UsdValidation validator finds no error in the written stage."""
    stage = Usd.Stage.Open(str(written[fmt]))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) > 0
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    hard = [e for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]
    for e in errors:
        if e.GetType() != UsdValidation.ValidationErrorType.Error:
            print(f"validation {e.GetType()}: {e.GetName()}: {e.GetMessage()}")
    assert hard == [], [e.GetErrorAsString() for e in hard]


def test_stage_metadata(written):
    """Stage is Z up, 1 m per unit, time codes per second = rate, /World default, 0..T-1."""
    stage = Usd.Stage.Open(str(written["usdc"]))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert stage.GetTimeCodesPerSecond() == RATE_HZ
    assert stage.GetFramesPerSecond() == RATE_HZ
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert stage.GetDefaultPrim().IsA(UsdGeom.Xform)
    assert stage.GetStartTimeCode() == 0
    assert stage.GetEndTimeCode() == FRAME_COUNT - 1


def test_body_time_samples_are_integer_frames(written):
    """Each body's translate and orient ops carry exactly the frames 0..T-1, no duplicates."""
    stage = Usd.Stage.Open(str(written["usdc"]))
    for name in BODY_NAMES:
        ops = UsdGeom.Xformable(stage.GetPrimAtPath(f"/World/Rover/{name}")).GetOrderedXformOps()
        assert [op.GetOpType() for op in ops] == [
            UsdGeom.XformOp.TypeTranslate,
            UsdGeom.XformOp.TypeOrient,
        ]
        for op in ops:
            samples = op.GetAttr().GetTimeSamples()
            assert len(samples) == FRAME_COUNT
            assert len(set(samples)) == len(samples)
            assert samples == [float(k) for k in range(FRAME_COUNT)]


def test_chassis_pose_round_trip(written):
    """Chassis translate/orient read back at a frame match the input (1 mm, 1e-5), and the
    composed transform maps a body-local point like the Warp (x, y, z, w) quaternion does."""
    pose = written["kwargs"]["body_pose"][SAMPLED_FRAME, CHASSIS]
    stage = Usd.Stage.Open(str(written["usdc"]))
    prim = stage.GetPrimAtPath("/World/Rover/chassis")
    translate, orient = UsdGeom.Xformable(prim).GetOrderedXformOps()
    p = np.array(translate.Get(SAMPLED_FRAME))
    q = orient.Get(SAMPLED_FRAME)
    q_xyzw = np.array([*q.GetImaginary(), q.GetReal()])
    assert np.max(np.abs(p - pose[:3])) < 1e-3
    assert np.max(np.abs(q_xyzw - pose[3:])) < 1e-5

    local = np.array([0.6, 0.35, 0.15])
    m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(SAMPLED_FRAME))
    world = np.array(m.Transform(Gf.Vec3d(*local)))
    expected = pose[:3] + quat_rotate(pose[3:], local)
    assert np.max(np.abs(world - expected)) < 1e-3


def test_body_geometry_sizes(written):
    """The chassis Cube spans the box size and a wheel Cylinder spans 2r x h x 2r (axis Y)."""
    stage = Usd.Stage.Open(str(written["usdc"]))
    cache = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_])
    chassis = stage.GetPrimAtPath("/World/Rover/chassis/Geom")
    assert chassis.IsA(UsdGeom.Cube)
    size = np.array(cache.ComputeUntransformedBound(chassis).ComputeAlignedRange().GetSize())
    local = UsdGeom.Xformable(chassis).GetLocalTransformation()
    box = np.array(local.Transform(Gf.Vec3d(*size)))
    assert np.allclose(box, BODY_SHAPES[0]["size"], atol=1e-6)
    wheel = stage.GetPrimAtPath("/World/Rover/wheel_FL/Geom")
    assert wheel.IsA(UsdGeom.Cylinder)
    size = np.array(cache.ComputeUntransformedBound(wheel).ComputeAlignedRange().GetSize())
    assert np.allclose(size, [0.4, 0.12, 0.4], atol=1e-6)


def test_terrain_is_static_with_friction_primvar(written):
    """Terrain mesh has no time samples; vertices sit on the heightfield; primvars:friction
    is per vertex and equals the input μ; displayColor follows the friction colormap."""
    heights, mu = written["kwargs"]["heights"], written["kwargs"]["mu"]
    ny, nx = heights.shape
    stage = Usd.Stage.Open(str(written["usdc"]))
    prim = stage.GetPrimAtPath("/World/Terrain")
    assert prim.IsA(UsdGeom.Mesh)
    for attr in prim.GetAttributes():
        assert attr.GetNumTimeSamples() == 0, attr.GetName()
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get())
    assert points.shape == (ny * nx, 3)
    assert np.allclose(points[:, 2], heights.ravel(), atol=1e-5)
    assert np.allclose(points[nx + 2, :2], [ORIGIN[0] + 2 * SPACING, ORIGIN[1] + SPACING])
    assert len(mesh.GetFaceVertexCountsAttr().Get()) == (ny - 1) * (nx - 1)
    friction = UsdGeom.PrimvarsAPI(prim).GetPrimvar("friction")
    assert friction.GetInterpolation() == UsdGeom.Tokens.vertex
    assert np.allclose(np.array(friction.Get()), mu.ravel(), atol=1e-6)
    color = mesh.GetDisplayColorPrimvar()
    assert color.GetInterpolation() == UsdGeom.Tokens.vertex
    assert np.allclose(np.array(color.Get()), friction_colors(mu.ravel()), atol=1e-6)
    extent = np.array(mesh.GetExtentAttr().Get())
    assert np.allclose(extent[:, 2], [heights.min(), heights.max()], atol=1e-5)


def test_large_terrain_is_decimated_keeping_edges(tmp_path):
    """A 700 x 900 map is decimated by a stride to <= ~250k vertices; the last row and column
    are kept, so the mesh spans the full map and μ matches at the kept samples."""
    ny, nx = 700, 900
    heights = np.zeros((ny, nx))
    mu = np.add.outer(np.arange(ny) * 1e-3, np.arange(nx) * 1e-4)
    pose = synthetic_pose(3)
    out = write_usd(
        tmp_path / "big.usd",
        heights=heights,
        spacing=0.1,
        mu=mu,
        rate_hz=RATE_HZ,
        body_names=BODY_NAMES,
        body_shapes=BODY_SHAPES,
        body_pose=pose,
        nominal_path=None,
        executed_path=None,
    )
    stride = terrain_stride(ny, nx)
    assert stride == 2
    stage = Usd.Stage.Open(str(out))
    prim = stage.GetPrimAtPath("/World/Terrain")
    points = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
    assert len(points) <= 250_000 + ny // stride + nx // stride + 1
    assert np.allclose(points.min(axis=0)[:2], [0, 0])
    assert np.allclose(points.max(axis=0)[:2], [(nx - 1) * 0.1, (ny - 1) * 0.1], atol=1e-5)
    friction = np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("friction").Get())
    j = np.rint(points[:, 1] / 0.1).astype(int)
    i = np.rint(points[:, 0] / 0.1).astype(int)
    assert np.allclose(friction, mu[j, i], atol=1e-6)


def test_paths_particles_and_explored_edges(written):
    """Paths are linear BasisCurves; particles are decimated to max_points with widths equal
    to diameters; explored edges are one curve each, coloured by OUTCOME_COLORS."""
    kw = written["kwargs"]
    stage = Usd.Stage.Open(str(written["usdc"]))
    for path, data in (
        ("/World/NominalPath", "nominal_path"),
        ("/World/ExecutedPath", "executed_path"),
    ):
        curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(path))
        assert curves.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        assert list(curves.GetCurveVertexCountsAttr().Get()) == [len(kw[data])]
        assert len(curves.GetWidthsAttr().Get()) == 1
        assert len(curves.GetDisplayColorPrimvar().Get()) == 1
    points = UsdGeom.Points(stage.GetPrimAtPath("/World/Particles"))
    assert 0 < len(points.GetPointsAttr().Get()) <= kw["max_points"]
    assert list(points.GetWidthsAttr().Get()) == pytest.approx([2 * kw["particle_radius"]])
    explored = UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/Explored"))
    assert len(explored.GetCurveVertexCountsAttr().Get()) == len(kw["explored_edges"])
    color = explored.GetDisplayColorPrimvar()
    assert color.GetInterpolation() == UsdGeom.Tokens.uniform
    expected = [OUTCOME_COLORS[o] for _, o in kw["explored_edges"]]
    assert np.allclose(np.array(color.Get()), expected, atol=1e-6)


def test_usda_is_text_and_default_is_crate(written, tmp_path):
    """usda=True writes a text layer (#usda); the default .usd is a binary crate (PXR-USDC)."""
    assert written["usda"].read_bytes().startswith(b"#usda")
    assert written["usdc"].read_bytes().startswith(b"PXR-USDC")
    kwargs = synthetic_kwargs(frame_count=2)
    assert write_usd(tmp_path / "t.usda", usda=True, **kwargs).read_bytes().startswith(b"#usda")
    assert write_usd(tmp_path / "t.usdc", **kwargs).read_bytes().startswith(b"PXR-USDC")
    with pytest.raises(ValueError, match="contradicts"):
        write_usd(tmp_path / "t2.usdc", usda=True, **kwargs)
    assert not (tmp_path / "t2.usdc").exists()


def test_failure_while_authoring_leaves_no_file(tmp_path, monkeypatch):
    """An exception while the stage is being built leaves nothing at the target path."""

    def boom(*args, **kwargs):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(usd_export, "_author_bodies", boom)
    target = tmp_path / "trajectory.usd"
    with pytest.raises(RuntimeError, match="simulated failure"):
        write_usd(target, **synthetic_kwargs(frame_count=2))
    assert list(tmp_path.iterdir()) == []


def test_failure_at_rename_keeps_old_file_and_no_temp(tmp_path, monkeypatch):
    """If the final rename fails, the previous file is untouched and the temp file is gone."""
    target = tmp_path / "trajectory.usd"
    target.write_bytes(b"previous")

    def boom(src, dst):
        raise OSError("disk gone")

    monkeypatch.setattr(atomic.os, "replace", boom)
    with pytest.raises(OSError, match="disk gone"):
        write_usd(target, **synthetic_kwargs(frame_count=2))
    assert target.read_bytes() == b"previous"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.usd"]


def test_rewrite_same_path_is_seen_by_open_stage(tmp_path):
    """Rewriting a path whose layer is already open in the process shows the new content."""
    target = tmp_path / "trajectory.usd"
    write_usd(target, **synthetic_kwargs(frame_count=5))
    stage = Usd.Stage.Open(str(target))
    assert stage.GetEndTimeCode() == 4
    write_usd(target, **synthetic_kwargs(frame_count=9))
    assert Usd.Stage.Open(str(target)).GetEndTimeCode() == 8


@pytest.mark.parametrize(
    "change, match",
    [
        ({"body_names": ["chassis"] * 10}, "unique"),
        ({"body_names": ["bad name", *BODY_NAMES[1:]]}, "valid USD prim name"),
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"explored_edges": [(np.zeros((2, 3)), "crashed")]}, "outcome"),
        ({"body_shapes": [{"kind": "sphere"}, *BODY_SHAPES[1:]]}, "kind"),
        ({"mu": np.zeros((3, 3))}, "mu shape"),
    ],
)
def test_bad_input_raises_and_writes_nothing(tmp_path, change, match):
    """Inconsistent input raises ValueError naming the problem, before anything is written."""
    kwargs = synthetic_kwargs(frame_count=2) | change
    with pytest.raises(ValueError, match=match):
        write_usd(tmp_path / "x.usd", **kwargs)
    assert list(tmp_path.iterdir()) == []
