"""Torch thread settings under contention: iterations per second of distill-map's inner step.

Each case runs, in a fresh process, the map network h (:class:`nssm.maps.distill.MapNet`, the default
128 x 4 configuration) through the step distill-map repeats: forward with the analytic Jacobian on
1024 points, a fold-style loss, backward, Adam. Cases: 1 or 2 torch threads, OpenMP's default
(ACTIVE, spinning) or PASSIVE wait policy, idle or beside a competitor (the same step in another
process with 2 threads and the default policy, i.e. a second distill-map as Snakemake would start
with --cores 2, or an older nssm without the PASSIVE default).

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


def run_case(threads: int, policy: str | None, seconds: float, competitor: bool) -> float:
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    env["OMP_NUM_THREADS"] = str(threads)
    if policy:
        env["OMP_WAIT_POLICY"] = policy
    rival = None
    if competitor:
        rival_env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
        rival_env["OMP_NUM_THREADS"] = "2"
        rival = subprocess.Popen([sys.executable, "-c", STEP.format(repo=str(REPO), threads=2, seconds=seconds + 6)],
                                 env=rival_env, stdout=subprocess.DEVNULL)
        time.sleep(2.0)
    try:
        out = subprocess.run([sys.executable, "-c", STEP.format(repo=str(REPO), threads=threads, seconds=seconds)],
                             env=env, capture_output=True, text=True, check=True)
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
    for competitor in (False, True):
        for threads, policy in ((1, None), (2, None), (2, "PASSIVE"), (1, "PASSIVE")):
            rate = run_case(threads, policy, args.seconds, competitor)
            rows.append((competitor, threads, policy or "default (ACTIVE)", rate))
            print(rows[-1], flush=True)
    lines = ["# Torch threads under contention (distill-map's step)", "",
             f"`{command_line()}`; {os.cpu_count()} cores; load besides the cases: {args.load}.", "",
             "| beside a 2-thread competitor | torch threads | OMP_WAIT_POLICY | it/s |", "|---|---|---|---|"]
    lines += [f"| {'yes' if c else 'no'} | {t} | {p} | {r:.1f} |" for c, t, p, r in rows]
    publish(lines, args.out)


if __name__ == "__main__":
    main()
