"""`accessibot router`: a Zenoh router in a Python process (no zenohd binary needed)."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import zenoh

from .service import setup_logging
from .session import BusConfigError, open_session, zenoh_config
from .signals import stop_on_signals

log = logging.getLogger(__name__)
DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


def open_router(
    listen: list[str] | None = None,
    *,
    config_file: Path | None = None,
    connect: list[str] | None = None,
) -> zenoh.Session:
    """Open a router session listening on ``listen`` (default: the deploy file's or 7447)."""
    if listen is None and config_file is None:
        listen = [DEFAULT_LISTEN]
    conf = zenoh_config(
        mode="router", listen=listen or [], connect=connect or [], config_file=config_file
    )
    return open_session(conf)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="accessibot router", description=__doc__)
    parser.add_argument(
        "--listen",
        nargs="*",
        default=None,
        help=f"endpoints to listen on (default {DEFAULT_LISTEN})",
    )
    parser.add_argument("--connect", nargs="*", default=None, help="other routers to connect to")
    parser.add_argument(
        "--zenoh-config",
        type=Path,
        default=None,
        help="Zenoh JSON5 config (deploy/*.json5: TLS, access control)",
    )
    parser.add_argument("--log-level", default="INFO")
    args = parser.parse_args(argv)
    setup_logging(args.log_level)
    try:
        session = open_router(args.listen, config_file=args.zenoh_config, connect=args.connect)
    except BusConfigError as exc:
        print(f"accessibot router: error: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    log.info("router %s listening on %s", session.zid(), args.listen or "(config)")
    stop.wait()
    session.close()
    log.info("router stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
