"""MuJoCo peer: the ``six-wheel`` rover driven on a rigid heightfield.

MuJoCo is the engine most users would compare warp_rover against, so the benchmark runs
the same rover in it: the same masses and dimensions, passive roll axles, velocity-driven
wheels with the same torque limit, the same friction μ and time step, on a rigid
heightfield made from the same height grid. Only the wheels touch the ground, as in
warp_rover. Contact is MuJoCo's soft contact with an elliptic friction cone and the
default ``solref``/``solimp``, the setting of ``shared/reference/rover-mechanics.md``.

Grid convention (as in :mod:`warp_rover.terrain.interp`): ``heights[j, i]`` is the terrain height
[m] at ``x = i·spacing``, ``y = j·spacing`` from the south-west corner of the grid. Row ``r``
of MuJoCo's ``hfield_data`` lies at increasing ``y`` and column ``c`` at increasing ``x``, so
the grid goes in as it is (normalised to [0, 1]), and the hfield geom is centred on the
grid so that world coordinates coincide. The MJCF ``elevation`` attribute is the other way
up (its first row is the north edge), so :func:`build_mjcf` flips the grid when it embeds.

MuJoCo is imported when a function needs it, so warp_rover does not depend on it.
"""

from __future__ import annotations

import math
import time
from enum import Enum

import numpy as np

from ..errors import InputError
from ..params import VehicleParams

__all__ = [
    "GRAVITY",
    "WHEEL_NAMES",
    "Ground",
    "build_mjcf",
    "build_model",
    "drive_straight",
    "forward_speed",
    "measure",
    "settle",
    "settle_loads",
    "wheel_contact_forces",
]

GRAVITY = 9.81
"""Magnitude of gravity [m/s²], along −z."""

WHEEL_NAMES = ("fl", "fr", "ml", "mr", "rl", "rr")
"""Wheel order everywhere: front-left, front-right, middle-left, middle-right, rear-left,
rear-right; left is +y."""

_AXLE_NAMES = ("front", "middle", "rear")
# The drop before settling: small, so the first impact does not bounce the rover.
_DROP_CLEARANCE = 0.01
# Depth of the hfield's solid base below its lowest point [m]; any positive value works.
_HFIELD_BASE = 0.5


class Ground(str, Enum):
    """Collision shape of the ground."""

    HFIELD = "hfield"
    """MuJoCo heightfield of the grid: one contact per touched triangle prism."""
    PLANE = "plane"
    """Infinite plane at the grid's height, flat grids only: MuJoCo's cheapest ground, as
    in the reference figures."""


def _import_mujoco():
    try:
        import mujoco
        import mujoco.rollout
    except ImportError as e:
        raise ImportError("pip install 'warp_rover[bench]'") from e
    return mujoco


def _check_grid(heights: np.ndarray, spacing: float) -> np.ndarray:
    heights = np.asarray(heights, dtype=np.float64)
    if heights.ndim != 2 or min(heights.shape) < 2:
        raise InputError(f"heights: expected a 2-D grid of at least 2 x 2, got {heights.shape}")
    if not np.all(np.isfinite(heights)):
        raise InputError("heights: expected finite values, got NaN or inf")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise InputError(f"spacing: expected a positive number [m], got {spacing!r}")
    return heights


def _elevation_scale(heights: np.ndarray) -> tuple[float, float]:
    """(lowest height, relief) [m]; a flat grid gets a unit relief so the hfield is valid."""
    low = float(heights.min())
    relief = float(heights.max()) - low
    return low, (relief if relief > 0.0 else 1.0)


def _normalised(heights: np.ndarray) -> np.ndarray:
    low, relief = _elevation_scale(heights)
    return (heights - low) / relief


def _axle_x(vehicle: VehicleParams) -> tuple[float, float, float]:
    """Axle positions along chassis x, front, middle, rear [m]."""
    return (vehicle.axle_spacing, 0.0, -vehicle.axle_spacing)


def _wheel_centres(vehicle: VehicleParams) -> np.ndarray:
    """Wheel centres in the chassis frame, in WHEEL_NAMES order, shape (6, 3) [m]."""
    z, y = -vehicle.chassis_height, 0.5 * vehicle.track
    return np.array([(x, s * y, z) for x in _axle_x(vehicle) for s in (1.0, -1.0)])


