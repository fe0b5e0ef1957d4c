"""Tests of the shared geometry core (nssm.geometry.triangles, .rotations, .geodesics) on known answers."""

import numpy as np
import pytest

from nssm.geometry.geodesics import GeodesicSolver
from nssm.geometry.rotations import rot_x, rot_y, rot_z
from nssm.geometry.triangles import (
    barycentric_interpolate,
    check_surface_points,
    face_areas,
    face_normals,
    unit_rows,
    vertex_normals,
)

from conftest import cube, icosphere

# Right-angled triangle in the z=0 plane (legs 3 and 4, counter-clockwise seen from +z) and the
# tetrahedron on the unit axis points with outward faces.
TRI_V = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 4.0, 0.0]])
TRI_F = np.array([[0, 1, 2]])
TET_V = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_triangle_area_and_normal():
    assert face_areas(TRI_V, TRI_F).tolist() == [6.0]
    assert face_normals(TRI_V, TRI_F).tolist() == [[0.0, 0.0, 12.0]]  # length 2 * area
    assert face_normals(TRI_V, TRI_F, unit=True).tolist() == [[0.0, 0.0, 1.0]]
    assert face_normals(TRI_V, TRI_F[:, [0, 2, 1]], unit=True).tolist() == [[0.0, 0.0, -1.0]]  # orientation


def test_tetrahedron_areas_and_outward_normals():
    np.testing.assert_allclose(face_areas(TET_V, TET_F), [0.5, 0.5, 0.5, np.sqrt(3) / 2], rtol=1e-15)
    n = face_normals(TET_V, TET_F, unit=True)
    expected = np.array([[0, 0, -1], [0, -1, 0], [-1, 0, 0], np.ones(3) / np.sqrt(3)])
    np.testing.assert_allclose(n, expected, atol=1e-15)
    centroid = TET_V.mean(0)
    assert (np.einsum("ij,ij->i", n, TET_V[TET_F].mean(1) - centroid) > 0).all()  # outward
    # the unnormalised normals of a closed surface sum to zero
    np.testing.assert_allclose(face_normals(TET_V, TET_F).sum(0), 0.0, atol=1e-15)


def test_cube_area_and_vertex_normals():
    V, F = cube()
    assert face_areas(V, F).sum() == pytest.approx(6.0)
    N = vertex_normals(V, F)
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0)
    assert (np.einsum("ij,ij->i", N, V - 0.5) > 0).all()  # corner normals point away from the centre
    unnormalised = vertex_normals(V, F, unit=False)
    np.testing.assert_allclose(unit_rows(unnormalised, None), N, atol=0)


def test_unit_rows_floors():
    x = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    assert unit_rows(x).tolist() == [[0.6, 0.8, 0.0], [0.0, 0.0, 0.0]]
    assert unit_rows(x, None).tolist() == [[0.6, 0.8, 0.0], [0.0, 0.0, 0.0]]
    with np.errstate(invalid="ignore"):
        assert np.isnan(unit_rows(x, 0.0)[1]).all()
    degenerate = np.zeros((3, 3))  # a face collapsed to a point
    assert face_normals(degenerate, TRI_F, unit=True).tolist() == [[0.0, 0.0, 0.0]]


def test_barycentrics_of_the_corners_give_the_vertices():
    face = np.repeat(np.arange(len(TET_F)), 3)
    bary = np.tile(np.eye(3), (len(TET_F), 1))
    np.testing.assert_array_equal(barycentric_interpolate(TET_V, TET_F, face, bary), TET_V[TET_F.ravel()])
    centroid = barycentric_interpolate(TRI_V, TRI_F, np.array([0]), np.full((1, 3), 1 / 3))
    np.testing.assert_allclose(centroid, [[1.0, 4.0 / 3.0, 0.0]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # any per-vertex values interpolate the same way
    np.testing.assert_allclose(barycentric_interpolate(uv, TRI_F, np.array([0]), np.array([[0.5, 0.25, 0.25]])),
                               [[0.25, 0.25]])


def test_check_surface_points():
    face, bary = check_surface_points(([0, 0], [[1, 0, 0], [0, 1, 0]]), 2, 1)
    assert face.dtype == np.int64 and bary.dtype == np.float64
    with pytest.raises(ValueError, match="face ids span"):
        check_surface_points(([0, 1], np.eye(3)[:2]), 2, 1, "points")
    with pytest.raises(ValueError, match="expected face"):
        check_surface_points(([0], np.eye(3)[:2]), 2, 1)


def test_rotations_of_known_vectors():
    np.testing.assert_allclose(rot_y(90.0) @ [1.0, 0, 0], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(rot_y(90.0) @ [0, 0, 1.0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(rot_x(90.0) @ [0, 1.0, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(rot_z(90.0) @ [1.0, 0, 0], [0, 1, 0], atol=1e-15)
    for rot in (rot_x, rot_y, rot_z):
        R = rot(37.0)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(rot(10.0) @ rot(27.0), R, atol=1e-15)
    np.testing.assert_array_equal(rot_y(0.0), np.eye(3))


def _flat_grid(n=21):
    """The unit square [0,1]^2 in the z=0 plane, n x n vertices, two triangles per cell."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
    F = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return V, F


@pytest.mark.parametrize("t_coef", [0.5, 1.0])
def test_heat_geodesics_on_a_flat_grid_are_euclidean(t_coef):
    pytest.importorskip("potpourri3d")
    V, F = _flat_grid()
    centre = int(np.argmin(np.linalg.norm(V - [0.5, 0.5, 0.0], axis=1)))
    solver = GeodesicSolver(V, F, t_coef=t_coef)
    d = solver.field(centre)
    exact = np.linalg.norm(V - V[centre], axis=1)
    inner = (exact > 0) & (exact < 0.4)  # the heat method is least accurate near the boundary
    assert d[centre] == pytest.approx(0.0, abs=1e-9)
    # measured on this grid (spacing 0.05, one diagonal per cell): max 0.024 / 0.019, median relative 2.8 % / 2.6 %
    assert np.abs(d - exact)[inner].max() < 0.03
    assert np.median(np.abs(d - exact)[inner] / exact[inner]) < 0.04
    # a surface point on the source's face is measured along the straight segment
    face = int(np.flatnonzero((F == centre).any(axis=1))[0])
    bary = np.full((1, 3), 1 / 3)
    point = barycentric_interpolate(V, F, np.array([face]), bary)
    got = solver.point_to_vertex(np.array([face]), bary, np.array([centre]))
    np.testing.assert_allclose(got, np.linalg.norm(point - V[centre], axis=1))


def test_exact_geodesics_on_a_sphere_approach_great_circles():
    pytest.importorskip("igl")
    V, F = icosphere(subdivisions=3)
    north = int(np.argmax(V[:, 2]))
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    d = GeodesicSolver(V, F, method="exact").field(north)
    great_circle = np.arccos(np.clip(V @ V[north], -1.0, 1.0))
    assert np.abs(d - great_circle).max() < 0.03 * np.pi  # polyhedral path, slightly longer
    pytest.importorskip("potpourri3d")
    heat = GeodesicSolver(V, F).field(north)
    assert np.median(np.abs(heat - great_circle)) < 0.03


def test_unknown_geodesic_method_is_refused():
    with pytest.raises(ValueError, match="unknown geodesic method"):
        GeodesicSolver(TET_V, TET_F, method="dijkstra")
