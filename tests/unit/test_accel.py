"""The device the training loops and the dinov2 backend run on (nssm.accel, the config key ``device``).

Where this machine has no GPU the CUDA tests are skipped; the CPU ones check that asking for a GPU that is
not there is a clear error, and that the device path leaves CPU results bit for bit as they were."""

import numpy as np
import pytest
import torch
import trimesh

from nssm.accel import DeviceError, check_device_name, device_name, onnx_providers, to_cpu, torch_device
from nssm.config import validate_config
from nssm.errors import ConfigError
from nssm.maps.distill import CutSide, DistillParams, distill
from nssm.maps.neural_surface import FrozenSurface, NeuralSurfaceConfig, OverfitParams, SurfaceSamples, overfit
from nssm.param.cut import cut_to_square
from nssm.param.slim import parameterise

pytestmark = pytest.mark.usefixtures("one_torch_thread")

HAS_CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not HAS_CUDA, reason="no CUDA device on this machine")
GRID = NeuralSurfaceConfig(hidden=32, blocks=1, grid_levels=3, grid_base=8, grid_max=32)
FIT = OverfitParams(iterations=200, batch=512, lr=1e-2, check_every=100, early_stop_error=0.0, checkpoint_every=50)
H = DistillParams(iterations=60, n_matches=64, n_domain=64, n_boundary=32, outlier_every=20, checkpoint_every=20,
                  warmup=5)


@pytest.fixture(scope="module")
def side():
    s = trimesh.creation.icosphere(subdivisions=2)
    V, F = np.asarray(s.vertices, dtype=np.float64), np.asarray(s.faces, dtype=np.int64)
    V *= np.sqrt(4.0 / s.area)
    cut = cut_to_square(V, F, np.argmax(V @ np.eye(3).T, axis=0), 1)
    return CutSide.from_cut(cut, parameterise(cut))


def shifted_matches(side, k=300, seed=0):
    """Matches that send each point of the sphere to one a little further along: h must move."""
    rng = np.random.default_rng(seed)
    face = rng.integers(0, len(side.faces), k)
    bary = rng.dirichlet(np.ones(3), k)
    return {"src_face": face, "src_bary": bary, "tgt_face": (face + 7) % len(side.faces), "tgt_bary": bary}


def test_device_names_are_checked():
    for good in ("auto", "cpu", "cuda", "cuda:1"):
        assert check_device_name(good) == good
    for bad in ("gpu", "cuda:", "CPU", "cuda:x"):
        with pytest.raises(DeviceError, match="config key `device`"):
            check_device_name(bad)
    import yaml

    from nssm.config import SCHEMA_PATH

    config = yaml.safe_load((SCHEMA_PATH.parents[2] / "config.yaml").read_text())
    assert validate_config(config)["device"] == "auto"
    with pytest.raises(ConfigError, match="config key 'device'"):
        validate_config({**config, "device": "gpu"})
    with pytest.raises(ConfigError, match="overrides.device': not a stage section"):  # a setting of the run, not per dataset
        validate_config({**config, "datasets": {**config["datasets"], "toy": {**config["datasets"]["toy"],
                                                                              "overrides": {"device": "cpu"}}}})
    assert device_name("cpu") == "cpu"


@pytest.mark.skipif(HAS_CUDA, reason="this machine has a GPU")
def test_auto_is_the_cpu_and_cuda_is_refused_where_there_is_no_gpu():
    assert torch_device("auto") == torch.device("cpu")
    with pytest.raises(DeviceError, match="sees no CUDA device -- set the config key `device` to auto or cpu"):
        torch_device("cuda")
    import onnxruntime as ort

    if "CUDAExecutionProvider" not in ort.get_available_providers():
        assert onnx_providers("auto") == onnx_providers("cpu") == ["CPUExecutionProvider"]
        with pytest.raises(DeviceError, match="no CUDA execution provider"):
            onnx_providers("cuda")


