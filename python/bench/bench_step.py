"""The Python package's step costs against the Rust slot, measured in one run (FCFS, 10 GDs, the
paper's constants, random actions), alternating the measurements round by round:

- rust: `UavMecEnv::step` timed in-process as `cargo bench --bench slot` times
  `slot_step/fcfs/10` (map seed 1, a cycle of 256 random actions, reset at the episode end);
- py: `UavMecEnv.step` from Python (the raw environment: obs, reward vector, flags, info);
- make: the same through `mo_gymnasium.make` (Gymnasium's OrderEnforcing wrapper in front);
- vec256: the native vector environment with 256 copies, per slot per copy, wall time, on one
  thread (the default; copy=False: the preallocated buffers; copy=True: fresh arrays, as
  SyncVectorEnv);
- vec256_nt: the same (copy=False) on as many threads as the machine has cores;
- rust_vec256: 256 Rust simulators stepped in turn with their observations, no Python (what the
  vector environment costs without its binding: the copies' own memory traffic);
- vec16: the vector environment with 16 copies, per slot per copy;
- numpy: bench/numpy_slot.py, a pure Python/numpy slot of the same model, for scale.

    python python/bench/bench_step.py [--rounds 5]

Prints each figure's median over the rounds (ns per slot) and the ratios to the Rust slot, in
wall time and in this thread's CPU time (`time.thread_time`, which leaves out the time other
processes held the core: on a shared machine the steadier figure; for vec256_nt, whose work
is partly on other threads, only the wall time counts).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time

import mo_gymnasium as mo_gym
import numpy as np

import mecbench
from mecbench import _core

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from numpy_slot import NumpyUavMec  # noqa: E402

OPTIONS = dict(gds=10, scheduler="fcfs")


class Clock:
    """Wall and thread CPU time of a block, per unit: ``with Clock(units) as c: ...``, then
    ``c.wall`` and ``c.cpu`` (s per unit)."""

    def __init__(self, units):
        self.units = units

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.thread_time()
        return self

    def __exit__(self, *exc):
        self.wall = (time.perf_counter() - self.w) / self.units
        self.cpu = (time.thread_time() - self.c) / self.units


def time_single(env, actions, steps):
    step, reset = env.step, env.reset
    reset(seed=1)
    n = len(actions)
    with Clock(steps) as c:
        for i in range(steps):
            if step(actions[i % n])[2]:
                reset()
    return c


def time_vector(vec, actions, steps):
    vec.reset(seed=1)
    step = vec.step
    n = len(actions)
    with Clock(steps * vec.num_envs) as c:
        for i in range(steps):
            step(actions[i % n])
    return c


def time_numpy(actions, steps):
    rng = np.random.default_rng(1)
    gd = rng.uniform(0, 1000, (10, 2))
    sim = NumpyUavMec(gd, rng.uniform(0, 1000, 2), rng=rng)
    n = len(actions)
    with Clock(steps) as c:
        for i in range(steps):
            if sim.step(actions[i % n])[1]:
                sim = NumpyUavMec(gd, rng.uniform(0, 1000, 2), rng=rng)
    return c


def time_rust(f, units):
    """A Rust timing function's own figure (wall, timed in Rust) and the thread's CPU time
    around the call (the simulators' set-up included, a small part of it)."""
    with Clock(units) as c:
        wall = f()
    c.wall = wall
    return c


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps", type=int, default=200_000, help="single-env steps per round")
    args = p.parse_args()
    rng = np.random.default_rng(7)
    actions = list(rng.uniform(-1, 1, (256, 3)).astype(np.float32))
    vec_actions = [rng.uniform(-1, 1, (256, 3)).astype(np.float32) for _ in range(16)]
    raw = mecbench.UavMecEnv(**OPTIONS)
    made = mo_gym.make("mecbench/UavMec-v0", **OPTIONS)
    vec = mecbench.UavMecVectorEnv(256, copy=False, **OPTIONS)
    vec_copy = mecbench.UavMecVectorEnv(256, copy=True, **OPTIONS)
    cores = os.cpu_count() or 1
    vec_nt = mecbench.UavMecVectorEnv(256, copy=False, threads=cores, **OPTIONS)
    vec16 = mecbench.UavMecVectorEnv(16, copy=False, **OPTIONS)
    vec16_actions = [a[:16].copy() for a in vec_actions]
    vsteps = max(args.steps // 256, 50)
    keys = [
        "rust",
        "py",
        "make",
        "vec256",
        "vec256_copy",
        "vec256_nt",
        "rust_vec256",
        "vec16",
        "numpy",
    ]
    clocks = {k: [] for k in keys}
    load0 = os.getloadavg()
    w0, c0 = time.perf_counter(), time.process_time()
    for _ in range(args.rounds):
        n = args.steps * 5
        clocks["rust"].append(time_rust(lambda: _core.time_rust_slot(n), n))
        clocks["py"].append(time_single(raw, actions, args.steps))
        clocks["make"].append(time_single(made, actions, args.steps))
        clocks["vec256"].append(time_vector(vec, vec_actions, vsteps))
        clocks["vec256_copy"].append(time_vector(vec_copy, vec_actions, vsteps))
        clocks["vec256_nt"].append(time_vector(vec_nt, vec_actions, vsteps))
        clocks["rust_vec256"].append(
            time_rust(lambda: _core.time_rust_vector(256, vsteps), 256 * vsteps)
        )
        clocks["vec16"].append(time_vector(vec16, vec16_actions, vsteps * 16))
        clocks["numpy"].append(time_numpy(actions, max(args.steps // 100, 500)))
    wall_s, cpu_s = time.perf_counter() - w0, time.process_time() - c0
    load = os.getloadavg()
    print(
        f"{args.rounds} rounds, load average {load0[0]:.1f} at the start, {load[0]:.1f} / "
        f"{load[1]:.1f} at the end ({os.cpu_count()} cores); the process had "
        f"{cpu_s:.1f} s of CPU in {wall_s:.1f} s; vec256_nt on {vec_nt.threads} threads"
    )
    for clock in ["wall", "cpu"]:
        runs = {k: [getattr(c, clock) for c in v] for k, v in clocks.items()}
        if clock == "cpu":
            del runs["vec256_nt"]
        med = {k: statistics.median(v) for k, v in runs.items()}
        print(f"\n{clock} time:\n")
        print("| what | ns per slot (median) | range | x Rust slot |")
        print("|---|---|---|---|")
        for k, v in runs.items():
            print(
                f"| {k} | {med[k] * 1e9:,.0f} | {min(v) * 1e9:,.0f}-{max(v) * 1e9:,.0f} "
                f"| {med[k] / med['rust']:.2f} |"
            )
        # Per-round ratios: each round's figures were taken next to each other.
        for k in ["py", "vec256", "rust_vec256", "vec256_nt"]:
            if k in runs:
                r = [a / b for a, b in zip(runs[k], runs["rust"])]
                print(f"{k} / rust per round ({clock}): {', '.join(f'{x:.2f}' for x in r)}")


if __name__ == "__main__":
    main()
