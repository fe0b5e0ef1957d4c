"""The artifact contract: one HDF5 file per stage output, written atomically, read with checks.

Writing: datasets go to ``.<name>.tmp-<pid>`` in the destination folder; the ``nssm_complete``
attribute is set last, the file is flushed and fsync'ed, then renamed over the destination.
A stage killed at any point leaves either the previous artifact or none, never a file under the
final name that reads as complete.

Reading: :func:`read_artifact` checks that the file is HDF5, complete, written by the expected
stage, with the current layout version, and that every required dataset of that stage's layout
(the stage's layout, :mod:`nssm.layout`) is present with the documented dtype and rank. Anything else raises
:class:`ArtifactError` with the path and the fix (usually: rerun the stage).

Cleaning: a writer killed before its rename leaves its temporary behind;
:func:`remove_stale_temporaries` deletes those of dead writers (the workflow calls it when it starts).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import resource
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nssm import __version__
from nssm.errors import ArtifactError
from nssm.layout import LAYOUT_VERSION, Layout, layout_of

PROVENANCE_KEYS = (
    "nssm_stage",
    "nssm_layout_version",
    "nssm_version",
    "code_fingerprint",
    "params_json",
    "inputs_json",
    "seed",
    "wall_seconds",
    "peak_rss_mb",
    "created_utc",
    "argv_json",
    "hostname",
    "nssm_complete",
)


def file_sha256(path, chunk: int = 1 << 20) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def peak_rss_mb() -> float:
    """Peak resident set size of this process in MiB (Linux reports ru_maxrss in KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@dataclass
class Artifact:
    """A read artifact: arrays by dataset name, plus attributes and decoded provenance."""

    path: Path
    stage: str
    arrays: dict[str, np.ndarray]
    attrs: dict
    params: dict
    inputs: dict

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name]
        except KeyError:
            raise ArtifactError(f"{self.path}: artifact of stage '{self.stage}' has no dataset '{name}'") from None

    def __contains__(self, name: str) -> bool:
        return name in self.arrays


@dataclass
class StageClock:
    """Started when a stage starts, so the artifact can record its wall time."""

    started: float = field(default_factory=time.perf_counter)

    def seconds(self) -> float:
        return time.perf_counter() - self.started


