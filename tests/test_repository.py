"""The repository explains itself: cited docs exist, links resolve, one home for MUJOCO_GL, a LICENSE."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_SKIP_DIRS = {".venv", "runs", ".git", "build", "__pycache__", ".pytest_cache", ".ruff_cache"}


def _git(*args: str) -> subprocess.CompletedProcess | None:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        return None
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


def _files(*suffixes: str) -> list[Path]:
    """The repository's files with these suffixes (tracked and untracked-not-ignored, or a walk)."""
    listed = _git("ls-files", "--cached", "--others", "--exclude-standard")
    if listed is not None and listed.returncode == 0:
        paths = [ROOT / line for line in listed.stdout.splitlines()]
    else:
        paths = [p for p in ROOT.rglob("*") if not _SKIP_DIRS & set(p.relative_to(ROOT).parts)]
    return sorted(p for p in paths if p.suffix in suffixes and p.is_file())


SOURCES = _files(".py", ".xml", ".md", ".txt", ".toml")


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_every_cited_docs_path_exists():
    cited = {(_rel(f), m) for f in SOURCES for m in re.findall(r"(?<![\w.])docs/[\w./-]*\w", f.read_text())}
    assert cited, "the code and README cite docs/"
    assert sorted(c for c in cited if not (ROOT / c[1]).exists()) == []
    assert (ROOT / "docs" / "MODEL.md").is_file() and (ROOT / "docs" / "DESIGN.md").is_file()


def test_model_and_design_references_point_into_docs():
    bare = re.compile(r"(?<![/\w])(MODEL|DESIGN)\.md")
    offenders = [
        f"{_rel(f)}:{n}"
        for f in SOURCES
        if not _rel(f).startswith("docs/") and f != Path(__file__).resolve()
        for n, line in enumerate(f.read_text().splitlines(), 1)
        if bare.search(line)
    ]
    assert offenders == [], "bare MODEL.md/DESIGN.md references: " + ", ".join(offenders)


def test_relative_markdown_links_resolve():
    broken = []
    for f in _files(".md"):
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", f.read_text()):
            if "://" not in target and not (f.parent / target).exists():
                broken.append(f"{_rel(f)} -> {target}")
    assert broken == []


def test_mujoco_gl_is_chosen_in_one_place():
    setters = [
        f"{_rel(f)}:{n}"
        for f in _files(".py")
        if f != Path(__file__).resolve()
        for n, line in enumerate(f.read_text().splitlines(), 1)
        if re.search(r"""(environ\[|setdefault\(|putenv\()["'](MUJOCO_GL|PYOPENGL_PLATFORM)["']""", line)
    ]
    # the heli command (heli/cli.py: choose_gl_backend) and the test session (tests/conftest.py); no library
    # module sets it on import
    assert {s.split(":")[0] for s in setters} == {"heli/cli.py", "tests/conftest.py"}, setters
    assert len(setters) == 4, setters
    assert "MUJOCO_GL" not in (ROOT / "Makefile").read_text()


def test_license_is_the_apache_2_text_pyproject_names():
    assert re.search(r'^license = "Apache-2.0"$', (ROOT / "pyproject.toml").read_text(), flags=re.M)
    text = (ROOT / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert "END OF TERMS AND CONDITIONS" in text and len(text.splitlines()) > 150


def test_mujoco_log_is_untracked_and_ignored():
    if _git("status") is None:
        pytest.skip("not a git checkout")
    assert _git("ls-files", "MUJOCO_LOG.TXT").stdout == ""
    assert _git("check-ignore", "-q", "MUJOCO_LOG.TXT").returncode == 0


def test_citation_file_names_the_project_and_the_thesis_as_pyproject_and_the_docs_do():
    yaml = pytest.importorskip("yaml")  # PyYAML: a dependency of dm_control's and of MkDocs
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software" and cff["authors"]
    version = re.search(r'^version = "([^"]+)"$', (ROOT / "pyproject.toml").read_text(), flags=re.M)[1]
    assert cff["version"] == version and cff["license"] == "Apache-2.0"
    (thesis,) = [r for r in cff["references"] if r["type"] == "thesis"]
    assert f"*{thesis['title']}*" in (ROOT / "docs/MODEL.md").read_text()


def test_the_command_chooses_egl_before_anything_imports_mujoco():
    """Without a display, `heli` sets MUJOCO_GL=egl before its parser imports heli_mj (dm_control); when the
    parser was built first, dm_control took GLFW and printed GLFW's missing-DISPLAY warning on every command,
    so a refusal was three lines, not one (the wheel check caught it)."""
    import os
    import subprocess
    import sys

    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    }
    code = "import sys, heli.cli; sys.exit(heli.cli.main(['eval', '--task', 'nope']))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "heli eval: error: unknown task 'nope'; choose one of hover, hover_wind, recover, track"
    ], r.stderr


def test_the_changelog_is_versioned_and_its_newest_version_is_the_package_s():
    """CHANGELOG.md in Keep a Changelog's form: `## [X.Y.Z] - YYYY-MM-DD` entries, newest first, each with
    Added/Changed/Deprecated/Removed/Fixed/Security sections only; the newest is pyproject.toml's version."""
    text = (ROOT / "CHANGELOG.md").read_text()
    versions = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d\d-\d\d$", text, flags=re.M)
    assert versions and len(versions) == len(re.findall(r"^## ", text, flags=re.M))
    assert versions == sorted(versions, key=lambda v: tuple(map(int, v.split("."))), reverse=True)
    version = re.search(r'^version = "([^"]+)"$', (ROOT / "pyproject.toml").read_text(), flags=re.M)[1]
    assert versions[0] == version
    kinds = set(re.findall(r"^### (.+)$", text, flags=re.M))
    assert kinds <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, kinds


def test_no_diary_dates_in_code():
    """Code says what is, not when it changed: a date in a .py file is history, which lives in git and in
    CHANGELOG.md."""
    dated = [f"{_rel(f)}:{n}" for f in _files(".py") for n, line in enumerate(f.read_text().splitlines(), 1)
             if re.search(r"\b20\d\d-[01]\d-[0-3]\d\b", line)]  # fmt: skip
    assert dated == []


def test_one_home_for_the_task_name_check():
    """ "unknown task ...; choose one of" is said once (heli_mj.tasks.known_task), not by every caller."""
    homes = [
        _rel(f)
        for f in _files(".py")
        if not _rel(f).startswith("tests/") and "unknown task {" in f.read_text()
    ]
    assert homes == ["heli_mj/tasks.py"]
