"""The paper's data module is neutral: the report and the tracking UI read it without importing each other."""

from __future__ import annotations

import subprocess
import sys


def test_paper_data_imports_neither_report_nor_tracking():
    """Importing qpp.paper loads no module of qpp.report or qpp.tracking."""
    code = ("import sys, qpp.paper; bad = sorted(m for m in sys.modules if m.startswith(('qpp.report', 'qpp.tracking'))); "
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""


def test_paper_tables_ratios_are_the_papers_means():
    """Each table's paper ratio is its improved row's mean over its baseline row's (Table 2: 55.54 / 350.74)."""
    from qpp.paper import PAPER_TABLES

    spec = PAPER_TABLES["table2"]
    assert spec.presets == ("q", "sspfq")
    assert abs(spec.paper_ratio - 55.54 / 350.74) < 1e-12
