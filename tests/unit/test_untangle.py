"""The repair of a map's folds (nssm.maps.untangle): known folds on a grid disk."""

import numpy as np
import pytest

from nssm.geometry.triangles import signed_areas
from nssm.geometry.topology import boundary_vertices
from nssm.maps.untangle import untangle


def grid_disk(k=9):
    """A k x k vertex grid of [-1, 1]^2, two counter-clockwise triangles a cell."""
    t = np.linspace(-1.0, 1.0, k)
    X, Y = np.meshgrid(t, t, indexing="xy")
    uv = np.stack([X.ravel(), Y.ravel()], 1)
    F = []
    for r in range(k - 1):
        for c in range(k - 1):
            v = r * k + c
            F += [[v, v + 1, v + k + 1], [v, v + k + 1, v + k]]
    return uv, np.array(F, np.int64)


def test_boundary_of_the_grid():
    uv, F = grid_disk(5)
    on = boundary_vertices(F, len(uv))
    assert on.sum() == 16 and np.all(np.isclose(np.abs(uv[on]).max(axis=1), 1.0))


@pytest.mark.parametrize("push", [0.3, 0.6])
def test_a_pushed_vertex_is_untangled_locally(push):
    uv, F = grid_disk()
    z = 0.9 * uv.copy()  # the map: a shrunk copy, so the reference's scale is not the map's
    centre = 4 * 9 + 4
    z[centre] += [push, 0.1]  # past its right neighbour (spacing 0.225): its triangles fold over
    before = signed_areas(z, F) <= 0
    assert before.sum() >= 1
    out, report = untangle(z, F, uv)
    assert (signed_areas(out, F) > 0).all()
    assert report.flipped_before == before.sum()
    on = boundary_vertices(F, len(uv))
    assert np.array_equal(out[on], z[on])  # the cut's boundary (the seams) never moves
    far = np.abs(uv - uv[centre]).max(axis=1) > 0.75  # beyond three rings of the fold
    assert np.array_equal(out[far], z[far])
    assert 0 < report.moved < len(uv) and report.max_displacement > 0


def test_a_map_without_folds_is_left_alone():
    uv, F = grid_disk()
    z = uv @ np.array([[0.8, 0.3], [-0.2, 0.9]])
    out, report = untangle(z, F, uv)
    assert np.array_equal(out, z) and report.moved == 0 and report.flipped_before == 0


def test_a_fold_of_held_vertices_is_reported_not_hidden():
    # the corner triangle (1, 2, 5) has all three vertices on the boundary: nothing of it may move, so its
    # flip stays and is counted
    uv, F = grid_disk(3)
    assert [1, 2, 5] in F.tolist()
    z = uv.copy()
    z[2] = [0.2, 0.2]  # the corner pulled inside, past the diagonal from vertex 1 to vertex 5
    flipped = int((signed_areas(z, F) <= 0).sum())
    assert flipped >= 1
    out, report = untangle(z, F, uv)
    on = boundary_vertices(F, len(uv))
    assert np.array_equal(out[on], z[on])
    assert report.flipped_before == flipped and int((signed_areas(out, F) <= 0).sum()) >= 1
