"""Torch thread settings under contention: iterations per second of distill-map's inner step.

Each case runs, in a fresh process, the map network h (:class:`nssm.maps.distill.MapNet`, the default
128 x 4 configuration) through the step distill-map repeats: forward with the analytic Jacobian on
1024 points, a fold-style loss, backward, Adam. Cases: 1 or 2 torch threads; OpenMP's default wait
policy (libgomp spins a while between parallel regions), PASSIVE (no spinning), or a bounded spin
(GOMP_SPINCOUNT); idle, beside a competitor (the same step in another process with 2 threads and the
default policy, i.e. an older nssm without the PASSIVE default), or beside a twin (a second process
with the same settings: two such jobs from Snakemake's --cores 2, or two workflows on one machine).

    python bench/bench_threads.py --out bench/results/threads.md

Run it with nothing else on the machine: the "idle" rows assume so.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from benchlib import command_line, publish

REPO = Path(__file__).resolve().parents[1]

STEP = r"""
import sys, time, torch
sys.path.insert(0, {repo!r})
from nssm.maps.distill import MapNet
torch.set_num_threads({threads})
torch.manual_seed(0)
h = MapNet()
opt = torch.optim.Adam(h.parameters(), lr=1e-3)
x = torch.rand(1024, 2) * 2 - 1
t0, n = time.perf_counter(), 0
while time.perf_counter() - t0 < {seconds}:
    y, J = h.forward_with_jacobian(x)
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    loss = (y - x.flip(1)).abs().mean() + torch.relu(-det).mean()
    opt.zero_grad(); loss.backward(); opt.step(); n += 1
print(n / (time.perf_counter() - t0))
"""


POLICIES = {  # name -> the environment a case runs with (besides OMP_NUM_THREADS)
    "default": {},
    "PASSIVE": {"OMP_WAIT_POLICY": "PASSIVE"},
    "GOMP_SPINCOUNT=100000": {"GOMP_SPINCOUNT": "100000"},
}


def _env(threads: int, policy: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    return {**env, "OMP_NUM_THREADS": str(threads), **POLICIES[policy]}


def run_case(threads: int, policy: str, seconds: float, beside: str) -> float:
    """it/s of the step; ``beside``: ``idle``, ``competitor`` (2 threads, default policy) or ``twin``."""
    rival = None
    if beside != "idle":
        rival_threads, rival_policy = (2, "default") if beside == "competitor" else (threads, policy)
        rival = subprocess.Popen(
            [sys.executable, "-c", STEP.format(repo=str(REPO), threads=rival_threads, seconds=seconds + 6)],
            env=_env(rival_threads, rival_policy), stdout=subprocess.DEVNULL)
        time.sleep(2.0)
    try:
        out = subprocess.run([sys.executable, "-c", STEP.format(repo=str(REPO), threads=threads, seconds=seconds)],
                             env=_env(threads, policy), capture_output=True, text=True, check=True)
        return float(out.stdout.strip().splitlines()[-1])
    finally:
        if rival is not None:
            rival.kill()
            rival.wait()


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--load", default="nothing else running", help="what else ran (recorded)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rows = []
    for beside in ("idle", "competitor", "twin"):
        for threads, policy in ((1, "default"), (2, "default"), (2, "PASSIVE"), (1, "PASSIVE"),
                                (2, "GOMP_SPINCOUNT=100000")):
            rate = run_case(threads, policy, args.seconds, beside)
            rows.append((beside, threads, policy, rate))
            print(rows[-1], flush=True)
    lines = ["# Torch threads under contention (distill-map's step)", "",
             f"`{command_line()}`; {os.cpu_count()} cores; load besides the cases: {args.load}.", "",
             "Beside: `idle` = nothing else; `competitor` = another process running the same step with 2 threads and",
             "OpenMP's default policy; `twin` = another process with the case's own settings (a second such job).", "",
             "| beside | torch threads | OpenMP wait | it/s |", "|---|---|---|---|"]
    lines += [f"| {b} | {t} | {p} | {r:.1f} |" for b, t, p, r in rows]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
