"""Diagnostic figures on a synthetic pair: an icosphere mapped to itself by the identity."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import REPO, icosphere
from nssm.report.figures import FIGURE_FILES, cone_roles, cut_edges, pair_figures, position_colours, transfer_colours

RES = 96


@pytest.fixture(scope="module")
def pair():
    from nssm.param.cut import cut_to_square
    from nssm.evaluation.metrics import identity_map
    from nssm.param.slim import parameterise

    V, F = icosphere(2, radius=0.5)
    # centre facing the camera (+Z), the other two at +X and behind (-Z, hidden in the front view)
    cones = np.array([int(np.argmax(V @ d)) for d in ([1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0])])
    centre = 1
    cut = cut_to_square(V, F, cones, centre)
    uv = parameterise(cut, max_iters=5).uv
    cut_arrays = {"uv": uv, "faces": cut.F, "vertex_origin": cut.vertex_origin, "boundary": cut.boundary,
                  "corners": cut.corners}
    face, bary = identity_map(len(V), F)
    return {"intake": {"vertices": V, "faces": F}, "cones": {"vertices_a": cones, "vertices_b": cones, "centre": centre},
            "cut_obj": cut, "cut": cut_arrays, "map": {"map_ba_face": face, "map_ba_bary": bary}}


def _read_ply_colours(path):
    lines = path.read_text().splitlines()
    n = int(next(line for line in lines if line.startswith("element vertex")).split()[-1])
    start = lines.index("end_header") + 1
    rows = np.array([line.split() for line in lines[start:start + n]], dtype=np.float64)
    return n, rows[:, 3:6]


def _check_outputs(out_dir, n_vertices, resolution):
    import matplotlib.image as mpimg

    for name in FIGURE_FILES:
        assert (out_dir / name).is_file(), name
    assert not list(out_dir.glob(".*tmp*")), "temporary files left behind"
    for name in ("cones_cut_A.png", "cones_cut_B.png", "uv_A.png", "uv_B.png"):
        assert mpimg.imread(out_dir / name).shape[:2] == (resolution, resolution), name
    assert mpimg.imread(out_dir / "transfer.png").shape[:2] == (resolution, 2 * resolution)
    n_a, colours_a = _read_ply_colours(out_dir / "transfer_A.ply")
    n_b, colours_b = _read_ply_colours(out_dir / "transfer_B.ply")
    assert n_a == n_b == n_vertices
    return colours_a, colours_b


def test_cut_edges_are_the_two_cut_paths(pair):
    cut = pair["cut_obj"]
    edges0, edges1 = cut_edges(cut.boundary, cut.corners, cut.vertex_origin)
    for edges, path in ((edges0, cut.path0), (edges1, cut.path1)):
        expected = np.unique(np.sort(np.stack([path[:-1], path[1:]], 1), axis=1), axis=0)
        np.testing.assert_array_equal(edges, expected)
    k0, kb, k1 = cone_roles(cut.corners, cut.vertex_origin, pair["cones"]["vertices_a"])
    assert (k0, kb, k1) == (0, 1, 2)  # the non-centre cones in index order: cone0 at a, cone1 at c
    with pytest.raises(ValueError, match="not one of the cones"):
        cone_roles(cut.corners, cut.vertex_origin, np.array([5, 6, 7]))


def test_identity_map_transfers_the_source_colours(pair, tmp_path):
    V, F = pair["intake"]["vertices"], pair["intake"]["faces"]
    colours = position_colours(V)
    assert colours.min() == 0.0 and colours.max() == 1.0
    np.testing.assert_allclose(transfer_colours(colours, F, pair["map"]["map_ba_face"], pair["map"]["map_ba_bary"]),
                               colours)
    written = pair_figures(tmp_path, pair["intake"], pair["intake"], pair["cones"], pair["cut"], pair["cut"],
                           pair["map"], resolution=RES)
    assert sorted(p.name for p in written) == sorted(FIGURE_FILES)
    colours_a, colours_b = _check_outputs(tmp_path, len(V), RES)
    np.testing.assert_array_equal(colours_a, colours_b)
    np.testing.assert_array_equal(colours_a, np.round(colours * 255))


def test_stage_script_reads_artifacts_and_writes_the_folder(pair, tmp_path):
    from nssm.artifact import write_artifact
    from nssm.layout import layout_of

    def write(name, stage, arrays, attrs=None):
        arrays, fields = dict(arrays), layout_of(stage).fields
        sizes = {dim: size for f in fields if f.name in arrays for dim, size in zip(f.shape, np.shape(arrays[f.name]))}
        for field in fields:  # fill what the figures do not read with placeholders of consistent sizes
            if not field.optional and field.name not in arrays:
                shape = tuple(d if isinstance(d, int) else sizes.get(d, 1) for d in field.shape)
                arrays[field.name] = np.zeros(shape, dtype=field.dtype)
        return write_artifact(tmp_path / name, stage, arrays, params={}, attrs=attrs)

    cones = pair["cones"]
    paths = {
        "intake-a": write("a.h5", "intake", pair["intake"]),
        "intake-b": write("b.h5", "intake", pair["intake"]),
        "cones": write("cones.h5", "cone-selection", {"vertices_a": cones["vertices_a"], "vertices_b": cones["vertices_b"]},
                       {"centre": cones["centre"]}),
        "cut-a": write("cut-a.h5", "cut-slim", pair["cut"]),
        "cut-b": write("cut-b.h5", "cut-slim", pair["cut"]),
        "map": write("map.h5", "distill-map", pair["map"]),
    }
    out = tmp_path / "figures"
    argv = [sys.executable, str(REPO / "stages" / "pair-figures.py"), "--out-dir", str(out), "--resolution", str(RES)]
    for flag, path in paths.items():
        argv += [f"--{flag}", str(path)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    colours_a, colours_b = _check_outputs(out, len(pair["intake"]["vertices"]), RES)
    np.testing.assert_array_equal(colours_a, colours_b)


def test_stage_refuses_a_wrong_artifact(pair, tmp_path):
    from nssm.artifact import write_artifact

    bogus = write_artifact(tmp_path / "x.h5", "align", {"scores": np.zeros(3)}, params={})
    argv = [sys.executable, str(REPO / "stages" / "pair-figures.py"), "--out-dir", str(tmp_path / "f")]
    for flag in ("intake-a", "intake-b", "cones", "cut-a", "cut-b", "map"):
        argv += [f"--{flag}", str(bogus)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "expected an artifact of stage 'intake'" in result.stderr
