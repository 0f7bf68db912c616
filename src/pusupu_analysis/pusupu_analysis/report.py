"""``pusupu report RUN_DIR [RUN_DIR ...]``: one self-contained HTML file of one or more runs.

The file has, per run, the tables of its ``summary.json`` (every key; the per-branch
numbers side by side), the comparison with the papers' numbers (the summary's ``paper``
section, and Dou's example when the run has it) and interactive plots (zoom, pan, hover,
legend toggles) of the following errors of axes 1-5, the branch forces with their
setpoints (dashed) and the branch force errors; with several runs, first a table and
bar charts that compare them. Signals come from :func:`pusupu_analysis.run_signals.load_signals`
only, so graph and in-process runs look the same.

Plots: plotly.js, embedded once in the file (no CDN: it opens offline). Its wheel ships
plotly.js (MIT licence, 4.8 MB minified); a hand-written SVG plotter would be ~100 times
smaller but would need its own zoom, hover and legend code and its own tests, while
plotly.js gives them tested and is what users know. To keep the file responsive, each
trace is reduced to at most ``--max-points`` points by a min/max envelope per bucket
(:func:`envelope`), which keeps every peak.

The page records any script error (``window.onerror``, rejected promises,
``console.error``) in ``<pre id="report-errors">`` and sets ``data-plots-rendered`` on
``<body>`` once every plot is drawn (its ``Plotly.newPlot`` promise resolved, seen
through plotly.py's ``post_script``), so a headless browser can check both.
"""

from __future__ import annotations

import html
import json
import math
import re
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
from plotly.offline import get_plotlyjs

from pusupu_common.runs import check_writable_folder, new_file, new_run_dir, write_atomic, write_free_name
from pusupu_common.validation import InputError, integer

from pusupu_analysis.metrics import envelope  # noqa: F401 - also report.envelope, where the plots use it
from pusupu_analysis.run_signals import load_signals, load_summary

DEFAULT_MAX_POINTS = 2000
COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"]
# big or nested keys shown in their own folded block instead of the key table
FOLDED = ("parameters_at_start", "parameter_changes", "parameter_changes_without_effect", "paper", "dou_example", "topics",
          "max_abs_diff_vs_inprocess", "cpu_s_during_run", "cpu_us_per_step")


# --------------------------------------------------------------------------- data