def _drop_height(
    heights: np.ndarray, spacing: float, x: float, y: float, heading: float, vehicle: VehicleParams
) -> float:
    """Chassis centre height [m] that puts every wheel just above the ground under it."""
    c, s = math.cos(heading), math.sin(heading)
    corners = []
    for wx, wy, _ in _wheel_centres(vehicle):
        for dx in (-vehicle.wheel_radius, vehicle.wheel_radius):
            for dy in (-0.5 * vehicle.wheel_width, 0.5 * vehicle.wheel_width):
                px, py = wx + dx, wy + dy
                corners.append((x + c * px - s * py, y + s * px + c * py))
    corners = np.array(corners) / spacing
    ny, nx = heights.shape
    lo = np.floor(corners.min(axis=0)).astype(int)
    hi = np.ceil(corners.max(axis=0)).astype(int)
    if lo[0] < 0 or lo[1] < 0 or hi[0] > nx - 1 or hi[1] > ny - 1:
        raise InputError(f"start: the rover at ({x}, {y}) is not inside the terrain grid")
    ground = float(heights[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1].max())
    return ground + vehicle.wheel_radius + vehicle.chassis_height + _DROP_CLEARANCE


def build_mjcf(
    heights: np.ndarray,
    spacing: float,
    *,
    dt: float = 1e-3,
    mu: float = 0.8,
    torque_limit: float = 150.0,
    wheel_kv: float = 300.0,
    start: tuple[float, float, float] | None = None,
    vehicle: VehicleParams | None = None,
    ground: Ground = Ground.HFIELD,
    embed_heights: bool = False,
) -> str:
    """MJCF of the rover on the ground of ``heights``: a heightfield, or a plane if flat.

    Args:
        heights: terrain heights [m], shape (ny, nx); ``heights[j, i]`` lies at
            ``x = i·spacing``, ``y = j·spacing``.
        spacing: grid spacing [m].
        dt: time step [s].
        mu: Coulomb friction coefficient of the wheel–ground contact.
        torque_limit: motor torque limit of each wheel, ± [N·m].
        wheel_kv: gain of the wheel velocity actuators [N·m·s/rad]: torque is
            ``kv·(target − ω)``, clipped to the limit: a proportional speed loop whose time
            constant is about 10 ms with the rover's mass reflected on the wheels
            (``(m/6)·r² + I_wheel = 3.1 kg·m²``), and whose speed error is about
            0.1 rad/s (2.5%) per 30 N·m of load, a wheel's share on a 13° slope.
        start: chassis pose ``(x [m], y [m], heading [rad])`` at the drop; default the
            centre of the grid, heading +x. The chassis starts level, 1 cm above the
            highest ground under its wheels.
        vehicle: geometry, masses and roll joints; default the ``six-wheel`` preset.
            Its motor fields are not used: the motors are ``torque_limit`` and
            ``wheel_kv``.
        ground: collision shape of the ground; :attr:`Ground.PLANE` needs a flat grid.
        embed_heights: write the heights into the hfield's ``elevation`` attribute, so the
            string alone is the whole scene (about 8 characters per sample). Without it,
            the heights are set after compilation; :func:`build_model` does both. No
            effect with a plane.

    Returns:
        The MJCF document.
    """
    heights = _check_grid(heights, spacing)
    ny, nx = heights.shape
    half_x, half_y = 0.5 * (nx - 1) * spacing, 0.5 * (ny - 1) * spacing
    low, relief = _elevation_scale(heights)
    ground = Ground(ground)
    if ground is Ground.PLANE and float(np.ptp(heights)) > 0.0:
        raise InputError(f"ground: a plane needs a flat grid, got a relief of {np.ptp(heights)} m")
    rover = vehicle if vehicle is not None else VehicleParams()
    x0, y0, heading = start if start is not None else (half_x, half_y, 0.0)
    z0 = _drop_height(heights, spacing, x0, y0, heading, rover)
    quat = f"{math.cos(0.5 * heading):.9g} 0 0 {math.sin(0.5 * heading):.9g}"

    friction = f"{mu:.9g} 0.005 0.0001"
    if ground is Ground.PLANE:
        asset = ""
        terrain = (
            f'<geom name="terrain" type="plane" size="{half_x:.9g} {half_y:.9g} 1"\n'
            f'          pos="{half_x:.9g} {half_y:.9g} {low:.9g}"'
        )
    else:
        elevation = ""
        if embed_heights:
            # MJCF elevation rows run north to south; ours run south to north.
            values = " ".join(f"{v:.7g}" for v in _normalised(heights)[::-1].ravel())
            elevation = f' elevation="{values}"'
        asset = f"""
  <asset>
    <hfield name="terrain" nrow="{ny}" ncol="{nx}"
            size="{half_x:.9g} {half_y:.9g} {relief:.9g} {_HFIELD_BASE:.9g}"{elevation}/>
  </asset>"""
        terrain = (
            '<geom name="terrain" type="hfield" hfield="terrain"\n'
            f'          pos="{half_x:.9g} {half_y:.9g} {low:.9g}"'
        )
    # Only wheels collide, and only with the terrain: terrain contype 1, wheels
    # conaffinity 1, every other combination 0.
    no_collision = 'contype="0" conaffinity="0"'
    cx, cy, cz = (0.5 * v for v in rover.chassis_size)
    axles = []
    roll_range = math.radians(rover.roll_limit_deg)
    for a, (name, ax) in enumerate(zip(_AXLE_NAMES, _axle_x(rover), strict=True)):
        wheels = []
        for side, wy in ((0, 0.5 * rover.track), (1, -0.5 * rover.track)):
            w = WHEEL_NAMES[2 * a + side]
            wheels.append(
                f"""
          <body name="wheel_{w}" pos="0 {wy:.9g} 0">
            <joint name="wheel_{w}" type="hinge" axis="0 1 0"/>
            <geom name="wheel_{w}" type="cylinder" zaxis="0 1 0"
                  size="{rover.wheel_radius:.9g} {0.5 * rover.wheel_width:.9g}"
                  mass="{rover.wheel_mass:.9g}" friction="{friction}"
                  contype="0" conaffinity="1"/>
          </body>"""
            )
        axles.append(
            f"""
        <body name="axle_{name}" pos="{ax:.9g} 0 {-rover.chassis_height:.9g}">
          <joint name="roll_{name}" type="hinge" axis="1 0 0" limited="true"
                 range="{-roll_range:.9g} {roll_range:.9g}"
                 stiffness="{rover.roll_stiffness:.9g}" damping="{rover.roll_damping:.9g}"/>
          <geom name="axle_{name}" type="cylinder" zaxis="0 1 0"
                size="{rover.axle_radius:.9g} {0.5 * rover.axle_length:.9g}"
                mass="{rover.axle_mass:.9g}" {no_collision}/>{"".join(wheels)}
        </body>"""
        )
    motors = "".join(
        f"""
    <velocity name="motor_{w}" joint="wheel_{w}" kv="{wheel_kv:.9g}" forcelimited="true"
              forcerange="{-torque_limit:.9g} {torque_limit:.9g}"/>"""
        for w in WHEEL_NAMES
    )
    return f"""<mujoco model="warp_rover six-wheel">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{dt:.9g}" gravity="0 0 {-GRAVITY:.9g}" integrator="implicitfast"
          cone="elliptic"/>{asset}
  <worldbody>
    {terrain} friction="{friction}" contype="1" conaffinity="0"/>
    <body name="chassis" pos="{x0:.9g} {y0:.9g} {z0:.9g}" quat="{quat}">
      <freejoint name="root"/>
      <geom name="chassis" type="box" size="{cx:.9g} {cy:.9g} {cz:.9g}"
            mass="{rover.chassis_mass:.9g}" {no_collision}/>{"".join(axles)}
    </body>
  </worldbody>
  <actuator>{motors}
  </actuator>
</mujoco>
"""


