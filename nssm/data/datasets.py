"""Dataset adapters: where a dataset keeps its meshes and ground truth, and how its pair lists read.

An adapter only knows file names; parsing ground truth is :mod:`nssm.data.groundtruth`'s job.
Adapters accept the full original datasets (same layout) from any root folder.

Adapter ``files`` is for one's own meshes: no ground truth (its pairs are mapped, never evaluated),
and a pair list that names mesh files (``creature_A.off scans/hand.obj``, relative to the dataset
root, any format intake reads). A pair list names a shape by its file when the name ends in a mesh
suffix or holds a folder; :func:`read_pairs` turns such a name into the shape's id
(:func:`shape_id`), which is also the shape's results folder, and the ``files`` adapter finds the
file again from the id.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from nssm.errors import DatasetError

_NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")
# Mesh files a pair list may name (the formats intake reads; SHREC'19's .mat has its own adapter).
MESH_FILE_SUFFIXES = (".off", ".obj", ".ply", ".stl")
# Joins a mesh file's folders and stem into its shape id (never part of a component: made '_').
FOLDER_SEPARATOR = "+"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


@dataclass(frozen=True)
class Adapter:
    name: str
    mesh_pattern: str  # relative to the root, with {shape}
    gt_patterns: tuple[str, ...]  # files a pair's evaluation reads, with {src}/{tgt}/{cls}
    # Results of other tools stored with the dataset, relative to the root (nssm.baselines.bim): BIM's
    # dense maps (a zip of BIM/<src>_<tgt>.map: the bim baseline is computed and evaluated) or only its
    # per-pair errors ({src}/{tgt}: the report shows them)
    bim_maps: str | None = None
    bim_results: str | None = None

    def mesh_path(self, root, shape: str) -> Path:
        return Path(root) / self.mesh_pattern.format(shape=shape)

    def ground_truth_paths(self, root, src: str, tgt: str) -> list[Path]:
        fields = {"src": src, "tgt": tgt, "src_cls": shrec07_class(src) if self.name == "shrec07" else ""}
        return [Path(root) / p.format(**fields) for p in self.gt_patterns]

    @property
    def has_ground_truth(self) -> bool:
        """Whether the dataset's pairs can be evaluated (and so get evaluate and baseline jobs)."""
        return bool(self.gt_patterns)


@dataclass(frozen=True)
class FilesAdapter(Adapter):
    """One's own meshes, no ground truth: shape id -> the mesh file it was made from (:func:`shape_id`)."""

    def mesh_path(self, root, shape: str) -> Path:
        """The mesh file of ``shape`` under ``root``: the file whose :func:`shape_id` it is. When there is
        none, a path naming the file names looked for (it does not exist, so intake reports it for that
        shape alone); when several files give the id (``a.off`` and ``a.ply``), a DatasetError."""
        *folders, stem = shape.split(FOLDER_SEPARATOR)
        folder = Path(root)
        for part in folders:
            found = [p for p in _entries(folder) if p.is_dir() and _safe_component(p.name) == part]
            if len(found) > 1:
                raise DatasetError(f"{folder}: folders {sorted(p.name for p in found)} give the same shape id part "
                                   f"'{part}' -- rename one")
            folder = found[0] if found else folder / part
        found = [p for p in _entries(folder)
                 if p.suffix.lower() in MESH_FILE_SUFFIXES and _safe_component(p.stem) == stem and p.is_file()]
        if len(found) > 1:
            raise DatasetError(
                f"{folder}: shape '{shape}' matches several mesh files {sorted(p.name for p in found)} -- the files "
                "adapter names a shape by its file name without the suffix: keep one of them there, move or rename "
                "the other")
        if found:
            return found[0]
        return folder / (stem + ",".join(MESH_FILE_SUFFIXES))  # e.g. x.off,.obj,.ply,.stl: does not exist


def _entries(folder: Path) -> list[Path]:
    try:
        return list(folder.iterdir())
    except OSError:  # missing folder: the shape's file is missing, which intake reports
        return []


def _safe_component(text: str) -> str:
    """``text`` as one safe path component: other characters than letters, digits, '_', '.' and '-'
    become '_', and so does a leading '.' (no hidden folders, no '.' or '..')."""
    text = _UNSAFE.sub("_", text)
    return "_" + text[1:] if text.startswith(".") else text


def shape_id(path: str) -> str:
    """The shape id of a mesh file a pair list names (relative to the dataset root): its stem, after its
    folders joined by '+', each made a safe path component (:func:`_safe_component`).
    ``creature_A.off`` -> ``creature_A``; ``scans/hand.v2.obj`` -> ``scans+hand.v2``;
    ``new/hand(1).ply`` -> ``new+hand_1_``."""
    parts = [p for p in path.replace("\\", "/").split("/") if p and p != "."]
    if not parts:
        raise DatasetError(f"{path!r} names no file")
    name = parts[-1]
    if name.lower().endswith(MESH_FILE_SUFFIXES):
        name = name.rsplit(".", 1)[0]
    return FOLDER_SEPARATOR.join(_safe_component(p) for p in parts[:-1] + [name])


