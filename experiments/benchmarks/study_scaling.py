"""Benchmark: study throughput (points/s) on 1 and 2 local workers and a 2-worker Dask
LocalCluster, in the same run; target >= 1.7x from 1 to 2 local workers.

The map is speed x kappa x design on the four-magnet lever model (preset
thesis-ch5-lever4, designs original/d1/d2/d3/parallel), analyses ``eig`` +
``steady_state``. The issue asks for speed x e_z x design; e_z (pick-up-welding height)
arrives with the flexible frame model, so the second axis is the lateral-friction share
kappa, the model-uncertainty parameter of docs/model_notes.md.

All executors are started and warmed up (workers spawned, models compiled) first, so
the ratio measures the parallel work, not process start-up (printed separately). The
timed runs are interleaved over several rounds and the median is reported, so load from
other processes on a shared machine hits every executor alike. Peak memory is the
largest summed RSS of this process and the executor's worker processes during its runs,
sampled every 50 ms. On a shared machine the wall-time ratio also measures the other
load; the "idle-core estimate" column bounds the wall time from the CPU time each
process (coordinator, workers) actually used: max(largest process CPU time, total CPU
time / number of CPUs).

    python experiments/benchmarks/study_scaling.py [--points-per-axis 40] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import threading
import time
from pathlib import Path

import psutil

from mtbctl.study.executors import DaskExecutor, Executor, LocalExecutor, SerialExecutor
from mtbctl.study.runner import run_study
from mtbctl.study.spec import parse_study

MODEL = "four-magnet-lever"
DESIGNS = ("original", "d1", "d2", "d3", "parallel")


def study_text(n: int, name: str = "scaling", chunk_size: int = 256) -> str:
    """The benchmark study: n speeds x n kappa values x 5 designs."""
    designs = ", ".join(f'"{d}"' for d in DESIGNS)
    return f"""
[study]
name = "{name}"
preset = "thesis-ch5-lever4"
models = ["{MODEL}"]
designs = [{designs}]
analyses = ["eig", "steady_state"]
chunk_size = {chunk_size}

[grid.speed_kmh]
range = [2.0, 80.0]
n = {n}