def build_model(heights: np.ndarray, spacing: float, **options):
    """Compiled ``mujoco.MjModel`` of :func:`build_mjcf` with the heights loaded.

    ``options`` are the keyword options of :func:`build_mjcf`.
    """
    mujoco = _import_mujoco()
    heights = _check_grid(heights, spacing)
    model = mujoco.MjModel.from_xml_string(build_mjcf(heights, spacing, **options))
    if model.nhfield:
        model.hfield_data[:] = _normalised(heights).ravel()
    return model


def settle(model, *, seconds: float = 1.0):
    """A new ``mujoco.MjData`` after ``seconds`` [s] at rest, wheels held at zero speed."""
    mujoco = _import_mujoco()
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.0
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return data


def wheel_contact_forces(model, data) -> tuple[np.ndarray, float]:
    """Contact forces on the wheels in the current state.

    Returns:
        (normal, vertical): the normal contact force on each wheel [N], shape (6,), in
        WHEEL_NAMES order (summed over the wheel's contacts), and the upward component of
        the total contact force on the wheels [N], normal and friction parts together.
    """
    mujoco = _import_mujoco()
    wheel_of_geom = {
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wheel_{w}"): k
        for k, w in enumerate(WHEEL_NAMES)
    }
    normal = np.zeros(len(WHEEL_NAMES))
    vertical = 0.0
    force = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.geom2 in wheel_of_geom:
            wheel, sign = wheel_of_geom[contact.geom2], 1.0
        elif contact.geom1 in wheel_of_geom:
            wheel, sign = wheel_of_geom[contact.geom1], -1.0
        else:
            continue
        mujoco.mj_contactForce(model, data, i, force)
        normal[wheel] += force[0]
        # frame rows are the normal (geom1 -> geom2) and the two tangents, in world axes.
        world = contact.frame.reshape(3, 3).T @ force[:3]
        vertical += sign * world[2]
    return normal, vertical


