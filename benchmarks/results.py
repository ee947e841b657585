"""The benchmark results file and the README's speed table, rendered from it.

``make bench`` writes ``benchmarks/results.json``; :func:`readme_table` turns it into the
Markdown between the README's ``<!-- bench:start -->`` and ``<!-- bench:end -->`` markers, and
a test checks the README holds exactly that rendering.
"""

from __future__ import annotations

import json
import os
import platform
import re
import sys
from datetime import date
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results.json"
README = ROOT / "README.md"
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def machine() -> dict:
    """What the numbers were measured on."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {p: metadata.version(p) for p in ("numpy", "scipy", "casadi", "numba")}
    return dict(
        date=date.today().isoformat(),
        cpu=cpu,
        cores=os.cpu_count(),
        python=sys.version.split()[0],
        **versions,
    )


def write(problems: list[dict], path: Path = RESULTS) -> Path:
    path.write_text(json.dumps(dict(machine=machine(), problems=problems), indent=1) + "\n")
    return path


def _seconds(s: float) -> str:
    return f"{s * 1e3:.2f} ms" if s < 0.1 else f"{s:.2f} s"


def _accuracy(acc: dict) -> str:
    parts = (f"{k} {v:.1e}" if v else f"{k} 0 (equal)" for k, v in acc.items())
    return "; ".join(parts) if acc else "not checked"


def _rows(rows: list[dict], label: str = "") -> list[str]:
    out = []
    for r in rows:
        ratio = "1 (formation)" if r["role"] == "formation" else f"{r['ratio']:.2f}x"
        name = f"{label}{r['name']}" + (" **(strongest)**" if r["role"] == "strongest" else "")
        if r["note"]:
            name += f" ({r['note']})"
        if r["role"] == "former baseline":
            name += " (former baseline)"
        out.append(f"| {name} | {_seconds(r['seconds'])} | {ratio} | {_accuracy(r['accuracy'])} |")
    return out


def readme_table(results: dict) -> str:
    """The README's speed section body: one table per problem, then the machine."""
    lines = []
    for p in results["problems"]:
        lines += [
            f"**{p['title']}** ({p['outputs']}; accuracy in {p['accuracy_unit']})",
            "",
            "| implementation | time | its time / formation's | max difference from a tight "
            "reference |",
            "| --- | --- | --- | --- |",
        ]
        if "groups" in p:
            for g in p["groups"]:
                lines += _rows(g["rows"], f"N = {g['n']:,} ({g['edges']:,} edges): ")
        else:
            lines += _rows(p["rows"])
        lines += ["", p["note"], ""]
    m = results["machine"]
    lines.append(
        f"Measured by `make bench` on {m['date']}: {m['cpu']}, {m['cores']} cores, Python "
        f"{m['python']}, numpy {m['numpy']}, SciPy {m['scipy']}, CasADi {m['casadi']}, numba "
        f"{m['numba']}; best of the repetitions, all implementations interleaved in one process."
    )
    return "\n".join(lines)


def update_readme(path: Path = README, results_path: Path = RESULTS) -> None:
    """Replace the README's speed table by the rendering of the results file."""
    text = path.read_text()
    body = readme_table(json.loads(results_path.read_text()))
    pattern = re.compile(re.escape(START) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise ValueError(f"{path} has no {START} ... {END} section")
    path.write_text(pattern.sub(lambda _: f"{START}\n{body}\n{END}", text))
