"""`accessibot wizard --console`: the operator's inputs in a terminal (no browser needed).

A plain line is the participant's words. Commands start with ``/`` (``//`` sends a line that
starts with a slash). Robot actions, level changes and delivery problems are printed as they
arrive. The parser is pure; :class:`TerminalConsole` drives an :class:`~.hub.OperatorHub`.
"""

from __future__ import annotations

import queue
import shlex
import threading
from dataclasses import dataclass, field
from typing import IO, Callable

from services.behaviour.scenarios import registry

from .counterbalance import plan
from .hub import OperatorHub
from .inputs import InputError, parse_behaviour_type, parse_scenario_order

HELP = """\
  TEXT              the participant's words (the behaviour service judges them)
  /pos [TEXT]       positive response      /neg [TEXT]   negative response
  /none             no response            /repeat       participant asks to repeat
  /say TEXT         the robot says TEXT    /mark TEXT    timestamped marker in the log
  /undo             undo the last speech / say input
  /resend ID        send a not delivered input again
  /start PID NAME TYPE ORDER   e.g. /start P07 Alex aware rt,rrf  (NAME may be "quoted")
  /plan INDEX [SESSION]        counterbalanced TYPE and ORDER for participant INDEX (0-based)
  /pause /resume /stop         session control
  /hold /release    hold the no-response timeout (participant thinking) / let it run again
  /estop            EMERGENCY STOP: silence the robot now
  /voice            test utterance (checklist)       /check   pre-session checklist
  /status           connection, session and pending inputs
  /help             this list                        /quit    leave the console"""


def scenario_help() -> str:
    """The registered scenarios with the words ORDER accepts for each (the registry's)."""
    lines = ["  scenarios (ORDER: names or short names, comma-separated):"]
    for spec in registry.specs():
        words = ", ".join(registry.aliases_of(spec))
        lines.append(f"    {spec.title:<20} {words}")
    return "\n".join(lines)


_CATEGORY_COMMANDS = {
    "pos": "positive",
    "neg": "negative",
    "none": "no_response",
    "repeat": "repeat",
}
_PLAIN = {
    "pause": "pause",
    "resume": "resume",
    "stop": "stop",
    "estop": "emergency_stop",
    "hold": "timeout_hold",
    "release": "timeout_release",
}


@dataclass(frozen=True)
class Command:
    """A parsed console line: ``name`` and its arguments."""

    name: str
    text: str = ""
    args: dict = field(default_factory=dict)


def parse_line(line: str) -> Command | None:
    """One console line -> Command (None for a blank line). InputError for a bad command."""
    line = line.rstrip("\r\n")
    if not line.strip():
        return None
    if line.startswith("//"):
        return Command("speech", line[1:])
    if not line.startswith("/"):
        return Command("speech", line)
    head, _, rest = line[1:].partition(" ")
    name, rest = head.lower(), rest.strip()
    if name in _CATEGORY_COMMANDS:
        return Command("speech", rest, {"category": _CATEGORY_COMMANDS[name]})
    if name in ("say", "mark", "marker"):
        if not rest:
            raise InputError(f"/{name} needs a text, e.g. /{name} hello")
        return Command("say" if name == "say" else "marker", rest)
    if name in _PLAIN:
        return Command(_PLAIN[name])
    if name == "start":
        try:
            parts = shlex.split(rest)
        except ValueError as exc:
            raise InputError(f"/start: {exc}") from None
        if len(parts) != 4:
            raise InputError("usage: /start PID NAME TYPE ORDER, e.g. /start P07 Alex aware rt,rrf")
        pid, pname, btype, order = parts
        return Command(
            "session_start",
            args={
                "participant_id": pid,
                "participant_name": pname,
                "behaviour_type": parse_behaviour_type(btype),
                "scenario_order": parse_scenario_order(order),
            },
        )
    if name == "plan":
        parts = rest.split()
        if not parts or len(parts) > 2 or not all(p.isdigit() for p in parts):
            raise InputError("usage: /plan INDEX [SESSION], e.g. /plan 3 1")
        return Command(
            "plan", args={"index": int(parts[0]), "session": int(parts[1]) if len(parts) > 1 else 1}
        )
    if name == "resend":
        if not rest:
            raise InputError("usage: /resend ID")
        return Command("resend", rest)
    if name in ("undo", "status", "help", "quit", "exit", "check", "voice"):
        return Command("quit" if name == "exit" else name)
    raise InputError(f"unknown command /{name}; /help lists the commands")


def format_event(event: dict) -> str | None:
    """One line for a hub event worth showing in the terminal (None = not shown)."""
    kind = event.get("type")
    if kind == "action":
        a = event["action"]
        extra = " ".join(filter(None, [a.get("face"), ",".join(a.get("gestures") or [])]))
        if a.get("silence"):
            return "ROBOT  [silenced: emergency stop]"
        return f"ROBOT  {a.get('utterance') or '(silent)'}  [{a.get('valence')} {extra}]".rstrip()
    if kind == "level":
        p = event["point"]
        c = event["level"]["components"]
        return (
            f"LEVEL  {p['level']} (finer {p['finer']})  lower {c['lower_trunk']} upper "
            f"{c['upper_trunk']} lean {c['lean']} arms {c['arms']}"
        )
    if kind == "state":
        s = event["state"]
        return f"STATE  {s['status']} {s.get('scenario') or ''} {s.get('stage') or ''}".rstrip()
    if kind == "alive":
        return "ALIVE  " + " ".join(f"{k}={v}" for k, v in sorted(event["alive"].items()))
    if kind == "input":
        rec = event["input"]
        if rec["status"] in ("not_delivered", "not_acknowledged"):
            return (
                f"NOT DELIVERED  {rec['id']}  {rec['summary']}: {rec['reason']} "
                f"(/resend {rec['id']})"
            )
        if rec["status"] == "acknowledged":
            return f"ok     {rec['id']}"
        if rec["status"] == "held":
            return f"HELD   {rec['id']}  {rec['summary']}: goes out when the link returns"
    if kind == "link":
        link = event["link"]
        if link["up"] is False:
            return f"LINK   robot link DOWN: {link.get('detail') or 'no answer'}"
        return "LINK   robot link up"
    return None