def settle_loads(
    heights: np.ndarray,
    spacing: float,
    *,
    seconds: float = 1.5,
    window: float = 0.2,
    **options,
) -> dict:
    """Wheel loads at rest, a cross-check that the contacts carry the weight.

    Builds the model (``options`` as in :func:`build_mjcf`), lets it settle for
    ``seconds`` [s] with the wheels held, then averages the contact forces over the next
    ``window`` [s]. At rest the upward contact force equals m·g; on flat ground so does
    the sum of the normal forces.

    Returns:
        JSON-able dict: ``weight_n`` (m·g), ``wheel_normal_force_n`` (6 floats),
        ``total_normal_force_n``, ``total_vertical_force_n``, ``relative_error`` (of the
        vertical total against m·g) and ``contact_count``.
    """
    mujoco = _import_mujoco()
    model = build_model(heights, spacing, **options)
    data = settle(model, seconds=seconds)
    steps = max(1, round(window / model.opt.timestep))
    normal_sum = np.zeros(len(WHEEL_NAMES))
    vertical_sum = 0.0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        normal, vertical = wheel_contact_forces(model, data)
        normal_sum += normal
        vertical_sum += vertical
    normal_mean = normal_sum / steps
    vertical_mean = vertical_sum / steps
    weight = float(model.body_mass.sum()) * float(np.linalg.norm(model.opt.gravity))
    return {
        "weight_n": weight,
        "wheel_normal_force_n": normal_mean.tolist(),
        "total_normal_force_n": float(normal_mean.sum()),
        "total_vertical_force_n": float(vertical_mean),
        "relative_error": float(abs(vertical_mean - weight) / weight),
        "contact_count": int(data.ncon),
    }


def forward_speed(model, data) -> float:
    """Speed of the chassis centre along the chassis x axis [m/s]."""
    mujoco = _import_mujoco()
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "root")
    qpos, qvel = model.jnt_qposadr[root], model.jnt_dofadr[root]
    w, x, y, z = data.qpos[qpos + 3 : qpos + 7]
    # First column of the rotation matrix of (w, x, y, z): the chassis x axis in world.
    axis = np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)])
    # A free joint's linear velocity is in world axes.
    return float(data.qvel[qvel : qvel + 3] @ axis)


def _wheel_target(model, speed: float) -> float:
    """Wheel speed [rad/s] that rolls at ``speed`` [m/s] without slip."""
    mujoco = _import_mujoco()
    wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_fl")
    return speed / float(model.geom_size[wheel, 0])


