"""The batch report: one static HTML page for the datasets of a run (``snakemake report``).

Per dataset: the means of ours and each baseline (Acc, Acc_sym, Bij, Inv), the cumulative error
curves (a matplotlib PNG embedded as base64), the seconds per stage from Snakemake's benchmark TSVs,
and one row per pair with the same metrics and thumbnails of the pair's figures where they exist
(`snakemake figures`). Failed pairs are listed with the specific error of the first stage that failed,
read from its log. The exact resolved config closes the page. The page needs no server: curves are
embedded, figures are linked relative to the page (or embedded with ``embed_figures``).
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nssm.catalog import METHOD_BY_NAME, OPTIONAL_PAIR_STEPS, PAIR_STEPS, SHAPE_STEPS, our_methods, refine_enabled
from nssm.report.collect import benchmark_seconds, collect, stored_readers

def _method(name: str):
    """The catalog's entry of a method; a method it does not know (a stored result) needs the shapes only."""
    from nssm.catalog import Method

    return METHOD_BY_NAME.get(name) or Method(name, "", "", False, (), SHAPE_STEPS, ())


FIGURES = (("transfer.png", "colour transfer"), ("cones_cut_A.png", "cones and cut on A"),
           ("cones_cut_B.png", "cones and cut on B"), ("uv_A.png", "UV layout of A"), ("uv_B.png", "UV layout of B"))
METRICS = (("acc", "Acc"), ("acc_sym", "Acc_sym"), ("bij", "Bij"), ("inv", "Inv"))


