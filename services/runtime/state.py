"""The one state folder of logs and recordings (never the current folder).

Resolution, first that is set: an explicit path (``--state-dir``, the ``state_dir`` setting),
``$ACCESSIBOT_STATE_DIR``, systemd's ``$STATE_DIRECTORY`` (a unit with ``StateDirectory=``),
``$XDG_STATE_HOME/accessibot``, ``~/.local/state/accessibot``. A relative explicit path is made
absolute against the current folder once, when it is resolved.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Mapping

APP = "accessibot"
ENV_VAR = "ACCESSIBOT_STATE_DIR"


def state_dir(explicit: Path | str | None = None, environ: Mapping[str, str] | None = None) -> Path:
    """The absolute state folder (not created here)."""
    env = os.environ if environ is None else environ
    if explicit:
        return Path(explicit).expanduser().absolute()
    if env.get(ENV_VAR):
        return Path(env[ENV_VAR]).expanduser().absolute()
    if env.get("STATE_DIRECTORY"):
        # systemd may list several folders separated by ':'; ours is the first
        return Path(env["STATE_DIRECTORY"].split(":")[0]).absolute()
    xdg = env.get("XDG_STATE_HOME")
    if xdg and Path(xdg).is_absolute():  # the XDG spec says to ignore relative values
        return Path(xdg) / APP
    home = env.get("HOME") or str(Path.home())
    return Path(home) / ".local" / "state" / APP


def private_dir(path: Path | str) -> Path:
    """Create ``path`` (and its parents) readable by the user only: logs and recordings hold
    what participants said and images of them."""
    path = Path(path)
    path.mkdir(mode=0o700, parents=True, exist_ok=True)
    return path


def open_private(path: Path | str, mode: str = "w"):
    """Open a new or existing file as ``open(path, mode)`` would, created with mode 0600."""
    flags = os.O_WRONLY | os.O_CREAT | (os.O_APPEND if "a" in mode else os.O_TRUNC)
    return os.fdopen(os.open(path, flags, 0o600), mode)


def add_state_dir_argument(parser) -> None:
    """``--state-dir`` with its default spelled out in --help."""
    parser.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        help=f"folder for logs and recordings (default ${ENV_VAR}, else "
        "$XDG_STATE_HOME/accessibot, else ~/.local/state/accessibot)",
    )


def console_token_file(state: Path | str, robot_id: str) -> Path:
    """Where the operator's console writes its fresh tokens and their URLs (mode 0600)."""
    return Path(state) / "wizard" / f"{robot_id}-console.tokens"
