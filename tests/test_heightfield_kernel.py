"""The height model that kernels and Python share: ``kernels.heightfield`` against
``terrain.heightfield.HeightField``."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_rover.terrain.heightfield import HeightField


def test_kernel_height_model_matches_python():
    """``kernels.heightfield.height_normal`` evaluates the same surface as
    ``HeightField.height_at``: heights within 1e-5 m and normals within 1e-5 at random
    points of a random grid (float32 kernel against float64 numpy)."""
    from warp_rover.kernels.heightfield import sample_heights

    rng = np.random.default_rng(0)
    z = rng.normal(size=(40, 60)).cumsum(axis=0).cumsum(axis=1) * 0.01
    hf = HeightField(z, 0.1)
    xy = rng.uniform([0.0, 0.0], [5.9, 3.9], size=(500, 2))
    out = wp.empty(500, dtype=wp.vec4, device="cpu")
    wp.launch(
        sample_heights,
        dim=500,
        inputs=[
            wp.array(z.astype(np.float32), dtype=float),
            0.1,
            wp.array(xy.astype(np.float32), dtype=wp.vec2),
        ],
        outputs=[out],
        device="cpu",
    )
    got = out.numpy()
    zp, n = hf.height_at(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(got[:, 3], zp, atol=1e-5)
    np.testing.assert_allclose(got[:, :3], n, atol=1e-5)
