"""Eight particles at a time: the ``vec8`` lane type of the terrain's SIMD blocks.

The terrain state lives in grid windows whose rows are cut into blocks of ``LANES``
consecutive cells; a kernel thread steps a whole block, each quantity a ``vec8`` (one
value per lane). Warp turns the component-wise operations on a ``vec8`` into loops of 8
that the CPU compiler vectorises (one AVX instruction per operation, sqrt and division
included), where one particle per thread leaves most of each vector register empty. On
a GPU the same code runs eight lanes per thread. The functions here are the lane-wise
operations Warp does not provide for vectors: shifts across a block boundary, sqrt,
selects and masks. A mask is a ``vec8`` of 1.0 (true) and 0.0 (false).
"""

import warp as wp

from .types import LANES

wp.set_module_options({"enable_backward": False})

SIMD_CPU_FLAGS = " ".join(
    [
        flag
        for flag in (wp.config.cpu_compiler_flags or "-march=native").split()
        if "slp-recursion-max-depth" not in flag
    ]
    + ["-mllvm=-slp-recursion-max-depth=32"]
)
"""CPU compiler flags of a module of ``vec8`` code: Warp's defaults with a deeper SLP
vectoriser (trees of depth 32 instead of 4). The terrain step at batch 32 (bench scene,
one thread, same state) takes 1,125 µs with Warp's cap of 4 (the connector arithmetic
stays scalar), 702 µs at LLVM's default 12, 560 µs from 24 up. The string is fixed for a
given Warp configuration, so the module's cache key is stable."""

vec8 = wp.types.vector(length=LANES, dtype=wp.float32)
"""One float per lane of a block."""


@wp.func
def lanes_next(a: vec8, b: vec8) -> vec8:
    """Each lane's right-hand neighbour (+1 along the row): lanes 1..7 of block ``a``,
    then lane 0 of the next block ``b``."""
    return vec8(a[1], a[2], a[3], a[4], a[5], a[6], a[7], b[0])


@wp.func
def lanes_prev(a: vec8, b: vec8) -> vec8:
    """Each lane's left-hand neighbour (-1 along the row) in block ``b``: lane 7 of the
    previous block ``a``, then lanes 0..6 of ``b``."""
    return vec8(a[7], b[0], b[1], b[2], b[3], b[4], b[5], b[6])


@wp.func
def lanes_sqrt(a: vec8) -> vec8:
    """Square root of every lane."""
    return vec8(
        wp.sqrt(a[0]), wp.sqrt(a[1]), wp.sqrt(a[2]), wp.sqrt(a[3]),
        wp.sqrt(a[4]), wp.sqrt(a[5]), wp.sqrt(a[6]), wp.sqrt(a[7]),
    )  # fmt: skip


@wp.func
def lanes_where(mask: vec8, a: vec8, b: vec8) -> vec8:
    """``a`` in the lanes where ``mask`` is set, ``b`` elsewhere (a select, so a NaN or an
    infinity in the lanes not taken does not leak)."""
    return vec8(
        wp.where(mask[0] > 0.0, a[0], b[0]), wp.where(mask[1] > 0.0, a[1], b[1]),
        wp.where(mask[2] > 0.0, a[2], b[2]), wp.where(mask[3] > 0.0, a[3], b[3]),
        wp.where(mask[4] > 0.0, a[4], b[4]), wp.where(mask[5] > 0.0, a[5], b[5]),
        wp.where(mask[6] > 0.0, a[6], b[6]), wp.where(mask[7] > 0.0, a[7], b[7]),
    )  # fmt: skip


@wp.func
def lanes_greater(a: vec8, s: float) -> vec8:
    """Mask of the lanes where ``a`` > ``s``."""
    return vec8(
        wp.where(a[0] > s, 1.0, 0.0), wp.where(a[1] > s, 1.0, 0.0),
        wp.where(a[2] > s, 1.0, 0.0), wp.where(a[3] > s, 1.0, 0.0),
        wp.where(a[4] > s, 1.0, 0.0), wp.where(a[5] > s, 1.0, 0.0),
        wp.where(a[6] > s, 1.0, 0.0), wp.where(a[7] > s, 1.0, 0.0),
    )  # fmt: skip


@wp.func
def lanes_less(a: vec8, s: float) -> vec8:
    """Mask of the lanes where ``a`` < ``s``."""
    return vec8(
        wp.where(a[0] < s, 1.0, 0.0), wp.where(a[1] < s, 1.0, 0.0),
        wp.where(a[2] < s, 1.0, 0.0), wp.where(a[3] < s, 1.0, 0.0),
        wp.where(a[4] < s, 1.0, 0.0), wp.where(a[5] < s, 1.0, 0.0),
        wp.where(a[6] < s, 1.0, 0.0), wp.where(a[7] < s, 1.0, 0.0),
    )  # fmt: skip


@wp.func
def lanes_any(mask: vec8) -> int:
    """1 if any lane of ``mask`` is set."""
    m = wp.max(
        wp.max(wp.max(mask[0], mask[1]), wp.max(mask[2], mask[3])),
        wp.max(wp.max(mask[4], mask[5]), wp.max(mask[6], mask[7])),
    )
    return wp.where(m > 0.0, 1, 0)


@wp.func
def lanes_or(a: vec8, b: vec8) -> vec8:
    """Lane-wise OR of two masks."""
    return wp.max(a, b)


@wp.func
def lanes_and(a: vec8, b: vec8) -> vec8:
    """Lane-wise AND of two masks."""
    return wp.min(a, b)
