"""Tests of nssm.data.groundtruth on the development data and on broken copies written to tmp_path."""

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from nssm.data import groundtruth as gt
from nssm.errors import DatasetError
from nssm.data.meshio import read_mesh

from conftest import REPO  # noqa: E402


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _copy_corres(src_root: Path, dst_root: Path, names) -> Path:
    """Copy some .vts/.sym.vts of a faust_r/tosca_noniso folder into a fresh tree; returns its root."""
    corres = dst_root / "vtx_5k" / "corres"
    corres.mkdir(parents=True)
    for name in names:
        for suffix in (".vts", ".sym.vts"):
            shutil.copy(src_root / "vtx_5k" / "corres" / f"{name}{suffix}", corres)
    return dst_root


# ---------------------------------------------------------------- faust_r / tosca_noniso


def test_faust_r_pair(shared_data):
    x, y, y_sym = gt.faust_r_gt(shared_data / "faust_r", "tr_reg_002", "tr_reg_007", n_vertices_x=4999, n_vertices_y=5001)
    assert x.dtype == np.int64 and x.shape == y.shape == y_sym.shape == (5000,)
    # README: tr_reg_002.vts spans 1…4999, tr_reg_007 1…4998 and .sym 2…4998 (1-based)
    assert (x.min(), x.max()) == (0, 4998)
    assert (y.min(), y.max()) == (0, 4997)
    assert (y_sym.min(), y_sym.max()) == (1, 4997)
    assert (y != y_sym).mean() > 0.9


def test_tosca_noniso_pair(shared_data):
    x, y, y_sym = gt.tosca_noniso_gt(
        shared_data / "tosca_noniso", "8_gorilla_01", "8_man_01", n_vertices_x=5000, n_vertices_y=5000
    )
    assert x.shape == y.shape == y_sym.shape == (900,)
    assert (x.min(), x.max()) == (2, 4997) and (y.min(), y.max()) == (1, 4999)


