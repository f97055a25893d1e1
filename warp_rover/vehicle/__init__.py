"""The rover: its rigid-body model (``model``), geometric placement on the terrain
(``placement``), the full simulated state a planner node stores (``state``) and the
host-side quaternion helpers (``quat``)."""

from .model import BODY_NAMES, WHEEL_NAMES, VehicleModel, build_vehicle
from .placement import Placement, Placer, body_poses, place
from .state import VehicleState, rest_state

__all__ = [
    "BODY_NAMES",
    "WHEEL_NAMES",
    "Placement",
    "Placer",
    "VehicleModel",
    "VehicleState",
    "body_poses",
    "build_vehicle",
    "place",
    "rest_state",
]
