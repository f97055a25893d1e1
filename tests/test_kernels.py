"""Kernels alone, driven through their launch functions (``warp_rover.sim.launches``):
the wheel–terrain contact automaton with one wheel and one particle, and the Newton–Euler
integration of free rigid bodies.

Contact set-up: wheel 0 (radius 0.25 m, width 0.2 m, axle along y) stands 5 mm deep on
one particle (shell radius 2 cm, μ = 0.5) with the default contact law of
``SimulationParams``; the other five wheels are far off the map. Nothing is integrated,
so the normal force F_n = k_n · 5 mm stays the same, and a tangential wheel velocity
v_t is imposed directly: the GRIP anchor then stretches by v_t·dt per step.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from warp_rover.kernels.bodies import BodyParams
from warp_rover.kernels.contact import ContactParams
from warp_rover.kernels.types import BODY_COUNT, FIRST_WHEEL, WHEEL_COUNT, ContactState, WheelMode
from warp_rover.params import SimulationParams
from warp_rover.sim.arrays import BatchArrays, BatchShape, StaticArrays, zeros
from warp_rover.sim.launches import launch_contact, launch_vehicle
from warp_rover.vehicle.quat import quat_rotate

DEVICE = "cpu"
SIM = SimulationParams()
MU = 0.5
NX = NY = 40
SPACING = 0.1
CELL = (20, 20)  # grid cell (i, j) of the particle
PARTICLE = np.array([CELL[0] * SPACING, CELL[1] * SPACING, 0.0])
WHEEL_RADIUS = 0.25
SPHERE_RADIUS = 0.02
PENETRATION = 0.005


# --------------------------------------------------------------------------- contact


def _contact_params() -> ContactParams:
    params = ContactParams()
    params.grid_nx, params.grid_ny, params.spacing = NX, NY, SPACING
    params.sphere_radius = SPHERE_RADIUS
    params.wheel_radius = WHEEL_RADIUS
    params.wheel_half_width = 0.1
    params.contact_ke, params.contact_kd = SIM.contact_stiffness, SIM.contact_damping
    params.tangent_ke, params.tangent_kd = SIM.tangential_stiffness, SIM.tangential_damping
    params.grip_length, params.regrip_speed = SIM.grip_length, SIM.regrip_speed
    params.dt = SIM.dt
    return params


class OneWheelOneParticle:
    """Wheel 0 on one particle; ``step`` runs ``wheel_contact`` once."""

    def __init__(self, state: ContactState, delta, wheel_velocity=(0.0, 0.0, 0.0)):
        self.params = _contact_params()
        self.mu = wp.array(np.full(NX * NY, MU, np.float32), dtype=float, device=DEVICE)
        a = BatchArrays.allocate(BatchShape(1, 1, (1, 1), 1, 1), DEVICE)
        self.arrays = a
        a.status.rollout_active.fill_(1)
        a.contacts.window_origin.assign(np.array([CELL], np.int32))
        a.contacts.window_slot.zero_()  # the one window cell holds slot 0
        a.particles.particle_gid.fill_(CELL[1] * NX + CELL[0])
        a.particles.particle_q[0].assign(PARTICLE[None, None].astype(np.float32))
        body_x = np.full((1, BODY_COUNT, 3), 100.0)  # off the map: no candidate cells
        height = WHEEL_RADIUS + SPHERE_RADIUS - PENETRATION
        body_x[0, FIRST_WHEEL] = PARTICLE + np.array([0.0, 0.0, height])
        a.bodies.body_x.assign(body_x.astype(np.float32))
        a.bodies.body_quat.assign(np.tile(np.float32([0, 0, 0, 1]), (1, BODY_COUNT, 1)))
        body_v = np.zeros((1, BODY_COUNT, 3), np.float32)
        body_v[0, FIRST_WHEEL] = wheel_velocity
        a.bodies.body_v.assign(body_v)
        a.contacts.contact_state.fill_(int(state))
        a.contacts.contact_delta.assign(np.asarray(delta, np.float32)[None, None])
        a.contacts.contact_owner.fill_(0 if state != ContactState.NONE else -1)

    def step(self):
        a = self.arrays
        a.particles.particle_f.zero_()  # as the terrain step leaves it
        launch_contact(
            self.params, self.mu, a.status, a.bodies, a.particles, a.contacts, a.wheels, cur=0
        )
        return self

    @property
    def state(self) -> int:
        return int(self.arrays.contacts.contact_state.numpy()[0, 0])

    @property
    def delta(self) -> np.ndarray:
        return self.arrays.contacts.contact_delta.numpy()[0, 0].astype(np.float64)

    @property
    def force(self) -> np.ndarray:
        """Terrain force on wheel 0 [N]: (tangential x, tangential y, normal z)."""
        return self.arrays.wheels.wheel_f.numpy()[0, 0].astype(np.float64)

    @property
    def normal_force(self) -> float:
        return float(self.arrays.wheels.wheel_load.numpy()[0, 0])


@pytest.fixture(scope="module")
def normal_force() -> float:
    """F_n [N] of the set-up, as the kernel computes it (k_n · 5 mm = 1000 N)."""
    f_n = OneWheelOneParticle(ContactState.NONE, (0.0, 0.0, 0.0)).step().normal_force
    assert f_n == pytest.approx(SIM.contact_stiffness * PENETRATION, rel=1e-4)
    return f_n


def _grip_stiffness(f_n: float) -> float:
    return max(SIM.tangential_stiffness, f_n / SIM.grip_length)


@pytest.mark.parametrize("load", [0.999, 1.001])
def test_grip_holds_below_the_friction_limit_and_slides_above(normal_force, load):
    """A GRIP contact at rest whose anchor carries a tangential force ``load`` x μ·F_n:
    at 0.999 it stays in GRIP, the anchor does not move (no slip growth: the same
    displacement to float32 precision) and F_t = -k_t·δ; at 1.001 it switches to SLIDE
    with |F_t| = μ·F_n (relative 1e-5) against the anchor, which slips back to the
    friction limit (δ = -F_t / k_t). The reaction on the particle is -F."""
    k_t = _grip_stiffness(normal_force)
    delta = np.array([load * MU * normal_force / k_t, 0.0, 0.0])
    c = OneWheelOneParticle(ContactState.GRIP, delta).step()
    f_t = c.force[:2]
    assert c.force[2] == pytest.approx(normal_force, rel=1e-6)
    if load < 1.0:
        assert c.state == ContactState.GRIP
        np.testing.assert_allclose(c.delta, delta, rtol=1e-6)
        np.testing.assert_allclose(f_t, -k_t * delta[:2], rtol=1e-5)
        assert np.linalg.norm(f_t) < MU * normal_force
    else:
        assert c.state == ContactState.SLIDE
        assert np.linalg.norm(f_t) == pytest.approx(MU * normal_force, rel=1e-5)
        assert f_t[0] < 0.0 and f_t[1] == 0.0
        np.testing.assert_allclose(c.delta[:2], -f_t / k_t, rtol=1e-5)
    particle_f = c.arrays.particles.particle_f.numpy()[0, 0]
    np.testing.assert_allclose(particle_f, -c.force, rtol=1e-6)


def test_grip_stretches_without_slip_then_slides_at_mu_fn(normal_force):
    """Under an imposed tangential velocity v_t = 0.02 m/s (above the regrip speed) the
    GRIP anchor stretches by exactly v_t·dt per step (no slip: within 1e-4 relative of
    k·v_t·dt after k steps) and F_t = -(k_t·δ + c_t·v_t), until the first step at which
    that would exceed μ·F_n: there the contact switches to SLIDE, and from then on
    |F_t| = μ·F_n (relative 1e-5), opposing v_t."""
    v_t = 0.02
    k_t = _grip_stiffness(normal_force)
    c = OneWheelOneParticle(ContactState.NONE, (0.0, 0.0, 0.0), wheel_velocity=(v_t, 0, 0))
    limit = MU * normal_force
    # Steps until the spring and damper reach the limit: k_t·k·v_t·dt + c_t·v_t > μ·F_n.
    switch = int(np.floor((limit - SIM.tangential_damping * v_t) / (k_t * v_t * SIM.dt))) + 1
    for k in range(1, switch + 5):
        c.step()
        f_t = c.force[0]
        if k < switch:
            assert c.state == ContactState.GRIP, k
            assert c.delta[0] == pytest.approx(k * v_t * SIM.dt, rel=1e-4), k
            expected = -(k_t * k * v_t * SIM.dt + SIM.tangential_damping * v_t)
            assert f_t == pytest.approx(expected, rel=1e-4), k
        else:
            assert c.state == ContactState.SLIDE, k
            assert f_t == pytest.approx(-limit, rel=1e-5), k


def test_slide_regrips_below_regrip_speed(normal_force):
    """SLIDE with the anchor at half the friction limit (the load rose since it slid):
    at a sliding speed of half ``regrip_speed`` it regrips, and GRIP's spring-damper
    F_t = -k_t·(δ + v_t·dt) - c_t·v_t (relative 1e-5) holds it; at twice the regrip speed
    in the same direction it keeps sliding at |F_t| = μ·F_n."""
    k_t = _grip_stiffness(normal_force)
    delta = np.array([0.5 * MU * normal_force / k_t, 0.0, 0.0])
    slow = 0.5 * SIM.regrip_speed
    c = OneWheelOneParticle(ContactState.SLIDE, delta, wheel_velocity=(slow, 0, 0)).step()
    assert c.state == ContactState.GRIP
    expected = -k_t * (delta[0] + slow * SIM.dt) - SIM.tangential_damping * slow
    assert c.force[0] == pytest.approx(expected, rel=1e-5)
    fast = 2.0 * SIM.regrip_speed
    c = OneWheelOneParticle(ContactState.SLIDE, delta, wheel_velocity=(fast, 0, 0)).step()
    assert c.state == ContactState.SLIDE
    assert c.force[0] == pytest.approx(-MU * normal_force, rel=1e-5)


def test_slide_regrips_when_the_sliding_velocity_reverses(normal_force):
    """SLIDE with the anchor at the friction limit (it slid along +x) and a sliding
    velocity that turned to -x at twice the regrip speed: the slide passed through zero
    within the step, so the contact regrips with the anchor carrying the friction force,
    F_t = -k_t·(δ + v_t·dt) - c_t·v_t (relative 1e-5), now below μ·F_n."""
    k_t = _grip_stiffness(normal_force)
    delta = np.array([MU * normal_force / k_t, 0.0, 0.0])
    v_t = -2.0 * SIM.regrip_speed
    c = OneWheelOneParticle(ContactState.SLIDE, delta, wheel_velocity=(v_t, 0, 0)).step()
    assert c.state == ContactState.GRIP
    expected = -k_t * (delta[0] + v_t * SIM.dt) - SIM.tangential_damping * v_t
    assert c.force[0] == pytest.approx(expected, rel=1e-5)
    assert abs(c.force[0]) < MU * normal_force


# --------------------------------------------------------------------------- bodies

FREE_DT = 1.0e-3
FREE_SECONDS = 0.5
# Ten free bodies, each with its own principal inertias [kg·m²], orientation and spin.
_RNG = np.random.default_rng(3)
INERTIA = _RNG.uniform(0.2, 3.0, (BODY_COUNT, 3))
QUAT0 = Rotation.random(BODY_COUNT, random_state=4).as_quat()  # (x, y, z, w)
OMEGA0 = _RNG.uniform(-3.0, 3.0, (BODY_COUNT, 3))  # world frame [rad/s]
X0 = _RNG.uniform(-1.0, 1.0, (BODY_COUNT, 3))
V0 = _RNG.uniform(-1.0, 1.0, (BODY_COUNT, 3))


def _free_body_params(gravity: float, dt: float) -> BodyParams:
    """No joint, suspension, roll or motor term acts (every gain zero, wheels FREE)."""
    params = BodyParams()
    for name in BodyParams.vars:
        setattr(params, name, 0)
    params.roll_limit = 10.0  # no roll stop
    params.gravity = gravity
    params.dt = dt
    return params


def _run_free_bodies(gravity: float, dt: float = FREE_DT) -> BatchArrays:
    """``FREE_SECONDS`` of ``vehicle_step`` at ``dt`` on ten unconnected bodies."""
    empty = np.zeros(0, np.int32)
    static = StaticArrays(
        rest_q=zeros(1, wp.vec3, DEVICE),
        particle_mu=zeros(1, float, DEVICE),
        body_mass=wp.array(np.full(BODY_COUNT, 2.0, np.float32), dtype=float, device=DEVICE),
        body_inertia=wp.array(INERTIA.astype(np.float32), dtype=wp.vec3, device=DEVICE),
        connector_a=wp.array(empty, dtype=wp.int32, device=DEVICE),
        connector_b=wp.array(empty, dtype=wp.int32, device=DEVICE),
        connector_pa=zeros(0, wp.vec3, DEVICE),
        connector_pb=zeros(0, wp.vec3, DEVICE),
    )
    a = BatchArrays.allocate(BatchShape(1, 1, (1, 1), 1, 1), DEVICE)
    a.status.rollout_active.fill_(1)
    a.wheels.wheel_mode.fill_(int(WheelMode.FREE))
    a.bodies.body_x.assign(X0[None].astype(np.float32))
    a.bodies.body_quat.assign(QUAT0[None].astype(np.float32))
    a.bodies.body_v.assign(V0[None].astype(np.float32))
    a.bodies.body_w.assign(OMEGA0[None].astype(np.float32))
    cmd = launch_vehicle(
        _free_body_params(gravity, dt), static, a.status, a.wheels, a.bodies, a.metrics,
        record_cmd=True,
    )  # fmt: skip
    for _ in range(round(FREE_SECONDS / dt)):
        cmd.launch()
    wp.synchronize_device(DEVICE)
    return a


def _world_inertia(quat: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    r = Rotation.from_quat(quat).as_matrix()
    return r @ np.diag(inertia) @ r.T


def _euler_reference(i: int, seconds: float) -> tuple[np.ndarray, Rotation]:
    """World-frame angular velocity and orientation of body i after ``seconds``, by
    solve_ivp (rtol 1e-10) of Euler's equations in the body frame,
    I·dω_b/dt = -ω_b × I·ω_b, with the orientation carried along (dq/dt = ½ q ⊗ ω_b)."""
    inertia = INERTIA[i]
    omega_b0 = Rotation.from_quat(QUAT0[i]).inv().apply(OMEGA0[i])

    def rhs(_t, y):
        w, (qx, qy, qz, qw) = y[:3], y[3:]
        dw = -np.cross(w, inertia * w) / inertia
        dq = 0.5 * np.array(
            [
                qw * w[0] + qy * w[2] - qz * w[1],
                qw * w[1] + qz * w[0] - qx * w[2],
                qw * w[2] + qx * w[1] - qy * w[0],
                -(qx * w[0] + qy * w[1] + qz * w[2]),
            ]
        )
        return np.concatenate([dw, dq])

    y0 = np.concatenate([omega_b0, QUAT0[i]])
    sol = solve_ivp(rhs, (0.0, seconds), y0, rtol=1e-10, atol=1e-12)
    w_b, q = sol.y[:3, -1], sol.y[3:, -1]
    rotation = Rotation.from_quat(q / np.linalg.norm(q))
    return rotation.apply(w_b), rotation


def _spin_errors(a: BatchArrays) -> tuple[np.ndarray, np.ndarray]:
    """Per body: |ω - ω_ref| / |ω₀| and |L - L₀| / |L₀| after ``FREE_SECONDS``."""
    omega = a.bodies.body_w.numpy()[0].astype(np.float64)
    quat = a.bodies.body_quat.numpy()[0].astype(np.float64)
    omega_err, momentum_err = np.zeros(BODY_COUNT), np.zeros(BODY_COUNT)
    for i in range(BODY_COUNT):
        ref, _ = _euler_reference(i, FREE_SECONDS)
        omega_err[i] = np.linalg.norm(omega[i] - ref) / np.linalg.norm(OMEGA0[i])
        l0 = _world_inertia(QUAT0[i], INERTIA[i]) @ OMEGA0[i]
        l1 = _world_inertia(quat[i], INERTIA[i]) @ omega[i]
        momentum_err[i] = np.linalg.norm(l1 - l0) / np.linalg.norm(l0)
    return omega_err, momentum_err


def test_free_body_follows_the_gyroscopic_euler_equations():
    """Ten unconnected bodies without gravity, each with its own principal inertias
    (0.2 to 3 kg·m²), orientation and spin (up to 3 rad/s per axis): after 0.5 s of
    ``vehicle_step`` at dt = 1 ms, each world-frame angular velocity is within 1% of |ω₀|
    of an independent solve_ivp integration of I·ω̇ = -ω × I·ω, and the world-frame
    angular momentum R·I·Rᵀ·ω is conserved within 1% of |L₀|. The integrator is first
    order (explicit in the gyroscopic term): at dt = 0.5 ms the largest ω error is
    between 0.4 and 0.6 of that at 1 ms. Measured: 0.40% and 0.24% at 1 ms, ratio 0.50."""
    omega_err, momentum_err = _spin_errors(_run_free_bodies(gravity=0.0))
    assert omega_err.max() <= 0.01, omega_err
    assert momentum_err.max() <= 0.01, momentum_err
    half_dt, _ = _spin_errors(_run_free_bodies(gravity=0.0, dt=0.5 * FREE_DT))
    assert 0.4 <= half_dt.max() / omega_err.max() <= 0.6


def test_free_fall_is_semi_implicit_euler_of_gravity():
    """With gravity only, the bodies' velocities fall by g·t exactly as the semi-implicit
    Euler scheme has it (v_n = v₀ - n·g·dt) and their positions follow its parabola
    x_n = x₀ + v₀·t - ½·g·t² - ½·g·dt·t, both to float32 rounding (1e-4 m/s, 1e-4 m), so
    within ½·g·dt·t = 2.5 mm of the exact parabola after 0.5 s; gravity puts no torque on
    a body, so the angular velocities are bit-identical to the run without it. Measured:
    1.5e-5 m/s and 1.3e-5 m."""
    g = 9.81
    a = _run_free_bodies(gravity=g)
    t = FREE_SECONDS
    x = a.bodies.body_x.numpy()[0].astype(np.float64)
    v = a.bodies.body_v.numpy()[0].astype(np.float64)
    down = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(v, V0 - g * t * down, atol=1e-4)
    scheme = X0 + V0 * t - (0.5 * g * t * t + 0.5 * g * FREE_DT * t) * down
    np.testing.assert_allclose(x, scheme, atol=1e-4)
    exact = X0 + V0 * t - 0.5 * g * t * t * down
    assert np.abs(x - exact).max() <= 0.5 * g * FREE_DT * t + 1e-4
    no_gravity = _run_free_bodies(gravity=0.0)
    assert np.array_equal(a.bodies.body_w.numpy(), no_gravity.bodies.body_w.numpy())


def test_free_body_rotation_matches_the_reference_orientation():
    """The orientation of each free body after 0.5 s (the ten bodies above, dt = 1 ms)
    turns each body axis to within 0.01 rad of where the solve_ivp reference turns it.
    Measured: at most 0.003 rad."""
    a = _run_free_bodies(gravity=0.0)
    quat = a.bodies.body_quat.numpy()[0].astype(np.float64)
    for i in range(BODY_COUNT):
        _, ref = _euler_reference(i, FREE_SECONDS)
        for axis in np.eye(3):
            got = quat_rotate(quat[i], axis)
            want = ref.apply(axis)
            assert np.arccos(np.clip(got @ want, -1.0, 1.0)) <= 0.01, i


def test_wheel_contact_is_launched_for_every_wheel():
    """``launch_contact`` covers the six wheels of every rollout: with the particle under
    wheel 0 only wheel 0 carries a load, the other five report NONE and zero force."""
    c = OneWheelOneParticle(ContactState.NONE, (0.0, 0.0, 0.0)).step()
    load = c.arrays.wheels.wheel_load.numpy()[0]
    state = c.arrays.wheels.wheel_state.numpy()[0]
    assert load.shape == (WHEEL_COUNT,)
    assert load[0] > 0.0 and np.all(load[1:] == 0.0)
    assert state[0] == ContactState.GRIP and np.all(state[1:] == ContactState.NONE)
