"""Checkpoints are read with weights_only: a planted pickle runs no code and is refused, and so is an
older checkpoint holding numpy arrays; overfit and distill-map name the file and go no further."""

import numpy as np
import pytest
import torch

from nssm.checkpoint import load_checkpoint, save_checkpoint
from nssm.errors import NssmError


class Planted:
    """Unpickling this would run code: it writes ``marker``."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('ran')",)


def plant(path, marker):
    torch.save({"seed": 0, "iteration": 3, "model": Planted(marker)}, path)
    return path


def test_a_planted_object_is_refused_without_running(tmp_path):
    marker = tmp_path / "marker"
    ck = plant(tmp_path / "h.ckpt", marker)
    with pytest.raises(NssmError, match=r"h\.ckpt: refused as a checkpoint.*delete it"):
        load_checkpoint(ck)
    assert not marker.exists()


def test_numpy_arrays_and_damaged_files_are_refused_plain_values_read(tmp_path):
    torch.save({"remaining": np.ones(3, dtype=bool)}, tmp_path / "old.ckpt")  # the format before weights_only
    with pytest.raises(NssmError, match="refused as a checkpoint"):
        load_checkpoint(tmp_path / "old.ckpt")
    rng = np.random.default_rng(1)
    good = {"numpy_rng": rng.bit_generator.state, "remaining": torch.ones(3, dtype=torch.bool), "losses": [0.5]}
    torch.save(good, tmp_path / "good.ckpt")
    data = (tmp_path / "good.ckpt").read_bytes()
    assert load_checkpoint(tmp_path / "good.ckpt")["numpy_rng"] == rng.bit_generator.state
    (tmp_path / "cut.ckpt").write_bytes(data[: len(data) // 2])
    with pytest.raises(NssmError, match="cannot be read"):
        load_checkpoint(tmp_path / "cut.ckpt")


def test_a_checkpoint_is_written_into_a_folder_that_does_not_exist_yet_and_replaced_whole(tmp_path):
    """A stage run by hand writes its first checkpoint before its artifact, so its folder may be new."""
    path = tmp_path / "new" / "pair" / "distill-map.h5.checkpoint"
    save_checkpoint(path, {"iteration": 1, "weights": torch.zeros(2)})
    save_checkpoint(path, {"iteration": 2, "weights": torch.ones(2)})
    ck = load_checkpoint(path)
    assert ck["iteration"] == 2 and torch.equal(ck["weights"], torch.ones(2))
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]  # no temporary left beside it
