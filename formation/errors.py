"""Exceptions a user of ``formation`` can cause, each with a message that says what to change."""


class FormationError(ValueError):
    """The formation graph or its parameters are invalid."""


class StateError(ValueError):
    """Robot positions or poses are unusable (wrong shape, not finite)."""


class SafetyDistanceError(StateError):
    """Two neighbouring robots are at or inside the safety distance delta."""


class UnknownNameError(KeyError):
    """An unknown law, potential or scenario name was given."""

    def __str__(self) -> str:  # KeyError quotes its message; show it plainly
        return str(self.args[0])


def check_choice(kind: str, value: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise :class:`UnknownNameError`."""
    if value not in choices:
        raise UnknownNameError(
            f"unknown {kind} {value!r}; choose one of: {', '.join(map(repr, choices))}"
        )
    return value
