"""Reports of a diagnosis: ``report.md``, ``report.html``, ``summary.json`` and the figures."""
from __future__ import annotations

import html
import json
from pathlib import Path

from .diagnose import Diagnosis
from .plots import write_figures
from .samples import QUANTITIES
from .summary import component_lines, standing, summary_dict


class _Page:
    """The same content as Markdown and as HTML."""

    def __init__(self, title: str) -> None:
        self.md: list[str] = [f"# {title}", ""]
        self.body: list[str] = [f"<h1>{html.escape(title)}</h1>"]

    def para(self, text: str, bold: bool = False) -> None:
        self.md.extend([f"**{text}**" if bold else text, ""])
        self.body.append(f"<p>{'<b>' if bold else ''}{html.escape(text)}{'</b>' if bold else ''}</p>")

    def items(self, lines: list[str]) -> None:
        self.md.extend([f"- {t}" for t in lines] + [""])
        self.body.append("<ul>" + "".join(f"<li>{html.escape(t)}</li>" for t in lines) + "</ul>")

    def section(self, title: str) -> None:
        self.md.extend([f"## {title}", ""])
        self.body.append(f"<h2>{html.escape(title)}</h2>")

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.md += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        self.md += ["| " + " | ".join(r) + " |" for r in rows] + [""]
        self.body.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in header) + "</tr>"
                         + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
                         + "</table>")

    def figure(self, name: str) -> None:
        self.md.extend([f"![{name}]({name})", ""])
        self.body.append(f'<p><img src="{html.escape(name)}" alt="{html.escape(name)}"></p>')

    def html(self) -> str:
        return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>diagnosis</title><style>"
                "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse;margin:1em 0}"
                "td,th{border:1px solid #bbb;padding:3px 6px;font-size:13px}img{max-width:100%}</style></head><body>"
                + "\n".join(self.body) + "</body></html>\n")


def _pct(v: float) -> str:
    return "n/a" if v != v else f"{100 * v:.1f} %"


def pages(d: Diagnosis, figures: list[str]) -> tuple[str, str]:
    """The report as Markdown and HTML."""
    page = _Page(f"Diagnosis of {d.data.name}")
    page.para(f"Verdict: {d.summary}.", bold=True)
    page.items(component_lines(d))
    page.para(f"{d.data.kind} data, {len(d.data)} rows; frame: {d.frame} ({d.frame_reason}); held-out unit: "
              f"{d.units.name} ({d.units.reason}), {len(d.folds)} folds.")
    page.section("What is left (held-out residual of the named explanation, or of the baseline)")
    sig = d.after.significant
    page.table(["component", "where", "Holm p"],
               [[QUANTITIES[f.component][0], f.where, f"{f.p_holm:.2g}"] for f in sig]
               or [["-", "nothing significant", ""]])
    if d.after.missing:
        page.para("Factors the data cannot provide: " + "; ".join(d.after.missing) + ".")
    page.section("Every test on what is left")
    page.table(["component", "factor", "statistic", "p", "Holm p", "where"],
               [[QUANTITIES[f.component][0], f.factor, f"{f.statistic:.3g}", f"{f.p_value:.2g}", f"{f.p_holm:.2g}",
                 f.where] for f in d.after.findings])
    page.section("Candidates, ranked by held-out improvement")
    comps = d.model.components
    rows = []
    for i, s in enumerate(d.ranking + d.pairs, 1):
        if not s.applicable:
            rows.append([str(i), s.name, s.label] + ["-"] * len(comps) + ["-", "-", f"not tested: {s.reason}"])
            continue
        cells = [f"{c.rms_after:.3g} {c.unit} ({100 * (c.ratio - 1):+.0f} %; "
                 f"{c.ratio_interval[0]:.2f}..{c.ratio_interval[1]:.2f})" for c in (s.changes[q] for q in comps)]
        state = standing(d, s, "named", "passes the rule; a better one is named")
        rows.append([str(i), s.name, s.label] + cells + [_pct(s.improvement), f"{s.p_holm:.2g}", state])
    page.table(["#", "candidate", "effect"] + [f"{QUANTITIES[q][0]} after (change; ratio 95 %)" for q in comps]
               + ["weighted improvement", "Holm p", "named?"], rows)
    page.section("Baseline and noise")
    base = d.baseline
    page.para("Fitted base parameters (all data): " + ", ".join(f"{k} = {v:.4g}" for k, v in base.values.items())
              + (f" (on a bound: {', '.join(base.at_bound)})" if base.at_bound else ""))
    page.items(d.notes)
    page.section("Figures")
    for f in figures:
        page.figure(f)
    return "\n".join(page.md), page.html()


def write_report(d: Diagnosis, out_dir: str | Path) -> list[Path]:
    """Write report.md, report.html, summary.json and the PNG figures; returns the files."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = write_figures(d, out)
    (out / "summary.json").write_text(json.dumps(summary_dict(d, figures), indent=2, allow_nan=False))
    md, page = pages(d, figures)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(page)
    return [out / "report.md", out / "report.html", out / "summary.json"] + [out / f for f in figures]
