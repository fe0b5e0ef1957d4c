#!/usr/bin/env python
"""Export a DINOv2 backbone to the ONNX feature model the vit-features stage reads.

Run once, on a machine that has the official checkpoint (see docs/dinov2.md for where to get it):

    python scripts/export_dinov2_onnx.py --arch vits14 --weights dinov2_vits14_pretrain.pth \\
        --blocks 9 11 --out models/dinov2_vits14.onnx

The model takes ``image`` (1,3,H,W) float32, ImageNet-normalised, H and W any multiples of 14, and
returns ``keys_block{b}`` (1, H/14*W/14, dim) per block and ``cls_attention`` (1, H/14*W/14). Arch,
patch size, blocks, dim, registers, mean/std and the checkpoint's sha256 are stored in the model's
metadata. The export is then checked: onnxruntime against torch on a random image (max abs difference
printed; exit status 1 above --tolerance). ``--random-weights`` (with ``--seed``) exports an untrained
model for tests, demos and timings only; its features are meaningless.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
import warnings
from pathlib import Path


from nssm.artifact import file_sha256
from nssm.views.dinov2 import IMAGENET_MEAN, IMAGENET_STD, Dinov2Onnx, ModelError
from nssm.errors import NssmError


def verify(features, out, check_hw=(224, 280), threads: int = 2, seed: int = 0) -> dict[str, dict[str, float]]:
    """Compare onnxruntime on ``out`` with torch ``features`` on a random ImageNet-normalised image of
    ``check_hw`` pixels: ``{output name: {"abs": max abs difference, "relative": that / max(1, max|torch|)}}``.
    Also opens ``out`` with :class:`Dinov2Onnx`, so that a file the pipeline would refuse fails here."""
    import numpy as np
    import onnxruntime as ort
    import torch

    Dinov2Onnx(out, threads=threads)  # the pipeline's own validation of names and metadata
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, size=(*check_hw, 3), dtype=np.uint8)
    image = ((rgb / 255.0 - np.array(IMAGENET_MEAN)) / np.array(IMAGENET_STD)).astype(np.float32)
    image = np.ascontiguousarray(image.transpose(2, 0, 1)[None])
    with torch.no_grad():
        ref = [t.numpy() for t in features(torch.from_numpy(image))]
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    session = ort.InferenceSession(str(out), options, providers=["CPUExecutionProvider"])
    got = session.run(list(features.output_names), {"image": image})
    diffs = {}
    for name, r, g in zip(features.output_names, ref, got):
        if r.shape != g.shape:
            raise ModelError(f"{out}: output {name} has shape {g.shape} in onnxruntime but {r.shape} in torch")
        worst = float(np.abs(r - g).max())
        diffs[name] = {"abs": worst, "relative": worst / float(max(1.0, np.abs(r).max()))}
    return diffs


# A single ONNX file up to this size (protobuf's limit is 2 GiB); above it weights go to <out>.data.
INLINE_LIMIT_BYTES = 1_800_000_000


def export_onnx(features, out, metadata: dict[str, str] | None = None, sample_hw=(224, 280)) -> Path:
    """Export ``features`` (an :class:`nssm.views.vit.Dinov2Features`) to ``out`` with a dynamic image size
    (sides: any multiples of the patch size), tracing on a ``sample_hw`` image.

    Input ``image`` (1,3,H,W) float32; outputs named ``features.output_names``. ``metadata`` goes to the
    model's metadata_props. Weights are stored inside the file when it stays under ~1.8 GB (ViT-S/B/L),
    else in ``<out>.data`` next to it (ViT-g). The file appears under its final name only when complete.
    Returns the path.
    """
    import torch

    out = Path(out)
    p = features.model.patch_size
    if len(sample_hw) != 2 or any(s <= 0 or s % p for s in sample_hw):
        raise ModelError(f"sample size {tuple(sample_hw)}: sides must be positive multiples of the patch size {p}")
    features = features.eval()
    image = torch.zeros(1, 3, *sample_hw)
    gh, gw = torch.export.Dim("gh", min=1, max=1024), torch.export.Dim("gw", min=1, max=1024)
    n_params = sum(t.numel() for t in features.parameters())
    inline = n_params * 4 < INLINE_LIMIT_BYTES
    onnx_log = logging.getLogger("torch.onnx")
    level = onnx_log.level
    onnx_log.setLevel(logging.ERROR)  # "torchvision is not installed" notices
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*LeafSpec.*", category=FutureWarning)  # torch-internal
            program = torch.onnx.export(
                features,
                (image,),
                input_names=["image"],
                output_names=list(features.output_names),
                dynamic_shapes={"image": {2: p * gh, 3: p * gw}},
                dynamo=True,
                external_data=not inline,
                verbose=False,
            )
    finally:
        onnx_log.setLevel(level)
    program.model.metadata_props.update(metadata or features.metadata())
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    try:
        if inline:
            program.save(tmp, external_data=False)
        else:  # the data file is named after the final model file, which the model refers to
            import onnx_ir as ir

            ir.save(program.model, tmp, external_data=f"{out.name}.data")
        os.replace(tmp, out)
        if inline:  # a side file left by an earlier, larger export under this name
            out.with_name(f"{out.name}.data").unlink(missing_ok=True)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def export_and_verify(features, out, metadata: dict[str, str], check_hw=(224, 280), threads: int = 2):
    """Export ``features`` (an :class:`nssm.views.vit.Dinov2Features`) to ``out`` and verify it.

    Returns (path, diffs) with diffs as in :func:`verify`."""
    path = export_onnx(features, out, metadata=metadata, sample_hw=check_hw)
    return path, verify(features, path, check_hw=check_hw, threads=threads)


def build_parser() -> argparse.ArgumentParser:
    from nssm.views.vit import ARCHS

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arch", choices=ARCHS, default="vits14", help="backbone (default vits14)")
    parser.add_argument("--registers", action="store_true", help="the _reg variant (4 register tokens)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--weights", type=Path, help="official checkpoint, e.g. dinov2_vits14_pretrain.pth")
    source.add_argument("--random-weights", action="store_true", help="untrained weights (tests/demos/timings only)")
    parser.add_argument("--seed", type=int, default=0, help="seed of --random-weights")
    parser.add_argument("--custom", metavar="DIM,DEPTH,HEADS",
                        help="tests/demos: a small non-official ViT of the same family (with --random-weights)")
    parser.add_argument("--blocks", type=int, nargs="+", default=[9, 11], help="0-based blocks whose keys to export")
    parser.add_argument("--cls-block", type=int, default=None, help="block of the CLS attention (default: last)")
    parser.add_argument("--cls-heads", type=int, nargs="+", default=None,
                        help="heads averaged in cls_attention (default: all; upstream NSSM used 0 2 4 5 of ViT-S)")
    parser.add_argument("--out", type=Path, required=True, help="ONNX file to write, e.g. models/dinov2_vits14.onnx")
    parser.add_argument("--check-size", type=int, nargs=2, default=[224, 280], metavar=("H", "W"),
                        help="image size of the trace and of the torch/onnxruntime check (multiples of 14)")
    parser.add_argument("--threads", type=int, default=2, help="onnxruntime threads of the check")
    parser.add_argument("--tolerance", type=float, default=1e-4,
                        help="largest accepted max|onnx - torch| / max(1, max|torch|) per output")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s: %(message)s")
    try:
        import torch

        from nssm.views.vit import Dinov2Features, VitConfig, build_model, get_config

        if args.custom:
            if not args.random_weights:
                raise ModelError("--custom has no official checkpoint: use it with --random-weights")
            try:
                dim, depth, heads = (int(v) for v in args.custom.split(","))
            except ValueError:
                raise ModelError(f"--custom {args.custom!r}: expected DIM,DEPTH,HEADS, e.g. 48,3,3") from None
            cfg = VitConfig.custom(dim, depth, heads, img_size=56, num_registers=4 if args.registers else 0,
                                   interpolate_antialias=args.registers,
                                   interpolate_offset=0.0 if args.registers else 0.1)
        else:
            cfg = get_config(args.arch, registers=args.registers)
        if any(s <= 0 or s % cfg.patch_size for s in args.check_size):
            raise ModelError(f"--check-size {args.check_size}: sides must be multiples of {cfg.patch_size}")
        started = time.perf_counter()
        model = build_model(cfg, weights=args.weights, seed=args.seed)
        features = Dinov2Features(model, blocks=args.blocks, cls_block=args.cls_block, cls_heads=args.cls_heads)
        extra = {"random_weights": "true" if args.random_weights else "false", "torch_version": torch.__version__}
        if args.random_weights:
            extra["seed"] = str(args.seed)
        else:
            extra |= {"weights": args.weights.name, "weights_sha256": file_sha256(args.weights)}
        print(f"{cfg.name}: dim {cfg.dim}, {cfg.depth} blocks, {cfg.heads} heads, {cfg.num_registers} registers; "
              f"keys of blocks {list(features.blocks)}, CLS attention of block {features.cls_block} "
              f"(heads: {'all' if features.cls_heads is None else list(features.cls_heads)})")
        path, diffs = export_and_verify(features, args.out, features.metadata(**extra),
                                        check_hw=tuple(args.check_size), threads=args.threads)
    except NssmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    data = path.with_name(path.name + ".data")
    size = path.stat().st_size + (data.stat().st_size if data.exists() else 0)
    print(f"wrote {path}{' and ' + data.name if data.exists() else ''} ({size / 1e6:.1f} MB) "
          f"in {time.perf_counter() - started:.1f} s")
    worst = 0.0
    for name in features.output_names:
        print(f"  {name}: max abs difference onnxruntime vs torch {diffs[name]['abs']:.3g} "
              f"(relative {diffs[name]['relative']:.3g}) on a {args.check_size[0]}x{args.check_size[1]} image")
        worst = max(worst, diffs[name]["relative"])
    if worst > args.tolerance:
        print(f"error: onnxruntime and torch differ by {worst:.3g} > tolerance {args.tolerance}", file=sys.stderr)
        return 1
    if args.random_weights:
        print("note: random weights -- for tests, demos and timings only")
    return 0


if __name__ == "__main__":
    sys.exit(main())
