"""The report of ``pusupu sensitivity``: ``report.md`` written from the study's numbers
(:func:`write_report`: the paragraphs, the tables, the figures) and the counts it is
written from (:func:`summary_counts`); the study itself is :mod:`pusupu_experiments.sensitivity`."""

from __future__ import annotations

from pathlib import Path

from pusupu_common.runs import write_text

from pusupu_experiments import compare

SCENARIO = compare.SCENARIO
NOISE_STD_N = compare.DEFAULT_NOISE_STD_N


def point_key(point) -> str:
    scale, delay, bw = point
    return f"friction{scale:g}-delay{delay}-bw{bw:g}"


def summary_counts(table_cells: dict, metric: str = "mean_branches") -> dict:
    """How many points the new controller wins significantly, loses significantly, or
    neither (keys of the points in each)."""
    out = {"new_significant": [], "base_significant": [], "not_significant": [], "not_compared": []}
    for key, c in table_cells.items():
        if "not_compared" in c:
            out["not_compared"].append(key)
        elif not c[metric]["significant"]:
            out["not_significant"].append(key)
        elif c[metric]["winner"] == "new":
            out["new_significant"].append(key)
        else:
            out["base_significant"].append(key)
    return out


# -- text ----------------------------------------------------------------------------------
def _pct(x: float) -> str:
    return f"{x * 100:+.1f} %"


def _where(keys: list[str], points_by_key: dict) -> str:
    """Grid points in words, grouped by friction scale."""
    if not keys:
        return "nowhere"
    parts = []
    for scale in sorted({points_by_key[k][0] for k in keys}):
        sub = [points_by_key[k] for k in keys if points_by_key[k][0] == scale]
        cells = ", ".join(f"delay {d}/{'ideal' if b == 0 else f'{b:g} Hz'}" for _, d, b in sub)
        parts.append(f"friction x{scale:g} ({cells})")
    return "; ".join(parts)


def table_paragraph(table: str, cells: dict, label: str) -> str:
    """The paragraph of one table, from its numbers only."""
    _, pos, base, new = next(t for t in compare.TABLES if t[0] == table)
    points_by_key = {k: tuple(c["point"]) for k, c in cells.items()}
    counts = summary_counts(cells)
    n = len(cells)
    compared = [c for c in cells.values() if "not_compared" not in c]
    title = "Table III" if table == "table_iii" else "Table IV"
    text = (f"**{title} ({pos} positions, {base} vs {new}, {label} gains).** The paper's ranking ({new} better "
            f"than {base}) holds, with a 95 % CI on the difference of the mean branch error that excludes 0, "
            f"at {len(counts['new_significant'])} of {n} grid points: {_where(counts['new_significant'], points_by_key)}. "
            f"{base} is significantly better at {len(counts['base_significant'])}: "
            f"{_where(counts['base_significant'], points_by_key)}. Not significant at "
            f"{len(counts['not_significant'])}: {_where(counts['not_significant'], points_by_key)}.")
    if counts["not_compared"]:
        text += (f" Not compared (a run faulted) at {len(counts['not_compared'])}: "
                 f"{_where(counts['not_compared'], points_by_key)}.")
    if compared:
        rel = [c["mean_branches"]["relative_improvement"] for c in compared]
        best = max(compared, key=lambda c: c["mean_branches"]["relative_improvement"])
        worst = min(compared, key=lambda c: c["mean_branches"]["relative_improvement"])
        text += (f" The relative improvement of {new} ranges from {_pct(min(rel))} "
                 f"({_where([point_key(worst['point'])], points_by_key)}) to {_pct(max(rel))} "
                 f"({_where([point_key(best['point'])], points_by_key)}).")
        b6 = summary_counts(cells, "branch6")
        text += (f" On branch 6 alone, {new} wins significantly at {len(b6['new_significant'])} points and "
                 f"loses significantly at {len(b6['base_significant'])}.")
    return text


def comparison_row(key: str, c: dict) -> str:
    if "not_compared" in c:
        return f"| {key} | not compared: {'; '.join(c['not_compared'])} | | | | | |"
    m, b6 = c["mean_branches"], c["branch6"]
    d = m["difference_N"]
    lo, hi = m["relative_improvement_ci"]
    p = "-" if d["p"] is None else f"{d['p']:.3g}"
    return (f"| {key} | {m['base_N']:.2f} | {m['new_N']:.2f} | {d['mean']:+.2f} [{d['ci_low']:+.2f}, "
            f"{d['ci_high']:+.2f}] | {_pct(m['relative_improvement'])} [{_pct(lo)}, {_pct(hi)}] | "
            f"{c[m['winner']] if m['winner'] != 'tie' else 'tie'}{' *' if m['significant'] else ''} (p {p}) | "
            f"{b6['base_N']:.2f} -> {b6['new_N']:.2f} ({_pct(b6['relative_improvement'])}"
            f"{' *' if b6['significant'] else ''}) |")


