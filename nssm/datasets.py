"""Dataset adapters: where a dataset keeps its meshes and ground truth, and how its pair lists read.

An adapter only knows file names; parsing ground truth is :mod:`nssm.groundtruth`'s job.
Adapters accept the full original datasets (same layout) from any root folder.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .errors import DatasetError

_NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")


@dataclass(frozen=True)
class Adapter:
    name: str
    mesh_pattern: str  # relative to the root, with {shape}
    gt_patterns: tuple[str, ...]  # files a pair's evaluation reads, with {src}/{tgt}/{cls}

    def mesh_path(self, root, shape: str) -> Path:
        return Path(root) / self.mesh_pattern.format(shape=shape)

    def ground_truth_paths(self, root, src: str, tgt: str) -> list[Path]:
        fields = {"src": src, "tgt": tgt, "src_cls": shrec07_class(src) if self.name == "shrec07" else ""}
        return [Path(root) / p.format(**fields) for p in self.gt_patterns]


ADAPTERS = {
    "toy": Adapter("toy", "{shape}.off", ("{src}_to_{tgt}.gt.txt",)),
    "faust_r": Adapter(
        "faust_r",
        "vtx_5k/{shape}.off",
        ("vtx_5k/corres/{src}.vts", "vtx_5k/corres/{tgt}.vts", "vtx_5k/corres/{tgt}.sym.vts"),
    ),
    "tosca_noniso": Adapter(
        "tosca_noniso",
        "vtx_5k/{shape}.off",
        ("vtx_5k/corres/{src}.vts", "vtx_5k/corres/{tgt}.vts", "vtx_5k/corres/{tgt}.sym.vts"),
    ),
    "shrec07": Adapter(
        "shrec07", "Meshes/{shape}.off", ("Corrs/{src}.vts", "Corrs/{tgt}.vts", "Corrs/{src_cls}.sym.info")
    ),
    "shrec19": Adapter("shrec19", "mat/{shape}.mat", ("matches/FARMgt_txt/{src}_{tgt}.txt",)),
}


def shrec07_class(shape: str) -> int:
    """SHREC'07 watertight class of a shape name (20 consecutive ids per class)."""
    from .groundtruth import shrec07_class as class_of_id

    try:
        return class_of_id(int(shape))
    except ValueError:
        raise DatasetError(f"SHREC'07 shape names are integers, got '{shape}'") from None


def adapter(name: str) -> Adapter:
    try:
        return ADAPTERS[name]
    except KeyError:
        raise DatasetError(f"unknown dataset adapter '{name}' (known: {', '.join(sorted(ADAPTERS))})") from None


def read_pairs(path, limit: int = 0) -> list[tuple[str, str]]:
    """Read a pair list: one ``src tgt`` per line, separated by tab, spaces or a comma.

    Blank lines and ``#`` comments are skipped; a last line without newline is fine.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: pair list does not exist -- check 'datasets.<name>.pairs' in config.yaml")
    pairs = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in re.split(r"[\s,]+", line) if p]
        if len(parts) != 2:
            raise DatasetError(f"{path}:{lineno}: expected two shape names, got {line!r}")
        for part in parts:
            if not _NAME.match(part):
                raise DatasetError(f"{path}:{lineno}: shape name {part!r} has characters not allowed in file names")
        pairs.append((parts[0], parts[1]))
    if not pairs:
        raise DatasetError(f"{path}: pair list is empty")
    return pairs[:limit] if limit else pairs
