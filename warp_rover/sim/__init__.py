"""The batched simulator: B rollouts stepped together by the Warp kernels (``simulator``),
what it takes and returns (``types``), and a driver for the terrain kernel alone
(``terrain_batch``)."""

from .simulator import RolloutBatch, Simulator
from .types import RolloutResult, RolloutSpec, Trajectory, record_every, record_rate_hz

__all__ = [
    "RolloutBatch",
    "RolloutResult",
    "RolloutSpec",
    "Simulator",
    "Trajectory",
    "record_every",
    "record_rate_hz",
]
