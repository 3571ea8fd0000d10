"""Every file reader under random and mutated files: a one-line error of its kind or a value.

Readers: session folders (meta.json, frames.csv, images; SessionReader and check_session),
settings files (TOML and JSON), wizard scripts, MCAP recordings. A crash is any other
exception; a hang is caught by pytest-timeout; memory is checked on the process' peak RSS.
"""

from __future__ import annotations

import json
import resource
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.recorder.foxglove_channels import ChannelSpec, ViewerMessage
from services.recorder.mcap_io import RecordingError, RecordingWriter, read_bus_records
from services.runtime import ServiceSettings, SettingsError, load_settings
from services.sensor.session_check import check_session
from services.sensor.session_format import SessionFormatError, SessionReader
from services.wizard.script import ScriptError, load_script, parse_script
from tests.fuzz.cases import count_case
from tests.fuzz.strategies import HOSTILE_VALUES, mutated_bytes
from tests.fuzz.test_session_inputs import make_session

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((ROOT / "services" / "wizard" / "scripts").glob("*.json"))
RSS_GROWTH_KB = 300 * 1024  # peak RSS may not grow by more than this over one test


@pytest.fixture(autouse=True)
def bounded_memory():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    yield
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown < RSS_GROWTH_KB, f"peak RSS grew by {grown} KB"


@pytest.fixture(scope="module")
def workdir():
    path = Path(tempfile.mkdtemp(prefix="fuzz-files-"))
    yield path
    shutil.rmtree(path, ignore_errors=True)


def _one_line(exc: BaseException) -> None:
    assert "\n" not in str(exc), str(exc)


# --- session folders ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def session(workdir) -> Path:
    return make_session(workdir / "good", n=2)


def read_whole_session(root: Path) -> None:
    """Everything a consumer reads; only SessionFormatError may come out."""
    try:
        reader = SessionReader(root)
        for _ in reader:
            pass
        reader.background(), reader.poses(), reader.joints(), reader.truth()
    except SessionFormatError as exc:
        _one_line(exc)
    report = check_session(root)  # never raises
    assert all("\n" not in p for p in report.problems)
    count_case("files")


def _copy(session: Path, workdir: Path) -> Path:
    dst = Path(tempfile.mkdtemp(dir=workdir))
    shutil.copytree(session, dst / "s")
    return dst / "s"


@pytest.mark.parametrize(
    "name", ["meta.json", "frames.csv", "color/000001.png", "depth/000000.png"]
)
@given(data=st.data())
def test_mutated_session_files(session, workdir, name, data):
    root = _copy(session, workdir)
    target = root / name
    target.write_bytes(data.draw(mutated_bytes(target.read_bytes())))
    read_whole_session(root)
    shutil.rmtree(root.parent)


@given(
    field=st.sampled_from(
        ["fps", "width", "height", "fx", "fy", "cx", "cy", "depth_scale", "gravity", "format"]
    ),
    value=HOSTILE_VALUES,
)
def test_hostile_meta_fields(session, workdir, field, value):
    root = _copy(session, workdir)
    meta = json.loads((root / "meta.json").read_text())
    meta[field] = value.decode("latin-1") if isinstance(value, bytes) else value
    (root / "meta.json").write_text(json.dumps(meta))
    read_whole_session(root)
    shutil.rmtree(root.parent)


@given(
    rows=st.lists(
        st.tuples(
            st.one_of(st.integers(-5, 10**13), st.text(max_size=6)),
            st.one_of(st.floats(allow_nan=True), st.text(max_size=6)),
            st.sampled_from(
                ["color/000000.png", "/etc/passwd", "../x.png", "color/000001.png", ""]
            ),
            st.sampled_from(["depth/000000.png", "depth/000001.png", ""]),
        ),
        max_size=6,
    )
)
def test_hostile_frame_rows(session, workdir, rows):
    root = _copy(session, workdir)
    lines = ["index,timestamp_s,color,depth"] + [",".join(map(str, r)) for r in rows]
    (root / "frames.csv").write_text("\n".join(lines) + "\n")
    read_whole_session(root)
    shutil.rmtree(root.parent)


# --- settings files ----------------------------------------------------------------------------

GOOD_TOML = (ROOT / "deploy" / "robot.toml").read_bytes()


@pytest.mark.parametrize("suffix", [".toml", ".json"])
@given(data=st.data())
def test_settings_files(workdir, suffix, data):
    base = (
        GOOD_TOML
        if suffix == ".toml"
        else json.dumps({"common": {"robot_id": "r1", "connect": ["tcp/127.0.0.1:7447"]}}).encode()
    )
    content = data.draw(st.one_of(st.binary(max_size=512), mutated_bytes(base)))
    path = Path(tempfile.mkdtemp(dir=workdir)) / f"settings{suffix}"
    path.write_bytes(content)
    try:
        load_settings(ServiceSettings, "nisa", ["--config", str(path)], environ={})
    except SettingsError as exc:
        _one_line(exc)
    count_case("files")


@given(value=st.one_of(st.text(max_size=80), st.sampled_from(["[", "[[", "[1]", "{}", "null"])))
def test_connect_variable(value):
    try:
        load_settings(ServiceSettings, "nisa", [], environ={"ACCESSIBOT_CONNECT": value})
    except SettingsError as exc:
        _one_line(exc)
    count_case("files")


# --- wizard scripts ----------------------------------------------------------------------------

JSONISH = st.recursive(
    HOSTILE_VALUES.filter(lambda v: not isinstance(v, bytes)),
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=12), inner, max_size=4)
    ),
    max_leaves=20,
)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
@given(data=st.data())
def test_mutated_scripts(workdir, script, data):
    path = Path(tempfile.mkdtemp(dir=workdir)) / "script.json"
    path.write_bytes(data.draw(mutated_bytes(script.read_bytes())))
    try:
        load_script(path)
    except ScriptError as exc:
        _one_line(exc)
    count_case("files")


@given(value=JSONISH)
def test_hostile_script_values(value):
    try:
        parse_script(value)
        parse_script({"steps": [value, {"stop": True}]})
    except ScriptError as exc:
        _one_line(exc)
    count_case("files")


# --- MCAP recordings ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recording(workdir) -> Path:
    path = workdir / "good.mcap"
    writer = RecordingWriter(path)
    for i in range(20):
        writer.write(
            "accessibot/robot1/nisa/level",
            bytes([i]) * 50,
            log_time_ns=i * 1000,
            publish_time_ns=i * 1000,
        )
    # a Foxglove channel beside the bus channels: the bus reader must pass it over
    spec = ChannelSpec("/robot1/nisa/level/json", "json", "nisa.level", "jsonschema", b"{}")
    writer.write_viewer(ViewerMessage(spec, b'{"level": "II"}', 25_000))
    writer.close()
    return path


@given(data=st.data())
def test_mutated_recordings(workdir, recording, data):
    path = Path(tempfile.mkdtemp(dir=workdir)) / "r.mcap"
    path.write_bytes(
        data.draw(st.one_of(mutated_bytes(recording.read_bytes()), st.binary(max_size=256)))
    )
    try:
        for rec in read_bus_records(path):
            assert isinstance(rec.payload, bytes)
    except RecordingError as exc:
        _one_line(exc)
    count_case("files")
