"""Cones whose cut Tutte cannot start from: the layout check finds them, and cone selection then takes the tips."""

import numpy as np
import pytest

from nssm.param.cones import select_cones
from nssm.param.square import layout_check


def capsule(n_around=8, n_along=200, length=20.0):
    """A thin closed tube along +x (radius 1, ``length`` long, 0.1 between rings), one apex vertex per end; outward."""
    angles = np.linspace(0, 2 * np.pi, n_around, endpoint=False)
    V = [[x, np.cos(a), np.sin(a)] for x in np.linspace(0, length, n_along) for a in angles]
    V = np.array(V + [[-1.0, 0, 0], [length + 1.0, 0, 0]])
    F = []
    for i in range(n_along - 1):
        for j in range(n_around):
            a, b = i * n_around + j, i * n_around + (j + 1) % n_around
            F += [[a, b, a + n_around], [b, b + n_around, a + n_around]]
    start, end, last = len(V) - 2, len(V) - 1, (n_along - 1) * n_around
    for j in range(n_around):
        F += [[start, (j + 1) % n_around, j], [end, last + j, last + (j + 1) % n_around]]
    return V, np.array(F, dtype=np.int64)


@pytest.fixture(scope="module")
def tube():
    return capsule()


def test_tutte_crushes_a_tube_cut_at_one_end_but_not_one_cut_through_its_tips(tube):
    V, F = tube
    apex_start, apex_end = len(V) - 2, len(V) - 1
    one_end = [apex_start, 3, 46]  # all within x < 0.6: the cut leaves 19 units of tube for Tutte to crush
    assert "flipped or degenerate triangles in the Tutte start" in layout_check(V, F, one_end, 1)
    assert layout_check(V, F, [apex_start, apex_end, 8 * 100], 2) is None


def test_cone_selection_falls_back_to_the_eccentric_candidates_when_the_ranked_ones_fail(tube):
    V, F = tube
    x = V[F].mean(axis=1)[:, 0]
    # every face matched to itself once; the faces of the first 8 units three times, so they rank first
    src = np.concatenate([np.arange(len(F))] + [np.flatnonzero(x < 8.0)] * 2)

    def check(cones_a, cones_b, centre):
        return layout_check(V, F, cones_a, centre)

    ranked = select_cones(V, F, V, F, src, src)
    assert ranked.selection == "count" and V[ranked.vertices_a, 0].max() < 8.0
    assert check(ranked.vertices_a, ranked.vertices_b, ranked.centre) is not None
    chosen = select_cones(V, F, V, F, src, src, layout_check=check)
    assert chosen.selection.startswith("eccentric (the count-ranked cones failed the layout check: ")
    ends = V[chosen.vertices_a, 0]
    assert ends.min() < 1.0 and ends.max() > 19.0  # through both ends of the tube
    assert check(chosen.vertices_a, chosen.vertices_b, chosen.centre) is None
    assert chosen.min_separation() >= chosen.tau
