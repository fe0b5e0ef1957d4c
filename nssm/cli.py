"""What every stage script shares: argument parsing, logging, error reporting, exit codes.

A stage script declares its inputs and outputs, then calls :func:`run_stage` with a function
that does the work. User errors (:class:`NssmError`) end the process with exit code 2 and a
one-paragraph message naming the stage; a stage that has not been implemented yet exits with
code 3 and says so; bugs keep their traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Callable

from .config import add_stage_arguments, params_from_args
from .errors import NssmError, StageNotImplementedError
from .provenance import code_fingerprint

EXIT_USER_ERROR = 2
EXIT_NOT_IMPLEMENTED = 3


def stage_parser(stage: str, description: str, section: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"stages/{stage}.py", description=description)
    if section is not None:
        add_stage_arguments(parser, section)
    parser.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    parser.add_argument("--threads", type=int, default=1, help="threads for numeric libraries (torch, onnxruntime)")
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
    try:
        params = params_from_args(args, section) if section else {}
        work(args, params, code_fingerprint(script))
    except StageNotImplementedError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_NOT_IMPLEMENTED
    except NssmError as exc:
        print(f"error: stage {stage} failed: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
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
    # (nssm.dinov2). embree's TBB pool still spawns one worker per core, but they stay idle: rays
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