def names_mesh_file(token: str) -> bool:
    """Whether a pair list's entry names a mesh file (a mesh suffix, or a folder) rather than a shape."""
    return "/" in token or token.lower().endswith(MESH_FILE_SUFFIXES)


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
        bim_maps="vtx_5k/maps/BIM.zip",
    ),
    "shrec07": Adapter(
        "shrec07", "Meshes/{shape}.off", ("Corrs/{src}.vts", "Corrs/{tgt}.vts", "Corrs/{src_cls}.sym.info"),
        bim_results="bim/BenchResult_BlendedMap_{src}_to_{tgt}.txt",
    ),
    "shrec19": Adapter("shrec19", "mat/{shape}.mat", ("matches/FARMgt_txt/{src}_{tgt}.txt",)),
    # one's own meshes: a pair list of mesh files, no ground truth (the `maps` target exports their maps)
    "files": FilesAdapter("files", "{shape}", ()),
}


def shrec07_class(shape: str) -> int:
    """SHREC'07 watertight class of a shape name (20 consecutive ids per class)."""
    from nssm.data.groundtruth import shrec07_class as class_of_id

    try:
        return class_of_id(int(shape))
    except ValueError:
        raise DatasetError(f"SHREC'07 shape names are integers, got '{shape}'") from None


def adapter(name: str) -> Adapter:
    try:
        return ADAPTERS[name]
    except KeyError:
        raise DatasetError(f"unknown dataset adapter '{name}' (known: {', '.join(sorted(ADAPTERS))})") from None


def orientation_references(pairs) -> dict[str, str]:
    """shape -> the shape whose intake it stands like under ``intake.up_axis: match``.

    The pairs form a graph; in each connected group the first shape in list order is the root (no
    reference: auto), and every other shape follows the shape through which a breadth-first walk from the
    root (neighbours in list order) first reaches it, so it is compared with a shape it is paired with and
    every pair's two shapes end up oriented alike through the chain. A shape's reference depends on the
    whole list, not on ``limit``: a shorter run keeps the same orientations.
    """
    neighbours: dict[str, list[str]] = {}
    for src, tgt in pairs:
        neighbours.setdefault(src, []).append(tgt)
        neighbours.setdefault(tgt, []).append(src)
    references: dict[str, str] = {}
    seen: set[str] = set()
    for root in neighbours:  # dicts keep insertion order: first appearance in the list
        if root in seen:
            continue
        seen.add(root)
        queue = [root]
        while queue:
            shape = queue.pop(0)
            for other in neighbours[shape]:
                if other not in seen:
                    seen.add(other)
                    references[other] = shape
                    queue.append(other)
    return references


def read_pairs(path, limit: int = 0) -> list[tuple[str, str]]:
    """Read a pair list: one ``src tgt`` per line, separated by tab, spaces or a comma.

    Blank lines and ``#`` comments are skipped; a last line without newline is fine. An entry may name
    a mesh file instead of a shape (adapter ``files``): a path relative to the dataset root ending in
    .off/.obj/.ply/.stl (or holding a folder), returned as its :func:`shape_id`; two different files
    of one list with the same id are an error.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: pair list does not exist -- check 'datasets.<name>.pairs' in config.yaml")
    pairs = []
    files: dict[str, str] = {}  # shape id -> the mesh file entry it came from
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [p for p in re.split(r"[\s,]+", line) if p]
        if len(parts) != 2:
            raise DatasetError(f"{path}:{lineno}: expected two shape names, got {line!r}")
        ids = []
        for part in parts:
            if names_mesh_file(part):
                ids.append(_file_entry_id(path, lineno, part, files))
            elif not _NAME.match(part):
                raise DatasetError(f"{path}:{lineno}: shape name {part!r} has characters not allowed in file names")
            else:
                ids.append(part)
        pairs.append((ids[0], ids[1]))
    if not pairs:
        raise DatasetError(f"{path}: pair list is empty")
    return pairs[:limit] if limit else pairs


def _file_entry_id(path, lineno: int, entry: str, files: dict) -> str:
    """The shape id of a pair list's mesh file ``entry``; ``files`` (id -> entry) catches two files with one id."""
    clean = entry.replace("\\", "/")
    absolute = clean.startswith("/")
    clean = "/".join(p for p in clean.split("/") if p and p != ".")
    if absolute or re.match(r"^[A-Za-z]:", clean):
        raise DatasetError(f"{path}:{lineno}: {entry!r} is an absolute path; mesh files are named relative to the "
                           "dataset root (datasets.<name>.root in config.yaml)")
    if ".." in clean.split("/"):
        raise DatasetError(f"{path}:{lineno}: {entry!r} leaves the dataset root ('..'); set the dataset root to a "
                           "folder that holds every mesh")
    ident = shape_id(clean)
    known = files.setdefault(ident, clean)
    if known != clean:
        raise DatasetError(f"{path}:{lineno}: {entry!r} and {known!r} give the same shape id '{ident}' (a shape is "
                           "named by its file name without the suffix) -- rename one of the files")
    return ident