[grid.kappa]
range = [0.0, 0.3]
n = {n}
"""


class PeakRSS:
    """Sample the summed RSS of a set of processes in a background thread.

    Parameters
    ----------
    pids : callable
        Returns the pids to sum (this process and the executor's workers).
    period : float
        Sampling period (s).
    """

    def __init__(self, pids, period: float = 0.05) -> None:
        self.pids = pids
        self.period = period
        self.peak = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            total = 0
            for pid in self.pids():
                try:
                    total += psutil.Process(pid).memory_info().rss
                except psutil.Error:
                    pass
            self.peak = max(self.peak, total)
            time.sleep(self.period)

    def __enter__(self) -> PeakRSS:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()


def _cpu(pids: list[int]) -> list[float]:
    """User + system CPU time (s) of each process (0 for one that is gone)."""
    out = []
    for pid in pids:
        try:
            t = psutil.Process(pid).cpu_times()
            out.append(t.user + t.system)
        except psutil.Error:
            out.append(0.0)
    return out


def worker_pids(executor: Executor) -> list[int]:
    """Pids of an executor's worker processes (empty for the serial executor)."""
    if isinstance(executor, LocalExecutor):
        return list(executor._pool._processes or {})
    if isinstance(executor, DaskExecutor):
        return list(executor._client.run(os.getpid).values())
    return []


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points-per-axis", type=int, default=40)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    n = args.points_per_axis
    makers = {
        "serial (in-process)": SerialExecutor,
        "local x1": lambda: LocalExecutor(1),
        "local x2": lambda: LocalExecutor(2),
        "dask LocalCluster x2": lambda: DaskExecutor(n_local=2),
    }
    load0 = os.getloadavg()
    study = parse_study(study_text(n))
    times: dict[str, list[float]] = {k: [] for k in makers}
    peak: dict[str, int] = dict.fromkeys(makers, 0)
    bound: dict[str, list[float]] = {k: [] for k in makers}
    startup: dict[str, float] = {}
    executors: dict[str, Executor] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        try:
            for label, make in makers.items():          # start and warm up every executor
                t0 = time.perf_counter()
                executors[label] = make()
                warm = parse_study(study_text(4, f"warm-{len(startup)}", chunk_size=2))
                run_study(warm, tmp / f"warm-{len(startup)}", executors[label], progress=False)
                startup[label] = time.perf_counter() - t0
            # interleaved rounds: load from other processes hits every executor alike
            for r in range(args.rounds):
                for k, (label, ex) in enumerate(executors.items()):
                    pids = [os.getpid(), *worker_pids(ex)]
                    cpu0 = _cpu(pids)
                    with PeakRSS(lambda pids=pids: pids) as mem:
                        t1 = time.perf_counter()
                        summary = run_study(study, tmp / f"run-{r}-{k}", ex, progress=False)
                        times[label].append(time.perf_counter() - t1)
                    cpu1 = _cpu(pids)
                    busy = [b - a for a, b in zip(cpu0, cpu1)]
                    # wall time on otherwise idle cores: no process can finish before its
                    # own CPU time, and the cores cannot deliver more than their count
                    bound[label].append(max(max(busy), sum(busy) / (os.cpu_count() or 1)))
                    assert summary.computed_points == study.n_points
                    peak[label] = max(peak[label], mem.peak)
        finally:
            for ex in executors.values():
                ex.close()
    rows = []
    for label in makers:
        med = statistics.median(times[label])
        idle = statistics.median(bound[label])
        rows.append({"executor": label, "points": study.n_points, "startup_s": startup[label],
                     "run_s_median": med, "run_s_all": times[label],
                     "points_per_s": study.n_points / med, "peak_rss_mb": peak[label] / 2**20,
                     "idle_core_estimate_points_per_s": study.n_points / idle})
    base = rows[1]["points_per_s"]
    base_idle = rows[1]["idle_core_estimate_points_per_s"]
    for r in rows:
        r["speedup_vs_local1"] = r["points_per_s"] / base
        r["idle_core_speedup_vs_local1"] = r["idle_core_estimate_points_per_s"] / base_idle
    if args.json:
        print(json.dumps({"load_avg_at_start": load0, "cpus": os.cpu_count(), "rows": rows},
                         indent=2))
        return
    print(f"study: {MODEL}, speed x kappa x design = {n} x {n} x {len(DESIGNS)} = "
          f"{study.n_points} points (eig + steady_state); {os.cpu_count()} CPUs, load average "
          f"at start "
          f"{load0[0]:.2f}; median of {args.rounds} interleaved rounds")
    print(f"{'executor':<22}{'startup s':>10}{'run s':>8}{'points/s':>10}{'x local1':>10}"
          f"{'peak RSS MB':>13}{'idle-core est. pts/s':>22}{'x':>6}")
    for r in rows:
        print(f"{r['executor']:<22}{r['startup_s']:>10.2f}{r['run_s_median']:>8.2f}"
              f"{r['points_per_s']:>10.0f}{r['speedup_vs_local1']:>10.2f}"
              f"{r['peak_rss_mb']:>13.0f}{r['idle_core_estimate_points_per_s']:>22.0f}"
              f"{r['idle_core_speedup_vs_local1']:>6.2f}")
    print("idle-core estimate: points / max(largest process CPU time, total CPU time / CPUs)"
          " -- the wall time if no other load shared the cores")
    ok = rows[2]["speedup_vs_local1"] >= 1.7
    print(f"target local x2 >= 1.7 x local x1: {'met' if ok else 'NOT met'} "
          f"({rows[2]['speedup_vs_local1']:.2f}x)")


if __name__ == "__main__":
    main()