def drive_straight(model, data, *, speed: float, seconds: float) -> float:
    """Drive all six wheels at ``speed`` [m/s] for ``seconds`` [s], stepping ``data``.

    Returns:
        The forward speed reached [m/s] (:func:`forward_speed`).
    """
    mujoco = _import_mujoco()
    data.ctrl[:] = _wheel_target(model, speed)
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
    return forward_speed(model, data)


def measure(
    heights: np.ndarray,
    spacing: float,
    *,
    threads: tuple[int, ...] = (1, 2),
    batch: int = 32,
    seconds: float = 2.0,
    speed: float = 1.0,
    settle_seconds: float = 1.0,
    **options,
) -> dict:
    """Throughput of ``mujoco.rollout`` driving the rover straight, on each thread count.

    The model is built (``options`` as in :func:`build_mjcf`) and settled at rest for
    ``settle_seconds``; from that state ``batch`` identical rollouts of ``seconds`` [s]
    drive every wheel at ``speed / wheel_radius``. Per thread count, one warm-up rollout
    of the full batch runs first; only the second is timed. Compilation, settling, the
    thread pool's start and the allocation of the inputs and outputs are not timed.

    Returns:
        JSON-able dict: the settings, ``contact_count`` after settling, and ``runs``, one
        entry per thread count with ``wall_s``, ``steps_per_s`` (model steps of the whole
        batch per wall second), ``vehicle_seconds_per_wall_s`` and the forward speed
        reached at the end (``final_forward_speed_mps``: mean, min, max over the batch).
    """
    mujoco = _import_mujoco()
    if batch < 1 or seconds <= 0.0 or not threads or min(threads) < 1:
        raise InputError(
            "measure: expected batch >= 1, seconds > 0 and thread counts >= 1, "
            f"got batch={batch}, seconds={seconds}, threads={threads}"
        )
    model = build_model(heights, spacing, **options)
    data = settle(model, seconds=settle_seconds)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(model, spec)
    state0 = np.empty(nstate)
    mujoco.mj_getState(model, data, state0, spec)
    initial_state = np.tile(state0, (batch, 1))
    initial_warmstart = np.tile(data.qacc_warmstart, (batch, 1))
    dt = float(model.opt.timestep)
    nstep = round(seconds / dt)
    control = np.full((batch, nstep, model.nu), _wheel_target(model, speed))
    states = np.empty((batch, nstep, nstate))
    scratch = mujoco.MjData(model)

    runs = []
    for nthread in threads:
        datas = [mujoco.MjData(model) for _ in range(nthread)]
        # nthread 0 runs on the calling thread, the honest single-thread figure.
        with mujoco.rollout.Rollout(nthread=nthread if nthread > 1 else 0) as pool:
            for _ in range(2):
                start = time.perf_counter()
                pool.rollout(
                    model,
                    datas,
                    initial_state,
                    control,
                    initial_warmstart=initial_warmstart,
                    state=states,
                )
                wall = time.perf_counter() - start
        final = []
        for b in range(batch):
            mujoco.mj_setState(model, scratch, states[b, -1], spec)
            final.append(forward_speed(model, scratch))
        runs.append(
            {
                "threads": int(nthread),
                "wall_s": wall,
                "steps_per_s": batch * nstep / wall,
                "vehicle_seconds_per_wall_s": batch * nstep * dt / wall,
                "final_forward_speed_mps": {
                    "mean": float(np.mean(final)),
                    "min": float(np.min(final)),
                    "max": float(np.max(final)),
                },
            }
        )
    return {
        "engine": "mujoco",
        "mujoco_version": mujoco.__version__,
        "integrator": "implicitfast",
        "cone": "elliptic",
        "ground": Ground(options.get("ground", Ground.HFIELD)).value,
        "wheel_kv": float(model.actuator_gainprm[0, 0]),
        "torque_limit_nm": float(model.actuator_forcerange[0, 1]),
        "mu": float(model.geom_friction[0, 0]),
        "dt_s": dt,
        "batch": int(batch),
        "seconds": nstep * dt,
        "nstep": int(nstep),
        "speed_command_mps": float(speed),
        "terrain": {
            "shape": [int(n) for n in np.shape(heights)],
            "spacing_m": float(spacing),
            "relief_m": float(np.ptp(heights)),
        },
        "contact_count": int(data.ncon),
        "runs": runs,
    }
