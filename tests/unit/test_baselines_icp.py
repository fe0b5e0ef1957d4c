"""The ICP baseline: the align stage's yaw convention, ICP on rigid copies, the stage CLI, the DAG."""

import subprocess
import sys

import numpy as np
import pytest

from nssm.artifact import read_artifact, write_artifact
from nssm.baselines.icp import _mean_nn_distance, alignment_rotation, icp_maps
from nssm.config import section_defaults
from nssm.evaluation.evaluate import GroundTruth, evaluate_maps
from nssm.views.features import align_views, embedded_features, wave_kernel_signature
from nssm.data.intake import intake_mesh
from nssm.cli import Context
from nssm.stages import align as align_stage
from nssm.data.meshio import read_mesh
from nssm.geometry.rotations import rot_x as _rot_x, rot_y as _rot_y
from nssm.views.render import render_views

from conftest import REPO, intake_artifact

N_YAW = 20


def _creature(rotation=np.eye(3)):
    V, F = read_mesh(REPO / "data" / "toy" / "creature_A.off")
    r = intake_mesh(V @ rotation.T, F, "toy", section_defaults("intake"))
    return r.vertices, r.faces


def _features_artifact(path, V, F):
    from nssm.views.pose import no_landmark_arrays

    """A vit-features artifact of the embedded backend on a small render grid (20 yaws, 2 rolls, 112 px)."""
    params = {**section_defaults("render_views"), "n_yaw": N_YAW, "n_roll": 2, "resolution": 112}
    views = render_views(V, F, params, progress=False)
    views.update(resolution=112, yfov_deg=params["yfov_deg"], camera_distance=params["camera_distance"])
    fparams = section_defaults("vit_features")
    feats = embedded_features(V, F, views, fparams, progress=False)
    rows = align_views(views["yaw_index"], views["roll_index"], N_YAW, 2)
    wks = fparams["embedded_n_descriptors"]
    arrays = {"match": feats["match"].astype(np.float16), "align": feats["match"][rows][..., :wks].astype(np.float16),
              "align_view": rows, "foreground": feats["foreground"],
              "saliency": feats["foreground"].astype(np.float32),
              "vertex_descriptor": wave_kernel_signature(V, F, fparams["embedded_n_eigenpairs"], wks).astype(np.float32),
              **no_landmark_arrays(len(V), *feats["foreground"].shape)}
    write_artifact(path, "vit-features", arrays, params=fparams,
                   attrs={"backend": "embedded", "foreground_rule": "coverage", "patch_size": 14, "n_yaw": N_YAW,
                          "n_roll": 2})
    return path


def test_the_align_stages_yaw_rotates_a_onto_b(tmp_path):
    """B = A turned by 3 yaw steps: the real align stage's artifact, read as the ICP stage reads it, overlays A on B."""
    k = 3
    VA, FA = _creature()
    VB, FB = _creature(_rot_y(360.0 * k / N_YAW))
    fa = _features_artifact(tmp_path / "a.h5", VA, FA)
    fb = _features_artifact(tmp_path / "b.h5", VB, FB)
    align_stage.run({"features_a": fa, "features_b": fb}, tmp_path / "align.h5", {"enabled": True, "method": "views"},
                    Context())
    align = read_artifact(tmp_path / "align.h5", "align")
    yaw = align.attrs["yaw_deg_of_b"]
    assert yaw == pytest.approx(360.0 * k / N_YAW) and align.attrs["method"] == "views"
    assert "yaw_refined_deg" not in align.attrs

    # the surface method (the embedded default) agrees, and refines the yaw
    ia, ib = intake_artifact(tmp_path / "ia.h5", VA, FA), intake_artifact(tmp_path / "ib.h5", VB, FB)
    align_stage.run({"features_a": fa, "features_b": fb, "intake_a": ia, "intake_b": ib}, tmp_path / "align-surface.h5",
                    {**section_defaults("align"), "enabled": True}, Context())
    surface = read_artifact(tmp_path / "align-surface.h5", "align")
    assert surface.attrs["method"] == "surface" and surface.attrs["shift"] == align.attrs["shift"]
    assert abs(surface.attrs["yaw_refined_deg"] - 360.0 * k / N_YAW) < 2.0

    def distance(R):
        # intake re-centres and re-scales the turned copy (its bounding box changed): undo only that
        P = VA @ R.T
        P = (P - P.mean(0)) * np.sqrt(((VB - VB.mean(0)) ** 2).sum() / ((P - P.mean(0)) ** 2).sum()) + VB.mean(0)
        return _mean_nn_distance(P, VB)

    assert distance(alignment_rotation(yaw)) < 1e-9  # measured 1e-16
    assert distance(alignment_rotation(-yaw)) > 0.05 and distance(np.eye(3)) > 0.05  # measured 0.073, 0.072


