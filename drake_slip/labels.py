"""The discrete labels of the model: contact mode and recoverability region."""

from __future__ import annotations

import enum
import numbers


def spelling(name: str) -> str:
    """The one spelling of a named value (a mode, scenario, step model, diagram configuration):
    lower case, words joined by hyphens. The older spelling with underscores reads the same:
    "at_rest" is "at-rest" (names stay case-sensitive: "At-Rest" is not a name)."""
    return name.replace("_", "-")


class Mode(enum.IntEnum):
    """Contact mode of the stance foot (docs/model.md §1)."""

    STICK = 0  # foot at rest, inside the friction cone
    SLIP_FORWARD = 1  # foot sliding forward, x_f_dot > 0
    SLIP_BACKWARD = 2  # foot sliding backward, x_f_dot < 0 (not in the paper)

    @property
    def label(self) -> str:
        """'stick', 'slip-forward' or 'slip-backward' (the CLI and JSON spelling)."""
        return self.name.lower().replace("_", "-")

    @classmethod
    def parse(cls, value) -> Mode:
        """A Mode from a Mode, its int value, its label or its name; ValueError otherwise."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            key = spelling(value.strip().lower())  # modes were always read case-insensitively
            for m in cls:
                if m.label == key:
                    return m
        elif isinstance(value, numbers.Integral) and not isinstance(value, bool) and value in (0, 1, 2):
            return cls(int(value))  # an int or a numpy integer
        allowed = ", ".join(m.label for m in cls)
        raise ValueError(f"mode must be one of {allowed}, got {value!r}")


class Region(enum.IntEnum):
    """Recoverability region of a state in one contact mode (paper Definition 1, docs/model.md §3.2)."""

    STABLE = 0  # reaches safety with u_r = 0
    RECOVERABLE = 1  # needs the ankle (bang-bang u_max), no step
    FALL_PRONE = 2  # no admissible ankle control recovers: a step is needed

    @property
    def label(self) -> str:
        """'stable', 'recoverable' or 'fall_prone' (the CLI and JSON spelling)."""
        return self.name.lower()
