"""Retry only what a retry can fix: a stage's user error (exit 2) or not-implemented (exit 3) is not resubmitted."""

import os
import subprocess
import sys
import textwrap
import time

from nssm import retry

from conftest import REPO

REFUSED = "error: stage intake failed: meshes/gone.off: file does not exist"


def test_the_permanent_error_line_is_found_at_the_end_of_a_fresh_log(tmp_path):
    start = time.time() - 1
    log = tmp_path / "intake.log"
    log.write_text("2026 intake INFO nssm: reading\n 40%|####      | 4/10\r 50%|#####     | 5/10" + REFUSED + "\n")
    assert retry.permanent_failure([tmp_path / "absent.log", log], start) == REFUSED
    log.write_text("error: stage distill-map is not implemented yet (tracked in the issue 'x')\n")
    assert "not implemented yet" in retry.permanent_failure([log], start)
    for text in ("Traceback (most recent call last):\nMemoryError\n", "Killed\n", ""):  # a retry may fix these
        log.write_text(text)
        assert retry.permanent_failure([log], start) is None
    log.write_text(REFUSED + "\n")
    old = time.time() - 3600
    os.utime(log, (old, old))  # an earlier run's log: this attempt failed before its shell started
    assert retry.permanent_failure([log], start) is None


def _job_class():
    """A fresh stand-in for snakemake.jobs.Job (install patches the class): one log, one configured retry."""

    class Rule:
        name = "intake"

    class Job:
        rule = Rule()

        def __init__(self, log):
            self.log, self.wildcards_dict = [log], {"dataset": "toy", "shape": log.stem}

        @property
        def restart_times(self):
            return 1

    return Job


def test_install_sets_the_retries_of_a_permanently_failed_job_to_zero(tmp_path):
    Job = _job_class()
    told = []
    assert retry.install(Job, time.time() - 1, report=told.append)
    assert retry.install(Job, time.time() - 1, report=told.append)  # twice (the workflow parsed again): one filter
    refused, killed = tmp_path / "refused.log", tmp_path / "killed.log"
    refused.write_text(REFUSED + "\n")
    killed.write_text("2026 intake INFO nssm: reading\n")
    assert Job(refused).restart_times == 0 and Job(killed).restart_times == 1
    assert Job(tmp_path / "never-started.log").restart_times == 1
    job = Job(refused)
    assert job.restart_times == 0 and job.restart_times == 0
    assert len(told) == 2 and told[0].startswith("not retrying intake (dataset=toy, shape=refused)") and REFUSED in told[0]

    class Other:  # a Snakemake without the property: nothing changes
        restart_times = 1

    assert not retry.install(Other, 0.0) and Other.restart_times == 1


def test_a_group_job_is_not_resubmitted_when_one_of_its_jobs_refused_its_input(tmp_path):
    Job = _job_class()

    class GroupJob:  # Snakemake's takes the largest of its jobs'
        def __init__(self, jobs):
            self.jobs = jobs

        @property
        def restart_times(self):
            return max(job.restart_times for job in self.jobs)

    assert retry.install(Job, time.time() - 1, report=lambda message: None, group_class=GroupJob)
    refused, killed = tmp_path / "refused.log", tmp_path / "killed.log"
    refused.write_text(REFUSED + "\n")
    killed.write_text("Killed\n")
    later = tmp_path / "render-views.log"  # never ran: its intake failed
    assert GroupJob([Job(refused), Job(later)]).restart_times == 0
    assert GroupJob([Job(killed), Job(later)]).restart_times == 1
    assert retry.install(Job, time.time() - 1, group_class=GroupJob)  # parsed again: still one filter
    assert GroupJob([Job(killed)]).restart_times == 1 and GroupJob([Job(refused)]).restart_times == 0


def test_snakemake_resubmits_a_killed_job_but_not_a_refused_one(tmp_path):
    """The real scheduler (local executor) with --retries 1: the filter is what the workflow installs."""
    (tmp_path / "Snakefile").write_text(textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO)!r})
        from snakemake.jobs import Job
        from nssm import retry
        retry.install(Job, time.time() - 1)
        rule all:
            input: expand("out/{{x}}", x=["refused", "crashed", "fine"])
        rule r:
            output: "out/{{x}}"
            log: "logs/{{x}}.log"
            resources: mem_mb=lambda wildcards, attempt: 100 * attempt
            shell:
                "echo {{resources.mem_mb}} >> runs_{{wildcards.x}}.txt; "
                "if [ {{wildcards.x}} = refused ]; then echo '{REFUSED}' > {{log}}; exit 2; fi; "
                "if [ {{wildcards.x}} = crashed ]; then echo 'Killed' > {{log}}; exit 137; fi; "
                "touch {{output}}"
    """))
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "1", "--retries", "1", "--keep-going"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert (tmp_path / "runs_refused.txt").read_text().split() == ["100"], text[-3000:]  # once, no second attempt
    assert (tmp_path / "runs_crashed.txt").read_text().split() == ["100", "200"]  # retried with twice the memory
    assert (tmp_path / "out" / "fine").exists()
    assert "not retrying r (x=refused): a retry cannot fix this failure" in text and REFUSED in text
    assert text.count("Trying to restart job") == 1
