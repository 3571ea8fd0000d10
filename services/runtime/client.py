"""What the bus tools (status, record, replay, topic, view) share: flags, settings, session.

Every tool takes the same flags with the same meaning as the services (``--connect``,
``--robot-id``, ``--config``, ``--zenoh-config``, ``--log-level``) and reads them through the same
layers: defaults < ``--config`` file (``[common]`` and ``[<tool>]`` tables) < environment
(``ACCESSIBOT_<FIELD>``, ``ACCESSIBOT_<TOOL>_<FIELD>``) < flags.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import zenoh

from .router import DEFAULT_LISTEN
from .session import BusConfigError, open_session, zenoh_config
from .settings import ServiceSettings, settings_from_namespace

#: the fields of ServiceSettings a tool takes from its flags
TOOL_FIELDS = ("robot_id", "connect", "zenoh_config", "log_level", "state_dir")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """--help with each default shown (unless the help text already says it) and the
    description's line breaks kept."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "default" not in text
            and action.default not in (None, False, "", argparse.SUPPRESS)
            and action.option_strings
            and action.nargs != 0
        ):
            text += " (default: %(default)s)"
        return text


def _endpoints(value: str) -> list[str]:
    out = [e.strip() for e in value.split(",") if e.strip()]
    if not out:
        raise argparse.ArgumentTypeError("an endpoint such as tcp/127.0.0.1:7447")
    return out


class _AppendEndpoints(argparse.Action):
    """One value per flag (never a positional swallowed); a bare flag means the file's."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, (getattr(namespace, self.dest) or []) + list(values))


def add_bus_arguments(parser: argparse.ArgumentParser, *, robot_id: bool = True) -> None:
    """--connect (one endpoint per flag, repeatable, or comma-separated), --zenoh-config,
    --robot-id, --config and --log-level, as every service has them."""
    parser.add_argument(
        "--connect",
        action=_AppendEndpoints,
        type=_endpoints,
        default=None,
        nargs="?",
        const=[],
        metavar="ENDPOINT",
        help=f"router endpoint; repeat or separate with commas for several "
        f"(default: the --zenoh-config file's, else {DEFAULT_LISTEN})",
    )
    parser.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        help="Zenoh JSON5 config (deploy/*.json5: TLS, access control)",
    )
    if robot_id:
        parser.add_argument(
            "--robot-id",
            default=None,
            help="robot namespace of the keys (default: the config file's, "
            "$ACCESSIBOT_ROBOT_ID, else robot1)",
        )
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="settings file (TOML or JSON, [common] and [<command>] tables)",
    )
    parser.add_argument(
        "--log-level",
        default=None,
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="logging threshold (default INFO)",
    )


def tool_settings(
    tool: str, args: argparse.Namespace, environ: dict[str, str] | None = None
) -> ServiceSettings:
    """The shared settings of a tool: defaults < config file < environment < flags.

    Raises SettingsError (one line naming the setting and where it came from).
    """
    ns = argparse.Namespace(config=getattr(args, "config", None))
    for name in TOOL_FIELDS:
        value = getattr(args, name, None)
        if name == "connect" and isinstance(value, str):
            value = _endpoints(value)
        setattr(ns, name, value)
    return settings_from_namespace(ServiceSettings, tool, ns, environ)


def router_hint(settings: ServiceSettings) -> str:
    """Where the tool looked for a router, and how to start one (for 'cannot connect' errors)."""
    where = (
        ", ".join(settings.connect)
        if settings.connect
        else (
            f"the endpoints of {settings.zenoh_config}" if settings.zenoh_config else DEFAULT_LISTEN
        )
    )
    return (
        f"no router at {where}: start one with `accessibot up` or `accessibot router`, "
        f"or point --connect at a running one"
    )


def open_client(settings: ServiceSettings) -> zenoh.Session:
    """A client session, failing at once with an error a person can act on (BusConfigError)."""
    conf = zenoh_config(mode="client", connect=settings.connect, config_file=settings.zenoh_config)
    # a client that cannot reach its router fails after the scouting timeout; keep it short
    conf.insert_json5("connect/timeout_ms", "1500")
    try:
        return open_session(conf)
    except BusConfigError as exc:
        if "zenoh config" in str(exc):
            raise
        raise BusConfigError(router_hint(settings)) from None
