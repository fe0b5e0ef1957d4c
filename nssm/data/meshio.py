"""Reading and writing triangle meshes: OFF, OBJ, PLY (ASCII and binary), STL and SHREC'19 MATLAB v5 ``.mat``.

Every reader returns ``(V, F)`` with ``V`` ``(n,3) float64`` and ``F`` ``(m,3) int64`` 0-based,
in the file's own vertex and face order (no merging, no renumbering), so that ground-truth
vertex ids of the datasets stay valid. STL has no shared vertices: its vertices are the
triangles' corners, three per face in file order, and intake merges the coincident ones (a
recorded repair). Anything a reader cannot represent faithfully (polygons, out-of-range indices,
unparsable numbers) raises :class:`InputMeshError`; file content is never echoed raw into a message.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from nssm.errors import InputMeshError

SUPPORTED_SUFFIXES = (".off", ".obj", ".ply", ".stl", ".mat")


def read_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh; returns ``V (n,3) float64``, ``F (m,3) int64`` (0-based)."""
    path = Path(path)
    if not path.exists():
        raise InputMeshError(path, "file does not exist", "check the dataset root and shape name in config.yaml")
    if path.stat().st_size == 0:
        raise InputMeshError(path, "file is empty", "re-export or re-download the mesh")
    suffix = path.suffix.lower()
    readers = {".off": _read_off, ".obj": _read_obj, ".ply": _read_ply, ".stl": _read_stl, ".mat": _read_shrec19_mat}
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


def shown(text, limit: int = 40) -> str:
    """``text`` (file content or a parser's message) as it may appear in an error line: quoted and cut to
    ``limit`` characters when it is printable text, else a note that it is binary data."""
    text = str(text)
    if "\ufffd" in text or not all(ch.isprintable() or ch in "\t" for ch in text):
        return "binary data, not text"
    return repr(text[:limit] + ("..." if len(text) > limit else ""))


def _parser_message(exc: Exception) -> str:
    """A parser's exception as text safe for an error line (no raw bytes, at most 200 characters)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    text = text.encode("ascii", "backslashreplace").decode("ascii")  # bytes a parser quotes become \x.. escapes
    if "\\x" in text:
        return f"{type(exc).__name__} on binary content"
    return text[:200] + ("..." if len(text) > 200 else "")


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
        raise InputMeshError(path, f"OFF variant {shown(header)} (colours/normals/4D) is not supported", "save as plain OFF")
    else:
        raise InputMeshError(path, f"not an OFF file: the first line is {shown(header)}", "check the file extension")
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

    # trimesh triangulates quads and polygons silently (and fails on a binary PLY mixing face sizes):
    # count each face's vertices first, so that a PLY with polygons is refused like an OFF or OBJ with
    # polygons, ASCII and binary alike
    sizes = _ply_face_sizes(path)
    if sizes is not None and (sizes != 3).any():
        raise _polygon_error(path, sizes)
    try:
        # process=False keeps the file's vertex order; trimesh would otherwise merge vertices.
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many unrelated types on bad input
        raise InputMeshError(path, f"PLY could not be parsed ({_parser_message(exc)})", "re-export the mesh as PLY or OFF") from None
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputMeshError(path, "PLY faces are not triangles", "triangulate the mesh first")
    return np.asarray(mesh.vertices), faces


_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
              "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_FACE_LISTS = ("vertex_indices", "vertex_index")


def _ply_header(data: bytes):
    """``(format, elements, data offset)`` of a PLY; elements are ``(name, count, properties)`` with a
    property ``(name, dtype)`` or ``(name, (count dtype, item dtype))``. None when the header is not valid."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        return None
    offset = data.find(b"\n", end) + 1
    fmt, elements = None, []
    try:
        for line in data[:end].decode("ascii").splitlines():
            parts = line.split()
            if parts[:1] == ["format"]:
                fmt = parts[1]
            elif parts[:1] == ["element"]:
                elements.append((parts[1], int(parts[2]), []))
            elif parts[:2] == ["property", "list"]:
                elements[-1][2].append((parts[4], (_PLY_TYPES[parts[2]], _PLY_TYPES[parts[3]])))
            elif parts[:1] == ["property"]:
                elements[-1][2].append((parts[2], _PLY_TYPES[parts[1]]))
    except (UnicodeDecodeError, KeyError, IndexError, ValueError):
        return None
    return (fmt, elements, offset) if fmt and offset > 0 else None