def test_the_cpu_device_path_is_the_default_bit_for_bit(side):
    """Passing the CPU explicitly (what device: auto resolves to here) changes nothing in the loop or the
    checkpoint, and a checkpoint holds only CPU tensors."""
    m = shifted_matches(side)
    default = distill(side, side, m, H, seed=3, progress=False)
    explicit = distill(side, side, m, H, seed=3, progress=False, device=torch.device("cpu"))
    for k in default.losses:
        assert np.array_equal(default.losses[k], explicit.losses[k]), k
    for v1, v2 in zip(default.model.state_dict().values(), explicit.model.state_dict().values()):
        assert torch.equal(v1, v2)
    assert default.losses["matches"][-5:].mean() < 0.9 * default.losses["matches"][0]  # h did move
    state = to_cpu({"a": [torch.ones(2)], "b": (torch.zeros(1), 3), "c": "x"})
    assert state["b"][1] == 3 and state["c"] == "x" and state["a"][0].device.type == "cpu"


@needs_cuda
def test_distill_on_the_gpu_agrees_with_the_cpu(side):
    """The same batches (drawn on the CPU's generators) on either device: the losses and h agree up to
    floating point, and the model comes back on the CPU."""
    m = shifted_matches(side)
    cpu = distill(side, side, m, H, seed=3, progress=False)
    gpu = distill(side, side, m, H, seed=3, progress=False, device=torch_device("cuda"))
    assert next(gpu.model.parameters()).device.type == "cpu"
    np.testing.assert_allclose(gpu.losses["total"], cpu.losses["total"], rtol=1e-3, atol=1e-6)
    with torch.no_grad():
        uv = torch.as_tensor(side.uv, dtype=torch.float32)
        assert (gpu.model(uv) - cpu.model(uv)).abs().max() < 1e-3


@needs_cuda
def test_overfit_and_neural_distill_on_the_gpu_agree_with_the_cpu_and_resume_across_devices(side, tmp_path):
    samples = SurfaceSamples(side.uv, side.faces, side.xyz)
    cpu = overfit(samples, GRID, FIT, seed=0, progress=False)
    gpu = overfit(samples, GRID, FIT, seed=0, progress=False, device=torch_device("cuda"))
    np.testing.assert_allclose(gpu.losses["total"], cpu.losses["total"], rtol=1e-3, atol=1e-7)
    f_cpu, f_gpu = FrozenSurface(cpu.model), FrozenSurface(gpu.model)
    m = shifted_matches(side)
    h_cpu = distill(side, side, m, H, seed=1, progress=False, surfaces=(f_cpu, f_cpu))
    h_gpu = distill(side, side, m, H, seed=1, progress=False, surfaces=(f_gpu, f_gpu), device=torch_device("cuda"))
    np.testing.assert_allclose(h_gpu.losses["total"], h_cpu.losses["total"], rtol=1e-3, atol=1e-6)
    # half on the GPU, the rest on the CPU from its checkpoint
    ck = tmp_path / "h.ckpt"
    distill(side, side, m, H, seed=1, progress=False, checkpoint_path=ck, stop_at=30, device=torch_device("cuda"))
    resumed = distill(side, side, m, H, seed=1, progress=False, checkpoint_path=ck)
    np.testing.assert_allclose(resumed.losses["total"], distill(side, side, m, H, seed=1, progress=False).losses["total"],
                               rtol=1e-3, atol=1e-6)


def test_stages_take_the_device_the_workflow_puts_in_their_environment(monkeypatch):
    from nssm.cli import stage_parser

    monkeypatch.setenv("NSSM_DEVICE", "cpu")
    assert stage_parser("distill-map", "", None).parse_args([]).device == "cpu"
    monkeypatch.delenv("NSSM_DEVICE")
    assert stage_parser("distill-map", "", None).parse_args([]).device == "auto"
    assert stage_parser("distill-map", "", None).parse_args(["--device", "cuda:1"]).device == "cuda:1"