def log_error(path: Path) -> str | None:
    """The error a stage's log ends with: its ``error:`` line, or a traceback's last line; None if none."""
    try:
        lines = [line.rstrip() for line in Path(path).read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return None
    errors = [line for line in lines if line.startswith("error:")]
    if errors:
        return errors[-1].removeprefix("error:").strip()
    if any(line.startswith("Traceback") for line in lines):
        return lines[-1].strip()
    return None


def pair_failure(base: Path, src: str, tgt: str, method: str) -> str:
    """Why a pair has no evaluation of ``method``: the first missing artifact upstream whose log has an error."""
    chain = [(f"shapes/{shape}", stage) for stage in _method(method).shape_steps
             for shape in dict.fromkeys((src, tgt))]
    chain += [(f"pairs/{src}/{tgt}", stage) for stage in _method(method).chain]
    chain += [(f"pairs/{src}/{tgt}", f"evaluate-{method}")]
    first_missing = None
    for folder, stage in chain:
        if stage.startswith("overfit-") and not (base / "logs" / folder / f"{stage}.log").exists():
            continue  # only in the DAG with distill_map.surface: neural
        if (base / folder / f"{stage}.h5").exists():
            continue
        first_missing = first_missing or f"{folder}/{stage}.h5"
        message = log_error(base / "logs" / folder / f"{stage}.log")
        if message:
            return f"{stage} ({folder.removeprefix('shapes/').removeprefix('pairs/')}): {message}"
    if first_missing:
        return f"not run: {first_missing} is missing and no log names an error (interrupted, or not requested)"
    return "the evaluate artifact is unreadable"


def pair_diagnostics(pair_dir: Path) -> dict:
    """What our stages recorded about a pair's map: flips, overlaps and unlocated points of the final map,
    the refinement's decision, the matches distill-map kept, the alignment's yaw, the cones, distill-map's
    loss curve and the map files. Missing artifacts leave their entries out."""
    from nssm.artifact import read_artifact
    from nssm.errors import NssmError

    def attrs(stage, fields=(), file=None):
        try:
            return read_artifact(pair_dir / (file or f"{stage}.h5"), stage, fields=list(fields))
        except NssmError:
            return None

    out: dict = {"files": {}}
    distill = attrs("distill-map", ["remaining_matches", "loss_total"])
    for stage, art in (("refine-map", attrs("refine-map")), ("distill-map", distill)):
        if art is not None:
            out["files"][f"{stage}.h5"] = pair_dir / f"{stage}.h5"
            if "final" not in out:
                out["final"] = stage
                out.update({k: int(art.attrs[k]) for k in ("n_flipped", "n_overlap", "n_unlocated")})
                if stage == "refine-map":
                    out["refined"] = (bool(art.attrs["accepted_ab"]), bool(art.attrs["accepted_ba"]))
    if distill is not None:
        out["matches_kept"] = (int(distill["remaining_matches"].sum()), len(distill["remaining_matches"]))
        out["loss_total"] = distill["loss_total"]
    align = attrs("align", ["scores"])
    if align is not None:
        out["yaw"] = float(align.attrs.get("yaw_refined_deg", align.attrs["yaw_deg_of_b"]))
    cones = attrs("cone-selection", ["vertices_a", "vertices_b"])
    if cones is not None:
        out["cones"] = (cones["vertices_a"].tolist(), cones["vertices_b"].tolist())
    export = pair_dir / "export"
    if export.is_dir():
        out["files"].update({f.name: f for f in sorted(export.iterdir()) if f.is_file()})
    return out


def loss_svg(curve, width: int = 120, height: int = 28) -> str:
    """A small inline sparkline of a loss curve (log scale), for the per-pair table."""
    y = np.log10(np.maximum(np.asarray(curve, dtype=np.float64), 1e-12))
    if len(y) < 2 or not np.isfinite(y).all():
        return "-"
    step = max(1, len(y) // width)
    y = y[::step]
    lo, hi = float(y.min()), float(y.max())
    ys = (hi - y) / (hi - lo if hi > lo else 1.0) * (height - 2) + 1
    xs = np.linspace(0, width, len(y))
    points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(xs, ys))
    return (f'<svg width="{width}" height="{height}"><title>loss_total, 10^{hi:.1f} to 10^{lo:.1f} over '
            f'{len(curve)} iterations</title><polyline fill="none" stroke="#36c" points="{points}"/></svg>')


@dataclass
class DatasetReport:
    name: str
    adapter: str
    methods: list[str]
    rows: list[dict]
    curves: dict = field(default_factory=dict)  # method -> (thresholds, [curve...], [curve_sym...])
    stage_seconds: dict = field(default_factory=dict)  # stage -> [seconds...]
    figures: list[dict] = field(default_factory=list)  # per row: {file name: path}
    diagnostics: list[dict] = field(default_factory=list)  # per row: our map's diagnostics (pair_diagnostics)


def _repo_path(repo: Path, path) -> Path:
    path = Path(path)
    return path if path.is_absolute() else repo / path


def collect_dataset(results_dir, name: str, config: dict, repo: Path) -> DatasetReport:
    """Everything the page shows about one dataset of the run."""
    from nssm.artifact import read_artifact
    from nssm.baselines.bim import dataset_baselines, stored_result_baselines
    from nssm.data.datasets import read_pairs
    from nssm.errors import NssmError

    entry = config["datasets"][name]
    root = _repo_path(repo, entry["root"])
    baselines = list(config.get("baselines", []))
    computed = dataset_baselines(entry["adapter"], baselines)
    stored = stored_result_baselines(entry["adapter"], baselines)
    ours = our_methods(refine_enabled(config, name))
    methods = ours + computed + [m for m in stored if m not in computed]
    pairs = read_pairs(_repo_path(repo, entry["pairs"]), entry.get("limit", 0))
    rows = collect(results_dir, name, pairs, methods, stored=stored_readers(entry["adapter"], root, stored))
    base = Path(results_dir) / name
    report = DatasetReport(name=name, adapter=entry["adapter"], methods=methods, rows=rows)
    evaluate = config.get("evaluate", {})
    thresholds = np.linspace(0.0, float(evaluate.get("curve_max", 0.5)), int(evaluate.get("curve_steps", 101)))
    for (src, tgt), row in zip(pairs, rows):
        pair_dir = base / "pairs" / src / tgt
        for method in methods:
            result = row[method]
            if "error" in result:
                if method not in stored and not (pair_dir / f"evaluate-{method}.h5").exists():
                    result["error"] = pair_failure(base, src, tgt, method)
                continue
            t, curves, curves_sym = report.curves.setdefault(method, (None, [], []))
            if result.get("stored"):
                curves.append((result["errors"][:, None] <= thresholds[None, :]).mean(0))
                curves_sym.append((result["errors_flip"][:, None] <= thresholds[None, :]).mean(0))
                report.curves[method] = (thresholds, curves, curves_sym)
                continue
            try:
                fields = ["curve_thresholds", "curve"] + ([] if math.isnan(result["acc_sym"]) else ["curve_sym"])
                art = read_artifact(pair_dir / f"evaluate-{method}.h5", "evaluate", fields=fields)
            except NssmError:
                continue
            if t is not None and (len(t) != len(art["curve_thresholds"]) or not np.allclose(t, art["curve_thresholds"])):
                continue  # an evaluation with other curve settings: left out of the mean curve
            curves.append(art["curve"])
            if "curve_sym" in art:
                curves_sym.append(art["curve_sym"])
            report.curves[method] = (art["curve_thresholds"], curves, curves_sym)
        baseline_stages = tuple(f"baseline-{m}" for m in methods if not m.startswith("nssm") and m not in stored)
        evaluate_stages = tuple(f"evaluate-{m}" for m in methods if m not in stored)
        for stage in PAIR_STEPS + OPTIONAL_PAIR_STEPS + baseline_stages + evaluate_stages:
            seconds = benchmark_seconds(base / "benchmarks" / "pairs" / src / tgt / f"{stage}.tsv")
            if not math.isnan(seconds):
                report.stage_seconds.setdefault(stage, []).append(seconds)
        report.figures.append({name_: pair_dir / "figures" / name_ for name_, _ in FIGURES
                               if (pair_dir / "figures" / name_).is_file()})
        report.diagnostics.append(pair_diagnostics(pair_dir))
        for method in methods:
            if method in stored or "error" in row[method]:
                continue
            row[method]["seconds"] = sum(
                s for s in (benchmark_seconds(base / "benchmarks" / "pairs" / src / tgt / f"{st}.tsv")
                            for st in _method(method).seconds + (f"evaluate-{method}",)) if not math.isnan(s))
    for shape in sorted({s for pair in pairs for s in pair}):
        for stage in SHAPE_STEPS:
            seconds = benchmark_seconds(base / "benchmarks" / "shapes" / shape / f"{stage}.tsv")
            if not math.isnan(seconds):
                report.stage_seconds.setdefault(stage, []).append(seconds)
    return report


# ----------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------


def curves_png(report: DatasetReport) -> bytes | None:
    """Mean cumulative error curves of every method (direct; symmetry-tolerant where there is one)."""
    if not any(curves for _, curves, _ in report.curves.values()):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    has_sym = any(sym for _, _, sym in report.curves.values())
    fig, axes = plt.subplots(1, 2 if has_sym else 1, figsize=(10 if has_sym else 5.5, 4), squeeze=False)
    panels = [("direct error", 1)] + ([("symmetry-tolerant error", 2)] if has_sym else [])
    for ax, (title, index) in zip(axes[0], panels):
        for method in report.methods:
            if method not in report.curves:
                continue
            entry = report.curves[method]
            thresholds, curves = entry[0], entry[index]
            if not curves:
                continue
            stored = any(r[method].get("stored") for r in report.rows if "error" not in r[method])
            note = (" (stored; flip = whole map)" if index == 2 else " (stored)") if stored else ""
            label = f"{method}{note} ({len(curves)} pairs)"
            ax.plot(thresholds, np.mean(curves, axis=0), label=label)
        ax.set_xlabel("geodesic error / sqrt(area)")
        ax.set_ylabel("fraction of ground-truth rows")
        ax.set_title(f"{report.name}: {title}")
        ax.set_ylim(0, 1.01)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90)
    plt.close(fig)
    return buffer.getvalue()


