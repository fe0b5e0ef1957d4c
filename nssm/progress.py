"""What a running stage shows on the console beside its log: a one-line status of long loops, and the
one error line of a failing stage.

A rule runs its stage with stdout and stderr going to the job's log and the console (the terminal
Snakemake runs in) kept as file descriptor 3, named by ``NSSM_CONSOLE_FD`` (``stage_shell`` in
workflow/rules/common.smk). :func:`tick` writes ``[label] what: done/total unit (pct%, elapsed, ~left)``
there at most every :data:`INTERVAL` seconds, so a 5-minute distillation shows where it is without
opening its log and a 10-second stage shows nothing; :func:`say` writes a line now. Outside the
workflow (no such descriptor: a stage run by hand, the tests) both write nothing: the log or the
terminal already has tqdm's bar.
"""

from __future__ import annotations

import os
import time

INTERVAL = 30.0  # seconds between two status lines of one loop

_label = ""
_stream = None  # None: not looked up yet; False: no console
_started: dict[str, float] = {}
_last: dict[str, float] = {}


def _console():
    global _stream
    if _stream is None:
        _stream = False
        fd = os.environ.get("NSSM_CONSOLE_FD")
        if fd:
            try:
                _stream = os.fdopen(int(fd), "w", buffering=1, closefd=False)
            except (OSError, ValueError):
                _stream = False
    return _stream or None


def set_label(label: str) -> None:
    """What every line of this process starts with (the stage and its shape or pair)."""
    global _label
    _label = label


def say(line: str) -> None:
    stream = _console()
    if stream is not None:
        try:
            stream.write(f"[{_label}] {line}\n" if _label else line + "\n")
        except OSError:  # the console went away (a closed terminal): the log still has everything
            pass


def tick(what: str, done: int, total: int, unit: str = "iterations") -> None:
    """Report ``done`` of ``total``: a line when INTERVAL seconds have passed since the last one (or since
    the loop started), and a last one at the end of a loop that printed before."""
    if _console() is None:
        return
    now = time.monotonic()
    start = _started.setdefault(what, now)
    last = _last.get(what, start)
    finished = done >= total
    if not (now - last >= INTERVAL or (finished and what in _last)):
        return
    _last[what] = now
    elapsed = now - start
    rate = done / elapsed if elapsed > 0 else 0.0
    left = f", ~{(total - done) / rate:.0f} s left" if rate > 0 and not finished else ""
    say(f"{what}: {done}/{total} {unit} ({100.0 * done / max(total, 1):.0f}%, {elapsed:.0f} s{left})")
