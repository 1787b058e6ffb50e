#!/usr/bin/env python3
"""Tables and figures of the study in docs/studies/fronts-fast-end.md.

Reads the runs.jsonl of a benchmarks/fronts.yaml run and of a benchmarks/fronts-budgets.yaml
run, prints the Markdown tables the study quotes and writes its SVG figures (matplotlib) under
docs/figures/fronts/.

    python3 scripts/fronts_study.py results/fronts/<stamp> results/fronts-budgets/<stamp>
"""
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("svg")
import matplotlib.pyplot as plt  # noqa: E402

matplotlib.rcParams["svg.hashsalt"] = "mecbench"  # stable ids: the committed SVGs diff cleanly
OUT = Path(__file__).resolve().parent.parent / "docs" / "figures" / "fronts"
BASES = ["EMO-PPO-SA", "EMO-PPO-SA prediction", "EMO-TDL-SA"]


def records(folder):
    out = []
    with open(Path(folder) / "runs.jsonl") as f:
        for line in f:
            line = line.strip()
            if line:
                r = json.loads(line)
                if r.get("status", "ok") in ("ok", "Ok", "done"):
                    out.append(r)
    return out


def cell_iters(r):
    """Training iterations per cell: per task (the record's) times N_p, plus the corner tasks'
    extra ones (from the generation records' steps)."""
    steps = sum(t["steps"] for g in r.get("generations", []) for t in g.get("tasks", []))
    return r["train_iterations"], steps


def tour_points(r):
    """The tour's members as {speed: (f1, f2)}."""
    pts = {}
    for m in r["front"]:
        lab = m.get("label") or ""
        mm = re.search(r"speed_mps\s*=\s*([\d.]+)", lab)
        if mm:
            pts[float(mm.group(1))] = m["objectives"]
    return pts


def hv_of(points, box):
    """The 2-D hypervolume of `points` (minimised) in the box [0, box], as a fraction of it (the
    2-D sweep of docs/algorithms.md)."""
    b1, b2 = box
    pts = sorted(p for p in points if p[0] < b1 and p[1] < b2)
    hv, prev2 = 0.0, b2
    for f1, f2 in pts:  # rising f1: each point adds the slab below the lowest f2 so far
        if f2 < prev2:
            hv += (b1 - f1) * (prev2 - f2)
            prev2 = f2
    return hv / (b1 * b2)


def hv_fraction(r):
    """The record's HV fraction of its feasible box; computed here for a record appended before
    its run ended, which lacks it."""
    if r.get("hv_fraction") is not None:
        return r["hv_fraction"]
    return hv_of(front_of(r), r["feasible_box"])


def front_of(r):
    return [m["objectives"] for m in r["front"]]


