"""``warp-rover terrain``: build the terrain model and write its summary."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_path
from ..scene import Scene
from ..terrain.model import TerrainModel, build_terrain

__all__ = ["run_terrain", "terrain_summary"]


def terrain_summary(scene: Scene, model: TerrainModel) -> dict:
    """The ``terrain.json`` document of DESIGN.md (plus the envelope error), with the
    terrain's datum keys."""
    hf = model.heightfield
    return {
        "scene": scene.name,
        "particle_count": model.particle_count,
        "spacing_m": hf.spacing,
        "origin": list(hf.origin),
        "size_m": list(hf.size),
        "height_range_m": [float(hf.heights.min()), float(hf.heights.max())],
        "covering_max_error_m": model.covering_max_error_m,
        "envelope_max_error_m": model.envelope_max_error_m,
        "sphere_radius_m": model.sphere_radius,
        "particle_mass_kg": model.particle_mass,
        "mu_range": [float(model.mu.min()), float(model.mu.max())],
        "connector_count": model.connector_count,
        **hf.datum.as_dict(),
    }


def run_terrain(scene: Scene, out: Path, *, quiet: bool = False) -> int:
    model = build_terrain(scene)
    summary = terrain_summary(scene, model)
    # Build everything first, then write both to temporary files and rename them last,
    # so a failure leaves neither behind.
    heights = model.heightfield.heights.astype(np.float32)
    with (
        atomic_path(out / "heightfield.npy") as tmp_npy,
        atomic_path(out / "terrain.json") as tmp_json,
    ):
        np.save(tmp_npy, heights)
        tmp_json.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    if not quiet:
        s = summary
        print(
            f"{scene.name}: {s['particle_count']} particles at {s['spacing_m']} m over "
            f"{s['size_m'][0]:.1f} x {s['size_m'][1]:.1f} m, heights "
            f"{s['height_range_m'][0]:.2f}..{s['height_range_m'][1]:.2f} m, covering error "
            f"{s['covering_max_error_m'] * 100:.2f} cm, mu {s['mu_range'][0]:.2f}.."
            f"{s['mu_range'][1]:.2f}, {s['connector_count']} connectors -> {out}",
            file=sys.stderr,
        )
    return 0
