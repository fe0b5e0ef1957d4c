"""Fetch MediaPipe's pose landmark model (BlazePose GHUM full, Apache 2.0) for vit_features.landmarks.

The weights come from a package registry, the only place this project may download from: the model file
ships inside PyPI's ``mediapipe==0.10.14`` wheel (later versions download it at run time instead). The
wheel is downloaded without its dependencies (mediapipe itself is never installed: it pins protobuf < 5
and pulls jax), the one file is extracted, its checksum checked, and the wheel deleted.

    python scripts/fetch_pose_model.py [--out models/pose_landmark_full.tflite]

Idempotent: a file with the right checksum is left alone. ``make setup`` runs it.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

WHEEL = "mediapipe==0.10.14"
MEMBER = "mediapipe/modules/pose_landmark/pose_landmark_full.tflite"
SHA256 = "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f"


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "models" / "pose_landmark_full.tflite")
    args = ap.parse_args(argv)
    if args.out.is_file() and sha256(args.out) == SHA256:
        print(f"{args.out}: present, checksum ok")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary", ":all:",
               "--python-version", "3.11", "--platform", "manylinux2014_x86_64", WHEEL, "-d", tmp]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode:
            print(f"fetch_pose_model: `{' '.join(cmd)}` failed:\n{done.stderr.strip()}\n"
                  "without the model, vit_features.landmarks auto runs with landmarks off", file=sys.stderr)
            return 1
        wheel = next(Path(tmp).glob("mediapipe-*.whl"))
        with zipfile.ZipFile(wheel) as z:
            data = z.read(MEMBER)
    digest = hashlib.sha256(data).hexdigest()
    if digest != SHA256:
        print(f"fetch_pose_model: {MEMBER} in {WHEEL} has sha256 {digest}, expected {SHA256}; not written",
              file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = args.out.with_name(f".{args.out.name}.tmp-{os.getpid()}")
    tmp_out.write_bytes(data)
    os.replace(tmp_out, args.out)
    print(f"{args.out}: written ({len(data)} bytes, sha256 ok)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