class TerminalConsole:
    """Reads lines from ``stdin``, sends them through ``hub``, prints to ``out``."""

    def __init__(
        self,
        hub: OperatorHub,
        stdin: IO[str],
        out: IO[str],
        *,
        stop: threading.Event | None = None,
        echo_acks: bool = False,
    ) -> None:
        self.hub, self._in, self._out = hub, stdin, out
        self._stop = stop or threading.Event()
        self._echo_acks = echo_acks
        self._print_lock = threading.Lock()
        self.errors = 0

    def _print(self, text: str) -> None:
        with self._print_lock:
            self._out.write(text + "\n")
            self._out.flush()

    def _on_event(self, event: dict) -> None:
        if (
            event.get("type") == "input"
            and event["input"]["status"] == "acknowledged"
            and not self._echo_acks
        ):
            return
        line = format_event(event)
        if line:
            self._print(line)

    def execute(self, cmd: Command) -> bool:
        """Run one command; False when the console should end."""
        hub = self.hub
        if cmd.name == "speech":
            rec = hub.speech(cmd.text, cmd.args.get("category"))
        elif cmd.name in ("say", "marker"):
            rec = hub.operator(cmd.name, text=cmd.text)
        elif cmd.name == "session_start":
            rec = hub.operator("session_start", **cmd.args)
        elif cmd.name in (
            "pause",
            "resume",
            "stop",
            "emergency_stop",
            "undo",
            "timeout_hold",
            "timeout_release",
        ):
            rec = hub.operator(cmd.name)
        elif cmd.name == "resend":
            rec = hub.resend(cmd.text)
        elif cmd.name == "voice":
            rec = hub.voice_test_start()
        elif cmd.name == "plan":
            p = plan(cmd.args["index"], cmd.args["session"])
            self._print(
                f"plan   participant {cmd.args['index']} session {p.session}: "
                f"{p.behaviour_type} {','.join(p.scenario_order)}"
            )
            return True
        elif cmd.name == "check":
            for c in hub.checks():
                self._print(f"check  [{c.state:>7}] {c.label}: {c.detail}")
            return True
        elif cmd.name == "status":
            self._print(self.status_text())
            return True
        elif cmd.name == "help":
            self._print(HELP)
            self._print(scenario_help())
            return True
        elif cmd.name == "quit":
            return False
        else:  # parse_line only makes the names above
            raise InputError(f"unknown command {cmd.name}")
        if rec.status == "not_delivered":
            self._print(
                f"NOT DELIVERED  {rec.input_id}  {rec.summary}: {rec.reason} "
                f"(/resend {rec.input_id})"
            )
        else:
            self._print(f"sent   {rec.input_id}  {rec.summary}")
        return True

    def status_text(self) -> str:
        hub = self.hub
        alive = hub.alive_counts()
        lines = [
            "status "
            + " ".join(
                f"{s}={'up' if alive.get(s) else 'DOWN'}"
                for s in ("sensor", "perception", "nisa", "behaviour")
            )
        ]
        st = hub.state
        if st is not None:
            lines.append(
                f"       session {st.status} {st.participant_id or '-'} "
                f"{st.behaviour_type or '-'} {st.scenario or '-'} {st.stage or '-'}"
            )
        if hub.level is not None:
            lines.append(f"       level {hub.level.level} (finer {hub.level.finer})")
        waiting = [r for r in hub.tracker.records() if r.status != "acknowledged"]
        for r in waiting[-10:]:
            lines.append(f"       {r.status:<16} {r.input_id}  {r.summary}")
        return "\n".join(lines)

    def handle_line(self, line: str) -> bool:
        """Parse and run one line, printing a one-line error for a bad one."""
        try:
            cmd = parse_line(line)
            return True if cmd is None else self.execute(cmd)
        except InputError as exc:
            self.errors += 1
            self._print(f"error  {exc}")
            return True

    def run(self, *, tick: Callable[[], None] | None = None) -> None:
        """Until end of input, /quit or ``stop``. Lines are read on a helper thread."""
        lines: queue.Queue[str | None] = queue.Queue()

        def reader() -> None:
            for line in self._in:
                lines.put(line)
            lines.put(None)

        threading.Thread(target=reader, name="wizard:stdin", daemon=True).start()
        self.hub.add_listener(self._on_event)
        self._print("accessibot wizard console: /help lists the commands")
        try:
            while not self._stop.is_set():
                try:
                    line = lines.get(timeout=0.2)
                except queue.Empty:
                    if tick:
                        tick()
                    continue
                if line is None or not self.handle_line(line):
                    break
        finally:
            self.hub.remove_listener(self._on_event)
