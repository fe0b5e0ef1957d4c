"""Reading and writing triangle meshes: OFF, OBJ, PLY and SHREC'19 MATLAB v5 ``.mat``.

Every reader returns ``(V, F)`` with ``V`` ``(n,3) float64`` and ``F`` ``(m,3) int64`` 0-based,
in the file's own vertex and face order (no merging, no renumbering), so that ground-truth
vertex ids of the datasets stay valid. Anything a reader cannot represent faithfully
(polygons, out-of-range indices, unparsable numbers) raises :class:`InputMeshError`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import InputMeshError

SUPPORTED_SUFFIXES = (".off", ".obj", ".ply", ".mat")


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh; returns ``V (n,3) float64``, ``F (m,3) int64`` (0-based)."""
    path = Path(path)
    if not path.exists():
        raise InputMeshError(path, "file does not exist", "check the dataset root and shape name in config.yaml")
    if path.stat().st_size == 0:
        raise InputMeshError(path, "file is empty", "re-export or re-download the mesh")
    suffix = path.suffix.lower()
    readers = {".off": _read_off, ".obj": _read_obj, ".ply": _read_ply, ".mat": _read_shrec19_mat}
    if suffix not in readers:
        raise InputMeshError(
            path, f"unsupported mesh format '{suffix}'", f"convert it to one of {', '.join(SUPPORTED_SUFFIXES)}"
        )
    V, F = readers[suffix](path)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise InputMeshError(path, f"no vertices could be read (got array of shape {V.shape})", "check the file")
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0:
        raise InputMeshError(path, f"no triangles could be read (got array of shape {F.shape})", "check the file")
    if F.min() < 0 or F.max() >= len(V):
        raise InputMeshError(
            path,
            f"face indices out of range: they span {F.min()}..{F.max()} but there are {len(V)} vertices",
            "the file is corrupt or uses another index base",
        )
    return V, F


def _polygon_error(path, sizes):
    sizes = np.asarray(sizes)
    bad = np.unique(sizes[sizes != 3])
    return InputMeshError(
        path,
        f"{int((sizes != 3).sum())} faces are not triangles (faces with {', '.join(map(str, bad))} vertices)",
        "triangulate the mesh first (e.g. MeshLab: Filters > Polygonal and Quad Mesh > Turn into a Pure-Triangular mesh)",
    )


def _read_off(path: Path):
    tokens = []
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            line = line.split("#", 1)[0].strip()
            if line:
                tokens.append(line)
    if not tokens:
        raise InputMeshError(path, "file has no content", "re-export the mesh")
    header = tokens[0]
    rest = tokens[1:]
    if header.upper().startswith("OFF"):
        extra = header[3:].split()
        if extra:  # "OFF nv nf ne" on one line
            rest = [" ".join(extra)] + rest
    elif header.upper().endswith("OFF"):
        raise InputMeshError(path, f"OFF variant '{header}' (colours/normals/4D) is not supported", "save as plain OFF")
    else:
        raise InputMeshError(path, f"not an OFF file: first line is '{header[:40]}'", "check the file extension")
    try:
        counts = rest[0].split()
        nv, nf = int(counts[0]), int(counts[1])
    except (IndexError, ValueError):
        raise InputMeshError(path, "OFF header has no valid 'nV nF nE' line", "the file is corrupt") from None
    if len(rest) < 1 + nv + nf:
        raise InputMeshError(
            path,
            f"file is truncated: header announces {nv} vertices and {nf} faces but only {len(rest) - 1} data lines follow",
            "re-download or re-export the mesh",
        )
    try:
        V = np.array([row.split()[:3] for row in rest[1 : 1 + nv]], dtype=np.float64)
    except ValueError:
        raise InputMeshError(path, "vertex lines contain values that are not numbers", "the file is corrupt") from None
    face_rows = [row.split() for row in rest[1 + nv : 1 + nv + nf]]
    try:
        sizes = [int(r[0]) for r in face_rows]
    except (ValueError, IndexError):
        raise InputMeshError(path, "face lines do not start with a vertex count", "the file is corrupt") from None
    if any(s != 3 for s in sizes):
        raise _polygon_error(path, sizes)
    try:
        F = np.array([r[1:4] for r in face_rows], dtype=np.int64)
    except ValueError:
        raise InputMeshError(path, "face lines contain indices that are not integers", "the file is corrupt") from None
    if V.shape != (nv, 3) or F.shape != (nf, 3):
        raise InputMeshError(path, "some vertex or face lines have too few entries", "the file is corrupt")
    return V, F


