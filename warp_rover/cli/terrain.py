"""``warp-rover terrain``: build the terrain model and write its summary."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..scene import Scene
from ..terrain.model import DISPLAY_NODES, FULL_MAP_LIMIT, DisplayGrid, TerrainModel, build_terrain

__all__ = ["run_terrain", "terrain_summary"]


def terrain_summary(scene: Scene, model: TerrainModel, grid: DisplayGrid | None = None) -> dict:
    """The ``terrain.json`` document of DESIGN.md (plus the envelope error, the tile
    counters and the height model's own resolution), with the terrain's datum keys.
    ``grid``: the sampled map the ranges come from (default ``model.display_grid()``)."""
    hf = model.heightfield
    grid = grid if grid is not None else model.display_grid()
    return {
        "scene": scene.name,
        "particle_count": model.particles_built,
        "grid_particle_count": model.particle_count,
        "spacing_m": model.spacing,
        "origin": list(hf.map_origin),
        "size_m": list(model.size),
        "extent_m": [
            float(hf.map_origin[0]),
            float(hf.map_origin[1]),
            float(hf.map_origin[0] + model.size[0]),
            float(hf.map_origin[1] + model.size[1]),
        ],
        "height_model": {
            "spacing_m": hf.spacing,
            "shape": list(hf.heights.shape),
            "origin": [float(v) for v in hf.origin],
        },
        "heightfield_spacing_m": grid.spacing,
        "heightfield_stride": grid.stride,
        "tiles": model.tiles.stats(),
        "height_range_m": [float(grid.heights.min()), float(grid.heights.max())],
        "covering_max_error_m": model.covering_max_error_m,
        "envelope_max_error_m": model.envelope_max_error_m,
        "sphere_radius_m": model.sphere_radius,
        "particle_mass_kg": model.particle_mass,
        "mu_range": [float(grid.mu.min()), float(grid.mu.max())],
        "connector_count": model.connector_count,
        **hf.datum.as_dict(),
    }


def run_terrain(scene: Scene, out: Path, *, quiet: bool = False) -> int:
    model = build_terrain(scene)
    # A map small enough is built whole (every particle); a larger one only where the
    # covering measure sampled it. heightfield.npy: the particle spacing up to
    # FULL_MAP_LIMIT nodes; past that every stride-th node, the smallest stride that
    # keeps DISPLAY_NODES nodes (4 MB; on the whole Jezero DTM 3.8 m, about the DEM's own
    # 3.7 m cells, so nothing the source holds is lost), and terrain.json says the spacing
    # and stride. Sampling a 20-million-node grid would take half a minute there.
    if model.particle_count <= FULL_MAP_LIMIT:
        model.node_heights()
        grid = model.display_grid(max_nodes=FULL_MAP_LIMIT)
    else:
        grid = model.display_grid(max_nodes=DISPLAY_NODES)
    summary = terrain_summary(scene, model, grid)
    # Build everything first, then write both to temporary files and rename them last,
    # so a failure leaves neither behind.
    heights = grid.heights.astype(np.float32)
    with (
        atomic_path(out / "heightfield.npy") as tmp_npy,
        atomic_path(out / "terrain.json") as tmp_json,
    ):
        np.save(tmp_npy, heights)
        tmp_json.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if not quiet:
        s = summary
        print(
            f"{scene.name}: {s['particle_count']} of {s['grid_particle_count']} particles built "
            f"at {s['spacing_m']} m over "
            f"{s['size_m'][0]:.1f} x {s['size_m'][1]:.1f} m, heights "
            f"{s['height_range_m'][0]:.2f}..{s['height_range_m'][1]:.2f} m, covering error "
            f"{s['covering_max_error_m'] * 100:.2f} cm, mu {s['mu_range'][0]:.2f}.."
            f"{s['mu_range'][1]:.2f}, {s['connector_count']} connectors -> {out}",
            file=sys.stderr,
        )
    return 0
