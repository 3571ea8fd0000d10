"""`accessibot code SESSION... [--coder ID]`: the coder's web page (aiohttp, the console's
access control: a token made at start, a Host allow-list, same-origin writes).

The page lists every detected static pose of the sessions, shows the colour frame from the
middle of the hold (depth on request) and takes the four components from the keyboard; each
answer is saved at once to ``SESSION/coders/<ID>.csv`` (services.coder.poses). ``--agreement
A.csv B.csv`` prints the inter-coder agreement and kappa of two coder files instead.
"""

from __future__ import annotations

import argparse
import asyncio
import csv
import json
import logging
import sys
import threading
from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
from aiohttp import web

from services.wizard.web.auth import AccessPolicy, check_ws_origin, write_token_file

from .app_thread import LocalPage
from .poses import (
    CoderError,
    PoseToCode,
    agreement,
    check_coder_id,
    code_pose,
    coder_file,
    read_coder_rows,
    session_poses,
    write_coder_rows,
    write_session_labels,
)

log = logging.getLogger(__name__)
STATIC = Path(__file__).with_name("static")
_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self'; "
    "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)


def frame_image(session: Path, index: int, kind: str) -> bytes:
    """JPEG of frame ``index`` of ``session``: colour as recorded, or depth as a colour map."""
    with open(session / "frames.csv", newline="") as f:
        row = next((r for r in csv.DictReader(f) if int(r["index"]) == index), None)
    if row is None:
        raise CoderError(f"{session}: no frame {index}")
    if kind == "depth":
        depth = cv2.imread(str(session / row["depth"]), cv2.IMREAD_UNCHANGED)
        if depth is None:
            raise CoderError(f"{session}: cannot read {row['depth']}")
        valid = depth > 0
        lo, hi = np.percentile(depth[valid], (2, 98)) if valid.any() else (0, 1)
        scaled = np.clip((depth.astype(np.float32) - lo) / max(hi - lo, 1.0) * 255, 0, 255)
        img = cv2.applyColorMap(scaled.astype(np.uint8), cv2.COLORMAP_TURBO)
        img[~valid] = 0
    else:
        img = cv2.imread(str(session / row["color"]), cv2.IMREAD_COLOR)
        if img is None:
            raise CoderError(f"{session}: cannot read {row['color']}")
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    return buf.tobytes()


class CoderServer(LocalPage):
    """The coder page for ``poses`` on ``host:port`` in its own event-loop thread."""

    role = "coder"
    csp = _CSP
    static_dir = STATIC
    static_files = ("coder.js", "coder.css")

    def __init__(
        self,
        poses: Sequence[PoseToCode],
        coder: str,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        policy: AccessPolicy | None = None,
    ) -> None:
        self.poses, self.coder = list(poses), check_coder_id(coder)
        super().__init__(host=host, port=port, policy=policy, name="coder:web")
        self._lock = threading.Lock()
        self._coded: dict[str, dict] = {}
        for session in {p.session for p in self.poses}:
            for r in read_coder_rows(coder_file(session, self.coder)):
                self._coded[f"{session.name}/{r['pose_id']}"] = r

    # --- handlers -----------------------------------------------------------------------------

    def _entry(self, i: int, p: PoseToCode) -> dict:
        return {
            "i": i,
            "key": p.key,
            "session": p.session.name,
            "pose_id": p.pose_id,
            "start_frame": p.start_frame,
            "end_frame": p.end_frame,
            "shown_frame": p.shown_frame,
            "participant_id": p.participant_id,
            "coded": self._coded.get(p.key),
        }

    async def list_poses(self, request: web.Request) -> web.Response:
        with self._lock:
            poses = [self._entry(i, p) for i, p in enumerate(self.poses)]
        return web.json_response({"coder": self.coder, "poses": poses})

    def _pose(self, request: web.Request) -> tuple[int, PoseToCode]:
        try:
            i = int(request.match_info["i"])
            return i, self.poses[i]
        except (ValueError, IndexError):
            raise web.HTTPNotFound(text="no such pose\n") from None

    async def image(self, request: web.Request) -> web.Response:
        _, p = self._pose(request)
        kind = request.query.get("kind", "color")
        if kind not in ("color", "depth"):
            raise web.HTTPBadRequest(text="kind must be color or depth\n")
        try:
            data = await asyncio.get_running_loop().run_in_executor(
                None, frame_image, p.session, p.shown_frame, kind
            )
        except CoderError as exc:
            raise web.HTTPNotFound(text=f"{exc}\n") from None
        return web.Response(
            body=data, content_type="image/jpeg", headers={"Cache-Control": "no-store"}
        )

    async def code(self, request: web.Request) -> web.Response:
        check_ws_origin(request, self.policy)  # a write must come from this page's own origin
        i, p = self._pose(request)
        try:
            body = await request.json()
            row = code_pose(
                p,
                self.coder,
                **{k: str(body.get(k, "")) for k in ("lower_trunk", "upper_trunk", "lean", "arms")},
            )
        except (json.JSONDecodeError, AttributeError):
            raise web.HTTPBadRequest(text="expected a JSON object\n") from None
        except CoderError as exc:
            raise web.HTTPBadRequest(text=f"{exc}\n") from None
        with self._lock:
            self._coded[p.key] = row
            rows = [r for k, r in self._coded.items() if k.split("/")[0] == p.session.name]
            write_coder_rows(coder_file(p.session, self.coder), rows)
        log.info("%s coded %s: %s / %s", self.coder, p.key, row["level"], row["finer"])
        return web.json_response(self._entry(i, p))

    def add_routes(self, app: web.Application) -> None:
        app.router.add_get("/api/poses", self.list_poses)
        app.router.add_get("/api/image/{i}", self.image)
        app.router.add_post("/api/code/{i}", self.code)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"accessibot code: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = _Parser(prog="accessibot code", description="code detected static poses by hand")
    p.add_argument("sessions", type=Path, nargs="*")
    p.add_argument("--coder", default="coder1", help="your coder id (file name of your answers)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8090)
    p.add_argument("--token-file", type=Path, help="also write the token and URL here (0600)")
    p.add_argument(
        "--agreement",
        type=Path,
        nargs=2,
        metavar=("A.csv", "B.csv"),
        help="print the agreement and kappa of two coder files and exit",
    )
    p.add_argument(
        "--labels",
        action="store_true",
        help="write each SESSION/poses.csv from the coder's answers (for accessibot eval) and exit",
    )
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.agreement:
            res = agreement(*args.agreement)
            print(json.dumps(res, indent=2))
            return 0
        if not args.sessions:
            p.error("give one or more SESSION folders (or --agreement A.csv B.csv)")
        if args.labels:
            for s in args.sessions:
                print(f"wrote {write_session_labels(s, args.coder)}")
            return 0
        poses = [pose for s in args.sessions for pose in session_poses(s)]
        server = CoderServer(poses, args.coder, host=args.host, port=args.port).start()
    except (CoderError, OSError) as exc:
        print(f"accessibot code: {exc}", file=sys.stderr)
        return 2
    if args.token_file:
        write_token_file(server.policy, args.token_file, base_url=server.url)
    print(
        f"{len(poses)} poses of {len(args.sessions)} session(s) for coder {args.coder}: "
        f"open {server.token_url()}",
        flush=True,
    )
    stop = threading.Event()
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0
