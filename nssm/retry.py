"""Retry only the failures a retry can fix.

Snakemake's ``retries`` (the SLURM profile sets 1) resubmits every failed job, with memory and time
multiplied by the attempt (``resources_of`` in workflow/rules/common.smk). A job killed for memory or
time, or lost with its node, can succeed on the second attempt; a stage that refused its input (exit
code 2, :data:`nssm.cli.EXIT_USER_ERROR`: a genus-3 mesh, a missing file) or is not implemented
(exit 3) fails the same way again, after a second wait in the queue with twice the memory.

Snakemake 9.27 has no per-exit-code retry, and its main process does not see a SLURM job's exit
code. What it does see is the stage's log on the shared filesystem: :func:`nssm.cli.run_stage`
writes exactly one line ``error: stage X failed: ...`` (or ``error: stage X is not implemented
yet ...``) before it exits with 2 (or 3), and the rule's shell truncates the log when the attempt
starts. :func:`install` makes a job's retry count 0 when its log, written during this run, holds
such a line; every other failure (a kill for memory or time, a lost node, a traceback) keeps the
configured retries.

Raising an error from a resources function on the second attempt (the other place that sees the
attempt) is no alternative: Snakemake's scheduler treats it as its own failure and cancels every
running job, which would end a ``--keep-going`` batch for one refused mesh.
"""

from __future__ import annotations

import os
import re
import sys

# The lines nssm.cli.run_stage writes before exiting with EXIT_USER_ERROR / EXIT_NOT_IMPLEMENTED.
# Searched anywhere in a line: an unfinished progress bar may precede it without a newline.
PERMANENT_ERROR = re.compile(r"error: stage \S+ (?:failed: |is not implemented yet).*")
_TAIL_BYTES = 1 << 16


def permanent_failure(log_paths, since: float) -> str | None:
    """The user-error or not-implemented line a stage wrote last in one of ``log_paths``, or None.

    Logs last modified before ``since`` (the workflow's start) are from an earlier run and ignored.
    Only the end of each log is read: the line is the last thing a stage writes.
    """
    for path in log_paths:
        try:
            if os.stat(path).st_mtime < since:
                continue
            with open(path, "rb") as fh:
                fh.seek(0, os.SEEK_END)
                fh.seek(max(0, fh.tell() - _TAIL_BYTES))
                tail = fh.read().decode("utf-8", errors="replace")
        except OSError:
            continue
        found = None
        for line in re.split(r"[\r\n]", tail):
            match = PERMANENT_ERROR.search(line)
            if match:
                found = match.group(0).strip()
        if found:
            return found
    return None


def install(job_class, since: float, report=None, group_class=None) -> bool:
    """Make ``job_class.restart_times`` 0 for a job whose log shows a permanent failure.

    ``job_class`` is ``snakemake.jobs.Job``, whose ``restart_times`` property the scheduler reads
    once a job has failed, to decide whether to resubmit it. ``group_class`` (``snakemake.jobs.GroupJob``,
    the SLURM profile's one job per shape or pair) takes the largest of its jobs', so a refused mesh
    would still resubmit its whole group: there it is made 0 as soon as one of its jobs failed for good.
    ``report(message)`` is told once per job not retried (default: a line on stderr).
    Returns False, changing nothing, when the property is not there (another Snakemake).
    """
    original = job_class.__dict__.get("restart_times")
    if not isinstance(original, property) or original.fget is None:
        return False
    if group_class is not None:
        group_property = group_class.__dict__.get("restart_times")
        if not isinstance(group_property, property) or group_property.fget is None:
            return False
    report = report or (lambda message: print(message, file=sys.stderr))
    state = getattr(original.fget, "_nssm_retry_state", None)
    if state is not None:  # installed already (the workflow parsed again in this process): a new run
        state.update(since=since, report=report, told={})
        _install_group(group_class, original.fget._nssm_original)
        return True
    state = {"since": since, "report": report, "told": {}}

    def restart_times(job):
        configured = original.fget(job)
        if not configured:
            return configured
        line = permanent_failure([str(f) for f in getattr(job, "log", ())], state["since"])
        if line is None:
            return configured
        if id(job) not in state["told"]:
            # keep the job itself: a bare id could be reused by a later job once this one is freed
            state["told"][id(job)] = job
            state["report"](f"not retrying {_describe(job)}: a retry cannot fix this failure ({line})")
        return 0

    restart_times._nssm_retry_state = state
    restart_times._nssm_original = original
    job_class.restart_times = property(restart_times, original.fset, original.fdel, original.__doc__)
    _install_group(group_class, original)
    return True


def _install_group(group_class, job_original: property):
    group_original = group_class.__dict__.get("restart_times") if group_class is not None else None
    if group_original is None or hasattr(group_original.fget, "_nssm_original"):
        return  # no group class, or filtered already

    def restart_times(group):
        # a member's own count dropped to 0 by the filter above: that member refused its input
        if any(job_original.fget(job) and job.restart_times == 0 for job in group.jobs):
            return 0
        return group_original.fget(group)

    restart_times._nssm_original = group_original
    group_class.restart_times = property(restart_times, group_original.fset, group_original.fdel,
                                         group_original.__doc__)


def _describe(job) -> str:
    wildcards = getattr(job, "wildcards_dict", None) or {}
    rule = getattr(getattr(job, "rule", None), "name", None) or repr(job)
    return f"{rule} ({', '.join(f'{k}={v}' for k, v in wildcards.items())})" if wildcards else rule