def test_vts_rejects_broken_files(shared_data, tmp_path):
    root = _copy_corres(shared_data / "faust_r", tmp_path / "faust_r", ["tr_reg_000", "tr_reg_001"])
    corres = root / "vtx_5k" / "corres"
    good = (corres / "tr_reg_001.vts").read_text().splitlines()

    with pytest.raises(DatasetError, match=r"tr_reg_009\.vts: ground-truth \.vts file does not exist"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_009")

    _write(corres / "tr_reg_001.vts", "\n".join(good[:-1]) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_001\.vts: expected 5000 rows, found 4999"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001")

    _write(corres / "tr_reg_001.vts", "\n".join(["0"] + good[1:]) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_001\.vts: vertex id 0 found, but ids in this file are 1-based"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001")

    _write(corres / "tr_reg_001.vts", "\n".join(["5002"] + good[1:]) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_001\.vts: vertex id 5002 is out of range for a mesh of 5001"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001", n_vertices_y=5001)

    _write(corres / "tr_reg_001.vts", "\n".join(["12 13"] + good[1:]) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_001\.vts: line 1 should hold one integer"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001")

    _write(corres / "tr_reg_001.vts", "\n".join(good[:10] + ["nan"] + good[11:]) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_001\.vts: line 11 is not an integer"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001")

    # the real vertex count of the source mesh is enforced too
    _write(corres / "tr_reg_001.vts", "\n".join(good) + "\n")
    with pytest.raises(DatasetError, match=r"tr_reg_000\.vts: vertex id \d+ is out of range for a mesh of 100"):
        gt.faust_r_gt(root, "tr_reg_000", "tr_reg_001", n_vertices_x=100)


def test_tosca_row_count_is_900(shared_data, tmp_path):
    root = _copy_corres(shared_data / "faust_r", tmp_path / "tosca", ["tr_reg_000", "tr_reg_001"])
    with pytest.raises(DatasetError, match="expected 900 rows, found 5000"):
        gt.tosca_noniso_gt(root, "tr_reg_000", "tr_reg_001")


def test_tosca_bim_map(shared_data, tmp_path):
    archive = shared_data / "tosca_noniso" / "vtx_5k" / "maps" / "BIM.zip"
    m = gt.read_tosca_bim_map(archive, "8_gorilla_01", "8_man_01", n_vertices_src=5000, n_vertices_tgt=5000)
    assert m.dtype == np.int64 and m.shape == (5000,)
    assert (m.min(), m.max()) == (49, 4999)  # README: 0-based, values 49…4999
    with pytest.raises(DatasetError, match=r"BIM\.zip!BIM/8_man_01_8_man_01\.map: no such map"):
        gt.read_tosca_bim_map(archive, "8_man_01", "8_man_01")
    with pytest.raises(DatasetError, match="expected 4000 rows"):
        gt.read_tosca_bim_map(archive, "8_gorilla_01", "8_man_01", n_vertices_src=4000)
    broken = tmp_path / "BIM.zip"
    with zipfile.ZipFile(broken, "w") as z:
        z.writestr("BIM/a_b.map", "0\n1\n5\n")
    with pytest.raises(DatasetError, match=r"a_b\.map: vertex id 5 is out of range for a mesh of 5 vertices"):
        gt.read_tosca_bim_map(broken, "a", "b", n_vertices_tgt=5)
    with pytest.raises(DatasetError, match="archive does not exist"):
        gt.read_tosca_bim_map(tmp_path / "none.zip", "a", "b")


# ---------------------------------------------------------------- shrec07


def test_shrec07_class_from_readme_and_layout(shared_data):
    readme = shared_data / "shrec07" / "README_watertight_shrec07.txt"
    for mesh_id in (1, 20, 21, 166, 205, 400):
        assert gt.shrec07_class(mesh_id, readme) == gt.shrec07_class(mesh_id)
    assert gt.shrec07_class(166) == 9 and gt.shrec07_class(21) == 2
    with pytest.raises(DatasetError, match="no class lists mesh id 401"):
        gt.shrec07_class(401, readme)


def test_shrec07_pair_and_symmetry(shared_data):
    root = shared_data / "shrec07"
    x, y, y_sym = gt.shrec07_gt(root, 1, 2, n_vertices_x=4706, n_vertices_y=10050)
    assert x.shape == y.shape == y_sym.shape == (36,)
    assert (x.min(), x.max(), y.min(), y.max()) == (348, 4698, 0, 10035)
    orbits = gt.read_shrec07_orbits(root / "Corrs" / "1.sym.info")
    assert sum(len(o) == 2 for o in orbits) == 14 and sum(len(o) == 1 for o in orbits) == 8
    perm = gt.shrec07_symmetry_permutation(orbits, 36)
    np.testing.assert_array_equal(perm[perm], np.arange(36))  # an involution
    assert perm[0] == 1 and perm[1] == 0  # toes of the right and left leg
    np.testing.assert_array_equal(y_sym, y[perm])
    # quirk: 14.sym.info ends with a copy of c14.info; both spring ends are self-symmetric
    assert gt.read_shrec07_orbits(root / "Corrs" / "14.sym.info") == [(0,), (1,)]
    # orbits larger than two (octopus legs) are kept in place
    octo = gt.read_shrec07_orbits(root / "Corrs" / "7.sym.info")
    assert max(len(o) for o in octo) == 8
    np.testing.assert_array_equal(gt.shrec07_symmetry_permutation(octo, 18), np.arange(18))
    with pytest.raises(DatasetError, match="no common landmarks"):
        gt.shrec07_gt(root, 1, 21)


def test_shrec07_landmarks_match_mesh(shared_data, tmp_path):
    V, _ = read_mesh(shared_data / "shrec07" / "Meshes" / "1.off")
    src = shared_data / "shrec07" / "Corrs" / "1.vts"
    ids = gt.read_shrec07_landmarks(src, V=V)
    assert ids[0] == 1836
    lines = src.read_text().splitlines()
    shifted = [f"{int(line.split()[0]) + 1} {' '.join(line.split()[1:])}" for line in lines]
    bad = _write(tmp_path / "Corrs" / "1.vts", "\n".join(shifted) + "\n")
    with pytest.raises(DatasetError, match=r"1\.vts: landmark 0 \(vertex 1837\) is .* away"):
        gt.read_shrec07_landmarks(bad, V=V)
    _write(bad, "  99999  0.1 0.2 0.3\n")
    with pytest.raises(DatasetError, match=r"1\.vts: vertex id 99999 is out of range for a mesh of 4706"):
        gt.read_shrec07_landmarks(bad, n_vertices=4706)
    _write(bad, "  12  0.1 0.2\n")
    with pytest.raises(DatasetError, match=r"1\.vts: landmark 0 should be 'vid x y z'"):
        gt.read_shrec07_landmarks(bad)
    _write(tmp_path / "Corrs" / "1.sym.info", "0 1\n1 2\n")
    with pytest.raises(DatasetError, match=r"1\.sym\.info: landmark 1 appears in more than one orbit"):
        gt.read_shrec07_orbits(tmp_path / "Corrs" / "1.sym.info")


def test_bim_result_parser(shared_data, tmp_path):
    path = shared_data / "shrec07" / "bim" / "BenchResult_BlendedMap_1_to_2.txt"
    res = gt.bim_benchmark_errors(path, n_landmarks=36)
    assert res["average"] == pytest.approx(0.0508213)
    assert res["errors"].shape == (36,) and res["errors"][0] == pytest.approx(0.0159765)
    assert res["errors"].mean() == pytest.approx(res["average"], abs=6e-6)
    assert res["flipped"] is False and res["average_flip"] == res["average"]
    blocks = gt.read_bim_result(path)
    assert blocks["Stats1"]["PerSampleErrors"][0] == pytest.approx(1.3985)
    assert blocks["StatsWithFlip"]["Flipped"] == ["false"]

    text = path.read_text()
    broken = _write(tmp_path / "bim" / "BenchResult_BlendedMap_1_to_2.txt", text.replace("[0.0508213]", "[0.5]", 1))
    with pytest.raises(DatasetError, match=r"1_to_2\.txt: block 'Stats' Average 0\.5 differs"):
        gt.bim_benchmark_errors(broken)
    with pytest.raises(DatasetError, match=r"1_to_2\.txt: block 'Stats' has 36 PerSampleErrors, expected 30"):
        gt.bim_benchmark_errors(path, n_landmarks=30)
    no_flip = text[: text.index("StatsWithFlip:")]
    _write(broken, no_flip)
    with pytest.raises(DatasetError, match=r"1_to_2\.txt: block 'StatsWithFlip' is missing"):
        gt.bim_benchmark_errors(broken)
    _write(broken, "\tAverage\t[1]\n")
    with pytest.raises(DatasetError, match=r"1_to_2\.txt: line 1 should be 'Key<TAB>\[values\]' inside a block"):
        gt.read_bim_result(broken)


# ---------------------------------------------------------------- shrec19


def test_shrec19_pair(shared_data):
    x, y = gt.shrec19_gt(shared_data / "shrec19", 1, 29, n_vertices_x=4706, n_vertices_y=12500)
    assert x.shape == y.shape == (6890,) and x.dtype == np.int64
    assert (x.min(), x.max()) == (0, 4705)
    assert 3 <= y.min() and y.max() <= 12498  # the file spans 4…12499 (1-based)


def test_shrec19_rejects_broken_files(shared_data, tmp_path):
    src = shared_data / "shrec19" / "matches" / "FARMgt_txt" / "1_29.txt"
    lines = src.read_text().splitlines()
    bad = _write(tmp_path / "1_29.txt", "\n".join(lines[:-1]) + "\n")
    with pytest.raises(DatasetError, match=r"1_29\.txt: expected 4706 rows \(one per vertex of the source shape\), found 4705"):
        gt.read_farm_gt(bad, n_vertices_x=4706)
    _write(bad, "\n".join(["0"] + lines[1:]) + "\n")
    with pytest.raises(DatasetError, match=r"1_29\.txt: vertex id 0 found, but ids in this file are 1-based"):
        gt.read_farm_gt(bad)
    with pytest.raises(DatasetError, match=r"1_29\.txt: vertex id 12499 is out of range for a mesh of 12000"):
        gt.read_farm_gt(src, n_vertices_y=12000)
    with pytest.raises(DatasetError, match=r"77\.mat: SHREC'19 shape file does not exist"):
        gt.read_smpl_matches(tmp_path / "77.mat")
    scipy_io = pytest.importorskip("scipy.io")
    scipy_io.savemat(tmp_path / "2.mat", {"smpl_matches": np.zeros((6890, 1), dtype=np.uint16)})
    with pytest.raises(DatasetError, match=r"2\.mat: vertex id 0 found, but ids in this file are 1-based"):
        gt.read_smpl_matches(tmp_path / "2.mat")
    scipy_io.savemat(tmp_path / "3.mat", {"smpl_matches": np.ones((10, 1), dtype=np.uint16)})
    with pytest.raises(DatasetError, match=r"3\.mat: expected 6890 smpl_matches rows, found 10"):
        gt.read_smpl_matches(tmp_path / "3.mat")
    _write(tmp_path / "4.mat", "not a mat file")
    with pytest.raises(DatasetError, match=r"4\.mat: "):
        gt.read_smpl_matches(tmp_path / "4.mat")


# ---------------------------------------------------------------- toy dense GT

TOY = "# toy ground truth: creature_A -> creature_B\n# face b0 b1 b2\n0 1 0 0\n2 0.25 0.25 0.5\n1 0 0.5 0.5\n"


def test_toy_dense_gt(tmp_path):
    path = _write(tmp_path / "creature_A_to_creature_B.gt.txt", TOY)
    face, bary = gt.toy_dense_gt(path, n_vertices=3, n_faces=3)
    assert face.tolist() == [0, 2, 1] and face.dtype == np.int64
    np.testing.assert_allclose(bary[1], [0.25, 0.25, 0.5])
    with pytest.raises(DatasetError, match=r"gt\.txt: expected 4 rows"):
        gt.toy_dense_gt(path, n_vertices=4)
    with pytest.raises(DatasetError, match=r"gt\.txt: face id 2 is out of range \(target has 2 faces"):
        gt.toy_dense_gt(path, n_faces=2)
    _write(path, TOY.replace("0.25 0.25 0.5", "0.5 0.5 0.5"))
    with pytest.raises(DatasetError, match=r"gt\.txt: line 4 has barycentric coordinates .* do not sum to 1"):
        gt.toy_dense_gt(path)
    _write(path, TOY.replace("1 0 0.5 0.5", "1 0 0.5"))
    with pytest.raises(DatasetError, match=r"gt\.txt: line 5 should be 'face b0 b1 b2'"):
        gt.toy_dense_gt(path)
    with pytest.raises(DatasetError, match=r"missing\.gt\.txt: toy ground-truth file does not exist"):
        gt.toy_dense_gt(tmp_path / "missing.gt.txt")


def test_toy_dense_gt_on_generated_data():
    """The generated toy pair, once it exists (data/toy/ is written by another stage)."""
    toy = REPO / "data" / "toy"
    path = toy / "creature_A_to_creature_B.gt.txt"
    meshes = {name: sorted(toy.glob(f"{name}.*")) for name in ("creature_A", "creature_B")}
    meshes = {k: [p for p in v if p.suffix in (".off", ".obj", ".ply")] for k, v in meshes.items()}
    if not path.is_file() or not all(meshes.values()):
        pytest.skip("toy dataset not generated yet")
    Va, _ = read_mesh(meshes["creature_A"][0])
    _, Fb = read_mesh(meshes["creature_B"][0])
    face, bary = gt.toy_dense_gt(path, n_vertices=len(Va), n_faces=len(Fb))
    assert face.shape == (len(Va),) and bary.shape == (len(Va), 3)
