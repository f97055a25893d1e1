"""The ``warp-rover`` command line. Exit codes: 0 success, 1 no plan, 2 bad input."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import InputError

__all__ = ["main"]


def _cmd_terrain(args) -> int:
    from .scene import load_scene
    from .terrain_cli import run_terrain

    scene = load_scene(args.scene)
    return run_terrain(scene, Path(args.out), quiet=args.quiet)


def _cmd_scenes(args) -> int:
    from .scene import bundled_scene_names, load_scene

    for name in bundled_scene_names():
        s = load_scene(name)
        print(f"{name:28s} {s.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="warp-rover",
        description="Physics-in-the-loop motion planning for a six-wheeled off-road rover.",
    )
    sub = p.add_subparsers(dest="command", required=True)

    t = sub.add_parser("terrain", help="build the terrain model, print and write its summary")
    t.add_argument("scene", help="scene file or bundled scene name")
    t.add_argument("--out", default="out", help="output folder (default: out)")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=_cmd_terrain)

    s = sub.add_parser("scenes", help="list the bundled scenes")
    s.set_defaults(func=_cmd_scenes)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except InputError as e:
        print(f"warp-rover: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
