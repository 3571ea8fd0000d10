"""Settings precedence: defaults < config file < environment < CLI flags; one-line errors."""

from __future__ import annotations

import pytest
from pydantic import Field

from services.runtime import ServiceSettings, SettingsError, load_settings


class DemoSettings(ServiceSettings):
    """Settings of a test service."""

    fps: float = Field(30.0, gt=0)
    loop: bool = False
    names: list[str] = Field(default_factory=list)


def test_defaults_run_out_of_the_box():
    s = load_settings(DemoSettings, "sensor", [], environ={})
    assert (
        s.fps == 30.0 and s.robot_id == "robot1" and s.connect is None
    )  # = the deploy file's, else the local router


def test_precedence(tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text('[common]\nrobot_id = "brian"\nfps = 10\n[sensor]\nfps = 15\nloop = true\n')
    s = load_settings(DemoSettings, "sensor", ["--config", str(cfg)], environ={})
    assert (s.robot_id, s.fps, s.loop) == ("brian", 15.0, True)
    env = {"ACCESSIBOT_FPS": "20", "ACCESSIBOT_SENSOR_NAMES": "a,b"}
    s = load_settings(DemoSettings, "sensor", ["--config", str(cfg)], environ=env)
    assert s.fps == 20.0 and s.names == ["a", "b"]
    env["ACCESSIBOT_SENSOR_FPS"] = "25"  # service-specific beats common
    s = load_settings(DemoSettings, "sensor", ["--config", str(cfg)], environ=env)
    assert s.fps == 25.0
    s = load_settings(
        DemoSettings,
        "sensor",
        ["--config", str(cfg), "--fps", "5", "--no-loop", "--names", "x"],
        environ=env,
    )
    assert (s.fps, s.loop, s.names) == (5.0, False, ["x"])


@pytest.mark.parametrize(
    "argv,env,match",
    [
        (["--fps", "-3"], {}, r"setting 'fps'.*\(from --fps\)"),
        ([], {"ACCESSIBOT_FPS": "fast"}, r"setting 'fps'.*\(from environment ACCESSIBOT_FPS\)"),
        (["--robot-id", "a/b"], {}, r"robot_id"),
    ],
)
def test_bad_values_name_the_setting_and_source(argv, env, match):
    with pytest.raises(SettingsError, match=match) as info:
        load_settings(DemoSettings, "sensor", argv, environ=env)
    assert "\n" not in str(info.value)


def test_bad_config_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[common\nfps=")
    with pytest.raises(SettingsError, match="bad.toml"):
        load_settings(DemoSettings, "sensor", ["--config", str(bad)], environ={})
    unknown = tmp_path / "u.toml"
    unknown.write_text("[sensor]\nframe_rate = 3\n")
    with pytest.raises(SettingsError, match="unknown setting 'frame_rate'"):
        load_settings(DemoSettings, "sensor", ["--config", str(unknown)], environ={})
    with pytest.raises(SettingsError, match="no such file|No such file"):
        load_settings(DemoSettings, "sensor", ["--config", str(tmp_path / "none.toml")], environ={})


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("list.json", b"[1, 2, 3]", r"list.json: must hold tables"),
        ("str.json", b'"robot1"', r"str.json: must hold tables"),
        ("deep.json", b"[" * 100_000, r"deep.json"),
        (
            "latin1.toml",
            '[common]\nrobot_id = "r\u00f6bot"\n'.encode("latin-1"),
            r"latin1.toml: not UTF-8",
        ),
        ("table.toml", b"common = 3\n", r"table.toml: \[common\] is not a table"),
        ("dir.toml", None, r"dir.toml"),
    ],
)
def test_a_bad_config_file_is_one_line_naming_it(tmp_path, name, content, match):
    path = tmp_path / name
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(SettingsError, match=match) as info:
        load_settings(DemoSettings, "sensor", ["--config", str(path)], environ={})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    "value",
    [
        "[",
        "[1, 2]",
        '{"a": 1}',
        "garbage",
        "tcp127.0.0.1:7447",
        '["tcp/127.0.0.1:7447", 5]',
        "[[[[[[[[[[",
        "http://x:80",
        "tcp/",
        "tcp/a b",
    ],
)
def test_a_bad_connect_variable_is_one_line_naming_it(value):
    with pytest.raises(SettingsError, match="ACCESSIBOT_CONNECT") as info:
        load_settings(DemoSettings, "sensor", [], environ={"ACCESSIBOT_CONNECT": value})
    assert "\n" not in str(info.value)


def test_good_connect_values_still_parse():
    for value, want in [
        ("tcp/127.0.0.1:7447", ["tcp/127.0.0.1:7447"]),
        ('["tls/robot.local:7447"]', ["tls/robot.local:7447"]),
        ("tcp/a:1, tcp/b:2", ["tcp/a:1", "tcp/b:2"]),
        ("", []),
        ("[]", []),
    ]:
        s = load_settings(DemoSettings, "sensor", [], environ={"ACCESSIBOT_CONNECT": value})
        assert s.connect == want


def test_a_service_exits_2_on_a_bad_config_so_up_does_not_restart_it(tmp_path, capsys):
    from services.nisa.service import NisaService
    from services.runtime import run_service

    bad = tmp_path / "robot.json"
    bad.write_text("[]")
    assert run_service(NisaService, ["--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robot.json" in err and "Traceback" not in err