def _fmt(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        if len(v) > 12:
            return "[" + ", ".join(_fmt(x) for x in v[:12]) + f", ... ({len(v)} values)]"
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return json.dumps(v)
    return str(v)


def flatten(summary: dict, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted key, formatted value) of every scalar or list in the summary."""
    rows = []
    for k, v in summary.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            rows += flatten(v, key + ".")
        else:
            rows.append((key, _fmt(v)))
    return rows


def _number(v) -> bool:
    """A JSON number the tables can format (an int beyond a float's range cannot)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    return isinstance(v, float) or abs(v) <= 1e308


def check_summary(summary: dict, where: str) -> dict:
    """The keys the report reads as numbers, names or tables, of the shapes pusupu's jobs
    write them (null or absent: not shown); any other key is shown as it is. A key of
    another shape is an InputError naming ``where`` (the file), the key and the value."""
    def refuse(key, value, allowed):
        raise InputError(f"key {key!r}", value, allowed, where)

    def mapping(key, v) -> dict:
        if v is not None and not isinstance(v, dict):
            refuse(key, v, "an object (or null)")
        return v or {}

    def numbers(key, v, n=None, nulls=True):
        if v is not None and not (isinstance(v, list) and all(_number(x) or (nulls and x is None) for x in v)
                                  and (n is None or len(v) == n) and (nulls or v)):
            refuse(key, v, ("a list of " + (f"{n} " if n else "") + "numbers" + (" or nulls" if nulls else ""))
                   + " (or null)")

    def number_map(key, v):
        if any(not _number(x) for x in mapping(key, v).values()):
            refuse(key, v, "an object of numbers (or null)")

    for key in ("scenario", "kind", "engine", "position_controller", "force_controller"):
        if summary.get(key) is not None and not isinstance(summary[key], str):
            refuse(key, summary[key], "a name (a string, or null)")
    errors = mapping("position_error_mm", summary.get("position_error_mm"))
    for sub in ("min", "max", "rms") if errors else ():
        if sub not in errors:
            refuse(f"position_error_mm.{sub}", "missing", "min, max and rms per axis, as the jobs write them")
        numbers(f"position_error_mm.{sub}", errors[sub], nulls=False)
    numbers("branch_force_error_N.mean_abs", mapping("branch_force_error_N", summary.get("branch_force_error_N"))
            .get("mean_abs"), 6)
    peaks = summary.get("peak_branch_force_N")
    number_map("peak_branch_force_N", peaks) if isinstance(peaks, dict) else numbers("peak_branch_force_N", peaks)
    numbers("peak_branch_force_reference_N", summary.get("peak_branch_force_reference_N"))
    if summary.get("max_peak_branch_force_N") is not None and not _number(summary["max_peak_branch_force_N"]):
        refuse("max_peak_branch_force_N", summary["max_peak_branch_force_N"], "a number (or null)")
    paper = mapping("paper", summary.get("paper"))
    for part in ("position_error_mm", "peak_branch_force_N"):
        section = mapping(f"paper.{part}", paper.get(part))
        for k, v in section.items():
            ok = isinstance(v, str) if k == "source" else (
                _number(v) or v is None if part == "peak_branch_force_N"
                else isinstance(v, list) and len(v) == 2 and all(map(_number, v)))
            if not ok:
                refuse(f"paper.{part}.{k}", v, "a string" if k == "source" else
                       "a number (or null)" if part == "peak_branch_force_N" else "[low, high] (two numbers)")
    dou = mapping("dou_example", summary.get("dou_example"))
    for prefix, d in (("", summary), ("dou_example.", dou)):
        if prefix or summary.get("kind") == "dou_example":
            if prefix:
                number_map("dou_example.peak_branch_force_N", d.get("peak_branch_force_N"))
            for kind, vals in mapping(f"{prefix}paper_peak_branch_force_N",
                                      d.get("paper_peak_branch_force_N")).items():
                number_map(f"{prefix}paper_peak_branch_force_N.{kind}", vals)
    for method, v in mapping("per_branch_peak_N", summary.get("per_branch_peak_N")).items():
        numbers(f"per_branch_peak_N.{method}", v, nulls=False)
    return summary


def paper_rows(summary: dict) -> list[tuple[str, str, str, str]]:
    """(quantity, this run, paper, source) for the numbers the papers publish."""
    paper = summary.get("paper") or {}
    rows = []
    pe, pc = summary.get("position_error_mm"), summary.get("position_controller")
    ref = (paper.get("position_error_mm") or {})
    if pe and pc in ref:
        lo, hi = ref[pc]
        rows.append((f"following error, axes 1-5, {pc} [mm]", f"{min(pe['min']):.3f} .. {max(pe['max']):.3f}",
                     f"{lo} .. {hi}", ref.get("source", "")))
    pk = paper.get("peak_branch_force_N") or {}
    peak = summary.get("max_peak_branch_force_N")
    if pk and peak is not None:
        red = summary.get("redundant", True)
        key, rig = ("redundant_wls", "rig_redundant") if red else ("non_redundant", "rig_non_redundant")
        rows.append((f"peak branch force, {'redundant (WLS)' if red else 'non-redundant'} [N]", f"{peak:.1f}",
                     f"{pk.get(key)} (numerical), {pk.get(rig)} (rig)", pk.get("source", "")))
    # Dou's example: its own run folder (pusupu dou) or the section a pusupu run adds
    dou = summary if summary.get("kind") == "dou_example" else (summary.get("dou_example") or {})
    theirs = dou.get("paper_peak_branch_force_N") or {}
    peaks = dou.get("peak_branch_force_N")
    for method, v in (peaks.items() if isinstance(peaks, dict) else []):
        ref = ", ".join(f"{vals[method]:g} ({kind})" for kind, vals in theirs.items()
                        if isinstance(vals, dict) and method in vals)
        rows.append((f"Dou's example, peak |F_qi|, {method} [N]", f"{v:.1f}", ref or "(none published)",
                     "Dou et al. 2014"))
    return rows


def branch_rows(summary: dict) -> list[list[str]]:
    """Per branch: following error min/max/RMS [mm] (axes 1-5), E [N], peak, setpoint peak."""
    def lst(v):
        return v if isinstance(v, list) else []      # e.g. pusupu dou: peaks by method, a dict
    pe = summary.get("position_error_mm") if isinstance(summary.get("position_error_mm"), dict) else {}
    pe = {k: lst(pe.get(k)) for k in ("min", "max", "rms")}
    fe = lst((summary.get("branch_force_error_N") or {}).get("mean_abs"))
    pk = lst(summary.get("peak_branch_force_N"))
    pr = lst(summary.get("peak_branch_force_reference_N"))
    n = max(len(fe), len(pk), len(pe.get("min", [])))
    rows = []
    for i in range(n):
        def col(lst, fmt):
            return fmt.format(lst[i]) if i < len(lst) and lst[i] is not None else ""
        rows.append([str(i + 1), col(pe.get("min", []), "{:.3f}"), col(pe.get("max", []), "{:.3f}"),
                     col(pe.get("rms", []), "{:.3f}"), col(fe, "{:.2f}"), col(pk, "{:.1f}"), col(pr, "{:.1f}")])
    return rows


# --------------------------------------------------------------------------- figures

def _line(x, y, name, color, dash=None, group=None, show=True, max_points=DEFAULT_MAX_POINTS):
    x, y = envelope(x, y, max_points)
    return go.Scatter(x=x, y=y, mode="lines", name=name, legendgroup=group, showlegend=show,
                      line=dict(color=color, width=1.2, dash=dash))


def _layout(title, ytitle, height=380):
    return dict(title=dict(text=title, font=dict(size=15)), height=height, margin=dict(l=60, r=20, t=50, b=45),
                xaxis=dict(title="time [s]"), yaxis=dict(title=ytitle), legend=dict(orientation="h", y=-0.18),
                template="plotly_white", hovermode="x unified")


def run_figures(sig: dict, label: str, max_points: int) -> list:
    """Following errors, branch forces with setpoints, branch force errors (what the
    signals allow)."""
    t = sig.get("t_s")
    figs = []
    if t is None:
        return figs
    if "position_error_m" in sig:
        e = sig["position_error_m"] * 1e3
        figs.append(go.Figure([_line(t, e[:, i], f"axis {i + 1}", COLORS[i % 8], max_points=max_points)
                               for i in range(e.shape[1])],
                              _layout(f"Following errors, axes 1-{e.shape[1]} ({label})", "reference - encoder [mm]")))
    if "branch_force_N" in sig:
        f = sig["branch_force_N"]
        ref = sig.get("branch_force_reference_N")
        traces = []
        for i in range(f.shape[1]):
            traces.append(_line(t, f[:, i], f"F{i + 1}", COLORS[i % 8], group=f"F{i + 1}", max_points=max_points))
            if ref is not None:
                traces.append(_line(t, ref[:, i], f"F{i + 1} setpoint", COLORS[i % 8], dash="dash",
                                    group=f"F{i + 1}", show=False, max_points=max_points))
        figs.append(go.Figure(traces, _layout(f"Branch forces ({label})" + (", setpoints dashed" if ref is not None
                                                                          else ""), "branch force [N]", 420)))
        if ref is not None:
            d = f - ref
            figs.append(go.Figure([_line(t, d[:, i], f"F{i + 1} - setpoint", COLORS[i % 8], max_points=max_points)
                                   for i in range(d.shape[1])],
                                  _layout(f"Branch force errors ({label})", "F - F_ref [N]")))
    return figs


def comparison_figures(runs: list[dict]) -> list:
    figs = []
    series = [("position_error_mm", "rms", "Following error RMS per axis", "RMS [mm]", "axis"),
              ("branch_force_error_N", "mean_abs", "Branch force error E = mean |F - F_ref| per branch", "E [N]",
               "branch")]
    for key, sub, title, ytitle, what in series:
        bars = []
        for k, r in enumerate(runs):
            vals = (r["summary"].get(key) or {}).get(sub)
            if vals:
                bars.append(go.Bar(x=[f"{what} {i + 1}" for i in range(len(vals))], y=vals, name=r["label"],
                                   marker_color=COLORS[k % 8]))
        if bars:
            figs.append(go.Figure(bars, dict(_layout(title, ytitle), barmode="group",
                                             hovermode="closest", xaxis=dict(title=""))))
    return figs


# --------------------------------------------------------------------------- HTML

#: JavaScript for the head of a report page: collects uncaught errors, unhandled rejections
#: and ``console.error`` calls into ``window.__reportErrors`` and shows them in the page's
#: ``#report-errors`` element, where test/test_report_browser.py reads them.
ERROR_CAPTURE_SCRIPT = """
window.__reportErrors = [];
(function () {
  function note(msg) {
    window.__reportErrors.push(String(msg));
    var el = document.getElementById('report-errors');
    if (el) { el.textContent = window.__reportErrors.join('\\n'); el.hidden = false; }
  }
  window.addEventListener('error', function (e) { note('error: ' + (e.message || e)); });
  window.addEventListener('unhandledrejection', function (e) { note('unhandled rejection: ' + e.reason); });
  var orig = console.error;
  console.error = function () { note('console.error: ' + Array.prototype.join.call(arguments, ' '));
                                return orig.apply(console, arguments); };
  window.__noteReportError = note;
})();
"""

#: run by plotly.py's ``to_html(post_script=...)`` once ``Plotly.newPlot``'s promise has
#: resolved (the plot is drawn): marks the div and tells the tail script
_DRAWN_SCRIPT = ("document.getElementById('{plot_id}').setAttribute('data-plot-drawn', '1');"
                 "document.dispatchEvent(new CustomEvent('pusupu-plot-drawn'));")

_TAIL_SCRIPT = """
(function () {
  var divs = Array.prototype.slice.call(document.querySelectorAll('.plotly-graph-div'));
  var finished = false;
  function drawn() {
    return divs.filter(function (d) { return d.getAttribute('data-plot-drawn') === '1'; }).length;
  }
  function done() {
    if (finished) { return; }
    finished = true;
    document.body.setAttribute('data-plots-rendered', String(drawn()));
    document.body.setAttribute('data-plots-expected', String(divs.length));
  }
  if (!window.Plotly) { window.__noteReportError('plotly.js did not load'); done(); return; }
  // newPlot draws asynchronously; a plot whose promise never resolves is not counted
  function check() { if (drawn() === divs.length) { done(); } }
  document.addEventListener('pusupu-plot-drawn', check);
  check();
  setTimeout(done, 3000);
})();
"""

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 24px auto; max-width: 1200px;
       color: #222; padding: 0 16px; }
h1 { font-size: 22px; } h2 { font-size: 19px; border-bottom: 1px solid #ccc; padding-bottom: 4px; margin-top: 36px; }
h3 { font-size: 16px; margin-top: 22px; }
table { border-collapse: collapse; margin: 8px 0 16px; font-size: 13px; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.key { font-family: ui-monospace, Menlo, monospace; white-space: nowrap; }
details { margin: 6px 0; } summary { cursor: pointer; color: #335; }
pre#report-errors { background: #fee; color: #900; padding: 8px; }
.note { color: #555; font-size: 13px; }
.warning { background: #fff3cd; border: 1px solid #d4a000; padding: 6px 10px; }
.plot { border: 1px solid #eee; margin: 10px 0; }
"""


_NUMERIC = re.compile(r"^[-+0-9.eE\[\], ()]*[0-9]|^(inf|null|true|false)$")


def parameter_change_notes(summary: dict) -> list[str]:
    """The warnings (HTML paragraphs, class ``warning``) of a run whose parameters changed
    while it ran (the summary's ``parameters_changed_during_run``), naming each change,
    and of the changes no step used (``parameter_changes_without_effect``)."""
    if summary.get("parameters_changed_during_run") is not True:
        return []
    changes = [c for c in summary.get("parameter_changes") or [] if isinstance(c, dict)]

    def one(c):
        return html.escape(f"{c.get('node')}.{c.get('parameter')}: {_fmt(c.get('from'))} -> {_fmt(c.get('to'))} "
                           f"at sim time {_fmt(c.get('sim_time_s'))} s")
    out = ['<p class="warning" data-parameters-changed>The parameters changed while this run ran: its results '
           "are not those of the parameters it started with (<code>parameters_at_start</code>). "
           + "; ".join(one(c) for c in changes) + ".</p>"]
    late = [c for c in summary.get("parameter_changes_without_effect") or [] if isinstance(c, dict)]
    if late:
        out.append('<p class="warning">Accepted after the run\'s last step, so no step used them: '
                   + "; ".join(one(c) for c in late) + ".</p>")
    return out


def _table(header: list[str], rows: list[list[str]], num_from: int = 1) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    def cls(j, c):
        if j < num_from:
            return "key"
        return "num" if _NUMERIC.match(c) else "text"
    body = "".join("<tr>" + "".join(
        f"<td class=\"{cls(j, c)}\">{html.escape(c)}</td>" for j, c in enumerate(r))
        + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _fig_html(fig, div_id: str) -> str:
    return '<div class="plot">' + pio.to_html(fig, include_plotlyjs=False, full_html=False, div_id=div_id,
                                               config={"displaylogo": False, "responsive": True},
                                               post_script=_DRAWN_SCRIPT) + "</div>"


def _label(run_dir: Path, s: dict) -> str:
    parts = [s.get("scenario") or s.get("kind"), s.get("position_controller"), s.get("force_controller"),
             s.get("engine")]
    return f"{run_dir.name} ({', '.join(str(p) for p in parts if p)})"


def load_runs(run_dirs: list[str | Path]) -> list[dict]:
    """Every run's summary and (when it has any) signals, read before anything is written."""
    if not run_dirs:
        raise InputError("RUN_DIR", run_dirs, "at least one run folder")
    runs = []
    for d in run_dirs:
        p = Path(d)
        if not p.is_dir():
            raise InputError("run folder", str(p), "an existing folder written by a pusupu job")
        s = check_summary(load_summary(p), str(p / "summary.json"))
        try:
            sig, why = load_signals(p), ""
        except (InputError, ValueError, KeyError, IndexError) as exc:
            # pusupu dou (a summary only), or a run that stopped before its bag held a step:
            # the report still shows the summary, and says why there are no plots
            sig, why = {}, str(exc)
        runs.append({"dir": p, "summary": s, "signals": sig, "label": _label(p, s), "no_signals": why})
    return runs


def render(runs: list[dict], max_points: int = DEFAULT_MAX_POINTS) -> str:
    """The whole HTML document."""
    parts = []
    n_fig = 0
    title = "pusupu report: " + (runs[0]["label"] if len(runs) == 1 else f"{len(runs)} runs compared")
    parts.append(f"<h1>{html.escape(title)}</h1>")
    parts.append('<pre id="report-errors" hidden></pre>')
    if len(runs) > 1:
        parts.append("<h2>Comparison</h2>")
        keys = ["scenario", "engine", "position_controller", "force_controller", "load_cell_noise_std_N",
                "duration_s", "max_peak_branch_force_N", "following_error_level", "real_time_factor",
                "parameters_changed_during_run"]
        rows = [[k] + [_fmt(r["summary"].get(k)) for r in runs] for k in keys]
        for i in range(6):
            rows.append([f"E branch {i + 1} [N]"] + [
                _fmt(((r["summary"].get("branch_force_error_N") or {}).get("mean_abs") or [None] * 6)[i])
                for r in runs])
        parts.append(_table(["key"] + [r["dir"].name for r in runs], rows))
        for fig in comparison_figures(runs):
            parts.append(_fig_html(fig, f"plot-{n_fig}"))
            n_fig += 1
    for k, r in enumerate(runs):
        s = r["summary"]
        parts.append(f"<h2 id=\"run-{k}\">{html.escape(r['label'])}</h2>")
        parts.append(f"<p class=\"note\">run folder: {html.escape(str(r['dir']))}</p>")
        parts.extend(parameter_change_notes(s))
        br = branch_rows(s)
        if br:
            parts.append("<h3>Per branch</h3>")
            parts.append(_table(["branch", "following error min [mm]", "max [mm]", "RMS [mm]", "E [N]",
                                 "peak |F| [N]", "peak |F_ref| [N]"], br))
        per = s.get("per_branch_peak_N")
        if isinstance(per, dict) and per and all(isinstance(v, list) for v in per.values()):
            parts.append("<h3>Peak |F_qi| per branch [N]</h3>")       # pusupu dou
            n = max(len(v) for v in per.values())
            parts.append(_table(["branch"] + list(per), [[str(i + 1)] + [
                f"{v[i]:.1f}" if i < len(v) else "" for v in per.values()] for i in range(n)]))
        pr = paper_rows(s)
        if pr:
            parts.append("<h3>Against the papers</h3>")
            parts.append(_table(["quantity", "this run", "paper", "source"], [list(x) for x in pr], num_from=1))
            if not str(s.get("scenario", "dou_circle")).startswith("dou_circle") and s.get("kind") != "dou_example":
                parts.append("<p class=\"note\">The papers' numbers are for Dou's circle; this run's scenario is "
                             f"{html.escape(str(s.get('scenario')))}, so they are shown for reference only.</p>")
        parts.append("<h3>Plots</h3>")
        figs = run_figures(r["signals"], r["dir"].name, max_points)
        if not figs:
            parts.append(f"<p class=\"note\">no signals in this run folder ({html.escape(r['no_signals'])})</p>")
        for fig in figs:
            parts.append(_fig_html(fig, f"plot-{n_fig}"))
            n_fig += 1
        plain = {key: v for key, v in s.items() if key not in FOLDED}
        parts.append("<h3>Summary keys</h3>")
        parts.append(_table(["key", "value"], [list(x) for x in flatten(plain)]))
        for key in FOLDED:
            if key in s and s[key]:
                parts.append(f"<details><summary>{html.escape(key)}</summary>"
                             + _table(["key", "value"], [list(x) for x in flatten({key: s[key]})]) + "</details>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>{html.escape(title)}</title><style>{_CSS}</style>"
            f"<script>{ERROR_CAPTURE_SCRIPT}</script>"
            f"<script type=\"text/javascript\">{get_plotlyjs()}</script></head><body>"
            + "\n".join(parts) + f"<script>{_TAIL_SCRIPT}</script></body></html>\n")


def write_report(run_dirs: list[str | Path], out: str | Path | None = None,
                 max_points: int = DEFAULT_MAX_POINTS) -> Path:
    """Read every run first (bad input: nothing written), then write the one HTML file,
    whole or not at all (:func:`runs.write_atomic`), never over an existing file. ``out``:
    a new file in an existing, writable folder (checked first). Default place:
    ``RUN_DIR/report.html`` for one run (``report-2.html``, ... when that exists), a new
    ``runs/<stamp>-report/`` folder for several."""
    max_points = integer("--max-points", max_points, low=10)
    path = new_file("--out", out) if out is not None else None
    runs = load_runs(run_dirs)
    if path is None and len(runs) == 1:
        folder = runs[0]["dir"]
        check_writable_folder("RUN_DIR", folder, "a run folder a report can be written into (else --out FILE)")
        return write_free_name(folder, "report", ".html", render(runs, max_points))
    if path is None:
        path = new_run_dir("report") / "report.html"
    return write_atomic(path, render(runs, max_points), replace=False)
