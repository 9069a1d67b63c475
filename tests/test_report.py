"""The README's headline tables and docs/results.md are generated from the committed result files
(issue 30): regenerating them changes nothing, and a number typed into a table is caught."""

from __future__ import annotations

import os
import shutil
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "experiments"))

import report  # noqa: E402


def test_committed_readme_and_results_page_are_what_the_generator_writes():
    assert report.main(["--check"]) == 0


def test_a_hand_edited_number_is_out_of_date(tmp_path):
    readme, page = tmp_path / "README.md", tmp_path / "results.md"
    shutil.copy(os.path.join(REPO, "README.md"), readme)
    shutil.copy(os.path.join(REPO, "docs", "results.md"), page)
    args = ["--readme", str(readme), "--out", str(page)]
    assert report.main(["--check", *args]) == 0
    text = readme.read_text()
    start = text.index("<!-- results:orient_any_pose -->")
    end = text.index("<!-- /results:orient_any_pose -->")
    block = text[start:end]
    edited = block.replace("| 92 |", "| 93 |", 1)
    assert edited != block
    readme.write_text(text[:start] + edited + text[end:])
    assert report.main(["--check", *args]) == 1
    assert report.main(args) == 0  # regenerating mends it
    assert readme.read_text() == text


def test_every_readme_marker_names_a_section_and_sections_have_sources():
    text = open(os.path.join(REPO, "README.md")).read()
    names = [m.group(2) for m in report.MARKER.finditer(text)]
    assert names and set(names) <= set(report.SECTIONS)
    page = open(os.path.join(REPO, "docs", "results.md")).read()
    assert page.count("Source: `results/") >= len(report.SECTIONS) - page.count("_Not measured yet")


def test_wilson_interval():
    lo, hi = report.wilson(0.5, 100)
    assert lo == pytest.approx(0.404, abs=1e-3) and hi == pytest.approx(0.596, abs=1e-3)
    lo, hi = report.wilson(1.0, 18)
    assert hi == 1.0 and lo == pytest.approx(0.824, abs=1e-3)
    assert report.wilson(0.0, 10)[0] == 0.0
