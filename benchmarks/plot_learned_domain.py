"""The learned-feature comparison's figure and table from a finished
``drake-vs campaign diagrams/campaign_learned_domain.yaml --out DIR`` (and, given, the
robustness campaign's DIR): each scheme's final pose error from each of the 20 starts (log
scale; filled: converged), and a Markdown table per scheme (converged, median and spread
of the final errors over all 20 starts).

    .venv/bin/python benchmarks/plot_learned_domain.py DOMAIN_DIR [ROBUSTNESS_DIR] [--png docs/images/learned_domain.png]
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def _rows(df, label_key):
    out = []
    for label, g in df.groupby(label_key, sort=False):
        conv = g["status"] == "converged"
        e, r = 1e3 * g["final_position_error"].to_numpy(), g["final_rotation_error_deg"].to_numpy()
        out.append((label, g, conv, e, r))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("domain")
    ap.add_argument("robustness", nargs="?")
    ap.add_argument("--png", default=None)
    a = ap.parse_args(argv)
    import pandas as pd
    df = pd.read_parquet(f"{a.domain}/results.parquet").sort_values("run")
    rows = _rows(df, "param:servo")
    print("| scheme | converged (of 20) | final position error, median (mm) | quartiles (mm) | final rotation error, median (deg) | statuses |")
    print("|---|---|---|---|---|---|")
    for label, g, conv, e, r in rows:
        q1, q3 = np.percentile(e, [25, 75])
        statuses = ", ".join(f"{k} {v}" for k, v in g["status"].value_counts().items())
        print(f"| {label} | {int(conv.sum())} | {np.median(e):.3g} | {q1:.3g} .. {q3:.3g} | {np.median(r):.3g} | {statuses} |")
    starts = df["param:initial"].unique().tolist()
    status = {label: dict(zip(g["param:initial"], g["status"])) for label, g, *_ in rows}
    names = list(status)
    print()
    for x in names:
        for y in names:
            if x != y:
                only = [s for s in starts if status[x][s] == "converged" and status[y][s] != "converged"]
                if only:
                    print(f"- {x} converges and {y} does not from {len(only)} starts: {', '.join(only)}")
    if a.robustness:
        r = pd.read_parquet(f"{a.robustness}/results.parquet").sort_values("run")
        print()
        print("| scheme | " + " | ".join(r["param:target.texture"].unique()) + " |")
        print("|---|" + "---|" * r["param:target.texture"].nunique())
        for label, g in r.groupby("param:servo", sort=False):
            cells = [f"{1e3 * e:.3g} mm, {d:.3g}°, {s}" for e, d, s in
                     zip(g["final_position_error"], g["final_rotation_error_deg"], g["status"])]
            print(f"| {label} | " + " | ".join(cells) + " |")
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 3.8))
        index = {s: i for i, s in enumerate(starts)}
        for j, (label, g, conv, e, _) in enumerate(rows):
            x = np.array([index[s] for s in g["param:initial"]]) + (j - (len(rows) - 1) / 2) * 0.14
            line = ax.semilogy(x[conv.to_numpy()], np.maximum(e[conv.to_numpy()], 1e-3), "o", ms=5, label=f"{label} ({int(conv.sum())}/20)")[0]
            ax.semilogy(x[~conv.to_numpy()], np.maximum(e[~conv.to_numpy()], 1e-3), "o", ms=5, mfc="none", color=line.get_color())
        ax.axhline(2.0, color="k", lw=0.8, ls="--")
        ax.set_xticks(range(len(starts)), [str(i) for i in range(len(starts))])
        ax.set_xlabel("start (campaign_learned_domain.yaml; filled: converged, hollow: not)")
        ax.set_ylabel("final position error (mm)")
        ax.legend(fontsize=7, ncol=3, loc="upper center")
        ax.grid(alpha=0.3, which="both")
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)
        print(f"\nwrote {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
