#!/usr/bin/env python3
"""Tables and figures of the study in docs/studies/route.md (project issue 36).

Reads the runs.jsonl of a benchmarks/route.yaml run (and, optionally, of a run whose methods
are route.yaml's at another budget, named `<method> x2`, and a folder of `bench trace` CSVs),
prints the Markdown tables the study quotes and writes its SVG figures (matplotlib) under
docs/figures/route/.

    python3 scripts/route_study.py results/route/<stamp> [BUDGETS_RUN | -] [TRACES]

Needs matplotlib (`pip install matplotlib`), as scripts/fronts_study.py does; no test runs it.

TRACES holds `<scenario>-seed<S>-<end>.csv` (and `.gds.csv`) from `bench trace`, e.g.
`uniform-seed1-delay.csv`; the figure draws each next to the tour's path of its record.
"""
import csv
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402
from fronts_study import front_of, hv_fraction, hv_of, records  # noqa: E402 (this folder)

matplotlib.rcParams["svg.hashsalt"] = "mecbench"  # stable ids: the committed SVGs diff cleanly
OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "route"
HEURISTICS = ["tour", "fixed oldest", "fixed nearest", "fixed tour"]
LEARNED = ["EMO-PPO-SA set", "EMO-PPO-SA set all", "EMO-PPO-SA velocity", "EMO-PPO-SA gd tour"]
SCENARIOS = {"uniform": "", "uneven": "uneven "}


def curve(r):
    """(cumulative env steps in millions, HV fraction of the archive) per generation."""
    out, steps = [], 0
    for g in r.get("generations", []):
        steps += sum(t["steps"] for t in g.get("tasks", []))
        out.append((steps / 1e6, hv_of(g["front"], r["feasible_box"])))
    return out


