"""Execute every report (jupytext percent scripts in reports/) into a build folder.

    python reports/build.py --out build/reports [--fast] [NAME ...]

For each ``reports/NAME.py`` it writes ``NAME.ipynb`` (executed) and ``NAME.html`` to the output
folder; the report saves its figures under ``OUT/NAME/``. ``--fast`` sets FORMATION_FAST=1 so the
reports use short horizons (what the test suite runs).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import jupytext
import nbformat
from nbclient import NotebookClient
from nbconvert import HTMLExporter

HERE = Path(__file__).resolve().parent
KERNEL = {"name": "python3", "display_name": "Python 3", "language": "python"}


def report_sources() -> list[Path]:
    return sorted(
        p for p in HERE.glob("*.py") if p.name != "build.py" and not p.name.startswith("_")
    )


def execute(source: Path, out_dir: Path, fast: bool = False, timeout: int = 1800) -> Path:
    """Execute one report (run from the repository root); return the executed notebook's path."""
    os.environ["FORMATION_REPORT_DIR"] = str(out_dir / source.stem)  # the report creates it
    os.environ["FORMATION_FAST"] = "1" if fast else "0"
    os.environ.setdefault("MPLBACKEND", "Agg")
    notebook = jupytext.read(source)
    notebook.metadata["kernelspec"] = KERNEL
    resources = {"metadata": {"path": str(HERE.parent)}}
    NotebookClient(notebook, timeout=timeout, resources=resources).execute()
    target = out_dir / f"{source.stem}.ipynb"
    nbformat.write(notebook, target)
    html, _ = HTMLExporter().from_notebook_node(notebook)
    (out_dir / f"{source.stem}.html").write_text(html)
    return target


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="reports to run (default: all)")
    parser.add_argument("--out", default="build/reports", type=Path)
    parser.add_argument("--fast", action="store_true", help="short horizons (test mode)")
    args = parser.parse_args(argv)
    known = {p.stem: p for p in report_sources()}
    missing = [n for n in args.names if n not in known]
    if missing:
        parser.error(f"unknown report(s) {missing}; available: {sorted(known)}")
    for source in [known[n] for n in args.names] or known.values():
        print(f"executing {source.name} ...", flush=True)
        print(f"  wrote {execute(source, args.out, fast=args.fast)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
