"""The wizard service's settings: the consoles, the console's access (hosts, TLS), the link.

One validated settings object (defaults < ``--config`` < ``ACCESSIBOT_WIZARD_*`` < flags); a bad
value is one line naming the setting. Kept apart from the service's wiring (service.py).
"""

from __future__ import annotations

import ipaddress
import ssl
from pathlib import Path

from pydantic import Field, field_validator, model_validator

from services.runtime import ServiceSettings
from services.runtime.state import console_token_file, state_dir


class WizardSettings(ServiceSettings):
    """Settings of the wizard service (operator consoles)."""

    http: bool = Field(True, description="serve the web console")
    http_host: str = Field("127.0.0.1", description="web console address (loopback by default)")
    http_port: int = Field(8088, ge=0, le=65535, description="web console port (0 = any free)")
    token_file: Path | None = Field(
        None,
        description="where the console's fresh tokens and "
        "their URLs go (mode 0600); default: the state folder's "
        "wizard/<robot_id>-console.tokens",
    )
    allowed_hosts: list[str] = Field(
        default_factory=list,
        max_length=32,
        description="more Host names the console answers to (the "
        "name or address the operator's browser uses), name[:port]",
    )
    tls_cert: Path | None = Field(
        None,
        description="TLS certificate of the console (PEM); required when http_host is not loopback",
    )
    tls_key: Path | None = Field(None, description="private key of tls_cert (PEM)")
    operator_id: str = Field(
        "operator",
        pattern=r"^[A-Za-z0-9_.-]{1,32}$",
        description="who operates (goes into every input)",
    )
    console: bool = Field(False, description="terminal console on stdin/stdout")
    script: Path | None = Field(None, description="scripted participant: JSON script to play")
    exit_after_script: bool = Field(True, description="stop the service when the script ends")
    audio: bool = Field(True, description="audio to the console and the scripted voice")
    mic: bool = Field(False, description="publish a local microphone (needs sounddevice)")
    voice: str = Field("en-us", max_length=32, description="espeak-ng voice of the script")
    ack_timeout_s: float = Field(5.0, gt=0, le=120, description="wait for behaviour's ack, s")
    link_probe_period_s: float = Field(
        0.5, gt=0, le=10, description="how often the link to the robot is probed, s"
    )
    link_timeout_s: float = Field(
        1.0,
        gt=0,
        le=10,
        description="the router must answer a probe within this, s, or the link is down",
    )
    held_max_age_s: float = Field(
        60.0,
        ge=0,
        le=3600,
        description="inputs typed while the "
        "link was down go out when it returns if younger than this, "
        "s; older ones are refused visibly (resend by hand)",
    )
    preview_hz: float = Field(5.0, gt=0, le=30, description="live view rate limit, Hz")
    preview_width: int = Field(320, ge=64, le=1280, description="live view width, px")
    disk_path: Path = Field(Path("."), description="where the session log goes (disk check)")
    min_disk_free_gb: float = Field(1.0, ge=0, description="free space the checklist wants, GB")

    @field_validator("script")
    @classmethod
    def _script_exists(cls, v: Path | None) -> Path | None:
        if v is not None and not Path(v).is_file():
            raise ValueError(f"script file {v} does not exist")
        return v

    @field_validator("allowed_hosts")
    @classmethod
    def _hosts(cls, v: list[str]) -> list[str]:
        if v:
            from .web.auth import new_policy  # aiohttp only when the web console is wanted

            new_policy("127.0.0.1", 1, extra_hosts=v)  # ValueError names a bad entry
        return v

    @model_validator(mode="after")
    def _tls_beyond_loopback(self) -> "WizardSettings":
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("tls_cert and tls_key go together: give both or neither")
        for name in ("tls_cert", "tls_key"):
            path = getattr(self, name)
            if path is not None and not Path(path).is_file():
                raise ValueError(f"{name} {path} does not exist")
        if self.http and not is_loopback(self.http_host) and self.tls_cert is None:
            raise ValueError(
                f"http_host {self.http_host} is beyond loopback: the console is "
                "served there over TLS only (give tls_cert and tls_key, the "
                "deploy certificates) or listen on 127.0.0.1"
            )
        return self


def token_file_of(settings: WizardSettings) -> Path:
    return settings.token_file or console_token_file(
        state_dir(settings.state_dir), settings.robot_id
    )


def tls_context(cert: Path, key: Path) -> ssl.SSLContext:
    """Server context of the console; ValueError naming the file when it does not load."""
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        ctx.load_cert_chain(str(cert), str(key))
    except (ssl.SSLError, OSError) as exc:
        raise ValueError(
            f"tls_cert {cert} / tls_key {key} do not load: {getattr(exc, 'reason', None) or exc}"
        ) from None
    return ctx


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
