"""The BIM baseline from stored results: TOSCA's dense maps as a map artifact, SHREC'07's stored errors."""

import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from nssm.artifact import read_artifact
from nssm.baselines.bim import bim_maps, bim_maps_path, dataset_baselines, stored_result_baselines
from nssm.errors import DatasetError
from nssm.data.groundtruth import bim_benchmark_errors, read_tosca_bim_map
from nssm.data.meshio import read_mesh
from nssm.report.collect import collect, stored_readers

from conftest import REPO, icosphere, intake_artifact


def test_bim_applies_only_to_datasets_that_ship_it():
    configured = ["zoomout", "icp", "bim"]
    assert dataset_baselines("tosca_noniso", configured) == configured
    for name in ("toy", "faust_r", "shrec07", "shrec19"):
        assert dataset_baselines(name, configured) == ["zoomout", "icp"]
    assert stored_result_baselines("shrec07", configured) == ["bim"]
    assert stored_result_baselines("tosca_noniso", configured) == []  # it has maps: evaluated, not read
    assert stored_result_baselines("faust_r", configured) == []
    with pytest.raises(DatasetError, match="adapter 'faust_r' has no stored BIM maps"):
        bim_maps_path("faust_r", "/x")


def _intake(V, F, order=None):
    """An intake artifact's index maps for a mesh whose vertices intake reordered by ``order``."""
    n = len(V)
    order = np.arange(n) if order is None else np.asarray(order)
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.arange(n)
    return {"vertices": V[order], "faces": inverse[F], "input_vertex_index": order, "vertex_from_input": inverse}


def _archive(path, maps: dict):
    with zipfile.ZipFile(path, "w") as z:
        for (src, tgt), ids in maps.items():
            z.writestr(f"BIM/{src}_{tgt}.map", "".join(f"{i}\n" for i in ids))
    return path


def test_stored_maps_are_translated_to_intake_numbering(tmp_path):
    V, F = icosphere(1)
    n = len(V)
    rng = np.random.default_rng(0)
    raw_ab, raw_ba = rng.integers(0, n, n), rng.integers(0, n, n)
    archive = _archive(tmp_path / "BIM.zip", {("a", "b"): raw_ab, ("b", "a"): raw_ba})
    ia, ib = _intake(V, F, rng.permutation(n)), _intake(V, F, rng.permutation(n))
    maps = bim_maps(archive, "a", "b", ia, ib)
    for key, raw, src, tgt in (("ab", raw_ab, ia, ib), ("ba", raw_ba, ib, ia)):
        face, bary = maps[f"map_{key}_face"], maps[f"map_{key}_bary"]
        landed = tgt["faces"][face, np.argmax(bary, axis=1)]  # the intake vertex each row lands on
        # intake vertex i of the source is file vertex input_vertex_index[i]; BIM sends it to file vertex raw[...]
        assert np.array_equal(landed, tgt["vertex_from_input"][raw[src["input_vertex_index"]]])
        assert np.allclose(bary.max(axis=1), 1.0)


def test_missing_bim_files_name_the_file(tmp_path):
    V, F = icosphere(1)
    ia = _intake(V, F)
    with pytest.raises(DatasetError, match=r"none\.zip: BIM map archive does not exist"):
        bim_maps(tmp_path / "none.zip", "a", "b", ia, ia)
    one_way = _archive(tmp_path / "BIM.zip", {("a", "b"): np.zeros(len(V), dtype=int)})
    with pytest.raises(DatasetError, match=r"BIM\.zip!BIM/b_a\.map: no such map"):
        bim_maps(one_way, "a", "b", ia, ia)
    V2, F2 = icosphere(2)
    with pytest.raises(DatasetError, match=r"BIM/a_b\.map.*rows"):
        bim_maps(one_way, "a", "b", _intake(V2, F2), ia)


def test_the_stage_on_a_tosca_pair_and_its_specific_error(shared_data, tmp_path):
    root = shared_data / "tosca_noniso"
    src, tgt = "8_gorilla_01", "8_man_01"
    paths = {}
    for shape in (src, tgt):
        V, F = read_mesh(root / "vtx_5k" / f"{shape}.off")
        paths[shape] = intake_artifact(tmp_path / f"{shape}.h5", V, F)
    archive = root / "vtx_5k" / "maps" / "BIM.zip"
    out = tmp_path / "bim.h5"
    cmd = [sys.executable, str(REPO / "stages" / "baseline-bim.py"), "--intake-a", str(paths[src]),
           "--intake-b", str(paths[tgt]), "--src", src, "--tgt", tgt, "--out", str(out)]
    proc = subprocess.run(cmd + ["--archive", str(archive)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    art = read_artifact(out, "baseline-bim")
    F_b = art["map_ab_face"]
    _, FB = read_mesh(root / "vtx_5k" / f"{tgt}.off")
    landed = FB[F_b, np.argmax(art["map_ab_bary"], axis=1)]
    assert np.array_equal(landed, read_tosca_bim_map(archive, src, tgt))
    assert len(art["map_ba_face"]) == 5000
    missing = subprocess.run(cmd + ["--archive", str(tmp_path / "maps" / "BIM.zip")], capture_output=True, text=True)
    assert missing.returncode == 2
    assert f"stage baseline-bim failed: {tmp_path / 'maps' / 'BIM.zip'}: BIM map archive does not exist" in missing.stderr


def test_shrec07_stored_errors_reach_the_table_rows(shared_data, tmp_path):
    root = shared_data / "shrec07"
    readers = stored_readers("shrec07", root, ["nssm", "zoomout", "bim"])
    assert set(readers) == {"bim"}
    rows = collect(tmp_path, "shrec07", [("1", "2"), ("2", "1")], ["nssm", "bim"], stored=readers)
    stored = bim_benchmark_errors(root / "bim" / "BenchResult_BlendedMap_1_to_2.txt")
    assert rows[0]["bim"]["acc"] == pytest.approx(stored["average"])
    assert rows[0]["bim"]["acc_flip"] == pytest.approx(stored["average_flip"])
    assert math.isnan(rows[0]["bim"]["bij"]) and "error" in rows[0]["nssm"]
    # BIM was run once per direction; the reverse has no file, and the row says which
    assert "BenchResult_BlendedMap_2_to_1.txt" in rows[1]["bim"]["error"]