def _data_uri(data: bytes, mime: str = "image/png") -> str:
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def _num(x, dagger: bool = False) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "<td>-</td>"
    return f"<td>{x:.3f}{'&dagger;' if dagger else ''}</td>"


def _metric_cells(result: dict) -> str:
    if "error" in result:
        return '<td class="failed" colspan="4">failed</td>'
    cells = [_num(result["acc"])]
    if result.get("stored"):
        cells.append(_num(result.get("acc_flip"), dagger=True))
    else:
        cells.append(_num(result["acc_sym"]))
    return "".join(cells + [_num(result["bij"]), _num(result["inv"])])


def _mean(values) -> float:
    values = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(values)) if values else math.nan


def _figure_src(path: Path, out_dir: Path, embed: bool) -> str:
    if embed:
        return _data_uri(path.read_bytes())
    return html.escape(Path(os.path.relpath(path, out_dir)).as_posix())


def dataset_section(report: DatasetReport, out_dir: Path, embed_figures: bool) -> str:
    e = html.escape
    n = len(report.rows)
    parts = [f'<h2 id="{e(report.name)}">{e(report.name)} <small>(adapter {e(report.adapter)}, {n} pairs)</small></h2>']
    # per-dataset means
    parts.append("<h3>Means over the pairs that finished</h3><table><tr><th>method</th><th>pairs</th>"
                 + "".join(f"<th>{label}</th>" for _, label in METRICS) + "<th>s/pair (map + evaluate)</th></tr>")
    stored_any = False
    for method in report.methods:
        ok = [r[method] for r in report.rows if "error" not in r[method]]
        stored = any(r.get("stored") for r in ok)
        stored_any |= stored
        sym_key = "acc_flip" if stored else "acc_sym"
        seconds = _mean([r.get("seconds", math.nan) for r in ok])
        parts.append(
            f"<tr><td>{e(method)}{' (stored)' if stored else ''}</td><td>{len(ok)}/{n}</td>"
            + _num(_mean([r["acc"] for r in ok])) + _num(_mean([r.get(sym_key) for r in ok]), dagger=stored)
            + _num(_mean([r["bij"] for r in ok])) + _num(_mean([r["inv"] for r in ok]))
            + (_num(seconds) if not stored else "<td>-</td>") + "</tr>")
    parts.append("</table>")
    if stored_any:
        parts.append("<p class=\"note\">(stored): BIM's results as shipped with the dataset, not recomputed. "
                     "Acc is BIM's reported <code>Stats.Average</code>; &dagger; is <code>StatsWithFlip.Average</code>, "
                     "the better of the direct and the symmetry-flipped ground truth for the whole map (our Acc_sym "
                     "takes the minimum per row). No map is stored, so no Bij / Inv.</p>")
    png = curves_png(report)
    if png:
        parts.append(f'<h3>Cumulative error curves</h3><img class="curves" alt="cumulative error curves of {e(report.name)}" '
                     f'src="{_data_uri(png)}">')
    # stage seconds
    if report.stage_seconds:
        parts.append("<h3>Seconds per stage (Snakemake benchmarks)</h3><table><tr><th>stage</th><th>jobs</th>"
                     "<th>mean s</th><th>max s</th><th>total s</th></tr>")
        for stage, values in report.stage_seconds.items():
            parts.append(f"<tr><td>{e(stage)}</td><td>{len(values)}</td>{_num(float(np.mean(values)))}"
                         f"{_num(float(np.max(values)))}{_num(float(np.sum(values)))}</tr>")
        parts.append("</table>")
    # per pair
    parts.append("<h3>Per pair</h3><table><tr><th rowspan=\"2\">pair</th>"
                 + "".join(f'<th colspan="4">{e(m)}</th>' for m in report.methods)
                 + '<th rowspan="2">s ours (pair + shapes)</th><th rowspan="2">figures</th></tr><tr>'
                 + "".join(f"<th>{label}</th>" for m in report.methods for _, label in METRICS) + "</tr>")
    for row, figures in zip(report.rows, report.figures):
        seconds = row["seconds_pair"] + row["seconds_shapes"]
        thumbs = "".join(
            f'<a href="{_figure_src(path, out_dir, embed_figures)}"><img class="thumb" title="{e(label)}" alt="{e(label)}" '
            f'src="{_figure_src(path, out_dir, embed_figures)}"></a>'
            for name, label in FIGURES if (path := figures.get(name)) is not None)
        parts.append(f'<tr class="pair"><td>{e(row["pair"])}</td>' + "".join(_metric_cells(row[m]) for m in report.methods)
                     + _num(seconds) + f"<td>{thumbs or '-'}</td></tr>")
    parts.append("</table>")
    parts += diagnostics_table(report, out_dir)
    failures = [(row["pair"], m, row[m]["error"]) for row in report.rows for m in report.methods if "error" in row[m]]
    if failures:
        parts.append(f'<h3 class="failed">Failed pairs ({len({p for p, _, _ in failures})})</h3><ul class="failures">')
        parts += [f"<li><b>{e(pair)}</b> ({e(m)}): <code>{e(message)}</code></li>" for pair, m, message in failures]
        parts.append("</ul>")
    return "\n".join(parts)


