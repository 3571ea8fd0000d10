"""The robot's actions as the wizard's bus-free tests make them."""

from schemas.interaction import RobotAction

NOW = 1_700_000_000.0


def robot_action(
    action_id: str,
    text: str = "Hello.",
    *,
    reply: str | None = None,
    silence: bool = False,
    rule: str = "VI.positive",
) -> RobotAction:
    """A neutral RobotAction saying `text`, in reply to the input `reply` (None: unprompted)."""
    return RobotAction(
        action_id=action_id,
        utterance=text,
        valence="neutral",
        face="neutral",
        voice_rate_wpm=160,
        voice_pitch=50,
        rule=rule,
        in_reply_to=reply,
        silence=silence,
        time_s=NOW,
    )