def _read_obj(path: Path):
    verts, faces, sizes = [], [], []
    with open(path, "r", errors="replace") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append(line.split()[1:4])
            elif line.startswith("f "):
                refs = line.split()[1:]
                sizes.append(len(refs))
                faces.append([r.split("/")[0] for r in refs])
    if any(s != 3 for s in sizes):
        raise _polygon_error(path, sizes)
    try:
        V = np.array(verts, dtype=np.float64).reshape(-1, 3)
        F = np.array(faces, dtype=np.int64).reshape(-1, 3)
    except ValueError:
        raise InputMeshError(path, "vertex or face lines could not be parsed", "the file is corrupt") from None
    # OBJ is 1-based; negative indices count back from the vertices seen so far (we only
    # support the common case where all vertices precede the faces).
    F = np.where(F > 0, F - 1, F + len(V))
    return V, F


def _read_ply(path: Path):
    import trimesh

    try:
        # process=False keeps the file's vertex order; trimesh would otherwise merge vertices.
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many unrelated types on bad input
        raise InputMeshError(path, f"PLY could not be parsed ({exc})", "re-export the mesh as PLY or OFF") from None
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputMeshError(path, "PLY faces are not triangles", "triangulate the mesh first")
    if _ply_has_polygons(path):
        raise InputMeshError(path, "PLY contains faces that are not triangles", "triangulate the mesh first")
    return np.asarray(mesh.vertices), faces


def _ply_has_polygons(path: Path) -> bool:
    """trimesh triangulates polygons silently; read the face list counts of ASCII PLY ourselves."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if b"format ascii" not in head:
        return False  # binary PLY: trimesh's triangulation is the best we have without another parser
    lines = Path(path).read_text(errors="replace").splitlines()
    try:
        end = lines.index("end_header")
    except ValueError:
        return False
    nv = nf = 0
    for line in lines[:end]:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            nv = int(parts[2])
        elif parts[:2] == ["element", "face"]:
            nf = int(parts[2])
    face_lines = lines[end + 1 + nv : end + 1 + nv + nf]
    return any(line.split()[0] != "3" for line in face_lines if line.strip())


def _read_shrec19_mat(path: Path):
    import scipy.io

    try:
        data = scipy.io.loadmat(path)
    except Exception as exc:
        raise InputMeshError(path, f"not a readable MATLAB v5 file ({exc})", "SHREC'19 .mat files are MATLAB v5") from None
    if "Shape_df" not in data:
        keys = sorted(k for k in data if not k.startswith("__"))
        raise InputMeshError(path, f"no 'Shape_df' struct (variables: {keys})", "expected the SHREC'19 layout")
    shape = data["Shape_df"][0, 0]
    try:
        V = np.asarray(shape["VERT"], dtype=np.float64)
        # TRIV is uint16 and 1-based: cast before subtracting, or 0 would wrap around.
        F = np.asarray(shape["TRIV"]).astype(np.int64)
    except (ValueError, KeyError):
        raise InputMeshError(path, "Shape_df lacks VERT or TRIV", "expected the SHREC'19 layout") from None
    if F.size and F.min() < 1:
        raise InputMeshError(path, "TRIV contains index 0 but SHREC'19 faces are 1-based", "the file is corrupt")
    return V, F - 1


def write_off(path, V, F) -> None:
    """Write a triangle mesh as OFF (full double precision), atomically."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    lines = ["OFF", f"{len(V)} {len(F)} 0"]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in V]
    lines += [f"3 {a} {b} {c}" for a, b, c in F]
    _atomic_write_text(path, "\n".join(lines) + "\n")


def write_ply(path, V, F, vertex_colors=None) -> None:
    """Write an ASCII PLY, optionally with per-vertex ``(n,3)`` colours in [0,1], atomically."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    header = ["ply", "format ascii 1.0", f"element vertex {len(V)}", "property double x", "property double y",
              "property double z"]
    if vertex_colors is not None:
        rgb = np.clip(np.round(np.asarray(vertex_colors) * 255), 0, 255).astype(np.uint8)
        header += ["property uchar red", "property uchar green", "property uchar blue"]
        vrows = [f"{x:.9g} {y:.9g} {z:.9g} {r} {g} {b}" for (x, y, z), (r, g, b) in zip(V, rgb)]
    else:
        vrows = [f"{x:.9g} {y:.9g} {z:.9g}" for x, y, z in V]
    header += [f"element face {len(F)}", "property list uchar int vertex_indices", "end_header"]
    frows = [f"3 {a} {b} {c}" for a, b, c in F]
    _atomic_write_text(path, "\n".join(header + vrows + frows) + "\n")


def _atomic_write_text(path, text: str) -> None:
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)
