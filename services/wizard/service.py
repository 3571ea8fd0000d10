"""The wizard service: the operator's consoles on the bus (paper V.C, Wizard of Oz speech input).

Reads:  nisa/level (AccessibilityLevel, latched), behaviour/action (RobotAction),
        behaviour/state (InteractionState, latched), perception/parts (FrameParts),
        perception/mask (UserMask), sensor/rgbd (RgbdFrame; colour only, for the live view),
        sensor/audio (AudioChunk; forwarded to pages that listen), */health (Health),
        liveliness accessibot/<robot>/alive/**.
Writes: wizard/speech (SpeechInput), wizard/operator (OperatorAction), sensor/audio
        (AudioChunk: the scripted participant's espeak-ng voice, or a microphone with --mic).

Modes: the web console (default, http://127.0.0.1:8088/), ``--console`` (terminal) and
``--script FILE`` (scripted participant); the web console runs alongside unless ``--no-http``.
The console's tokens are made fresh at every start and written, with their URLs, to
``token_file`` (mode 0600; default ``$XDG_STATE_HOME/accessibot/wizard/<robot_id>-console.tokens``),
never to a log. Beyond loopback it is served over TLS only (``tls_cert`` / ``tls_key``).
The wizard writes no log of its own: every input is on the bus and the behaviour service logs it.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from pathlib import Path
from typing import IO

from schemas import topics
from schemas.health import Health
from schemas.perception import FrameParts, UserMask
from schemas.sensor import AudioChunk, RgbdFrame
from services.runtime import Service, run_service
from services.sensor.codecs import decode_color

from . import audio, preview
from .console import TerminalConsole
from .hub import OperatorHub
from .script import ScriptResult, ScriptRunner, load_script
from .settings import WizardSettings, is_loopback, tls_context, token_file_of

__all__ = ["WizardService", "WizardSettings", "is_loopback", "main", "tls_context", "token_file_of"]

log = logging.getLogger(__name__)


class WizardService(Service):
    """Wires the operator hub to the bus and runs the chosen consoles."""

    name = "wizard"
    Settings = WizardSettings

    def __init__(
        self,
        settings: WizardSettings,
        *,
        stdin: IO[str] | None = None,
        stdout: IO[str] | None = None,
        **kwargs,
    ) -> None:
        super().__init__(settings, **kwargs)
        self.script = load_script(settings.script) if settings.script else None
        self.ssl_context = (
            tls_context(settings.tls_cert, settings.tls_key)
            if settings.http and settings.tls_cert
            else None
        )
        self.token_file: Path | None = None
        self._stdin, self._stdout = stdin, stdout
        self.hub: OperatorHub | None = None
        self.web = None
        self.script_result: ScriptResult | None = None
        self._media_lock = threading.Lock()
        self._mask: UserMask | None = None
        self._parts: FrameParts | None = None
        self._last_preview = 0.0
        self._audio_out: audio.PacedAudioOut | None = None
        self._mic = None
        self._liveliness = None
        self._audio_pub = None

    # --- wiring --------------------------------------------------------------------------------
    def setup(self) -> None:
        s: WizardSettings = self.settings
        bus = self.bus
        speech_pub = bus.publisher(topics.SPEECH)
        operator_pub = bus.publisher(topics.OPERATOR)
        self.hub = OperatorHub(
            publish_speech=speech_pub.put,
            publish_operator=operator_pub.put,
            operator_id=s.operator_id,
            ack_timeout_s=s.ack_timeout_s,
            disk_path=str(s.disk_path),
            min_disk_free_bytes=s.min_disk_free_gb * 1e9,
            held_max_age_s=s.held_max_age_s,
        )
        hub = self.hub
        bus.subscribe(topics.LEVEL, hub.on_level)
        bus.subscribe(topics.ROBOT_ACTION, hub.on_action)
        bus.subscribe(topics.INTERACTION_STATE, hub.on_state)
        bus.subscribe(
            topics.health_topic("behaviour"), self._on_health, key=topics.health_key_all(s.robot_id)
        )
        bus.subscribe(topics.FRAME_PARTS, self._on_parts)
        self._watch_liveliness()
        if s.audio:
            self._audio_pub = bus.publisher(topics.AUDIO)
            if self.script is not None:
                if audio.espeak_available():
                    self._audio_out = audio.PacedAudioOut(self._emit_audio)
                else:
                    log.warning("espeak-ng is not installed; the scripted participant is silent")
            if s.mic:
                try:
                    self._mic = audio.Microphone(self._emit_audio)
                except audio.AudioUnavailable as exc:
                    log.warning("%s", exc)
        if s.http:
            # aiohttp only when the web console is wanted
            from .web.app import WebConsole
            from .web.auth import write_token_file

            bus.subscribe(topics.USER_MASK, self._on_mask)
            bus.subscribe(topics.RGBD_FRAME, self._on_frame)
            if s.audio:
                bus.subscribe(topics.AUDIO, self._on_audio)
            self.web = WebConsole(
                hub,
                host=s.http_host,
                port=s.http_port,
                extra_hosts=s.allowed_hosts,
                ssl_context=self.ssl_context,
                on_refused=self._on_refused,
            )
            try:
                self.web.start()
            except OSError as exc:
                raise ValueError(
                    f"web console cannot listen on {s.http_host}:{s.http_port}: "
                    f"{exc.strerror or exc}"
                ) from None
            path = token_file_of(s)
            try:
                self.token_file = write_token_file(self.web.policy, path, base_url=self.web.url)
            except OSError as exc:
                raise ValueError(
                    f"token_file {path}: cannot write it: {exc.strerror or exc}"
                ) from None
            # the URL without its token: the tokens are in the file only, never in a log
            log.info(
                "web console at %s: open the operator's URL from %s (observer's too)",
                self.web.url,
                self.token_file,
            )
        self.every(0.2, hub.tick, name="ack-timeouts")
        self.every(s.link_probe_period_s, self._probe_link, name="link")

    def _probe_link(self) -> None:
        """Is the robot's router answering? (the Zenoh lease alone notices only after ~10 s)"""
        s: WizardSettings = self.settings
        session = self.bus.session
        up, detail = True, ""
        if not (list(session.info.routers_zid()) or list(session.info.peers_zid())):
            up, detail = False, "no connection to the robot's router"
        else:
            # a liveliness query is answered at once by the router, also when no service is
            # alive; over a cut link it only times out
            t0 = time.monotonic()
            try:
                replies = list(
                    session.liveliness().get(
                        topics.liveliness_key_all(s.robot_id), timeout=s.link_timeout_s
                    )
                )
            except Exception as exc:  # a closing session
                replies, detail = [], f"probe failed: {exc}"
                up = False
            if up and (
                any(r.ok is None for r in replies)
                or time.monotonic() - t0 >= 0.9 * s.link_timeout_s
            ):
                up, detail = (
                    False,
                    f"the robot's router did not answer within {s.link_timeout_s:g} s",
                )
        self.health.set_counter("link_up", float(up))
        self.hub.on_link(up, detail)

    def _on_refused(self, kind: str) -> None:
        self.health.increment(f"console_refused_{kind}")

    def _watch_liveliness(self) -> None:
        key = topics.liveliness_key_all(self.settings.robot_id)
        prefix = key[:-2]
        hub = self.hub

        def on_token(sample) -> None:
            # zenoh thread: only bookkeeping, no zenoh calls (zenoh-notes)
            rest = str(sample.key_expr)[len(prefix) :].split("/")
            if rest and rest[0]:
                alive = str(sample.kind).upper().endswith("PUT")
                hub.on_alive(rest[0], rest[1] if len(rest) > 1 else "", alive)

        session = self.bus.session
        self._liveliness = session.liveliness().declare_subscriber(key, on_token, history=True)
        # the history arrives asynchronously; ask once so the first input already knows
        try:
            for reply in session.liveliness().get(key, timeout=1.0):
                if reply.ok is not None:
                    on_token(reply.ok)
        except Exception as exc:
            log.warning("liveliness query failed: %s", exc)

    def _on_health(self, health: Health) -> None:
        self.hub.on_health(health)

    def _on_parts(self, parts: FrameParts) -> None:
        with self._media_lock:
            self._parts = parts
        self.hub.on_frame_state(parts.state)

    def _on_mask(self, mask: UserMask) -> None:
        with self._media_lock:
            self._mask = mask

    def _on_frame(self, frame: RgbdFrame) -> None:
        web = self.web
        now = time.monotonic()
        if (
            web is None
            or web.client_count == 0
            or now - self._last_preview < 1 / self.settings.preview_hz
        ):
            return
        self._last_preview = now
        with self._media_lock:
            mask, parts = self._mask, self._parts
        with self.health.stage("preview"):
            bgr = decode_color(frame.color)
            m = None
            if mask is not None and abs(mask.frame_index - frame.frame_index) <= 30:
                try:
                    m = preview.decode_mask(mask.mask)
                except ValueError:
                    m = None
            boxes, user_box = {}, None
            if parts is not None and abs(parts.frame_index - frame.frame_index) <= 30:
                boxes = dict(parts.parts)
                if parts.user is not None and 0 <= parts.user < len(parts.persons):
                    user_box = parts.persons[parts.user].bbox
            jpeg = preview.compose(
                bgr, mask=m, parts=boxes, user_box=user_box, width=self.settings.preview_width
            )
        web.broadcast_preview(jpeg)

    def _on_audio(self, chunk: AudioChunk) -> None:
        if self.web is not None and self.web.listening:
            self.web.broadcast_audio(chunk.data, chunk.sample_rate, chunk.channels)

    def _emit_audio(
        self, seq: int, data: bytes, sample_rate: int, channels: int, text: str | None
    ) -> None:
        if self._audio_pub is None:
            return
        self._audio_pub.put(
            AudioChunk(
                stream_id=f"wizard-{self.settings.operator_id}",
                seq=seq,
                capture_time_s=time.time(),
                sample_rate=sample_rate,
                channels=channels,
                data=data,
                text=text,
            )
        )

    def speak(self, text: str) -> None:
        """The scripted participant's line, spoken onto sensor/audio (if espeak-ng is here)."""
        if self._audio_out is None:
            return
        pcm, sr = audio.synthesize(text, voice=self.settings.voice)
        self._audio_out.speak(pcm, sr, text)

    # --- modes ---------------------------------------------------------------------------------
    def run(self) -> None:
        s: WizardSettings = self.settings
        if self.script is not None:
            runner = ScriptRunner(self.hub, self.script, speak=self.speak, stop=self.stopping)
            self.script_result = runner.run()
            if self._audio_out is not None:  # let the last line finish on sensor/audio
                deadline = time.monotonic() + 15.0
                while (
                    not self._audio_out.idle()
                    and time.monotonic() < deadline
                    and not self.stopping.is_set()
                ):
                    time.sleep(0.05)
            r = self.script_result
            self.exit_code = 0 if r.ok else 1
            self.log.info(
                "script finished: %d steps, %d timed out, %s",
                len(r.steps),
                r.timeouts,
                "ok" if r.ok else "with problems",
            )
            if s.exit_after_script or self.stopping.is_set():
                return
        if s.console:
            console = TerminalConsole(
                self.hub, self._stdin or sys.stdin, self._stdout or sys.stdout, stop=self.stopping
            )
            console.run()
            return
        self.stopping.wait()

    def teardown(self) -> None:
        if self.web is not None:
            self.web.stop()
        if self.token_file is not None:  # its tokens die with this process
            try:
                self.token_file.unlink()
            except OSError:
                pass
        if self._audio_out is not None:
            self._audio_out.close()
        if self._mic is not None:
            self._mic.close()
        if self._liveliness is not None:
            try:
                self._liveliness.undeclare()
            except Exception:
                pass


def main(argv: list[str] | None = None) -> int:
    """`accessibot wizard`: exit 0, 2 for bad settings, 1 if a script step failed."""
    return run_service(WizardService, argv)
