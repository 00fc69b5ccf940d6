"""Typed errors of the project (one hierarchy for plant, envs, controllers and mtbctl).

Every error the packages raise on purpose derives from :class:`MtbError`; each says what
was expected and what was got, so that a user who passed a bad value on the command line
knows which field to change and to what. The command line turns any :class:`MtbError`
into one line ``error: <message>`` and exit code 2.

The classes keep their historical built-in bases (``ValueError``, ``RuntimeError``,
``OSError``, ``ImportError``) so that ``except ValueError`` in user code still works.
The base lives here because ``plant`` is the bottom of the dependency rule
(plant <- envs <- controllers <- mtbctl).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

__all__ = [
    "DependencyError",
    "InputFileError",
    "LimitCycleError",
    "ModelError",
    "MtbError",
    "OutputExistsError",
    "OutputPathError",
    "ParameterError",
    "SimulationError",
    "SteadyStateError",
    "ValidityWarning",
    "choices_text",
    "unknown_choice",
]


class MtbError(Exception):
    """Base class of every error the project raises on purpose."""


class ParameterError(MtbError, ValueError):
    """A parameter or option has a bad name or a value outside its allowed range."""


class ModelError(MtbError, ValueError):
    """A model, option or netlist was requested that does not exist or does not fit."""


class SteadyStateError(MtbError, RuntimeError):
    """No steady state was found, or the one found is not unique nearby."""


class LimitCycleError(MtbError, RuntimeError):
    """No periodic orbit was found (the run settles to a steady state, diverges, Newton
    shooting does not converge, or the converged orbit is degenerate)."""


class SimulationError(MtbError, RuntimeError):
    """The integrator failed or ran out of its step/time budget.

    Parameters
    ----------
    message : str
        What failed.
    t : float, optional
        The time reached (s).
    state : mapping of str to float, optional
        The state at ``t`` (SI units); the largest entries are named in the message.
    """

    def __init__(self, message: str, t: float | None = None,
                 state: Mapping[str, float] | None = None) -> None:
        self.t = t
        self.state = dict(state) if state is not None else None
        text = message
        if t is not None:
            text += f" at t = {t:.6g} s"
        if self.state:
            worst = sorted(self.state.items(), key=lambda kv: -abs(_finite_or_inf(kv[1])))
            text += "; state there: " + ", ".join(f"{k} = {v:.4g}" for k, v in worst[:4])
        super().__init__(text)


def _finite_or_inf(v: float) -> float:
    return v if v == v else float("inf")


class _PathMessage(Exception):
    """An error about a path: ``[option] path: reason``, with the three kept as attributes
    (``path``, ``reason``, ``option``)."""

    def __init__(self, path: str | Path, reason: str, option: str | None = None) -> None:
        self.path = str(path)
        self.reason = reason
        self.option = option
        where = f"{option} {self.path}" if option else self.path
        super().__init__(f"{where}: {reason}")

    def __reduce__(self):  # the constructor's arguments, so that it crosses process pools
        return (type(self), (self.path, self.reason, self.option))


class InputFileError(_PathMessage, ParameterError):
    """A file given as input is missing, is a folder, or has a bad format or shape.

    Parameters
    ----------
    path : path
        The file.
    reason : str
        What is wrong with it.
    option : str, optional
        The command-line option or argument that named the file (``--config``).
    """


class OutputPathError(_PathMessage, MtbError, OSError):
    """An output path cannot be written (its folder is a file, it is a folder, it exists
    and overwriting was not allowed, or the file system refused)."""

    def __str__(self) -> str:  # OSError would print its errno tuple
        return str(self.args[0])


class OutputExistsError(OutputPathError, FileExistsError):
    """An output file exists and overwriting was not allowed (``--force``)."""


class DependencyError(MtbError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, module: str, extra: str, feature: str) -> None:
        self.module = module
        self.extra = extra
        super().__init__(f"{feature} needs the Python package {module!r}, which is not "
                         f"installed; install it with: pip install 'mtbctl[{extra}]'")


class ValidityWarning(UserWarning):
    """A result was computed outside the model's range of validity (it is flagged
    ``valid: false`` in JSON output)."""


def choices_text(choices: Sequence[str]) -> str:
    """``a, b or c`` for error messages."""
    items = list(choices)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " or " + items[-1]


def unknown_choice(what: str, value: object, choices: Iterable[object], *,
                   error: type[Exception] = ModelError, extra: str = "") -> Exception:
    """The error for a name that is not one of its choices.

    Its message is ``<what> <value> is unknown; expected one of <choices><extra>``, the one
    form every registry lookup (models, presets, designs, controllers, scenarios, …) uses.

    Parameters
    ----------
    what : str
        What the name names, as the user wrote it: a field (``"model"``) or an option
        (``"--preset"``); empty for none.
    value : object
        The name given; a list or tuple names several bad entries at once.
    choices : iterable
        The valid names, in the order to show them.
    error : type, optional
        The exception class (default :class:`ModelError`).
    extra : str, optional
        Text appended to the list of choices (``" or None"``, ``" (files .json, …)"``).

    Returns
    -------
    Exception
        An instance of ``error``, to be raised by the caller (``raise unknown_choice(…)
        from None``).
    """
    shown = (", ".join(map(repr, value)) if isinstance(value, (list, tuple))
             else repr(value))
    head = f"{what} {shown}" if what else shown
    return error(f"{head} is unknown; expected one of "
                 f"{', '.join(map(str, choices))}{extra}")
