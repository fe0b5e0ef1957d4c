"""nssm.param.square: the cut-slim layout as a function (cut-slim and refine-map share it)."""

import numpy as np
import pytest

from nssm.param.square import slim_kwargs, square_layout

from conftest import icosphere


def test_square_layout_puts_the_cones_on_the_corners():
    V, F = icosphere(2)
    cones = np.array([0, 30, 100])
    arrays, scale, report = square_layout(V, F, cones, 2, slim_max_iterations=20, slim_rel_tol=3e-3, slim_soft_p=1e8,
                                          tutte_reweight_iterations=10)
    uv, origin = arrays["uv"], arrays["vertex_origin"]
    # corners a, b, c, b' are cone0, the centre (twice), cone1
    np.testing.assert_array_equal(origin[arrays["corners"]], [0, 100, 30, 100])
    np.testing.assert_allclose(uv[arrays["corners"]], [[-1, 1], [1, 1], [1, -1], [-1, -1]], atol=1e-6)
    assert report["n_flipped"] == 0
    # xyz is scaled to area 4
    e1 = arrays["xyz"][arrays["faces"][:, 1]] - arrays["xyz"][arrays["faces"][:, 0]]
    e2 = arrays["xyz"][arrays["faces"][:, 2]] - arrays["xyz"][arrays["faces"][:, 0]]
    assert 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1).sum() == pytest.approx(4.0, rel=1e-9)
    assert scale > 0


def test_slim_kwargs_takes_only_slims_settings():
    params = {"slim_max_iterations": 5, "slim_rel_tol": 1e-3, "slim_soft_p": 1e8, "tutte_reweight_iterations": 2,
              "other": 1}
    assert slim_kwargs(params) == {"slim_max_iterations": 5, "slim_rel_tol": 1e-3, "slim_soft_p": 1e8,
                                   "tutte_reweight_iterations": 2}
