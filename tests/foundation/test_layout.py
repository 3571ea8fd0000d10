"""What the layout promises and no linter checks: modules stay small, and the tracked files speak
of the project alone (no path of one machine, no names of who did what)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
MAX_MODULE_LINES = 400
#: Absolute paths that only exist on one machine.
MACHINE_PATH = re.compile(r"(?<![\w.])(/work/|/home/[a-z]\w*/|/Users/\w+/|/root/|[A-Z]:\\Users\\)")
#: How a team divides work: role names and the like.
ROLE = re.compile(r"\bengineer(s|'s)?\b|\bthe lead(?:'s)?\b(?! in\b)|\bhelper sessions?\b", re.I)
#: Word lists and questionnaires are data, not prose about the project.
DATA = {"services/behaviour/data/words.txt"}
BINARY = {".npz", ".joblib", ".png", ".jpg", ".mcap", ".onnx", ".pem", ".ico"}


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(
            ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True, timeout=30
        ).stdout
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout")
    return [ROOT / line for line in out.splitlines() if line and (ROOT / line).is_file()]


def _modules() -> list[Path]:
    """The project's Python modules outside tests/ (walked when this is not a git checkout)."""
    try:
        files = _tracked()
    except pytest.skip.Exception:
        files = [
            p
            for top in ("services", "schemas", "bench", "deploy")
            for p in (ROOT / top).rglob("*.py")
        ]
    return [
        p
        for p in files
        if p.suffix == ".py" and not p.relative_to(ROOT).as_posix().startswith("tests/")
    ]


def test_no_module_outside_tests_exceeds_the_limit():
    modules = _modules()
    assert len(modules) > 150  # the modules were found
    long = []
    for path in modules:
        rel = path.relative_to(ROOT).as_posix()
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > MAX_MODULE_LINES:
            long.append(f"{rel}: {n} lines")
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_tracked_files_name_no_machine_path_and_no_role():
    found = []
    for path in _tracked():
        rel = path.relative_to(ROOT).as_posix()
        if path.suffix in BINARY or rel in DATA or rel == "tests/foundation/test_layout.py":
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), start=1):
            if MACHINE_PATH.search(line) or ROLE.search(line):
                found.append(f"{rel}:{n}: {line.strip()[:80]}")
    assert not found, "\n".join(found)


@pytest.mark.parametrize(
    "line",
    [
        "see /work/main/docs",
        "ask the lead",
        "the sensor engineer's",
        "C:\\Users\\me\\x",
        "/home/alice/data",
    ],
)
def test_the_checks_catch_what_they_look_for(line):
    assert MACHINE_PATH.search(line) or ROLE.search(line)


@pytest.mark.parametrize(
    "line",
    [
        "The robot took the lead in the interaction.",
        "/tmp is fine",
        "services/perception/pipeline.py",
        "mount --rm /root",
    ],
)
def test_the_checks_let_ordinary_text_through(line):
    assert not ROLE.search(line)
