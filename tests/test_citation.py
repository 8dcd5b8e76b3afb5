"""The project is citable and says one thing about itself: CITATION.cff, the README's BibTeX, the thesis's
title page, pyproject's version and Python range, the README and CI; the API reference lists every module."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
THESIS = Path("/work/shared/thesis.txt")


def _cff() -> dict:
    return yaml.safe_load((ROOT / "CITATION.cff").read_text())


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_citation_cff_names_the_thesis_by_its_title_page():
    """(tests/test_repository.py checks the file's form, version and licence against pyproject.)"""
    cff = _cff()
    assert cff["title"].startswith("heli-mj") and all(a.get("name") for a in cff["authors"])
    (thesis,) = [r for r in cff["references"] if r["type"] == "thesis"]
    assert thesis["title"] == "Low-Level control of small scale helicopter using Soft Actor-Critic method"
    if THESIS.is_file():  # the title page, where the thesis text is at hand (its first line, in LaTeX)
        latex = {"begin", "array", "c", "textbf", "end"}
        words = [
            w for w in re.findall(r"[A-Za-z][A-Za-z-]*", THESIS.read_text().splitlines()[0]) if w not in latex
        ]
        assert thesis["title"] == " ".join(words)


def test_readme_bibtex_carries_the_same_titles():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```bibtex\n(.*?)```", readme, re.S)
    assert block, "README has no BibTeX block"
    titles = re.findall(r"title\s*=\s*\{(.*?)\},?\n", block[1])
    cff = _cff()
    assert titles == [cff["title"], cff["references"][0]["title"]]


def test_readme_pyproject_and_ci_agree_on_the_python_versions():
    spec = _pyproject()["project"]["requires-python"]
    low, high = re.fullmatch(r">=3\.(\d+),<3\.(\d+)", spec).groups()
    versions = f"3.{low}-3.{int(high) - 1}"
    assert versions == "3.11-3.13"
    assert f"Python {versions}" in (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert f"Python {versions}" in ci and f"(3, {low}) <= v <= (3, {int(high) - 1})" in ci


def test_the_api_reference_lists_every_public_module():
    listed = set(re.findall(r"^::: ([\w.]+)$", (ROOT / "docs" / "api.md").read_text(), re.M))
    for package in ("aero", "heli_mj", "viz", "agents", "agents/sac", "heli"):
        modules = {package.replace("/", ".")} | {
            f"{package.replace('/', '.')}.{p.stem}"
            for p in (ROOT / package).glob("*.py")
            if not p.name.startswith("_")
        }
        assert modules <= listed, sorted(modules - listed)


def test_help_texts_state_no_speed_figures_of_their_own():
    """Speed and size claims have one source, the results reference: help texts point there."""
    import subprocess
    import sys

    for command in ("train", "eval", "robust", "record"):
        r = subprocess.run([sys.executable, "-m", "heli", command, "--help"], capture_output=True, text=True)
        text = " ".join(r.stdout.split())
        assert r.returncode == 0 and not re.search(r"about a minute|about \d+ ?x|\d+(\.\d+)? MB\b", text), (
            command
        )
    assert "docs/results.md" in subprocess.run([sys.executable, "-m", "heli", "train", "--help"],
                                               capture_output=True, text=True).stdout  # fmt: skip
