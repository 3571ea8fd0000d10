"""`accessibot questionnaire`: a CSV template to fill, the import of filled files into a study
folder, and the questionnaire page served to the participant (questionnaire_page)."""

from __future__ import annotations

import argparse
import csv
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from schemas.vocab import BEHAVIOUR_TYPES

from .questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    SELF_REPORT_COLUMNS,
    Instruments,
    QuestionnaireError,
    load_instruments,
    read_questionnaire,
    read_self_report,
    template_rows,
    write_rows,
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"accessibot questionnaire: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """``accessibot questionnaire serve|template|import``: the participant's page, a blank CSV
    to fill by hand, or check hand-filled CSV and copy it into a study folder."""
    p = _Parser(prog="accessibot questionnaire", description=main.__doc__)
    sub = p.add_subparsers(dest="what", required=True)
    t = sub.add_parser("template", help="blank SBQ CSV of one session")
    t.add_argument("out", type=Path)
    t.add_argument("--participant", required=True)
    t.add_argument("--behaviour-type", required=True, choices=BEHAVIOUR_TYPES)
    i = sub.add_parser("import", help="validate filled CSV files and copy them into STUDY_DIR")
    i.add_argument("files", type=Path, nargs="+")
    i.add_argument("study_dir", type=Path)
    s = sub.add_parser("serve", help="the page a participant answers on after a session")
    s.add_argument("study_dir", type=Path)
    s.add_argument("--participant", required=True)
    s.add_argument("--behaviour-type", required=True, choices=BEHAVIOUR_TYPES)
    s.add_argument("--host", default="127.0.0.1")
    s.add_argument("--port", type=int, default=8091)
    args = p.parse_args(argv)
    try:
        inst = load_instruments()
        if args.what == "serve":
            return _serve(args, inst)
        if args.what == "template":
            write_rows(
                args.out,
                QUESTIONNAIRE_COLUMNS,
                template_rows(inst, args.participant, args.behaviour_type),
            )
            print(f"wrote {args.out}")
            return 0
        for f in args.files:
            with open(f, newline="", encoding="utf-8-sig") as fh:
                header = next(csv.reader(fh), [])
            if "openness" in header:
                rows, kind, cols = read_self_report(f, inst), "self_report", SELF_REPORT_COLUMNS
            else:
                rows, kind, cols = (
                    read_questionnaire(f, inst),
                    "questionnaire",
                    QUESTIONNAIRE_COLUMNS,
                )
            dest = write_rows(args.study_dir / f"{kind}-{f.stem}.csv", cols, rows)
            print(f"{f}: {len(rows)} answers -> {dest}")
    except (QuestionnaireError, OSError, ValueError) as exc:
        print(f"accessibot questionnaire: {exc}", file=sys.stderr)
        return 2
    return 0


def _serve(args, inst: Instruments) -> int:
    import threading

    from .questionnaire_page import QuestionnairePage

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    page = QuestionnairePage(
        args.study_dir, inst, args.participant, args.behaviour_type, host=args.host, port=args.port
    ).start()
    print(
        f"questionnaire of {args.participant} ({args.behaviour_type}): open {page.token_url()}",
        flush=True,
    )
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        page.stop()
    return 0
