"""Benchmark the MuJoCo peer: the six-wheel rover driving straight, batched with rollout.

Runs :func:`warp_rover.bench.mujoco_peer.measure` on three grounds, 40 m x 40 m at 0.1 m
spacing: gentle sine hills (0.3 m), the same grid flat, and a flat plane (MuJoCo's
cheapest ground, the setting of ``shared/reference/rover-mechanics.md``). Also checks that
at rest the wheel contacts carry m·g. Prints one JSON document; exits 1 if a check fails.

    python tools/bench_mujoco.py [--quick] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys

import numpy as np

from warp_rover.bench import mujoco_peer

# Figures of a quick run are only a smoke test: too short to time well.
QUICK = {"batch": 4, "seconds": 0.5}
# Weight carried by the contacts at rest, relative tolerance.
LOAD_TOLERANCE = 0.02
# Speed reached on flat ground, relative tolerance; on hills the speed along the chassis
# axis varies with the rover's pitch, so only flat runs are checked.
SPEED_TOLERANCE = 0.05


def sine_hills(
    size: float = 40.0,
    spacing: float = 0.1,
    *,
    amplitude: float = 0.3,
    wavelength: tuple[float, float] = (8.0, 10.0),
) -> np.ndarray:
    """Heights [m] of gentle hills, shape (n, n), ``heights[j, i]`` at (i, j)·spacing.

    ``amplitude·sin(2πx/λx)·cos(2π(y − size/2)/λy)``: along the centre line y = size/2,
    where the benchmark drives, the profile is a full sine of ``amplitude``; across it the
    ground tilts, so the roll axles work. Largest slope 2π·0.3/8 = 0.24 (13°).
    """
    n = round(size / spacing) + 1
    s = np.arange(n) * spacing
    return (
        amplitude
        * np.sin(2.0 * math.pi * s[None, :] / wavelength[0])
        * np.cos(2.0 * math.pi * (s[:, None] - 0.5 * size) / wavelength[1])
    )


def machine_info() -> dict:
    """CPU model, core counts, Python, NumPy and MuJoCo versions."""
    import mujoco

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        "cpu_model": cpu,
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smoke test: batch 4, 0.5 s")
    parser.add_argument("--out", help="also write the JSON to this file")
    parser.add_argument("--batch", type=int, default=32, help="rollouts per batch")
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated time [s]")
    parser.add_argument("--speed", type=float, default=1.0, help="commanded speed [m/s]")
    parser.add_argument(
        "--threads", type=int, nargs="+", default=[1, 2], help="thread counts to time"
    )
    args = parser.parse_args(argv)

    batch, seconds = (
        (QUICK["batch"], QUICK["seconds"]) if args.quick else (args.batch, args.seconds)
    )
    spacing = 0.1
    hills = sine_hills(40.0, spacing)
    flat = np.zeros_like(hills)
    grounds = {
        "hills_hfield": (hills, mujoco_peer.Ground.HFIELD),
        "flat_hfield": (flat, mujoco_peer.Ground.HFIELD),
        "flat_plane": (flat, mujoco_peer.Ground.PLANE),
    }

    failures = []
    results = {}
    for name, (heights, ground) in grounds.items():
        loads = mujoco_peer.settle_loads(heights, spacing, ground=ground)
        if loads["relative_error"] > LOAD_TOLERANCE:
            failures.append(f"{name}: contacts carry {loads['total_vertical_force_n']:.1f} N")
        figures = mujoco_peer.measure(
            heights,
            spacing,
            threads=tuple(args.threads),
            batch=batch,
            seconds=seconds,
            speed=args.speed,
            ground=ground,
        )
        if heights is flat and seconds >= 1.0:
            for run in figures["runs"]:
                reached = run["final_forward_speed_mps"]["mean"]
                if abs(reached - args.speed) > SPEED_TOLERANCE * abs(args.speed):
                    failures.append(f"{name}: reached {reached:.3f} m/s")
        results[name] = {"settle_loads": loads, **figures}

    report = {
        "benchmark": "mujoco_peer straight drive",
        "quick": bool(args.quick),
        "machine": machine_info(),
        "results": results,
        "failures": failures,
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    if failures:
        print("FAILED: " + "; ".join(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
