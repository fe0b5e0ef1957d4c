"""What every stage shares: its command line, logging, threads, error reporting, exit codes.

Each stage module (``nssm/stages/<stage>.py``) declares a :class:`StageSpec` (its id, config
section, input and output files, own options) and a function ``run(inputs, out, params, ctx)``
with the same signature everywhere; its script in ``stages/`` calls :func:`main`. User errors
(:class:`NssmError`) end the process with exit code 2 and a one-paragraph message naming the
stage; a stage that has not been implemented yet exits with code 3 and says so; bugs keep their
traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path
from dataclasses import dataclass, field
from typing import Callable

from nssm import progress
from nssm.artifact import StageClock
from nssm.config import add_stage_arguments, params_from_args
from nssm.errors import NssmError, StageNotImplementedError
from nssm.provenance import code_fingerprint

EXIT_USER_ERROR = 2
EXIT_NOT_IMPLEMENTED = 3

REPO = Path(__file__).resolve().parents[1]


class Option:
    """A stage's own command-line option (beyond its files and config section): argparse's arguments."""

    def __init__(self, flag: str, **kwargs):
        self.flag, self.kwargs = flag, kwargs

    @property
    def dest(self) -> str:
        return self.kwargs.get("dest", self.flag.lstrip("-").replace("-", "_"))


@dataclass(frozen=True)
class StageSpec:
    """A stage's command line. ``id`` names its script, artifacts and logs (``cut-slim``); ``section``
    is its config section, also its rule, resources key and module name (``cut_slim``); None for a
    stage without parameters. ``inputs``/``outputs`` map a role to its help: ``--<role> PATH``."""

    id: str
    section: str | None
    inputs: dict
    outputs: dict
    doc: str = ""
    optional_inputs: dict = field(default_factory=dict)
    options: tuple = ()

    def parser(self) -> argparse.ArgumentParser:
        parser = stage_parser(self.id, self.doc, self.section)
        add_io(parser, self.inputs, self.outputs)
        for role, help_text in self.optional_inputs.items():
            parser.add_argument(f"--{role.replace('_', '-')}", dest=role, type=Path, metavar="PATH", help=help_text)
        for option in self.options:
            parser.add_argument(option.flag, **option.kwargs)
        return parser


@dataclass
class Context:
    """What the runner hands a stage beside its files and parameters: the code fingerprint it records,
    its thread budget, its own options (``--side``, ``--preset``, ...), the clock started with the
    stage, and the repository (for paths in the config that are relative to it)."""

    fingerprint: str = ""
    threads: int = 1
    device: str = "auto"
    options: dict = field(default_factory=dict)
    clock: StageClock = field(default_factory=StageClock)
    repo: Path = REPO

    @staticmethod
    def checkpoint_path(out) -> Path:
        """Beside the artifact and not owned by Snakemake, so a killed job resumes from it."""
        out = Path(out)
        return out.with_name(out.name + ".checkpoint")


def main(spec: StageSpec, run: Callable, script: str, argv: list[str] | None = None) -> int:
    """The whole of a stage script: parse ``argv`` for ``spec``, then ``run(inputs, out, params, ctx)``."""
    parser = spec.parser()

    def work(args, params, fingerprint):
        out = getattr(args, next(iter(spec.outputs)))
        progress.set_label(_job_label(spec.id, out))
        roles = list(spec.inputs) + list(spec.optional_inputs)
        inputs = {role: getattr(args, role) for role in roles if getattr(args, role) is not None}
        (out_role,) = spec.outputs
        ctx = Context(fingerprint=fingerprint, threads=args.threads, device=args.device,
                      options={o.dest: getattr(args, o.dest) for o in spec.options})
        run(inputs, getattr(args, out_role), params, ctx)

    return run_stage(spec.id, script, parser, spec.section, work, argv)


def _job_label(stage: str, out) -> str:
    """``distill-map tr_reg_000->tr_reg_001`` for a pair's artifact ``.../pairs/SRC/TGT/x.h5`` (the figure and
    export folders sit one level deeper), ``intake tr_reg_000`` for a shape's ``.../shapes/SHAPE/x.h5``."""
    parts = Path(out).resolve().parts
    for kind in ("pairs", "shapes"):
        if kind in parts[:-1]:
            i = len(parts) - 1 - parts[::-1].index(kind)
            names = parts[i + 1:i + 3] if kind == "pairs" else parts[i + 1:i + 2]
            return f"{stage} {'->'.join(names)}"
    return stage