def main():
    route = records(sys.argv[1])
    budgets = records(sys.argv[2]) if len(sys.argv) > 2 and Path(sys.argv[2], "runs.jsonl").exists() else []
    traces = Path(sys.argv[3]) if len(sys.argv) > 3 else None
    OUT.mkdir(parents=True, exist_ok=True)
    by = {(r["method"], r["seed"]): r for r in route}
    bb = {(r["method"], r["seed"]): r for r in budgets}
    seeds = sorted({r["seed"] for r in route})

    # Table 1: HV fraction and cardinality by method and seed, per scenario, and the bar.
    for scen, pre in SCENARIOS.items():
        print(f"## {scen}: HV fraction / cardinality / lowest f1 (task-s) at f2 (kJ)\n")
        print("| method | " + " | ".join(f"seed {s}" for s in seeds) + " |")
        print("|---|" + "---|" * len(seeds))
        for m in HEURISTICS + LEARNED:
            cells = []
            for s in seeds:
                r = by.get((pre + m, s))
                if r is None:
                    cells.append("not run")
                    continue
                f = front_of(r)
                lo = min(f, key=lambda p: p[0])
                cells.append(f"{hv_fraction(r):.3f} / {r.get('cardinality', len(f))} / "
                             f"{lo[0]:,.0f} at {lo[1] / 1000:.1f}")
            print(f"| {m} | " + " | ".join(cells) + " |")
        print()
        print("| seed | best heuristic (HV) | tour | set policy | set - best heuristic | set >= tour |")
        print("|---|---|---|---|---|---|")
        for s in seeds:
            hs = [(hv_fraction(by[(pre + h, s)]), h) for h in HEURISTICS if (pre + h, s) in by]
            st = by.get((pre + "EMO-PPO-SA set", s))
            tour = by.get((pre + "tour", s))
            if not hs or st is None or tour is None:
                continue
            best = max(hs)
            v = hv_fraction(st)
            print(f"| {s} | {best[1]} ({best[0]:.3f}) | {hv_fraction(tour):.3f} | {v:.3f} | "
                  f"{v - best[0]:+.3f} | {'yes' if v >= hv_fraction(tour) else 'no'} |")
        print()

    # Figure 1: HV fraction against training steps, per scenario and seed.
    fig, axes = plt.subplots(2, len(seeds), figsize=(4.2 * len(seeds), 7.0), sharey=True,
                             squeeze=False)
    colours = {"EMO-PPO-SA set": "tab:red", "EMO-PPO-SA set all": "tab:orange",
               "EMO-PPO-SA velocity": "tab:blue",
               "EMO-PPO-SA gd tour": "tab:green"}
    print("## HV fraction of the archive against steps (generation by generation)\n")
    print("| scenario | method | seed | " + " | ".join(f"g{g}" for g in range(7)) + " | x2 budget end |")
    print("|---|---|---|" + "---|" * 8)
    for row, (scen, pre) in enumerate(SCENARIOS.items()):
        for ax, s in zip(axes[row], seeds):
            for m in LEARNED:
                r = by.get((pre + m, s))
                if r is None:
                    continue
                c = curve(r)
                ax.plot([x for x, _ in c], [y for _, y in c], "o-", color=colours[m], label=m,
                        markersize=3)
                x2 = bb.get((pre + m + " x2", s))
                c2 = curve(x2) if x2 else []
                if c2:
                    ax.plot([x for x, _ in c2], [y for _, y in c2], "s--", color=colours[m],
                            label=m + " x2", markersize=3, alpha=0.7)
                print(f"| {scen} | {m} | {s} | " + " | ".join(f"{y:.3f}" for _, y in c)
                      + f" | {c2[-1][1]:.3f} |" if c2 else
                      f"| {scen} | {m} | {s} | " + " | ".join(f"{y:.3f}" for _, y in c) + " | - |")
            hs = [(hv_fraction(by[(pre + h, s)]), h) for h in HEURISTICS if (pre + h, s) in by]
            if hs:
                best = max(hs)
                ax.axhline(best[0], color="black", ls=":", lw=1, label=f"best heuristic ({best[1]})")
            ax.set_title(f"{scen}, seed {s}")
            ax.set_xlabel("env steps (millions, training and evaluation)")
            if s == seeds[0]:
                ax.set_ylabel("HV fraction of the box")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "hv-vs-steps.svg")
    plt.close(fig)
    print()

    # Table 3: where the set policy's steps go (seed 1): each weight's tasks, steps, objectives.
    for scen, pre in SCENARIOS.items():
        r = by.get((pre + "EMO-PPO-SA set", seeds[0]))
        if r is None:
            continue
        print(f"## where the steps go: {scen}, seed {seeds[0]}, EMO-PPO-SA set\n")
        print("| w1 (delay) | tasks | steps | f1, f2 (kJ) after the warm-up | at the last generation | best f1 |")
        print("|---|---|---|---|---|---|")
        rows = defaultdict(list)
        for g in r.get("generations", []):
            for t in g.get("tasks", []):
                rows[round(t["weight"][0], 2)].append((g["generation"], t["steps"], t["objectives"]))
        for w in sorted(rows):
            ts = rows[w]
            first, last = ts[0][2], ts[-1][2]
            best = min(o[0] for _, _, o in ts)
            print(f"| {w:.2f} | {len(ts)} | {sum(st for _, st, _ in ts):,} | {first[0]:,.0f}, "
                  f"{first[1] / 1000:.1f} | {last[0]:,.0f}, {last[1] / 1000:.1f} | {best:,.0f} |")
        print()

    # Figure 2: the learned routes (bench trace CSVs) next to the tour's.
    if traces and traces.exists():
        files = sorted(p for p in traces.glob("*.csv") if not p.name.endswith(".gds.csv"))
        if files:
            fig, axes = plt.subplots(1, len(files) + 1, figsize=(3.6 * (len(files) + 1), 3.8),
                                     squeeze=False)
            axes = axes[0]
            tour = by.get(("tour", seeds[0]))
            panels = [(f.stem, f) for f in files]
            for ax, (name, f) in zip(axes, panels):
                path = [(float(r["x_m"]), float(r["y_m"])) for r in csv.DictReader(open(f))]
                gds_file = f.with_suffix(".gds.csv")
                gds = [(float(r["x_m"]), float(r["y_m"])) for r in csv.DictReader(open(gds_file))] \
                    if gds_file.exists() else []
                ax.plot([p[0] for p in path], [p[1] for p in path], "-", lw=0.8, color="tab:red")
                ax.plot(path[0][0], path[0][1], "k^")
                ax.scatter([g[0] for g in gds], [g[1] for g in gds], s=18, color="black", zorder=3)
                ax.set_title(name, fontsize=9)
                ax.set_aspect("equal")
            if tour is not None:
                ax = axes[-1]
                path = tour["trajectory"]
                ax.plot([p[0] for p in path], [p[1] for p in path], "-", lw=0.8, color="tab:gray")
                m = tour.get("map") or {}
                gds = m.get("gds") or m.get("gd_positions") or []
                if gds:
                    ax.scatter([g[0] for g in gds], [g[1] for g in gds], s=18, color="black", zorder=3)
                ax.set_title(f"tour (balanced member), seed {seeds[0]}", fontsize=9)
                ax.set_aspect("equal")
            fig.tight_layout()
            fig.savefig(OUT / "routes.svg")
            plt.close(fig)


if __name__ == "__main__":
    main()