def main():
    fronts_dir, budgets_dir = sys.argv[1], sys.argv[2]
    OUT.mkdir(parents=True, exist_ok=True)
    fr = records(fronts_dir)
    br = records(budgets_dir) if Path(budgets_dir, "runs.jsonl").exists() else []
    by = {(r["method"], r["seed"]): r for r in fr + br}
    seeds = sorted({r["seed"] for r in fr})
    methods = [m for m in dict.fromkeys(r["method"] for r in fr)]

    # Table 1: per seed, HV fraction, cardinality, lowest f1 and energy there, for fronts.yaml.
    print("## fronts.yaml: HV fraction / cardinality / lowest f1 (task-s) at f2 (kJ)\n")
    print("| method | " + " | ".join(f"seed {s}" for s in seeds) + " |")
    print("|---|" + "---|" * len(seeds))
    for m in methods:
        cells = []
        for s in seeds:
            r = by.get((m, s))
            if r is None:
                cells.append("not run")
                continue
            f = front_of(r)
            lo = min(f, key=lambda p: p[0])
            cells.append(
                f"{hv_fraction(r):.3f} / {r.get('cardinality', len(f))} / "
                f"{lo[0]:,.0f} at {lo[1] / 1000:.1f}"
            )
        print(f"| {m} | " + " | ".join(cells) + " |")
    print()
    tour15 = {}
    for s in seeds:
        t = by.get(("greedy-tour", s))
        if t:
            tour15[s] = tour_points(t).get(15.0)
    print("15 m/s tour (f1 task-s, f2 kJ): " + ", ".join(
        f"seed {s}: {p[0]:,.0f} at {p[1] / 1000:.1f}" for s, p in tour15.items() if p))
    print()
    # Acceptance per seed.
    print("| seed | best learned (HV fraction) | tour | best >= tour | learned reaching f1 < 15 m/s tour's | TDL, PPO > circle & spiral |")
    print("|---|---|---|---|---|---|")
    for s in seeds:
        learned = [m for m in methods if not m.startswith("greedy") and (m, s) in by]
        if not learned or ("greedy-tour", s) not in by:
            continue
        best = max(learned, key=lambda m: hv_fraction(by[(m, s)]))
        tour = hv_fraction(by[("greedy-tour", s)])
        t15 = tour15.get(s)
        reach = [m for m in learned if t15 and min(p[0] for p in front_of(by[(m, s)])) < t15[0]]
        heur = max(hv_fraction(by[(g, s)]) for g in ("greedy-circle", "greedy-spiral") if (g, s) in by)
        above = all(hv_fraction(by[(m, s)]) > heur for m in ("EMO-PPO-SA", "EMO-TDL-SA") if (m, s) in by)
        print(f"| {s} | {best} ({hv_fraction(by[(best, s)]):.3f}) | {tour:.3f} | "
              f"{'yes' if hv_fraction(by[(best, s)]) >= tour else 'no'} | "
              f"{', '.join(reach) if reach else 'none'} | {'yes' if above else 'no'} |")
    print()

    # Figure 1: HV fraction against iterations per cell.
    fig, axes = plt.subplots(1, len(seeds), figsize=(4.2 * len(seeds), 3.6), sharey=True)
    axes = axes if len(seeds) > 1 else [axes]
    colours = {"EMO-PPO-SA": "tab:blue", "EMO-PPO-SA prediction": "tab:orange", "EMO-TDL-SA": "tab:green"}
    print("## HV fraction against iterations per cell (seeds " + ", ".join(map(str, seeds)) + ")\n")
    rows = defaultdict(dict)
    for ax, s in zip(axes, seeds):
        for base in BASES:
            pts = []
            for (m, seed), r in by.items():
                if seed != s:
                    continue
                mm = re.fullmatch(re.escape(base) + r"(?: b(\d+))?", m)
                if mm:
                    n = int(mm.group(1)) if mm.group(1) else 500
                    pts.append((n, hv_fraction(r)))
                    rows[(base, n)][s] = hv_fraction(r)
            pts.sort()
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", color=colours[base], label=base)
        for g, style in (("greedy-tour", "k--"), ("greedy-circle", "k:"), ("greedy-spiral", "k-.")):
            if (g, s) in by:
                ax.axhline(hv_fraction(by[(g, s)]), ls=style[1:], color="k", lw=1,
                           label=g.replace("greedy-", "greedy ") + (" 8-30 m/s" if g == "greedy-tour" else ""))
        ax.set_xscale("log")
        ax.set_xticks([50, 100, 200, 500])
        ax.set_xticklabels(["50", "100", "200", "500"])
        ax.set_xlabel("iterations per cell (x 2,048 steps)")
        ax.set_title(f"seed {s}")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("HV fraction of the feasible box")
    axes[-1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(OUT / "hv-vs-budget.svg")
    plt.close(fig)
    print("| method | iterations per cell | " + " | ".join(f"seed {s}" for s in seeds) + " |")
    print("|---|---|" + "---|" * len(seeds))
    for (base, n) in sorted(rows, key=lambda k: (BASES.index(k[0]), k[1])):
        print(f"| {base} | {n} | " + " | ".join(
            f"{rows[(base, n)][s]:.3f}" if s in rows[(base, n)] else "-" for s in seeds) + " |")
    print()
    # Levers at the same budget.
    for m in sorted({m for (m, _) in by}):
        if "delay" in m or "extreme" in m:
            print(f"lever {m}: " + ", ".join(
                f"seed {s}: HV {hv_fraction(by[(m, s)]):.3f}, lowest f1 "
                f"{min(p[0] for p in front_of(by[(m, s)])):,.0f}, steps "
                f"{sum(t['steps'] for g in by[(m, s)]['generations'] for t in g['tasks']):,}"
                for s in seeds if (m, s) in by))
    print()

    # Figure 2: where the steps go, per seed, for the framework methods of fronts.yaml.
    learned = [m for m in methods if not m.startswith("greedy")]
    learned += [m for m in dict.fromkeys(r["method"] for r in br) if m.endswith(" b100")]
    for s in seeds:
        ms = [m for m in learned if (m, s) in by]
        if not ms:
            continue
        fig, axes = plt.subplots(2, len(ms), figsize=(3.6 * len(ms), 6.4), squeeze=False)
        for j, m in enumerate(ms):
            r = by[(m, s)]
            ax, bx = axes[0][j], axes[1][j]
            if ("greedy-tour", s) in by:
                tp = sorted(tour_points(by[("greedy-tour", s)]).items())
                ax.plot([p[1][0] / 1000 for p in tp], [p[1][1] / 1000 for p in tp], "k^--", ms=4, lw=0.8, label="tour 8-30 m/s")
            f = sorted(front_of(r))
            ax.plot([p[0] / 1000 for p in f], [p[1] / 1000 for p in f], "s", mfc="none", color="tab:red", ms=6, label="final front")
            per_w = defaultdict(lambda: [0, []])
            for g in r["generations"]:
                for t in g.get("tasks", []):
                    w1 = t["weight"][0]
                    sc = ax.scatter(t["objectives"][0] / 1000, t["objectives"][1] / 1000, c=[w1], cmap="viridis",
                                    vmin=0, vmax=1, s=10 + 40 * g["generation"] / max(1, len(r["generations"]) - 1))
                    bx.scatter(g["generation"], t["objectives"][0] / 1000, c=[w1], cmap="viridis", vmin=0, vmax=1,
                               s=8 + 60 * t["steps"] / 400_000)
                    key = round(w1, 2)
                    per_w[key][0] += t["steps"]
                    per_w[key][1].append((g["generation"], t["objectives"]))
            ax.set_title(f"{m}\nseed {s}", fontsize=9)
            ax.set_xlabel("f1 delay (k task-s)")
            ax.set_ylabel("f2 energy (kJ)")
            bx.set_xlabel("generation (0 = warm-up)")
            bx.set_ylabel("task's f1 (k task-s); size ~ steps")
            ax.grid(alpha=0.3)
            bx.grid(alpha=0.3)
            if j == 0:
                ax.legend(fontsize=7)
            print(f"### steps by weight: {m}, seed {s}\n")
            print("| w1 (delay) | tasks | steps | f1, f2 (kJ) at first | at last | best f1 |")
            print("|---|---|---|---|---|---|")
            for key in sorted(per_w):
                st, hist = per_w[key]
                hist.sort(key=lambda h: h[0])
                best = min(h[1][0] for h in hist)
                a, b = hist[0][1], hist[-1][1]
                print(f"| {key:.2f} | {len(hist)} | {st:,} | {a[0]:,.0f}, {a[1] / 1000:.1f} (g{hist[0][0]}) | "
                      f"{b[0]:,.0f}, {b[1] / 1000:.1f} (g{hist[-1][0]}) | {best:,.0f} |")
            print()
        fig.colorbar(sc, ax=axes[0].tolist(), label="task's w1 (delay weight)", shrink=0.8)
        fig.savefig(OUT / f"tasks-seed{s}.svg")
        plt.close(fig)


if __name__ == "__main__":
    main()
