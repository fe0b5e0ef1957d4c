"""Writing and reading the training checkpoints of overfit and distill-map (refine-map's too) safely.

A checkpoint holds tensors and plain Python values only (numpy arrays are stored as tensors, a
numpy generator's state is a dict of str and int), so it is read with ``torch.load(weights_only=True)``:
a checkpoint planted in a shared results folder cannot run code on resume; it is refused with an
error naming the file. Whether a readable checkpoint belongs to the job (seed, parameters, ...) is
checked by the caller.
"""

from __future__ import annotations

import os
import pickle

from nssm.errors import NssmError


def save_checkpoint(path, state: dict) -> None:
    """``state`` written to ``path`` atomically (a reader sees the old file or the new one, never half), its
    folder made first: a stage run by hand may write its checkpoint before anything else in a new folder."""
    import torch

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    tmp = f"{path}.tmp{os.getpid()}"
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_checkpoint(path, error: type[NssmError] = NssmError) -> dict:
    """The checkpoint at ``path``, read with weights_only; ``error`` when it holds anything else or is damaged."""
    import torch

    try:
        ck = torch.load(path, weights_only=True)
    except pickle.UnpicklingError as exc:
        detail = next((line.strip() for line in str(exc).splitlines() if "Unsupported" in line), "")
        raise error(f"{path}: refused as a checkpoint: it holds more than tensors and plain values"
                    f"{f' ({detail[:200]})' if detail else ''}; it was written by an older nssm or by someone "
                    "else -- delete it to start afresh") from None
    except (RuntimeError, EOFError, OSError) as exc:
        raise error(f"{path}: the checkpoint cannot be read ({str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__}); "
                    "delete it to start afresh") from None
    if not isinstance(ck, dict):
        raise error(f"{path}: not a checkpoint of this stage (a {type(ck).__name__}); delete it to start afresh")
    return ck
