"""The batched simulator: B rollouts stepped together by the Warp kernels.

``types``: what it takes and returns. ``arrays``: the device arrays, in named groups.
``launches``: one launch function per kernel. ``packing``: specs into arrays, arrays
into results. ``rollout_batch``: one batch (load, run, results). ``simulator``: lists of
rollouts over host threads. ``terrain_batch``: a driver for the terrain kernel alone.
"""

from .rollout_batch import RolloutBatch
from .simulator import Simulator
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