def _ply_face_sizes(path: Path) -> np.ndarray | None:
    """The vertex count of every face of a PLY, ASCII or binary; None where the file's layout is not
    understood here (trimesh, which parsed it, then decides alone)."""
    data = Path(path).read_bytes()
    header = _ply_header(data)
    if header is None:
        return None
    fmt, elements, offset = header
    if not any(name == "face" for name, _, _ in elements):
        return None
    if fmt == "ascii":
        return _ply_ascii_face_sizes(data[offset:], elements)
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    if order is None:
        return None
    pos = offset
    for name, count, props in elements:
        lists = [i for i, (_, t) in enumerate(props) if isinstance(t, tuple)]
        if name == "face":
            index = next((i for i in lists if props[i][0] in _FACE_LISTS), None)
            return None if index is None else _ply_binary_list_counts(data, pos, count, props, index, order)
        if not lists:  # fixed-size rows: skip them at once
            pos += count * sum(np.dtype(t).itemsize for _, t in props)
            continue
        pos = _ply_binary_skip(data, pos, count, props, order)
        if pos is None:
            return None
    return None


def _ply_binary_list_counts(data, pos, count, props, index, order):
    """The counts of list property ``index`` of ``count`` binary rows starting at ``pos``."""
    sizes = [np.dtype(t).itemsize if not isinstance(t, tuple) else None for _, t in props]
    if sum(isinstance(t, tuple) for _, t in props) == 1:
        # one list: if every face were a triangle the rows would have one size; read all counts at that stride
        count_type, item_type = props[index][1]
        row = sum(s for s in sizes if s) + np.dtype(count_type).itemsize + 3 * np.dtype(item_type).itemsize
        before = sum(s for s in sizes[:index] if s)
        if pos + count * row <= len(data):
            counts = np.ndarray((count,), dtype=np.dtype(count_type).newbyteorder(order), buffer=data,
                                offset=pos + before, strides=(row,))
            if (counts == 3).all():
                return counts.astype(np.int64)
    # some face is not a triangle (or the rows vary otherwise): walk the rows
    out = np.empty(count, dtype=np.int64)
    for k in range(count):
        for i, (_, t) in enumerate(props):
            if not isinstance(t, tuple):
                pos += np.dtype(t).itemsize
                continue
            ct, it = np.dtype(t[0]).newbyteorder(order), np.dtype(t[1])
            if pos + ct.itemsize > len(data):
                return None  # truncated: trimesh's problem, not a polygon
            n = int(np.frombuffer(data, dtype=ct, count=1, offset=pos)[0])
            pos += ct.itemsize + n * it.itemsize
            if i == index:
                out[k] = n
    return out


def _ply_binary_skip(data, pos, count, props, order):
    """The offset after ``count`` binary rows with list properties, or None if the file ends first."""
    for _ in range(count):
        for _, t in props:
            if not isinstance(t, tuple):
                pos += np.dtype(t).itemsize
                continue
            ct = np.dtype(t[0]).newbyteorder(order)
            if pos + ct.itemsize > len(data):
                return None
            pos += ct.itemsize + int(np.frombuffer(data, dtype=ct, count=1, offset=pos)[0]) * np.dtype(t[1]).itemsize
    return pos


def _ply_ascii_face_sizes(body: bytes, elements) -> np.ndarray | None:
    """The face vertex counts of an ASCII PLY body: one line per element row, in header order."""
    lines = [line for line in body.decode("ascii", errors="replace").splitlines() if line.strip()]
    start = 0
    for name, count, props in elements:
        if name != "face":
            start += count
            continue
        sizes = []
        for line in lines[start:start + count]:
            tokens, pos = line.split(), 0
            try:
                for prop_name, t in props:
                    if not isinstance(t, tuple):
                        pos += 1
                        continue
                    n = int(float(tokens[pos]))
                    if prop_name in _FACE_LISTS:
                        sizes.append(n)
                    pos += 1 + n
            except (IndexError, ValueError):
                return None
        return np.asarray(sizes, dtype=np.int64)
    return None


def _read_stl(path: Path):
    import trimesh

    try:
        # process=False: no merging; the vertices are the triangles' corners in file order
        mesh = trimesh.load(path, process=False, force="mesh", file_type="stl")
    except Exception as exc:  # trimesh raises many unrelated types on bad input
        raise InputMeshError(path, f"STL could not be parsed ({_parser_message(exc)})", "re-export the mesh") from None
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _read_shrec19_mat(path: Path):
    import scipy.io

    try:
        data = scipy.io.loadmat(path)
    except Exception as exc:
        raise InputMeshError(path, f"not a readable MATLAB v5 file ({_parser_message(exc)})",
                             "SHREC'19 .mat files are MATLAB v5") from None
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
