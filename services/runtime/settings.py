"""Validated settings per service: defaults < config file < environment < CLI flags.

A service declares a subclass of :class:`ServiceSettings` (plain pydantic, extra fields forbidden).
:func:`load_settings` builds an argparse parser from the fields (``--field-name``), reads an
optional TOML/JSON config file (``[common]`` and ``[<service>]`` tables), then environment
variables ``ACCESSIBOT_<FIELD>`` and ``ACCESSIBOT_<SERVICE>_<FIELD>``, then the flags.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import tomllib
import typing
from pathlib import Path
from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from schemas.topics import check_robot_id

from .settings_help import help_text_of

S = TypeVar("S", bound="ServiceSettings")

# a Zenoh locator: <protocol>/<address>[?<metadata>][#<config>], e.g. tcp/127.0.0.1:7447
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream|unixpipe|serial|vsock)/[^/\s]\S*$")


class SettingsError(ValueError):
    """A setting is invalid; the message is one line naming it and where it came from."""


class ServiceSettings(BaseModel):
    """Settings every service shares (bus connection, identity, health)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    robot_id: str = Field("robot1", description="namespace of this robot's keys")
    mode: Literal["client", "peer", "router"] = Field("client", description="Zenoh session mode")
    connect: list[str] | None = Field(
        None,
        description="Zenoh endpoints to connect to "
        "(default: the zenoh_config file's, else tcp/127.0.0.1:7447)",
    )
    listen: list[str] = Field(default_factory=list, description="Zenoh endpoints to listen on")
    zenoh_config: Path | None = Field(None, description="Zenoh JSON5 config file (deploy/)")
    health_period_s: float = Field(2.0, gt=0, le=60, description="health publish period, s")
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    state_dir: Path | None = Field(
        None,
        description="folder for logs and recordings (default "
        "$XDG_STATE_HOME/accessibot, else ~/.local/state/accessibot)",
    )

    @field_validator("robot_id")
    @classmethod
    def _robot_id(cls, v: str) -> str:
        return check_robot_id(v)

    @field_validator("connect", "listen")
    @classmethod
    def _endpoints(cls, v: list[str] | None) -> list[str] | None:
        for endpoint in v or ():
            if not _ENDPOINT.match(endpoint):
                raise ValueError(f"{endpoint!r} is not a Zenoh endpoint like tcp/127.0.0.1:7447")
        return v


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _is_bool(annotation: Any) -> bool:
    return annotation is bool


def _is_list(annotation: Any) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (list, tuple):
        return True
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return any(_is_list(a) for a in typing.get_args(annotation) if a is not type(None))
    return False


def add_settings_arguments(parser: argparse.ArgumentParser, cls: type[ServiceSettings]) -> None:
    """Add one flag per settings field (defaults stay None so unset flags do not override)."""
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="settings file (TOML or JSON) with [common] and per-service tables",
    )
    for name, field in cls.model_fields.items():
        help_text = help_text_of(field)
        if _is_bool(field.annotation):
            parser.add_argument(
                _flag(name),
                dest=name,
                default=None,
                action=argparse.BooleanOptionalAction,
                help=help_text,
            )
        elif _is_list(field.annotation):
            parser.add_argument(_flag(name), dest=name, default=None, nargs="*", help=help_text)
        else:
            parser.add_argument(_flag(name), dest=name, default=None, help=help_text)


def read_config_file(path: Path, service: str) -> dict[str, Any]:
    """``[common]`` then ``[<service>]`` tables of a TOML or JSON settings file."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SettingsError(f"config file {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise SettingsError(f"config file {path}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = json.loads(text) if str(path).endswith(".json") else tomllib.loads(text)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise SettingsError(f"config file {path}: {exc}".splitlines()[0]) from None
    except RecursionError:
        raise SettingsError(f"config file {path}: nested too deeply") from None
    if not isinstance(data, dict):
        raise SettingsError(
            f"config file {path}: must hold tables ([common], [{service}]), "
            f"not a {type(data).__name__}"
        )
    out: dict[str, Any] = {}
    for table in ("common", service):
        section = data.get(table, {})
        if not isinstance(section, dict):
            raise SettingsError(f"config file {path}: [{table}] is not a table")
        out.update(section)
    return out


def read_env(
    cls: type[ServiceSettings],
    service: str,
    environ: dict[str, str],
    names: dict[str, str] | None = None,
) -> dict[str, Any]:
    """``ACCESSIBOT_<FIELD>`` then ``ACCESSIBOT_<SERVICE>_<FIELD>``; lists as JSON or commas.

    names: filled with the variable each field came from.
    """
    out: dict[str, Any] = {}
    for prefix in ("ACCESSIBOT_", f"ACCESSIBOT_{service.upper()}_"):
        for name, field in cls.model_fields.items():
            raw = environ.get(prefix + name.upper())
            if raw is None:
                continue
            if names is not None:
                names[name] = prefix + name.upper()
            if _is_list(field.annotation):
                raw = raw.strip()
                if raw.startswith("["):
                    try:
                        value = json.loads(raw)
                    except (ValueError, RecursionError):
                        value = None
                    if not isinstance(value, list):
                        raise SettingsError(
                            f"environment {prefix}{name.upper()}: not a JSON "
                            f"list of strings nor comma-separated"
                        )
                    out[name] = value
                else:
                    out[name] = [x.strip() for x in raw.split(",") if x.strip()]
            else:
                out[name] = raw
    return out


def settings_from_namespace(
    cls: type[S], service: str, ns: argparse.Namespace, environ: dict[str, str] | None = None
) -> S:
    """Merge file < env < flags from a parsed namespace and validate."""
    environ = dict(os.environ if environ is None else environ)
    sources: dict[str, str] = {}
    merged: dict[str, Any] = {}
    config = getattr(ns, "config", None)
    if config is not None:
        for k, v in read_config_file(config, service).items():
            merged[k], sources[k] = v, f"config file {config}"
    env_names: dict[str, str] = {}
    for k, v in read_env(cls, service, environ, env_names).items():
        merged[k], sources[k] = v, f"environment {env_names[k]}"
    for k in cls.model_fields:
        v = getattr(ns, k, None)
        if v is not None:
            merged[k], sources[k] = v, _flag(k)
    try:
        return cls.model_validate(merged)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = str(err["loc"][0]) if err.get("loc") else "?"
        where = sources.get(loc, "default")
        if err.get("type") == "extra_forbidden":
            raise SettingsError(f"unknown setting {loc!r} (from {where})") from None
        raise SettingsError(f"setting {loc!r}: {err['msg']} (from {where})") from None


def load_settings(
    cls: type[S],
    service: str,
    argv: list[str] | None = None,
    environ: dict[str, str] | None = None,
    prog: str | None = None,
) -> S:
    """Parse ``argv`` with flags generated from ``cls`` and return validated settings."""
    parser = argparse.ArgumentParser(
        prog=prog or f"accessibot {service}",
        description=(cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else None,
    )
    add_settings_arguments(parser, cls)
    ns = parser.parse_args(argv)
    return settings_from_namespace(cls, service, ns, environ)