def diagnostics_table(report: DatasetReport, out_dir: Path) -> list[str]:
    """Per pair: what our stages recorded about the map (pair_diagnostics), with links to the map files."""
    e = html.escape
    if not any(d.get("final") for d in report.diagnostics):
        return []
    parts = ["<h3>Our map per pair: diagnostics</h3><table><tr><th>pair</th><th>final map</th><th>flipped</th>"
             "<th>overlaps</th><th>unlocated</th><th>refined A&rarr;B / B&rarr;A</th><th>matches kept</th>"
             "<th>yaw of B (deg)</th><th>cones A / B</th><th>distill-map loss</th><th>files</th></tr>"]
    for row, d in zip(report.rows, report.diagnostics):
        if not d.get("final"):
            parts.append(f'<tr><td>{e(row["pair"])}</td><td colspan="10">-</td></tr>')
            continue
        refined = " / ".join("yes" if x else "no" for x in d["refined"]) if "refined" in d else "-"
        kept = f"{d['matches_kept'][0]} of {d['matches_kept'][1]}" if "matches_kept" in d else "-"
        cones = " / ".join(",".join(map(str, c)) for c in d["cones"]) if "cones" in d else "-"
        files = " ".join(f'<a href="{e(Path(os.path.relpath(p, out_dir)).as_posix())}">{e(name)}</a>'
                         for name, p in d["files"].items())
        parts.append(f'<tr><td>{e(row["pair"])}</td><td>{e(d["final"])}</td><td>{d["n_flipped"]}</td>'
                     f'<td>{d["n_overlap"]}</td><td>{d["n_unlocated"]}</td><td>{refined}</td><td>{kept}</td>'
                     + (f"<td>{d['yaw']:.1f}</td>" if "yaw" in d else "<td>-</td>")
                     + f"<td>{e(cones)}</td><td>{loss_svg(d['loss_total']) if 'loss_total' in d else '-'}</td>"
                     f"<td>{files}</td></tr>")
    parts.append("</table>")
    return parts


