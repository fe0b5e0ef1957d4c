"""Shared fixtures: small meshes with known answers, the shared benchmark data, the repo root."""

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data():
    if not SHARED_DATA.is_dir():
        pytest.skip(f"benchmark data not found at {SHARED_DATA}")
    return SHARED_DATA


def cube():
    """Unit cube [0,1]^3 as 12 outward-oriented triangles: area 6, volume 1, genus 0."""
    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    F = []
    for a, b, c, d in quads:
        F += [(a, b, c), (a, c, d)]
    return V, np.array(F, dtype=np.int64)


def icosphere(subdivisions=2, radius=1.0):
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def torus(n_major=24, n_minor=12, R=1.0, r=0.35):
    """A genus-1 torus with outward orientation."""
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    u = 2 * np.pi * i / n_major
    v = 2 * np.pi * j / n_minor
    V = np.stack([(R + r * np.cos(v)) * np.cos(u), r * np.sin(v), (R + r * np.cos(v)) * np.sin(u)], -1).reshape(-1, 3)
    idx = lambda a, b: (a % n_major) * n_minor + (b % n_minor)  # noqa: E731
    F = []
    for a in range(n_major):
        for b in range(n_minor):
            F += [(idx(a, b), idx(a, b + 1), idx(a + 1, b)), (idx(a + 1, b), idx(a, b + 1), idx(a + 1, b + 1))]
    F = np.array(F, dtype=np.int64)
    from nssm.geometry.topology import signed_volume

    if signed_volume(V, F) < 0:
        F = F[:, [0, 2, 1]]
    return V, F


def intake_arrays(n_faces_extra=0):
    """The arrays of an intake artifact of a small icosphere (identity numbering and transform)."""
    V, F = icosphere(1)
    return {
        "vertices": V,
        "faces": F,
        "input_vertex_index": np.arange(len(V)),
        "input_face_index": np.arange(len(F)),
        "vertex_from_input": np.arange(len(V)),
        "transform": np.eye(4),
        "transform_inverse": np.eye(4),
    }


def intake_artifact(path, V, F):
    """A minimal intake artifact of an already clean mesh (identity numbering and transform)."""
    from nssm.artifact import write_artifact

    n = len(V)
    write_artifact(path, "intake", {
        "vertices": V, "faces": F, "input_vertex_index": np.arange(n), "input_face_index": np.arange(len(F)),
        "vertex_from_input": np.arange(n), "transform": np.eye(4), "transform_inverse": np.eye(4)}, params={})
    return path


def copy_workflow(root, fake_stage):
    """A copy of the workflow in ``root`` whose stages after intake are test doubles:
    ``fake_stage(script_name)`` gives each double's source. Returns ``root``."""
    import shutil

    for name in ("Snakefile", "workflow", "envs", "nssm", "scripts"):  # envs: the rules' conda env files
        src = REPO / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, root / name)
    (root / "stages").mkdir()
    shutil.copy(REPO / "stages" / "intake.py", root / "stages" / "intake.py")
    for script in (REPO / "stages").glob("*.py"):
        if script.name != "intake.py":
            (root / "stages" / script.name).write_text(fake_stage(script.name))
    return root


@pytest.fixture(scope="module")
def one_torch_thread():
    """The test machine is shared; one torch thread is faster under load."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)
