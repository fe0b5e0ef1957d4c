"""Ground-truth correspondences and published baseline results of the development datasets.

Every loader returns plain ``int64`` / ``float64`` arrays with **0-based** vertex ids, whatever the
file's own index base (see ``data/README.md`` for the formats). Broken input raises
:class:`~nssm.errors.DatasetError` whose message starts with the offending file: missing file,
unparsable line, wrong number of rows, ids of the wrong base or out of range. Loaders take the
vertex counts of the meshes (``n_vertices*=``) and check every id against them when given.

A pair's GT is returned as rows ``(x, y, y_sym)``: vertex ``x[r]`` of X corresponds to vertex
``y[r]`` of Y, and ``y_sym[r]`` is its left-right symmetric counterpart on Y (SHREC'19 has no
symmetric GT and returns ``(x, y)``). These feed :func:`nssm.evaluation.metrics.accuracy` directly.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import numpy as np

from nssm.errors import DatasetError

FAUST_R_ROWS = 5000
TOSCA_NONISO_ROWS = 900
SHREC19_SMPL_ROWS = 6890
SHREC07_SHAPES_PER_CLASS = 20

# ----------------------------------------------------------------------------------------------
# Generic parsing and validation
# ----------------------------------------------------------------------------------------------


def _lines(path: Path, what: str) -> list[str]:
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: {what} file does not exist")
    with open(path, "r", errors="replace") as fh:
        return fh.read().splitlines()


def _int_column(path: Path, what: str) -> np.ndarray:
    """A file with one integer per line (blank lines at the end are tolerated)."""
    lines = _lines(path, what)
    while lines and not lines[-1].strip():
        lines.pop()
    values = np.empty(len(lines), dtype=np.int64)
    for i, line in enumerate(lines):
        tokens = line.split()
        if len(tokens) != 1:
            raise DatasetError(f"{path}: line {i + 1} should hold one integer, found {line.strip()[:60]!r}")
        try:
            values[i] = int(tokens[0])
        except ValueError:
            raise DatasetError(f"{path}: line {i + 1} is not an integer: {tokens[0][:40]!r}") from None
    if len(values) == 0:
        raise DatasetError(f"{path}: {what} file is empty")
    return values


def _check_count(path, values, expected: int | None, what: str):
    if expected is not None and len(values) != expected:
        raise DatasetError(f"{path}: expected {expected} {what}, found {len(values)}")


def _to_zero_based(path, ids: np.ndarray, base: int, n_vertices: int | None) -> np.ndarray:
    """Check ids of a file with index base ``base`` (0 or 1) and return them 0-based."""
    lo, hi = int(ids.min()), int(ids.max())
    if lo < base:
        hint = " (the file looks 0-based)" if base == 1 and lo == 0 else ""
        raise DatasetError(f"{path}: vertex id {lo} found, but ids in this file are {base}-based{hint}")
    if n_vertices is not None and hi - base >= n_vertices:
        hint = " (the file looks 1-based)" if base == 0 and hi == n_vertices else ""
        raise DatasetError(
            f"{path}: vertex id {hi} is out of range for a mesh of {n_vertices} vertices "
            f"({base}-based ids){hint}"
        )
    return ids - base


# ----------------------------------------------------------------------------------------------
# faust_r and tosca_noniso: .vts / .sym.vts (1-based, one row per template point)
# ----------------------------------------------------------------------------------------------


def read_vts(path, *, n_rows: int | None = None, n_vertices: int | None = None) -> np.ndarray:
    """Read a 1-based ``.vts`` / ``.sym.vts`` file of faust_r / tosca_noniso; ``(n_rows,) int64`` 0-based."""
    ids = _int_column(Path(path), "ground-truth .vts")
    _check_count(path, ids, n_rows, "rows")
    return _to_zero_based(path, ids, 1, n_vertices)


def _vts_pair(corres: Path, x: str, y: str, n_rows: int, n_vertices_x, n_vertices_y):
    gx = read_vts(corres / f"{x}.vts", n_rows=n_rows, n_vertices=n_vertices_x)
    gy = read_vts(corres / f"{y}.vts", n_rows=n_rows, n_vertices=n_vertices_y)
    gy_sym = read_vts(corres / f"{y}.sym.vts", n_rows=n_rows, n_vertices=n_vertices_y)
    return gx, gy, gy_sym


def faust_r_gt(root, x: str, y: str, *, n_vertices_x: int | None = None, n_vertices_y: int | None = None):
    """Direct and symmetric GT of the faust_r pair X→Y (``root`` = the ``faust_r`` folder).

    Returns ``(x_ids, y_ids, y_sym_ids)``, each ``(5000,) int64`` 0-based.
    """
    return _vts_pair(Path(root) / "vtx_5k" / "corres", x, y, FAUST_R_ROWS, n_vertices_x, n_vertices_y)


def tosca_noniso_gt(root, x: str, y: str, *, n_vertices_x: int | None = None, n_vertices_y: int | None = None):
    """Direct and symmetric GT of the tosca_noniso pair X→Y (``root`` = the ``tosca_noniso`` folder).

    Returns ``(x_ids, y_ids, y_sym_ids)``, each ``(900,) int64`` 0-based.
    """
    return _vts_pair(Path(root) / "vtx_5k" / "corres", x, y, TOSCA_NONISO_ROWS, n_vertices_x, n_vertices_y)


def read_tosca_bim_map(
    zip_path, src: str, tgt: str, *, n_vertices_src: int | None = None, n_vertices_tgt: int | None = None
) -> np.ndarray:
    """The BIM baseline map src→tgt from ``vtx_5k/maps/BIM.zip`` as a vertex→vertex map.

    Returns ``(n_src,) int64``: 0-based vertex id on tgt for every vertex of src (the archive's
    ``BIM/<src>_<tgt>.map`` is 0-based already). Convert with
    :func:`nssm.evaluation.metrics.vertex_map_to_dense` for the metrics.
    """
    zip_path = Path(zip_path)
    member = f"BIM/{src}_{tgt}.map"
    label = f"{zip_path}!{member}"
    if not zip_path.is_file():
        raise DatasetError(f"{zip_path}: BIM map archive does not exist")
    try:
        with zipfile.ZipFile(zip_path) as archive:
            text = archive.read(member).decode("ascii", errors="replace")
    except KeyError:
        raise DatasetError(f"{label}: no such map in the archive (pair {src} → {tgt} was not computed)") from None
    except zipfile.BadZipFile as exc:
        raise DatasetError(f"{zip_path}: not a readable zip archive ({exc})") from None
    try:
        ids = np.array([int(t) for t in text.split()], dtype=np.int64)
    except ValueError:
        raise DatasetError(f"{label}: contains a value that is not an integer") from None
    if len(ids) == 0:
        raise DatasetError(f"{label}: map is empty")
    _check_count(label, ids, n_vertices_src, "rows (one per source vertex)")
    return _to_zero_based(label, ids, 0, n_vertices_tgt)


# ----------------------------------------------------------------------------------------------
# shrec07: landmarks, symmetry orbits, BIM benchmark results
# ----------------------------------------------------------------------------------------------

_README_CLASS_LINE = re.compile(r"^\s*(\d+)\s*\.\s*([A-Za-z]+).*?(\d+)\s*-\s*(\d+)\s*$")


def shrec07_class(mesh_id: int, readme=None) -> int:
    """The SHREC'07 class (1-based) of a mesh id.

    With ``readme`` (``README_watertight_shrec07.txt``), the id ranges listed there are used;
    without it, the benchmark's fixed layout of 20 consecutive ids per class (1-20 class 1, ...).
    """
    mesh_id = int(mesh_id)
    if mesh_id < 1:
        raise DatasetError(f"SHREC'07 mesh ids start at 1, got {mesh_id}")
    if readme is None:
        return (mesh_id - 1) // SHREC07_SHAPES_PER_CLASS + 1
    for line in _lines(Path(readme), "SHREC'07 README"):
        match = _README_CLASS_LINE.match(line)
        if match and int(match.group(3)) <= mesh_id <= int(match.group(4)):
            return int(match.group(1))
    raise DatasetError(f"{readme}: no class lists mesh id {mesh_id}")


def read_shrec07_landmarks(path, *, n_vertices: int | None = None, V: np.ndarray | None = None) -> np.ndarray:
    """Read ``Corrs/<id>.vts`` (lines ``vid x y z``, 0-based); returns ``(k,) int64`` vertex ids.

    With ``V (n,3)`` the xyz columns are also checked against the mesh (they repeat the vertex's
    coordinates to ~6 digits), which catches a file paired with the wrong mesh or base.
    """
    path = Path(path)
    rows = [line.split() for line in _lines(path, "SHREC'07 landmark")]
    rows = [r for r in rows if r]
    if not rows:
        raise DatasetError(f"{path}: landmark file is empty")
    ids = np.empty(len(rows), dtype=np.int64)
    xyz = np.empty((len(rows), 3))
    for i, r in enumerate(rows):
        if len(r) != 4:
            raise DatasetError(f"{path}: landmark {i} should be 'vid x y z', found {' '.join(r)[:60]!r}")
        try:
            ids[i] = int(r[0])
            xyz[i] = [float(t) for t in r[1:]]
        except ValueError:
            raise DatasetError(f"{path}: landmark {i} is not 'int float float float': {' '.join(r)[:60]!r}") from None
    if V is not None:
        n_vertices = len(V) if n_vertices is None else n_vertices
    ids = _to_zero_based(path, ids, 0, n_vertices)
    if V is not None:
        off = np.linalg.norm(np.asarray(V)[ids] - xyz, axis=1)
        bad = np.flatnonzero(off > 1e-3 * max(1.0, float(np.abs(xyz).max())))
        if bad.size:
            raise DatasetError(
                f"{path}: landmark {bad[0]} (vertex {ids[bad[0]]}) is {off[bad[0]]:.3g} away from the "
                f"mesh vertex it names; wrong mesh or index base"
            )
    return ids


def read_shrec07_orbits(path) -> list[tuple[int, ...]]:
    """Read ``Corrs/<class>.sym.info``: one tuple of 0-based landmark indices per symmetry orbit.

    Lines that are not purely integers are skipped: ``14.sym.info`` ends with a copy of the class
    description (``0: one end`` ...). A landmark listed in two orbits is an error.
    """
    orbits = []
    for line in _lines(Path(path), "SHREC'07 symmetry"):
        tokens = line.split()
        if tokens and all(t.isdigit() for t in tokens):
            orbits.append(tuple(int(t) for t in tokens))
    if not orbits:
        raise DatasetError(f"{path}: no symmetry orbits found")
    flat = [k for orbit in orbits for k in orbit]
    if len(flat) != len(set(flat)):
        dup = next(k for k in flat if flat.count(k) > 1)
        raise DatasetError(f"{path}: landmark {dup} appears in more than one orbit")
    return orbits


def shrec07_symmetry_permutation(orbits, n_landmarks: int, *, source="orbits") -> np.ndarray:
    """Landmark k → its bilateral symmetric partner, ``(n_landmarks,) int64``.

    Two-element orbits are swapped; singletons map to themselves. Larger orbits (octopus legs,
    table corners: rotational symmetries) also map to themselves, because the files' orbit order
    does not define one consistent rotation (in class 8 the corners run clockwise and the legs
    counter-clockwise), so the symmetric GT is the direct GT on those landmarks.
    """
    perm = np.arange(n_landmarks, dtype=np.int64)
    for orbit in orbits:
        if max(orbit) >= n_landmarks:
            raise DatasetError(f"{source}: orbit {orbit} names landmark {max(orbit)}, but there are {n_landmarks}")
        if len(orbit) == 2:
            perm[orbit[0]], perm[orbit[1]] = orbit[1], orbit[0]
    return perm


def shrec07_gt(root, x_id: int, y_id: int, *, n_vertices_x: int | None = None, n_vertices_y: int | None = None):
    """Direct and symmetric landmark GT of the SHREC'07 pair X→Y (``root`` = the ``shrec07`` folder).

    Returns ``(x_ids, y_ids, y_sym_ids)``, each ``(k,) int64`` 0-based, k = the class's landmark
    count; ``y_sym_ids[k]`` is the vertex of Y's symmetric partner of landmark k
    (:func:`shrec07_symmetry_permutation`).
    """
    root = Path(root)
    readme = root / "README_watertight_shrec07.txt"
    readme = readme if readme.is_file() else None
    cx, cy = shrec07_class(x_id, readme), shrec07_class(y_id, readme)
    if cx != cy:
        raise DatasetError(f"SHREC'07 meshes {x_id} (class {cx}) and {y_id} (class {cy}) have no common landmarks")
    gx = read_shrec07_landmarks(root / "Corrs" / f"{x_id}.vts", n_vertices=n_vertices_x)
    y_path = root / "Corrs" / f"{y_id}.vts"
    gy = read_shrec07_landmarks(y_path, n_vertices=n_vertices_y)
    if len(gx) != len(gy):
        raise DatasetError(f"{y_path}: {len(gy)} landmarks, but mesh {x_id} of the same class has {len(gx)}")
    sym_path = root / "Corrs" / f"{cx}.sym.info"
    perm = shrec07_symmetry_permutation(read_shrec07_orbits(sym_path), len(gx), source=sym_path)
    return gx, gy, gy[perm]


def read_bim_result(path) -> dict[str, dict[str, list]]:
    """Parse a BIM ``BenchResult_*.txt`` file into ``{block: {key: [values]}}``.

    Blocks start with ``Name:`` at column 0, followed by tab-indented ``Key<TAB>[v1, v2, ...]``
    lines. Numeric values become floats; others (``true``/``false``, folder names) stay strings.
    """
    path = Path(path)
    blocks: dict[str, dict[str, list]] = {}
    current = None
    for number, line in enumerate(_lines(path, "BIM result"), start=1):
        if not line.strip():
            continue
        if not line[0].isspace():
            if not line.rstrip().endswith(":"):
                raise DatasetError(f"{path}: line {number} should start a block ('Name:'), found {line[:60]!r}")
            current = blocks.setdefault(line.rstrip()[:-1], {})
            continue
        parts = line.strip().split(None, 1)
        if current is None or len(parts) != 2 or not (parts[1].startswith("[") and parts[1].endswith("]")):
            raise DatasetError(f"{path}: line {number} should be 'Key<TAB>[values]' inside a block: {line[:60]!r}")
        values = [v.strip() for v in parts[1][1:-1].split(",") if v.strip()]
        current[parts[0]] = [_number_or_text(v) for v in values]
    if not blocks:
        raise DatasetError(f"{path}: no result blocks found")
    return blocks


def _number_or_text(value: str):
    try:
        return float(value)
    except ValueError:
        return value


def bim_benchmark_errors(path, *, n_landmarks: int | None = None) -> dict:
    """The reported BIM result of a SHREC'07 pair from ``bim/BenchResult_BlendedMap_X_to_Y.txt``.

    Returns ``{"errors": (k,) float64, "average": float, "errors_flip": (k,) float64,
    "average_flip": float, "flipped": bool}`` from the ``Stats`` and ``StatsWithFlip`` blocks
    (errors are geodesic / sqrt(area(Y)), one per landmark in ``.vts`` order). ``Average`` is
    checked to be the mean of ``PerSampleErrors`` and, with ``n_landmarks``, their count.
    """
    blocks = read_bim_result(path)
    out = {}
    for block, suffix in (("Stats", ""), ("StatsWithFlip", "_flip")):
        if block not in blocks:
            raise DatasetError(f"{path}: block '{block}' is missing")
        stats = blocks[block]
        for key in ("PerSampleErrors", "Average"):
            if key not in stats or not stats[key] or any(isinstance(v, str) for v in stats[key]):
                raise DatasetError(f"{path}: block '{block}' has no numeric '{key}'")
        errors = np.asarray(stats["PerSampleErrors"], dtype=np.float64)
        average = float(stats["Average"][0])
        if n_landmarks is not None and len(errors) != n_landmarks:
            raise DatasetError(f"{path}: block '{block}' has {len(errors)} PerSampleErrors, expected {n_landmarks}")
        # The files store 6 significant digits; their mean agrees with Average to ~6e-6.
        if abs(errors.mean() - average) > 1e-4 * max(1.0, abs(average)):
            raise DatasetError(
                f"{path}: block '{block}' Average {average} differs from the mean of PerSampleErrors {errors.mean():.6g}"
            )
        out["errors" + suffix] = errors
        out["average" + suffix] = average
    flipped = blocks["StatsWithFlip"].get("Flipped", ["false"])[0]
    out["flipped"] = str(flipped).lower() == "true"
    return out


# ----------------------------------------------------------------------------------------------
# shrec19: FARM ground truth and SMPL rows
# ----------------------------------------------------------------------------------------------


def read_farm_gt(path, *, n_vertices_x: int | None = None, n_vertices_y: int | None = None) -> np.ndarray:
    """Read ``matches/FARMgt_txt/X_Y.txt`` (one 1-based Y id per vertex of X); ``(n_X,) int64`` 0-based."""
    ids = _int_column(Path(path), "SHREC'19 ground-truth")
    _check_count(path, ids, n_vertices_x, "rows (one per vertex of the source shape)")
    return _to_zero_based(path, ids, 1, n_vertices_y)


def read_smpl_matches(mat_path, *, n_vertices: int | None = None) -> np.ndarray:
    """The ``smpl_matches`` rows of a SHREC'19 ``.mat`` (1-based); ``(6890,) int64`` 0-based.

    Ids are checked against ``n_vertices`` if given, else against the file's own ``Shape_df.n``.
    """
    import scipy.io  # lazy

    mat_path = Path(mat_path)
    if not mat_path.is_file():
        raise DatasetError(f"{mat_path}: SHREC'19 shape file does not exist")
    try:
        data = scipy.io.loadmat(mat_path, variable_names=["smpl_matches", "Shape_df"])
    except Exception as exc:  # scipy raises several types for a broken or foreign file
        raise DatasetError(f"{mat_path}: cannot be read as a MATLAB v5 file ({exc})") from None
    if "smpl_matches" not in data:
        raise DatasetError(f"{mat_path}: has no 'smpl_matches' variable")
    ids = np.asarray(data["smpl_matches"]).astype(np.int64).ravel()
    _check_count(mat_path, ids, SHREC19_SMPL_ROWS, "smpl_matches rows")
    if n_vertices is None and "Shape_df" in data:
        n_vertices = int(np.asarray(data["Shape_df"][0, 0]["n"]).ravel()[0])
    return _to_zero_based(mat_path, ids, 1, n_vertices)


def shrec19_gt(root, x_id, y_id, *, n_vertices_x: int | None = None, n_vertices_y: int | None = None):
    """The evaluated GT rows of the SHREC'19 pair X→Y (``root`` = the ``shrec19`` folder).

    Only the 6890 SMPL rows are evaluated (README §3): ``x_rows = smpl_matches_X`` and
    ``y_rows = GT[x_rows]``. Returns ``(x_rows, y_rows)``, each ``(6890,) int64`` 0-based (ids repeat).
    Note: the track normalises errors by a per-pair geodesic diameter, not sqrt(area).
    """
    root = Path(root)
    x_rows = read_smpl_matches(root / "mat" / f"{x_id}.mat", n_vertices=n_vertices_x)
    gt = read_farm_gt(
        root / "matches" / "FARMgt_txt" / f"{x_id}_{y_id}.txt", n_vertices_x=n_vertices_x, n_vertices_y=n_vertices_y
    )
    if x_rows.max() >= len(gt):
        raise DatasetError(
            f"{root / 'mat' / f'{x_id}.mat'}: smpl_matches names vertex {x_rows.max()}, "
            f"but the GT file has only {len(gt)} rows"
        )
    return x_rows, gt[x_rows]


# ----------------------------------------------------------------------------------------------
# toy dataset: dense barycentric GT
# ----------------------------------------------------------------------------------------------


def toy_dense_gt(path, *, n_vertices: int | None = None, n_faces: int | None = None):
    """Read a toy dense GT ``<A>_to_<B>.gt.txt``: ``#`` comment lines, then one ``face b0 b1 b2``
    line per vertex of A (face 0-based on B).

    Returns the dense map ``(face (n_A,) int64, bary (n_A,3) float64)``. Checks the row count
    (``n_vertices`` of A), the face range (``n_faces`` of B) and that each row's coordinates are
    non-negative and sum to 1 (to 1e-5).
    """
    path = Path(path)
    rows = []
    numbers = []
    for number, line in enumerate(_lines(path, "toy ground-truth"), start=1):
        text = line.split("#", 1)[0].strip()
        if text:
            rows.append(text.split())
            numbers.append(number)
    if not rows:
        raise DatasetError(f"{path}: no ground-truth rows")
    face = np.empty(len(rows), dtype=np.int64)
    bary = np.empty((len(rows), 3))
    for i, (r, number) in enumerate(zip(rows, numbers)):
        if len(r) != 4:
            raise DatasetError(f"{path}: line {number} should be 'face b0 b1 b2', found {' '.join(r)[:60]!r}")
        try:
            face[i] = int(r[0])
            bary[i] = [float(t) for t in r[1:]]
        except ValueError:
            raise DatasetError(f"{path}: line {number} is not 'int float float float': {' '.join(r)[:60]!r}") from None
    _check_count(path, face, n_vertices, "rows (one per vertex of the source mesh)")
    if face.min() < 0 or (n_faces is not None and face.max() >= n_faces):
        bad = face.min() if face.min() < 0 else face.max()
        raise DatasetError(f"{path}: face id {bad} is out of range (target has {n_faces} faces, ids 0-based)")
    bad = np.flatnonzero((bary.min(axis=1) < -1e-5) | (np.abs(bary.sum(axis=1) - 1.0) > 1e-5))
    if bad.size:
        raise DatasetError(
            f"{path}: line {numbers[bad[0]]} has barycentric coordinates {bary[bad[0]].tolist()} "
            f"that are negative or do not sum to 1"
        )
    return face, bary