STYLE = """
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.2em; font-size: 13px; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
th { background: #eee; } td:first-child { text-align: left; white-space: nowrap; }
td.failed, .failed { color: #b00; text-align: center; }
img.thumb { height: 90px; margin-right: 3px; } img.curves { max-width: 100%; }
.note { font-size: 12px; color: #555; max-width: 60em; }
pre { background: #f6f6f6; padding: 0.8em; font-size: 12px; overflow-x: auto; }
"""


def render_html(reports: list[DatasetReport], config: dict, out_path, embed_figures: bool = False) -> str:
    import time

    import yaml

    out_dir = Path(out_path).resolve().parent
    e = html.escape
    title = f"nssm batch report: {config.get('run', '')}"
    body = [f"<h1>{e(title)}</h1>",
            f"<p>Generated {time.strftime('%Y-%m-%d %H:%M:%S')} from <code>{e(str(config.get('results', '')))}</code>. "
            "Errors are geodesic distances on the target / sqrt(area); Bij is the A&rarr;B&rarr;A round trip / "
            "sqrt(area of A); Inv the fraction of flipped mapped triangles. "
            + " ".join(f'<a href="#{e(r.name)}">{e(r.name)}</a>' for r in reports) + "</p>"]
    body += [dataset_section(r, out_dir, embed_figures) for r in reports]
    body.append("<h2>Resolved configuration</h2><pre>" + e(yaml.safe_dump(config, sort_keys=False)) + "</pre>")
    return (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{e(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def write_report(results_dir, config: dict, out_path, repo, embed_figures: bool = False) -> Path:
    """Collect the run's datasets and write the page atomically; returns its path."""
    from nssm.config import run_datasets

    reports = [collect_dataset(results_dir, name, config, Path(repo)) for name in run_datasets(config)]
    text = render_html(reports, config, out_path, embed_figures=embed_figures)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(f".{out_path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    tmp.replace(out_path)
    return out_path


def load_config(path) -> dict:
    """A resolved config written by the report rule (JSON or YAML)."""
    text = Path(path).read_text()
    if str(path).endswith(".json"):
        return json.loads(text)
    import yaml

    return yaml.safe_load(text)
