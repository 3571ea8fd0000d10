"""The registry of source names: one list that the setting, its errors and the sources follow."""

from __future__ import annotations

import ast
import importlib
import typing
from pathlib import Path

import pytest

from services.runtime.settings import SettingsError, load_settings
from services.sensor import sources
from services.sensor.service import SensorSettings
from services.sensor.sources import (
    SOURCE_NAMES,
    SOURCE_SPECS,
    SOURCES,
    FrameSource,
    open_source,
    parse_source_spec,
)

PACKAGE = Path(sources.__file__).parent


def _settings(argv):
    return load_settings(SensorSettings, "sensor", argv, environ={})


def test_setting_is_a_literal_of_the_registry():
    assert SOURCE_NAMES == tuple(SOURCES) == ("synthetic", "session", "realsense", "k4a", "openni2")
    ann = SensorSettings.model_fields["source"].annotation
    assert typing.get_origin(ann) is typing.Literal
    assert typing.get_args(ann) == SOURCE_NAMES
    assert SOURCE_SPECS == ("synthetic", "session:PATH", "realsense", "k4a", "openni2")


def test_every_kind_opens_its_class():
    # the factories name real classes (devices are imported without opening one)
    for kind in SOURCES.values():
        module, _, cls = kind.factory.partition(":")
        assert isinstance(getattr(importlib.import_module(module, sources.__name__), cls), type)


def test_session_spec_is_short_for_two_settings(tmp_path):
    a = _settings(["--source", f"session:{tmp_path}"])
    b = _settings(["--source", "session", "--session-path", str(tmp_path)])
    assert (a.source, a.session_path) == (b.source, b.session_path) == ("session", tmp_path)
    assert a.source_spec == f"session:{tmp_path}"
    assert _settings([]).source_spec == "synthetic"
    with pytest.raises(SettingsError, match="different folders"):
        _settings(["--source", f"session:{tmp_path}", "--session-path", str(tmp_path / "x")])


@pytest.mark.parametrize("bad", ["webcam", "Synthetic", "kinect"])
def test_unknown_name_lists_the_registry(bad):
    with pytest.raises(SettingsError) as exc:
        _settings(["--source", bad])
    msg = str(exc.value)
    assert "source must be one of " + ", ".join(SOURCE_SPECS) in msg and "\n" not in msg
    with pytest.raises(ValueError, match="source must be one of"):
        open_source(bad)


def test_spec_paths():
    kind, path = parse_source_spec("session:/data/s1")
    assert kind.name == "session" and path == "/data/s1"
    assert parse_source_spec("synthetic") == (SOURCES["synthetic"], None)
    with pytest.raises(ValueError, match="needs a path"):
        parse_source_spec("session")
    with pytest.raises(ValueError, match="takes no path"):
        parse_source_spec("synthetic:/x")


def test_synthetic_is_a_frame_source():
    src = open_source("synthetic", seed=1, fps=5.0, seconds=1.0, loop=False)
    assert isinstance(src, FrameSource)


def _imports(path: Path) -> set[str]:
    """Modules imported at the top level of a file (relative ones as '.name')."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom):
            out.add("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_sources_import_only_the_base_not_one_another():
    for name in ("synthetic", "session", "devices"):
        got = {m for m in _imports(PACKAGE / f"{name}.py") if m.startswith(".")}
        assert got <= {".base", "..session_format"}, (name, got)
    assert not {m for m in _imports(PACKAGE / "base.py") if m.startswith(".")}


def test_docs_table_lists_the_registry():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "sensor.md").read_text()
    section = doc.split("\n## Sources\n", 1)[1].split("\n## ", 1)[0]
    rows = [ln.split("`")[1] for ln in section.splitlines() if ln.startswith("| `")]
    assert tuple(rows) == SOURCE_SPECS