def write_artifact(
    path,
    stage: str,
    arrays: dict,
    *,
    params: dict,
    inputs: dict | None = None,
    attrs: dict | None = None,
    seed: int | None = None,
    code_fingerprint: str = "",
    clock: StageClock | None = None,
) -> Path:
    """Validate ``arrays`` against the stage's layout and write them atomically to ``path``.

    ``inputs`` maps an input role (e.g. ``"mesh"``) to a file path; each is recorded with its
    sha256. ``attrs`` are stage-specific scalar or JSON-able attributes (dicts/lists are stored
    as JSON strings). Returns the final path.
    """
    import h5py

    path = Path(path)
    layout = _layout(stage, path)
    arrays = _cast_arrays(layout, arrays)
    _validate_arrays(layout, arrays, path, writing=True)
    documented = {name for name, _ in layout.attrs}
    undocumented = sorted(set(attrs or {}) - documented)
    if undocumented:
        raise ArtifactError(f"{path}: stage '{stage}' writes attributes {undocumented} that its layout does not document "
                            f"-- add them to the layout (nssm/stages/, LAYOUTS) and regenerate docs/artifacts.md")
    inputs = inputs or {}
    provenance = {
        "nssm_stage": stage,
        "nssm_layout_version": LAYOUT_VERSION,
        "nssm_version": __version__,
        "code_fingerprint": code_fingerprint,
        "params_json": json.dumps(params, sort_keys=True, default=_json_default),
        "inputs_json": json.dumps(
            {role: {"path": str(p), "sha256": file_sha256(p)} for role, p in inputs.items()}, sort_keys=True
        ),
        "seed": -1 if seed is None else int(seed),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "argv_json": json.dumps(sys.argv),
        "hostname": socket.gethostname(),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with h5py.File(tmp, "w") as h5:
            for name, value in arrays.items():
                h5.create_dataset(name, data=np.asarray(value), compression=_compression(value))
            for key, value in (attrs or {}).items():
                h5.attrs[key] = _attr_value(value)
            for key, value in provenance.items():
                h5.attrs[key] = value
            h5.attrs["wall_seconds"] = float(clock.seconds()) if clock else -1.0
            h5.attrs["peak_rss_mb"] = peak_rss_mb()
            # Set last: a reader treats a file without it as incomplete.
            h5.attrs["nssm_complete"] = True
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_artifact(path, stage: str, fields: list[str] | None = None) -> Artifact:
    """Read and check an artifact written by ``stage``; load ``fields`` (default: all datasets)."""
    import h5py

    path = Path(path)
    rerun = f"delete it and rerun stage '{stage}'"
    if not path.exists():
        raise ArtifactError(f"{path}: artifact of stage '{stage}' does not exist -- run stage '{stage}' first")
    if not h5py.is_hdf5(path):
        raise ArtifactError(f"{path}: not an HDF5 file (truncated or foreign) -- {rerun}")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot be opened as HDF5 ({exc}); the file is truncated or corrupt -- {rerun}") from None
    with h5:
        attrs = {key: _decode_attr(h5.attrs[key]) for key in h5.attrs}
        if not attrs.get("nssm_complete", False):
            raise ArtifactError(f"{path}: artifact is incomplete (the writing stage was interrupted) -- {rerun}")
        found_stage = attrs.get("nssm_stage")
        if found_stage != stage:
            raise ArtifactError(
                f"{path}: expected an artifact of stage '{stage}' but this one was written by "
                f"{repr(found_stage) if found_stage else 'something that is not nssm'} -- check the file given"
            )
        version = attrs.get("nssm_layout_version")
        if version != LAYOUT_VERSION:
            raise ArtifactError(
                f"{path}: layout version {version} but this nssm reads version {LAYOUT_VERSION} -- {rerun}"
            )
        layout = _layout(stage, path)
        names = _dataset_names(h5)
        missing = [f.name for f in layout.fields if not f.optional and f.name not in names]
        if missing:
            raise ArtifactError(f"{path}: missing datasets {missing} for stage '{stage}' -- {rerun}")
        wanted = names if fields is None else fields
        try:
            arrays = {name: h5[name][()] for name in wanted}
        except KeyError as exc:
            raise ArtifactError(f"{path}: no dataset {exc} in artifact of stage '{stage}'") from None
        except OSError as exc:
            raise ArtifactError(f"{path}: data cannot be read ({exc}); the file is corrupt -- {rerun}") from None
    _validate_arrays(layout, arrays, path, writing=False)
    params = json.loads(attrs.get("params_json", "{}"))
    inputs = json.loads(attrs.get("inputs_json", "{}"))
    return Artifact(path=path, stage=stage, arrays=arrays, attrs=attrs, params=params, inputs=inputs)


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def damage(path) -> str | None:
    """Why the HDF5 file at ``path`` cannot be a complete artifact, or None when it can.

    Cheap (opens the file and reads one attribute): empty, truncated (HDF5 refuses a file shorter
    than its superblock says), unreadable, or without ``nssm_complete`` (interrupted). A file that
    is not HDF5 at all gets None: it is foreign, not damaged, and :func:`read_artifact` refuses it.
    """
    import h5py

    path = Path(path)
    with open(path, "rb") as fh:
        head = fh.read(len(HDF5_SIGNATURE))
    if not head:
        return "empty file"
    if head != HDF5_SIGNATURE:
        return "truncated inside the HDF5 signature" if HDF5_SIGNATURE.startswith(head) else None
    try:
        with h5py.File(path, "r") as h5:
            if not bool(h5.attrs.get("nssm_complete", False)):
                return "incomplete (the writing stage was interrupted)"
    except OSError as exc:
        return f"truncated or corrupt ({exc})"
    return None


# What a killed writer leaves: the atomic writers' hidden ``.<name>.tmp-<pid>`` (artifacts, figures,
# meshes, pages) and torch.save's ``<name>.tmp<pid>`` of the training checkpoints (overfit, distill-map).
_TEMPORARY = re.compile(r"^(?:\..+\.tmp-|.+\.checkpoint\.tmp)(\d+)$")
STALE_TEMPORARY_AGE_S = 600.0


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def remove_stale_temporaries(folder, min_age_s: float = STALE_TEMPORARY_AGE_S, now: float | None = None) -> list[Path]:
    """Delete the temporaries killed writers left under ``folder``; returns the paths removed.

    A temporary is stale when the process named by the PID in its name does not exist on this host
    and the file has not been modified for ``min_age_s`` seconds. The age guard is for a folder shared
    between hosts (a cluster's): the PID of a writer on another node means nothing here, but a live
    writer renames its temporary within seconds of its last write, so an old one is dead wherever it
    was written. Temporaries of live PIDs are kept (a running stage is writing them).
    """
    folder = Path(folder)
    now = time.time() if now is None else now
    removed = []
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            match = _TEMPORARY.match(name)
            if not match or _pid_alive(int(match.group(1))):
                continue
            path = Path(dirpath) / name
            try:
                if now - path.stat().st_mtime < min_age_s:
                    continue
                path.unlink()
            except OSError:  # gone meanwhile, or not ours to delete
                continue
            removed.append(path)
    return removed


def _layout(stage: str, path: Path) -> Layout:
    layout = layout_of(stage)
    if layout is None:
        raise ArtifactError(f"{path}: no artifact layout is defined for stage '{stage}'")
    return layout


def _dataset_names(h5) -> list[str]:
    import h5py

    names = []
    h5.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    return names


def _cast_arrays(layout: Layout, arrays: dict) -> dict:
    """Arrays whose dtype converts to the layout's without loss (int32 -> int64, float32 -> float64, bool ->
    uint8 ...) are converted; a lossy one (float64 -> float32) is left for the check to refuse: the stage
    says so itself where it means it."""
    dtypes = {f.name: f.dtype for f in layout.fields if f.dtype != "str"}
    out = {}
    for name, value in arrays.items():
        arr = np.asarray(value)
        want = dtypes.get(name)
        if want is not None and arr.dtype != np.dtype(want) and np.can_cast(arr.dtype, want, casting="safe"):
            arr = arr.astype(want)
        out[name] = arr
    return out


def _validate_arrays(layout: Layout, arrays: dict, path: Path, writing: bool) -> None:
    """Check dtype kind and shape against the layout; symbolic dimensions must agree across fields."""
    sizes: dict[str, int] = {}
    known = {f.name: f for f in layout.fields}
    for name, value in arrays.items():
        spec = known.get(name)
        if spec is None:
            if writing:
                raise ArtifactError(f"{path}: dataset '{name}' is not in the documented layout of stage '{layout.stage}'")
            continue
        arr = np.asarray(value)
        if np.dtype(spec.dtype) != arr.dtype and not (spec.dtype == "str" and arr.dtype.kind in "OSU"):
            raise ArtifactError(
                f"{path}: dataset '{name}' of stage '{layout.stage}' has dtype {arr.dtype}, layout says {spec.dtype}"
            )
        if len(spec.shape) != arr.ndim:
            raise ArtifactError(
                f"{path}: dataset '{name}' of stage '{layout.stage}' has shape {arr.shape}, layout says {spec.shape}"
            )
        for dim, size in zip(spec.shape, arr.shape):
            if isinstance(dim, int):
                if dim != size:
                    raise ArtifactError(f"{path}: dataset '{name}' has shape {arr.shape}, layout says {spec.shape}")
            elif sizes.setdefault(dim, size) != size:
                raise ArtifactError(
                    f"{path}: dimension '{dim}' of dataset '{name}' is {size} but another dataset has {sizes[dim]}"
                )
    if writing:
        missing = [f.name for f in layout.fields if not f.optional and f.name not in arrays]
        if missing:
            raise ArtifactError(f"{path}: stage '{layout.stage}' must write datasets {missing}")


def _compression(value):
    arr = np.asarray(value)
    return "gzip" if arr.nbytes > (1 << 16) and arr.dtype.kind != "O" else None


def _json_default(obj):
    if isinstance(obj, (np.integer, np.floating)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj)}")


def _attr_value(value):
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=_json_default)
    if value is None:
        return "null"
    return value


def _decode_attr(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
