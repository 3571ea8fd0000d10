"""`accessibot questionnaire serve STUDY_DIR --participant P --behaviour-type T`: the page on
which a participant answers, after a session, the SBQ per scenario and the self-report per stage.

The form is built from the instrument files (services/study/data/) and, for the self-report, from
the stages the participant's logged session went through (STUDY_DIR/logs). Submitted answers
are validated by the same readers as hand-filled CSV and written as tidy CSV into the study
folder: ``questionnaire-<P>-<T>.csv`` and ``self_report-<P>-<T>.csv`` (a later submission of the
same session replaces them). Access: the console's auth module (a token per start, a Host
allow-list, submissions only from the page's own origin).
"""

from __future__ import annotations

import logging
from pathlib import Path

from aiohttp import web

from services.behaviour.scenarios import registry
from services.coder.app_thread import LocalPage
from services.wizard.web.auth import AccessPolicy, check_ws_origin

from .questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    SELF_REPORT_COLUMNS,
    Instruments,
    QuestionnaireError,
    read_questionnaire,
    read_self_report,
    write_rows,
)
from .study_data import StudyError, read_sessions

log = logging.getLogger(__name__)
STATIC = Path(__file__).with_name("static")
_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; connect-src 'self'; "
    "frame-ancestors 'none'; base-uri 'none'; form-action 'none'"
)


def session_stages(
    study_dir: Path, participant_id: str, behaviour_type: str
) -> tuple[list[str], list[tuple[str, str]]]:
    """Scenario order and (scenario, stage) list of the participant's logged session."""
    sessions = [
        s
        for s in read_sessions(study_dir / "logs")
        if s.participant_id == participant_id and s.behaviour_type == behaviour_type
    ]
    if not sessions:
        raise StudyError(
            f"{study_dir / 'logs'}: no logged {behaviour_type} session of {participant_id}"
        )
    s = sessions[-1]
    stages = [st for st in s.stages if st[1] not in ("finished", "goodbye")]
    return s.scenario_order, stages


class QuestionnairePage(LocalPage):
    """The page of one participant's session; ``start()`` serves it, ``stop()`` ends it."""

    role = "researcher"
    csp = _CSP
    static_dir = STATIC
    index_file = "questionnaire.html"
    static_files = ("questionnaire.js", "questionnaire.css")

    def __init__(
        self,
        study_dir: Path,
        instruments: Instruments,
        participant_id: str,
        behaviour_type: str,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        policy: AccessPolicy | None = None,
    ) -> None:
        self.study_dir, self.inst = Path(study_dir), instruments
        self.participant_id, self.behaviour_type = participant_id, behaviour_type
        self.scenarios, self.stages = session_stages(self.study_dir, participant_id, behaviour_type)
        super().__init__(host=host, port=port, policy=policy, name="questionnaire:web")

    @property
    def files(self) -> tuple[Path, Path]:
        tag = f"{self.participant_id}-{self.behaviour_type}"
        return (
            self.study_dir / f"questionnaire-{tag}.csv",
            self.study_dir / f"self_report-{tag}.csv",
        )

    async def form(self, request: web.Request) -> web.Response:
        inst = self.inst
        return web.json_response(
            {
                "participant_id": self.participant_id,
                "behaviour_type": self.behaviour_type,
                "scenarios": self.scenarios,
                "titles": {s.name: s.title for s in registry.specs() if s.name in self.scenarios},
                "likert": {str(k): v for k, v in inst.likert.items()},
                "items": [
                    {"id": i.id, "construct": i.construct, "text": i.text} for i in inst.items
                ],
                "self_report": {
                    "question": inst.self_report_question,
                    "scale": {str(k): v for k, v in inst.openness.items()},
                    "stages": [{"scenario": sc, "stage": st} for sc, st in self.stages],
                },
            }
        )

    async def submit(self, request: web.Request) -> web.Response:
        check_ws_origin(request, self.policy)  # answers only from this page's own origin
        try:
            body = await request.json()
            sbq, report = body.get("sbq") or {}, body.get("self_report") or {}
            construct = {i.id: i.construct for i in self.inst.items}
            q_rows = [
                {
                    "participant_id": self.participant_id,
                    "behaviour_type": self.behaviour_type,
                    "scenario": sc,
                    "construct": construct.get(item, ""),
                    "item": item,
                    "rating": str(rating),
                }
                for sc, answers in sbq.items()
                for item, rating in answers.items()
            ]
            s_rows = [
                {
                    "participant_id": self.participant_id,
                    "behaviour_type": self.behaviour_type,
                    "scenario": key.split("/")[0],
                    "stage": key.split("/", 1)[-1],
                    "openness": str(v),
                }
                for key, v in report.items()
            ]
        except (ValueError, AttributeError):
            raise web.HTTPBadRequest(
                text='expected {"sbq": {...}, "self_report": {...}}\n'
            ) from None
        q_path, s_path = self.files
        tmp_q, tmp_s = q_path.with_suffix(".new"), s_path.with_suffix(".new")
        try:  # validated by the readers of hand-filled files before anything is replaced
            write_rows(tmp_q, QUESTIONNAIRE_COLUMNS, q_rows)
            write_rows(tmp_s, SELF_REPORT_COLUMNS, s_rows)
            n_q = len(read_questionnaire(tmp_q, self.inst))
            n_s = len(read_self_report(tmp_s, self.inst))
        except QuestionnaireError as exc:
            tmp_q.unlink(missing_ok=True)
            tmp_s.unlink(missing_ok=True)
            raise web.HTTPBadRequest(text=f"{str(exc).split(': ', 1)[-1]}\n") from None
        tmp_q.replace(q_path)
        tmp_s.replace(s_path)
        log.info(
            "answers of %s (%s): %d SBQ, %d self-report",
            self.participant_id,
            self.behaviour_type,
            n_q,
            n_s,
        )
        return web.json_response(
            {"sbq": n_q, "self_report": n_s, "files": [q_path.name, s_path.name]}
        )

    def add_routes(self, app: web.Application) -> None:
        app.router.add_get("/api/form", self.form)
        app.router.add_post("/api/answers", self.submit)
