"""The parameter discipline of every Warp kernel and function in ``kernels/`` (as MuJoCo
Warp's kernel analyser checks it), read from the source:

- an array a kernel writes is suffixed ``_out``, or sits in a parameter group whose
  comment says ``in/out`` (state read and updated in place);
- an ``_out`` array, and every array of an ``in/out`` group, is written;
- a kernel lists every array it only reads before every array it writes, so its launch
  splits them into ``inputs=`` and ``outputs=``;
- settings come in ``@wp.struct``s: a kernel takes at most two loose scalars.

Writes are ``a[...] = ...``, ``a[...] += ...`` (also on a component, ``a[...][lane] +=
...``), ``wp.atomic_*(a, ...)``, and passing ``a`` to a function that writes that
parameter: one of the same module, or one it imports from another kernel module
(``kernels.step_loop`` calls the per-rollout functions of the step's kernels).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import warp_rover.kernels

KERNEL_DIR = Path(warp_rover.kernels.__file__).parent
MODULES = sorted(p for p in KERNEL_DIR.glob("*.py") if p.name not in ("__init__.py", "types.py"))
_ARRAY = re.compile(r"^wp\.array(\dd)?\[")
_SCALARS = {"float", "int", "wp.float32", "wp.int32", "wp.uint64"}


def _decorator(fn: ast.FunctionDef) -> str | None:
    for d in fn.decorator_list:
        name = ast.unparse(d)
        if name in ("wp.kernel", "wp.func"):
            return name
    return None


def _groups(fn: ast.FunctionDef, lines: list[str]) -> dict[str, str]:
    """The comment heading the group of each parameter ("" before any)."""
    out, heading = {}, ""
    by_line = {a.lineno: a.arg for a in fn.args.args}
    for n in range(fn.lineno, fn.body[0].lineno):
        text = lines[n - 1].strip()
        if text.startswith("#"):
            heading = text
        elif n in by_line:
            out[by_line[n]] = heading
    return out


def _direct_writes(fn: ast.FunctionDef) -> tuple[set[str], list[tuple[str, list]]]:
    """Names written by subscript stores or atomics, and the calls made (callee, args)."""
    written, calls = set(), []
    for node in ast.walk(fn):
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AugAssign):
            targets = [node.target]
        for t in targets:
            # a[i] = ..., and a[i][lane] += ... (a component of an array's vector)
            while isinstance(t, ast.Subscript) and isinstance(t.value, ast.Subscript):
                t = t.value
            if isinstance(t, ast.Subscript) and isinstance(t.value, ast.Name):
                written.add(t.value.id)
        if isinstance(node, ast.Call):
            callee = ast.unparse(node.func)
            if callee.startswith("wp.atomic_") and isinstance(node.args[0], ast.Name):
                written.add(node.args[0].id)
            calls.append((callee, node.args))
    return written, calls


def _imported(tree: ast.Module, seen: frozenset[str]) -> dict[str, dict]:
    """The functions a kernel module imports from its sibling modules (``from .x import
    f``), analysed in their own module."""
    out = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
            path = KERNEL_DIR / f"{node.module}.py"
            if path.name in seen or not path.exists():
                continue
            theirs = _analyse(path, seen)
            out.update({a.name: theirs[a.name] for a in node.names if a.name in theirs})
    return out


def _analyse(path: Path, seen: frozenset[str] = frozenset()) -> dict[str, dict]:
    """Per kernel or function: decorator, parameters, annotations, groups, written."""
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    tree = ast.parse(source)
    imported = _imported(tree, seen | {path.name})
    info = {}
    for fn in tree.body:
        if not isinstance(fn, ast.FunctionDef) or _decorator(fn) is None:
            continue
        written, calls = _direct_writes(fn)
        info[fn.name] = {
            "kind": _decorator(fn),
            "params": [a.arg for a in fn.args.args],
            "annotation": {a.arg: ast.unparse(a.annotation) for a in fn.args.args},
            "groups": _groups(fn, lines),
            "written": written,
            "calls": calls,
        }
    # Writes through same-module and imported functions, to a fixpoint.
    callees = {**imported, **info}
    changed = True
    while changed:
        changed = False
        for f in info.values():
            for callee, args in f["calls"]:
                if callee not in callees:
                    continue
                for arg, param in zip(args, callees[callee]["params"]):
                    if (
                        isinstance(arg, ast.Name)
                        and param in callees[callee]["written"]
                        and arg.id in f["params"]
                        and arg.id not in f["written"]
                    ):
                        f["written"].add(arg.id)
                        changed = True
    return info


def _functions() -> list:
    return [
        pytest.param(f, id=f"{path.stem}.{name}")
        for path in MODULES
        for name, f in _analyse(path).items()
    ]


def test_every_kernel_module_has_kernels_or_functions():
    """The analyser sees every kernel module (a module it cannot parse would pass the
    checks below vacuously): each has at least one ``@wp.kernel`` or ``@wp.func``, and
    all together hold the twelve kernels of the project."""
    kernels = set()
    for path in MODULES:
        info = _analyse(path)
        assert info, path.name
        kernels |= {name for name, f in info.items() if f["kind"] == "wp.kernel"}
    assert kernels == {
        "control_step", "wheel_contact", "terrain_step", "terrain_active_set", "vehicle_step",
        "kinetic_damping", "sample_surface", "place_configurations", "sample_heights",
        "eval_dubins_csc", "cast_down", "step_loop",
    }  # fmt: skip


@pytest.mark.parametrize("f", _functions())
def test_written_arrays_are_marked_and_marked_arrays_written(f):
    """Every array parameter it writes ends in ``_out`` or is in an ``in/out`` group;
    every ``_out`` parameter and every ``in/out`` parameter is written."""
    arrays = [p for p in f["params"] if _ARRAY.match(f["annotation"][p])]
    for p in arrays:
        in_out = "in/out" in f["groups"].get(p, "").lower()
        if p in f["written"]:
            assert p.endswith("_out") or in_out, f"{p} is written but not marked"
        else:
            assert not p.endswith("_out"), f"{p} is suffixed _out but never written"
            assert not in_out, f"{p} is in an in/out group but never written"


@pytest.mark.parametrize("f", [p for p in _functions() if p.values[0]["kind"] == "wp.kernel"])
def test_kernels_read_before_they_write_and_take_structs(f):
    """A kernel's read-only parameters all come before its written ones (the launch's
    ``inputs=`` then ``outputs=``), and it takes at most two loose scalars: the rest of
    its settings come in a ``@wp.struct``."""
    written = [i for i, p in enumerate(f["params"]) if p in f["written"]]
    read_only = [i for i, p in enumerate(f["params"]) if p not in f["written"]]
    assert written, "a kernel that writes nothing"
    assert max(read_only) < min(written), f["params"]
    scalars = [p for p in f["params"] if f["annotation"][p] in _SCALARS]
    assert len(scalars) <= 2, scalars
