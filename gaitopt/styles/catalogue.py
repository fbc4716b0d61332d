"""The study's style labels: walking verbs with the meaning and training sentence viewers were shown.

Source: the study's Table "train_words" (meanings from the Oxford dictionary, sentences from the
cited texts) and the paragraph after it, which says why each of the six gaits got its label (for
saunter also its results, which name "the swing leg moving past the landing position and coming
back to it" as what set that gait apart). These
words are data shared by everything that names a gait (style scores, palettes, viewer studies), so
they live in one place.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Label:
    """A walking verb: what it means, how it is used, and why the study gave it to its gait."""

    name: str
    meaning: str
    sentence: str
    why: str = ""


CATALOGUE: dict[str, Label] = {
    label.name: label
    for label in (
        Label(
            "drag",
            "To trail, to hang with its weight, while moving or being moved; to move with "
            "friction on the ground or surface.",
            "I have to drag myself out of bed each day.",
            "a slow movement and a minimal lift of the swing leg from the ground",
        ),
        Label(
            "lope",
            "To run or move with a long bounding stride.",
            "She put the horse into a lope and headed for the shed.",
            "the swing leg takes a relatively bigger step, as if trying a long stride",
        ),
        Label(
            "saunter",
            "Walk leisurely and with no apparent aim.",
            "In June, some flights were delayed at Kennedy when about 100 turtles, seeking a "
            "place to lay their eggs, sauntered across a runway.",
            "the leg movement appeared leisurely, the swing leg moving past the landing "
            "position and coming back to it",
        ),
        Label(
            "shuffle",
            "Walk by dragging one's feet along or without lifting them fully from the ground.",
            "I stepped into my skis and shuffled to the edge of the steep slope.",
            "small steps and minimal lift from the ground",
        ),
        Label(
            "skim",
            "To move, glide, fly or float, lightly and rapidly over or along (the ground, etc.)",
            "The swallows skimmed along the surface of water.",
            "a seemingly gliding movement profile",
        ),
        Label(
            "stagger",
            "To sway involuntarily from side to side when trying to stand or walk erect.",
            "A young woman staggered towards the landlady, and then fell down in a swoon.",
            "slow walking with multiple swings of the swing leg before taking the step",
        ),
    )
}


def label(name: str) -> Label:
    """The catalogue's label ``name`` (case-insensitive); a clear error naming the choices."""
    key = str(name).strip().lower()
    if key not in CATALOGUE:
        raise ValueError(f"unknown style label {name!r}; choose one of {', '.join(CATALOGUE)}")
    return CATALOGUE[key]