def write_report(run_dir: Path, result: dict) -> Path:
    lines = ["# Sensitivity of the force-controller ranking to the plant", "",
             f"Command: `{result['command']}`", "",
             f"Scenario `{SCENARIO}` (the Dou circle), {result['duration_s']:.3f} s simulated per run"
             + (" (**--quick slice: a smoke test, not a result**)" if result["quick"] else "")
             + f", load-cell noise {NOISE_STD_N:g} N (1 sigma), seeds 1..{result['seeds']} (paired between the "
             f"two controllers of a comparison). Grid: friction scale {result['grid']['friction_scales']} x the "
             f"shipped friction, link delay {result['grid']['delays']} control periods, load-cell bandwidth "
             f"{result['grid']['bandwidths_hz']} Hz (0: ideal cell). {len(result['runs'])} runs, wall time "
             f"{result['grid_wall_time_s']:.0f} s with {result['jobs']} job(s).", "",
             "Metric: the mean over branches 1-6 of E_i = mean |F_i - F_ref,i| [N]; difference = E_new - E_base "
             "per seed, its mean with a 95 % CI (Student t) and the paired t-test's p; relative improvement = "
             "-mean difference / mean E_base (> 0: the new controller is better), its CI the difference's CI "
             "over mean E_base; `*`: the CI excludes 0. Branch 6 (force-controlled) alone in the last column.", "",
             "## Findings", ""]
    for table, *_ in compare.TABLES:
        lines += [table_paragraph(table, result["tables"][table], "shipped"), ""]
    if result.get("retune"):
        lines += [retune_paragraph(result["retune"]), ""]
    for table, pos, base, new in compare.TABLES:
        title = "Table III" if table == "table_iii" else "Table IV"
        lines += [f"## {title}: {pos} positions, {base} (base) vs {new} (new), shipped gains", "",
                  f"![heat map]({result['figures'][table]})", "",
                  "| point | E base [N] | E new [N] | difference [N] (95 % CI) | relative improvement (CI) "
                  "| winner (p) | branch 6: E base -> new |", "|---|---:|---:|---:|---:|---|---|"]
        lines += [comparison_row(k, c) for k, c in result["tables"][table].items()]
        lines.append("")
    if result.get("retune"):
        rt = result["retune"]
        lines += ["## Re-tuned gains", "",
                  f"Re-tuned with `pusupu_experiments.tuning.tune` on `tuning_waypoints` with each plant's sections, "
                  f"budget {rt['budget']} candidates per controller ({rt['n_explore']} Sobol points; the shipped "
                  f"gains came from budget {rt['procedure_budget']}), wall time {rt['wall_time_s']:.0f} s.", ""]
        for table, pos, base, new in compare.TABLES:
            lines += [f"### {table}: {base} vs {new}, re-tuned at each plant", "",
                      "| point | E base [N] | E new [N] | difference [N] (95 % CI) | relative improvement (CI) "
                      "| winner (p) | branch 6: E base -> new |", "|---|---:|---:|---:|---:|---|---|"]
            lines += [comparison_row(k, c) for k, c in rt["tables"][table].items()]
            lines.append("")
        lines += ["Tuning objective J [N] on each plant's tuning tour: the search's start point, its best, "
                  "and the shipped gains (budget 200 on the shipped plant) for comparison.", "",
                  "| point | controller | J start -> best [N] | J shipped gains [N] | gains |", "|---|---|---|---|---|"]
        for key, per in rt["tunings"].items():
            for force, t in per.items():
                g = ", ".join(f"{k} {v:.4g}" for k, v in t["best_gains"].items())
                lines.append(f"| {key} | {force} | {t['start']['J_N']:.2f} -> {t['best']['J_N']:.2f} | "
                             f"{t['shipped']['J_N']:.2f} | {g} |")
        lines.append("")
    return write_text(Path(run_dir) / "report.md", "\n".join(lines) + "\n")


def retune_paragraph(rt: dict) -> str:
    """Whether the ranking changes with re-tuned gains, from the numbers."""
    tunings = [t for per in rt["tunings"].values() for t in per.values()]
    better = sum(1 for t in tunings if t["best"]["J_N"] < t["shipped"]["J_N"])
    parts = [f"**Re-tuned gains** (budget {rt['budget']} per controller at {len(rt['points'])} plants). "
             f"The re-tuning found a lower tuning cost J than the shipped gains have on the same plant in "
             f"{better} of {len(tunings)} tunings" + (" (where it did not, the comparison with re-tuned gains "
                                                       "compares worse gains, not better-tuned ones)"
                                                       if better < len(tunings) else "") + "."]
    for table, pos, base, new in compare.TABLES:
        changed, same, faulted = [], [], []
        for key, c in rt["tables"][table].items():
            s = rt["shipped_tables"][table][key]
            if "not_compared" in c or "not_compared" in s:
                faulted.append(key)
                continue
            before = (s["mean_branches"]["winner"], s["mean_branches"]["significant"])
            after = (c["mean_branches"]["winner"], c["mean_branches"]["significant"])
            (same if before == after else changed).append(
                f"{key}: {_pct(s['mean_branches']['relative_improvement'])}"
                f"{'*' if before[1] else ''} -> {_pct(c['mean_branches']['relative_improvement'])}"
                f"{'*' if after[1] else ''}")
        parts.append(f"{table} ({new} vs {base}): the winner and its significance change at {len(changed)} of "
                     f"{len(changed) + len(same)} plants" + (f" ({'; '.join(changed)})" if changed else "")
                     + (f"; unchanged at {'; '.join(same)}" if same else "")
                     + (f"; not compared (a run faulted) at {', '.join(faulted)}" if faulted else "") + ".")
    return " ".join(parts)
