"""Where the torch and onnxruntime stages compute: the config key ``device`` (``auto``, ``cpu``, ``cuda``,
``cuda:N``), which the workflow hands every stage as ``$NSSM_DEVICE`` (the default of its ``--device``).

``auto`` takes the GPU where torch (or onnxruntime, for the DINOv2 backend) sees one and the CPU otherwise.
The device is not a stage parameter: like the thread count it changes results only in the last bits
(reduction order), so switching it does not invalidate finished artifacts; the artifacts of the stages
that train record where they ran (attr ``device``).

Only the training loops move to the GPU. Sampling stays on the CPU's random generators (so a run draws
the same batches on either device, and a checkpoint resumes on the other), and the trained network
comes back to the CPU before maps are read off it, so everything downstream is the CPU code.
"""

from __future__ import annotations

import re

from nssm.errors import NssmError

DEVICE_CHOICES = "auto, cpu, cuda or cuda:N"
_PATTERN = re.compile(r"^(auto|cpu|cuda(:[0-9]+)?)$")


class DeviceError(NssmError):
    """The configured device cannot be used on this machine."""


def check_device_name(requested: str) -> str:
    if not _PATTERN.match(str(requested)):
        raise DeviceError(f"device {requested!r} is not one of {DEVICE_CHOICES} (config key `device`)")
    return str(requested)


def _cuda_index(requested: str) -> int:
    return int(requested.split(":")[1]) if ":" in requested else 0


def torch_device(requested: str = "auto"):
    """The :class:`torch.device` a training loop runs on; a clear error where CUDA is asked for and absent."""
    import torch

    requested = check_device_name(requested)
    if requested == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if requested.startswith("cuda"):
        if not torch.cuda.is_available():
            build = "a CPU-only build" if torch.version.cuda is None else f"built for CUDA {torch.version.cuda}"
            raise DeviceError(
                f"device {requested!r} asked for, but torch {torch.__version__} ({build}) sees no CUDA device -- "
                "set the config key `device` to auto or cpu, or install a CUDA build of torch")
        if _cuda_index(requested) >= torch.cuda.device_count():
            raise DeviceError(f"device {requested!r} asked for, but torch sees {torch.cuda.device_count()} CUDA "
                              "device(s) -- set the config key `device` to cuda:0 or auto")
    return torch.device(requested)


def device_name(device) -> str:
    """``cpu`` or ``cuda:N``, as the artifacts record it."""
    import torch

    device = torch.device(device)
    if device.type == "cuda":
        return f"cuda:{device.index if device.index is not None else torch.cuda.current_device()}"
    return device.type


def onnx_providers(requested: str = "auto") -> list:
    """onnxruntime's execution providers for the DINOv2 session, in the order it should try them (``cuda:N``:
    the CUDA provider on device N)."""
    import onnxruntime as ort

    requested = check_device_name(requested)
    has_cuda = "CUDAExecutionProvider" in ort.get_available_providers()
    if requested.startswith("cuda") and not has_cuda:
        raise DeviceError(
            f"device {requested!r} asked for, but onnxruntime {ort.__version__} has no CUDA execution provider "
            "(install onnxruntime-gpu) -- or set the config key `device` to auto or cpu")
    if requested == "cpu" or not has_cuda:
        return ["CPUExecutionProvider"]
    return [("CUDAExecutionProvider", {"device_id": _cuda_index(requested)}), "CPUExecutionProvider"]


def to_cpu(state):
    """A checkpoint's nested state with every tensor on the CPU, so it resumes on either device."""
    import torch

    if isinstance(state, torch.Tensor):
        return state.detach().cpu()
    if isinstance(state, dict):
        return {k: to_cpu(v) for k, v in state.items()}
    if isinstance(state, (list, tuple)):
        return type(state)(to_cpu(v) for v in state)
    return state
