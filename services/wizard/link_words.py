"""The scripted participant's answers in the tutor's word-linking game (`{"link_word": true}`
steps of a wizard script): a word starting with the letter the robot asked for, never one
already played in the game, by either side.
"""

from __future__ import annotations

import re

#: Words the scripted participant links with, by first letter (word-linking game).
LINK_WORDS = {
    "a": ("apple", "anchor", "arrow"),
    "b": ("banana", "bridge", "basket"),
    "c": ("candle", "castle", "cloud"),
    "d": ("dragon", "desert", "dolphin"),
    "e": ("eagle", "engine", "echo"),
    "f": ("forest", "feather", "fountain"),
    "g": ("garden", "guitar", "glove"),
    "h": ("honey", "harbour", "helmet"),
    "i": ("island", "iron", "igloo"),
    "j": ("jungle", "jacket", "jewel"),
    "k": ("kettle", "kitten", "kingdom"),
    "l": ("lemon", "ladder", "lantern"),
    "m": ("mountain", "mirror", "melon"),
    "n": ("needle", "night", "napkin"),
    "o": ("orange", "ocean", "owl"),
    "p": ("pencil", "planet", "pumpkin"),
    "q": ("queen", "quilt", "question"),
    "r": ("river", "rocket", "ribbon"),
    "s": ("sugar", "silver", "spider"),
    "t": ("tiger", "tomato", "tunnel"),
    "u": ("umbrella", "uncle", "unicorn"),
    "v": ("violin", "valley", "velvet"),
    "w": ("window", "whale", "winter"),
    "x": ("xylophone",),
    "y": ("yellow", "yacht", "yogurt"),
    "z": ("zebra", "zipper", "zero"),
}
_LETTER = re.compile(r"\bletter ([a-z])\b", re.IGNORECASE)
_ROBOT_WORD = re.compile(r"\b(?:my word is|i will say) ([a-z]+)", re.IGNORECASE)
#: the robot's acknowledgement of the participant's word ("Apple, good one."): whoever said it,
#: by the script's link_word or by a plain "say" step, it is used
_ACCEPTED = re.compile(r"\b([a-z]+), good one\b", re.IGNORECASE)


def robot_words(robot_utterances: list[str]) -> set[str]:
    """The words the robot played in the word-linking game ("My word is X", "I will say X"),
    lower case: used words, which a participant's answer must not repeat."""
    return {w.lower() for text in robot_utterances for w in _ROBOT_WORD.findall(text)}


def played_words(robot_utterances: list[str]) -> set[str]:
    """Every word played in the word-linking game as the robot's lines tell it, lower case: the
    robot's own (`robot_words`) and the participant's it accepted."""
    accepted = {w.lower() for text in robot_utterances for w in _ACCEPTED.findall(text)}
    return robot_words(robot_utterances) | accepted


def link_word(robot_utterances: list[str], used: set[str], *, letter_from: int = 3) -> str:
    """A word starting with the letter the robot asked for, none of `used` and none played in
    the game as `robot_utterances` (oldest first) tell it (`played_words`).

    The letter is read from the newest `letter_from` utterances, newest first: the one in "...
    the letter X" or, failing that, the last letter of the robot's own word ("My word is X");
    "apple"-like fallbacks when neither is found.
    """
    used = used | played_words(robot_utterances)
    letter = None
    for text in reversed(robot_utterances[-letter_from:]):
        m = _LETTER.findall(text)
        if m:
            letter = m[-1].lower()
            break
        m = _ROBOT_WORD.findall(text)
        if m:
            letter = m[-1][-1].lower()
            break
    for word in LINK_WORDS.get(letter or "a", ()) + LINK_WORDS["a"]:
        if word not in used:
            return word
    return "apple"
