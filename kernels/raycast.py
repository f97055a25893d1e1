"""Warp kernels that sample a triangle mesh as a heightfield by vertical ray casts."""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.struct
class RayGrid:
    """Where ``cast_down`` casts its rays, in the mesh's frame (south-west corner of the
    XY bounding box at the origin)."""

    spacing: float  # sample spacing [m]
    x_max: float  # extent of the box along x [m]
    y_max: float  # extent of the box along y [m]
    inset: float  # samples stay this far inside the box [m]
    z_top: float  # height the rays start from [m]
    max_t: float  # longest ray [m]


@wp.kernel
def cast_down(
    # Model:
    mesh_id: wp.uint64,
    # In:
    grid: RayGrid,
    # Out:
    height_out: wp.array2d[wp.float32],
    hit_out: wp.array2d[wp.int32],
):
    """Cast one ray straight down (-z) per heightfield sample.

    Sample (j, i) starts at (i·spacing, j·spacing, z_top) in the mesh's frame, whose
    south-west corner of the XY bounding box is (0, 0). Samples are kept ``inset`` [m]
    inside [0, x_max] x [0, y_max]: a ray exactly on the mesh's outer edge can slip past
    it through rounding, and there the surface has no other side to catch it.

    Writes ``height_out[j, i]`` = z of the first (top-most) hit [m] and ``hit_out[j, i]``
    = 1 on a hit, 0 on a miss (``height_out`` is then left at 0).
    """
    j, i = wp.tid()
    x = wp.clamp(float(i) * grid.spacing, grid.inset, grid.x_max - grid.inset)
    y = wp.clamp(float(j) * grid.spacing, grid.inset, grid.y_max - grid.inset)
    hit = wp.mesh_query_ray(mesh_id, wp.vec3(x, y, grid.z_top), wp.vec3(0.0, 0.0, -1.0), grid.max_t)
    if hit.result:
        height_out[j, i] = grid.z_top - hit.t
        hit_out[j, i] = 1
    else:
        height_out[j, i] = 0.0
        hit_out[j, i] = 0
