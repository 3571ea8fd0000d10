"""`accessibot`: one command, a subcommand per service and per tool.

Subcommands are imported lazily, so `accessibot status` does not pay for OpenCV or sklearn.
"""

from __future__ import annotations

import importlib
import sys

#: subcommand -> (module, help). Each module has ``main(argv) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "sensor": ("services.sensor.service", "RGB-D source service (--help lists the frame sources)"),
    "perception": ("services.perception.service", "static-pose estimation service"),
    "nisa": ("services.nisa.service", "accessibility level service"),
    "behaviour": ("services.behaviour.service", "scenario state machines and robot actions"),
    "wizard": ("services.wizard.service", "operator console (web, terminal, scripted)"),
    "router": ("services.runtime.router", "Zenoh router in a Python process"),
    "up": ("services.runtime.launcher", "start the router and every service, restart on crash"),
    "status": ("services.runtime.status", "which services are alive, and their health"),
    "demo": ("services.demo.main", "the whole system on its embedded default, end to end"),
    "generate": ("services.sensor.generate", "write synthetic RGB-D sessions with labels"),
    "import": ("services.sensor.importers", "import real RGB-D recordings as sessions"),
    "eval": ("services.nisa.evaluate", "score the pipeline against coder labels (Table V)"),
    "train-regions": ("services.perception.train_regions", "train the skin-region classifier"),
    "train-parts": ("services.perception.train_parts", "learn the body-part segmentation"),
    "record": ("services.recorder.record", "record the bus into an MCAP file"),
    "replay": ("services.recorder.replay", "put an MCAP recording back on the bus"),
    "export": (
        "services.recorder.export",
        "an MCAP recording as a session folder with its live poses",
    ),
    "code": ("services.coder.server", "code detected static poses by hand (web page)"),
    "study-demo": ("services.study.demo", "a whole Section V study with scripted participants"),
    "analyse": ("services.study.analyse", "Tables VIII and IX, self-report, coder agreement"),
    "questionnaire": ("services.study.questionnaire_cli", "questionnaire CSV template and import"),
    "view": ("services.recorder.view", "the bus live in Foxglove (WebSocket server)"),
    "topic": ("services.runtime.topic", "topics on the bus: list, echo KEY, hz KEY"),
    "info": ("services.recorder.info", "channels, counts, rates and duration of an MCAP file"),
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = ["usage: accessibot COMMAND [ARGS...]", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in COMMANDS.items()]
    lines += ["", "accessibot COMMAND --help for the command's options"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"accessibot: unknown command {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    module_name, _ = COMMANDS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        print(
            f"accessibot {name}: not available: missing module {exc.name!r} "
            f"(install the extra that provides it)",
            file=sys.stderr,
        )
        return 2
    result = module.main(rest)
    return int(result or 0)


if __name__ == "__main__":
    sys.exit(main())