def stage_parser(stage: str, description: str, section: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"stages/{stage}.py", description=description)
    if section is not None:
        add_stage_arguments(parser, section)
    parser.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    parser.add_argument("--threads", type=int, default=1, help="threads for numeric libraries (torch, onnxruntime)")
    parser.add_argument("--device", default=os.environ.get("NSSM_DEVICE", "auto"),
                        help="where torch and onnxruntime compute: auto (the GPU where one is seen, else the CPU), cpu, "
                        "cuda or cuda:N (default: $NSSM_DEVICE, which the workflow sets from its config key device, "
                        "else auto; nssm.accel)")
    return parser


def run_stage(
    stage: str,
    script: str,
    parser: argparse.ArgumentParser,
    section: str | None,
    work: Callable[[argparse.Namespace, dict, str], None],
    argv: list[str] | None = None,
) -> int:
    """Parse ``argv``, set up logging and threads, call ``work(args, params, code_fingerprint)``."""
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, args.log_level),
        format=f"%(asctime)s {stage} %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    _limit_threads(args.threads)
    log_hint = f" (log: {os.environ['NSSM_LOG']})" if os.environ.get("NSSM_LOG") else ""
    try:
        params = params_from_args(args, section) if section else {}
        work(args, params, code_fingerprint(script))
    except StageNotImplementedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        progress.say(f"error: {exc}")
        return EXIT_NOT_IMPLEMENTED
    except NssmError as exc:
        print(f"error: stage {stage} failed: {exc}", file=sys.stderr)
        progress.say(f"error: stage {stage} failed: {exc}")
        return EXIT_USER_ERROR
    except Exception as exc:  # a bug: the traceback goes to the log, its last line to the console too
        progress.say(f"error: stage {stage} crashed: {type(exc).__name__}: {exc}{log_hint}")
        raise
    return 0


def not_implemented(stage: str, issue: str) -> Callable:
    """The work function of a stage whose implementation has not landed: fails loudly, writes nothing."""

    def work(args, params, fingerprint):
        raise StageNotImplementedError(f"stage {stage} is not implemented yet (tracked in the issue '{issue}')")

    return work


def add_io(parser: argparse.ArgumentParser, inputs: dict[str, str], outputs: dict[str, str]) -> None:
    """Declare input and output files as required ``--name PATH`` options, with help."""
    group_in = parser.add_argument_group("inputs")
    for name, help_text in inputs.items():
        group_in.add_argument(f"--{name.replace('_', '-')}", dest=name, type=Path, required=True, metavar="PATH",
                              help=help_text)
    group_out = parser.add_argument_group("outputs")
    for name, help_text in outputs.items():
        group_out.add_argument(f"--{name.replace('_', '-')}", dest=name, type=Path, required=True, metavar="PATH",
                               help=help_text)


def _limit_threads(threads: int) -> None:
    import os

    # Numeric libraries read these at import; set them before anything heavy is imported. torch takes
    # its intra-op threads from OMP_NUM_THREADS, libigl's parallel_for (SLIM, ...) from IGL_NUM_THREADS
    # (else every core of the node, whatever the job was given); onnxruntime is told explicitly
    # (nssm.views.dinov2). embree's TBB pool still spawns one worker per core, but they stay idle: rays
    # are traced one call at a time from Python.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
                "IGL_NUM_THREADS"):
        os.environ[var] = str(threads)
    # OpenMP's default wait policy spins idle threads between parallel regions; when another process
    # holds a core the spinning threads steal it from the working one, and torch's small kernels ran
    # 10-70x slower (a 2-thread distill-map beside another busy job: 2.6 against 30 it/s with PASSIVE,
    # bench/results/threads.md). A user's explicit setting wins.
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
