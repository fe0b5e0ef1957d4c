"""Adapter `files`: one's own meshes named by a pair list of mesh files, no ground truth."""

import numpy as np
import pytest

from nssm.data.datasets import ADAPTERS, adapter, read_pairs, shape_id
from nssm.errors import DatasetError

from conftest import REPO


def test_a_pair_list_of_mesh_files_gives_shape_ids_from_the_file_stems(tmp_path):
    path = tmp_path / "pairs.txt"
    path.write_text("creature_A.off creature_B.off\nscans/hand.v2.obj, ./x.PLY  # a comment\n"
                    "new/hand(1).ply\tscans/.hidden.stl\nscans\\win.off x.PLY\n")
    assert read_pairs(path) == [("creature_A", "creature_B"), ("scans+hand.v2", "x"),
                                ("new+hand_1_", "scans+_hidden"), ("scans+win", "x")]
    assert shape_id("a b/c;d.off") == "a_b+c_d" and shape_id("x.tar.stl") == "x.tar"
    path.write_text("a/b.off c\nd e\n")  # shape names and files can be mixed; names stay strict
    assert read_pairs(path) == [("a+b", "c"), ("d", "e")]


@pytest.mark.parametrize("text, message", [
    ("a.off b.off\nsub/a.off c.off\na.ply b.off\n", r"pairs.txt:3: 'a.ply' and 'a.off' give the same shape id 'a'"),
    ("/home/me/a.off b.off\n", "absolute path"),
    ("../a.off b.off\n", "leaves the dataset root"),
    ("a.off b$c\n", "characters not allowed"),
])
def test_pair_lists_of_files_refuse_what_cannot_be_a_shape(tmp_path, text, message):
    path = tmp_path / "pairs.txt"
    path.write_text(text)
    with pytest.raises(DatasetError, match=message):
        read_pairs(path)


def test_the_files_adapter_finds_the_file_of_a_shape_id_in_any_format(tmp_path):
    for name in ("creature_A.off", "scans/hand.v2.obj", "new/hand(1).ply", "x.PLY", "y.stl", "notes.txt"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("")
    files = adapter("files")
    for name in ("creature_A.off", "scans/hand.v2.obj", "new/hand(1).ply", "x.PLY", "y.stl"):
        assert files.mesh_path(tmp_path, shape_id(name)) == tmp_path / name
    missing = files.mesh_path(tmp_path, "scans+nothing")
    assert not missing.exists() and missing == tmp_path / "scans" / "nothing.off,.obj,.ply,.stl"
    assert files.mesh_path(tmp_path, "notes") == tmp_path / "notes.off,.obj,.ply,.stl"  # not a mesh suffix
    (tmp_path / "y.off").write_text("")
    with pytest.raises(DatasetError, match=r"shape 'y' matches several mesh files \['y.off', 'y.stl'\]"):
        files.mesh_path(tmp_path, "y")


def test_only_the_files_adapter_has_no_ground_truth():
    assert {name for name, a in ADAPTERS.items() if not a.has_ground_truth} == {"files"}
    assert adapter("files").ground_truth_paths("/data", "a", "b") == []


def test_evaluating_a_pair_without_ground_truth_says_what_to_do():
    from nssm.evaluation.evaluate import load_ground_truth

    intake = {"vertex_from_input": np.arange(4)}
    with pytest.raises(DatasetError, match="adapter 'files' has no ground truth.*snakemake maps"):
        load_ground_truth("files", "/data", "a", "b", intake, intake)


def test_the_bundled_dataset_mine_names_the_toy_meshes():
    import yaml

    from nssm.config import validate_config

    config = validate_config(yaml.safe_load((REPO / "config.yaml").read_text()))
    entry = config["datasets"]["mine"]
    assert entry["adapter"] == "files"
    pairs = read_pairs(REPO / entry["pairs"])
    assert pairs == [("creature_A", "creature_B")]
    for shape in pairs[0]:
        assert adapter("files").mesh_path(REPO / entry["root"], shape) == REPO / "data" / "toy" / f"{shape}.off"