def _identity_truth(n):
    rows = np.arange(0, n, 10)  # every 10th vertex keeps the geodesic solves (one per row) cheap
    return GroundTruth(x=rows, y=rows, y_sym=None, n_dropped=0)


@pytest.mark.parametrize("scale", [1.0, 1.15])
def test_icp_of_a_rigidly_moved_copy_is_exact(scale):
    """B = A turned by the alignment's yaw, tilted 6 degrees, shifted (and scaled): ICP recovers it, Acc ~ 0."""
    VA, FA = _creature()
    yaw = 360.0 * 7 / N_YAW
    R = _rot_x(6.0) @ _rot_y(yaw)
    VB = scale * VA @ R.T + np.array([0.03, -0.02, 0.04])
    result = icp_maps(VA, FA, VB, FA, yaw_deg=yaw, scale=scale != 1.0)
    assert result["distance_registered"] < 1e-4 < result["distance_aligned"]
    assert result["scale"] == pytest.approx(scale, rel=1e-4)
    truth = _identity_truth(len(VA))
    ev = evaluate_maps(VA, FA, VB, FA, (result["map_ab_face"], result["map_ab_bary"]),
                       (result["map_ba_face"], result["map_ba_bary"]), truth, section_defaults("evaluate"))
    assert ev["attrs"]["acc"] < 1e-3 and ev["attrs"]["bij"] < 1e-3 and ev["attrs"]["inv"] == 0.0


def test_icp_without_the_alignment_is_stuck_on_a_turned_copy():
    """The alignment matters: from the wrong start (180 degrees off) ICP lands in a poor local minimum."""
    VA, FA = _creature()
    VB = VA @ _rot_y(180.0).T
    truth = _identity_truth(len(VA))
    stuck = icp_maps(VA, FA, VB, FA, yaw_deg=0.0)
    ev = evaluate_maps(VA, FA, VB, FA, (stuck["map_ab_face"], stuck["map_ab_bary"]),
                       (stuck["map_ba_face"], stuck["map_ba_bary"]), truth, section_defaults("evaluate"))
    assert ev["attrs"]["acc"] > 0.05


def test_the_stage_cli_writes_a_dense_map_artifact(tmp_path):
    VA, FA = _creature()
    yaw = 360.0 * 15 / N_YAW
    VB = VA @ _rot_y(yaw).T + 0.01
    a, b = intake_artifact(tmp_path / "a.h5", VA, FA), intake_artifact(tmp_path / "b.h5", VB, FA)
    write_artifact(tmp_path / "align.h5", "align", {"scores": np.zeros(N_YAW)}, params={"enabled": True},
                   attrs={"shift": 5, "n_yaw": N_YAW, "yaw_deg_of_b": yaw, "margin": 2.0, "backend": "embedded"})
    out = tmp_path / "icp.h5"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "baseline-icp.py"), "--intake-a", str(a),
                           "--intake-b", str(b), "--align", str(tmp_path / "align.h5"), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    art = read_artifact(out, "baseline-icp")
    assert art.attrs["yaw_deg"] == yaw and art.attrs["distance_registered"] < 1e-4
    assert art.params == section_defaults("baseline_icp")
    assert np.allclose(art["transform"][:3, :3], _rot_y(yaw), atol=1e-4)
    corner = FA[art["map_ab_face"], np.argmax(art["map_ab_bary"], axis=1)]
    assert (corner == np.arange(len(VA))).mean() > 0.99  # every vertex lands on its own copy
    assert art["map_ba_face"].shape == (len(VB),) and art["map_ba_bary"].shape == (len(VB), 3)
