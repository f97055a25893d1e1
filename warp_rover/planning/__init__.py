"""The two-level planner: nominal segments (``segments``), analytic paths (``dubins``,
``reeds_shepp``), batched edge rollouts (``rollout``) and the A* search (``search``)."""

from .rollout import edge_corridor, edge_spec, rollout_edges
from .search import EdgeRecord, Node, Planner, PlanResult, plan
from .segments import Edge, Segment, nominal_duration, path_segments, sample_segments, segment_end

__all__ = [
    "Edge",
    "EdgeRecord",
    "Node",
    "PlanResult",
    "Planner",
    "Segment",
    "edge_corridor",
    "edge_spec",
    "nominal_duration",
    "path_segments",
    "plan",
    "rollout_edges",
    "sample_segments",
    "segment_end",
]
