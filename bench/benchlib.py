"""What every benchmark script here shares: the command line it records and how it publishes its table.

The scripts run as ``python bench/<name>.py``, which puts this folder on ``sys.path``.
"""

import shlex
import sys
from pathlib import Path


def command_line() -> str:
    """The command that produced a table, as a user would retype it."""
    return "python " + " ".join(shlex.quote(a) for a in sys.argv)


def publish(lines: list[str], out: Path | None) -> str:
    """Print the markdown report and, with ``out``, record it there (parents created)."""
    text = "\n".join(lines).rstrip("\n") + "\n"
    print(text)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    return text
