"""The result tables are what the JSONs say, and the JSONs what the code flies."""

from __future__ import annotations

import json
import re
import shutil

import pytest

from agents.evaluate import evaluate
from tools import report


def test_every_table_is_rendered_from_its_jsons():
    assert report.stale() == [], (
        "run `python -m tools.report` (after `make results`) to regenerate the tables"
    )
    for name in report.TABLES:
        assert any(f"<!-- report:{name} -->" in (report.ROOT / d).read_text() for d in report.DOCUMENTS), name


def test_a_table_edited_by_hand_is_caught(tmp_path):
    for d in report.DOCUMENTS:
        (tmp_path / d).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(report.ROOT / d, tmp_path / d)
    readme = tmp_path / "README.md"
    text = readme.read_text()
    row = next(ln for ln in text.splitlines() if ln.startswith("| lqr |"))
    readme.write_text(text.replace(row, row.replace(" %", "0 %", 1)))
    assert report.stale(tmp_path) == ["README.md"]
    assert report.write(tmp_path) == ["README.md"] and report.stale(tmp_path) == []
    assert readme.read_text() == text


def test_a_changed_json_is_caught(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(report.RESULTS, results)
    path = results / "eval" / "lqr_hover.json"
    doc = json.loads(path.read_text())
    doc["episodes"][0]["success"] = False
    path.write_text(json.dumps(doc))
    assert set(report.stale(results=results)) == set(report.DOCUMENTS)


def test_the_lqr_hover_row_is_what_lqr_flies():
    """LQR on `hover` is deterministic: re-flown, it gives its JSON, its outcomes exactly and its figures to
    1e-9 (numpy's SIMD paths differ in the last bits: AVX-512 against AVX2, 1e-12 relative)."""
    shipped = json.loads((report.RESULTS / "eval" / "lqr_hover.json").read_text())
    flown, _ = evaluate("lqr", "hover", seed=shipped["seed"], progress=False)
    pairs = [
        *zip(flown["episodes"], shipped["episodes"], strict=True),
        (flown["summary"], shipped["summary"]),
    ]
    for got, want in pairs:
        assert got.keys() == want.keys()
        for key, value in want.items():
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert got[key] == value, key


def test_the_readme_is_a_guide_whose_figures_come_from_the_renderer():
    text = (report.ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 220
    outside = re.sub(r"<!-- report:\w+ -->.*?<!-- /report -->", "", text, flags=re.S)
    assert not re.search(r"\b20\d\d-\d\d-\d\d\b|this round|first round", outside)  # no run history
    assert not re.findall(r"\d+(?:\.\d+)? ?%|\b\d+/\d+\b", outside)  # results only through the renderer


def test_compare_finds_the_episodes_another_float_path_flies_otherwise(tmp_path):
    """`python -m tools.report --compare DIR`: results/ beside a re-flown copy, episode by episode."""
    other = tmp_path / "other"
    shutil.copytree(report.RESULTS, other)
    rows = {r["file"]: r for r in report.compare(other)}
    shipped = [*report.RESULTS.glob("eval/*.json"), *report.RESULTS.glob("robust/*.json.gz")]
    assert len(rows) == len(shipped) > 25 and all(
        r["outcomes_differ"] == 0 and r["max_relative_difference"] == 0 for r in rows.values()
    )
    path = other / "eval" / "lqr_hover.json"
    doc = json.loads(path.read_text())
    doc["episodes"][3]["success"] = not doc["episodes"][3]["success"]
    doc["episodes"][5]["final_position_error_m"] *= 1.5
    path.write_text(json.dumps(doc))
    (other / "eval" / "lqr_track.json").unlink()
    rows = {r["file"]: r for r in report.compare(other)}
    assert rows["eval/lqr_hover.json"]["outcomes_differ"] == 1
    assert rows["eval/lqr_hover.json"]["max_relative_difference"] == pytest.approx(0.5)
    assert rows["eval/lqr_track.json"] == {"file": "eval/lqr_track.json", "missing": True}
    assert "missing in" in report.format_comparison(list(rows.values()), other)


def test_the_results_page_is_a_reference_not_a_notebook():
    """docs/results.md: the current figures, each table with its command, no dated diary sections; results/
    keeps only what a table is rendered from (the evaluations, fly.sh, the benchmarks' JSONs the tables read)."""
    text = (report.ROOT / "docs" / "results.md").read_text()
    assert len(text.splitlines()) <= 340
    assert not re.findall(r"^#+ .*\b20\d\d-\d\d-\d\d", text, flags=re.M)  # no dated sections
    assert "steal" not in text.replace("steal 0 %", "")
    from tools import bench_tables

    read = {getattr(bench_tables, name) for name in ("SOLVE", "SOLVE_BUSY", "UPDATE", "SIM")}
    assert {str(p.relative_to(report.RESULTS)) for p in (report.RESULTS / "bench").iterdir()} == read
    assert {p.name for p in report.RESULTS.iterdir()} == {"bench", "eval", "robust", "flight", "fly.sh"}
