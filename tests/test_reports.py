"""Every report executes in fast mode (short horizons), so a broken report fails the suite."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "reports"))
import build  # noqa: E402  (reports/build.py)


@pytest.mark.parametrize("source", build.report_sources(), ids=lambda p: p.stem)
def test_report_executes_in_fast_mode(source, tmp_path):
    notebook = build.execute(source, tmp_path, fast=True, timeout=600)
    assert notebook.exists()
    assert (tmp_path / f"{source.stem}.html").exists()
    assert any((tmp_path / source.stem).glob("*.png")), "a report should save its figures"
