"""Parsers of command-line values: each turns a bad value into a one-line message that names
it and says what is allowed (argparse prefixes the option).

One rule for lists everywhere (systems, controllers, scenarios, trajectories, gains of a single
run's scenario list): an empty entry or an entry given twice is refused, never dropped or
merged silently.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from flatloops.controllers import resolve
from flatloops.controllers.loading import known_controllers
from flatloops.errors import FlatloopsError, InvalidParameter
from flatloops.registry import split_names
from flatloops.scenarios import parse_scenario, parse_scenario_list
from flatloops.systems import SYSTEMS


def path(option: str):
    """A file path; the empty string is refused (it would mean the current folder)."""
    def parse(text: str) -> Path:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"{text!r} is empty; {option} needs a file name")
        return Path(text)

    return parse


def positive(name: str, unit: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; give {name} > 0 {unit}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{text} is not allowed; {name} must be > 0 {unit}")
        return value

    return parse


def _number(text: str, name: str, allowed: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; {name} takes {allowed}") from None
    return value


def fraction(name: str):
    """A number in (0, 1]."""
    def parse(text: str) -> float:
        value = _number(text, name, "a number in (0, 1]")
        if not (0 < value <= 1):
            raise argparse.ArgumentTypeError(f"{text} is not allowed; {name} takes a number in (0, 1]")
        return value

    return parse


def non_negative(name: str, unit: str):
    """A finite number >= 0."""
    def parse(text: str) -> float:
        value = _number(text, name, f"a number >= 0 {unit}".strip())
        if not (math.isfinite(value) and value >= 0):
            message = f"{text} is not allowed; {name} must be finite and >= 0 {unit}"
            raise argparse.ArgumentTypeError(message.strip())
        return value

    return parse


def system_name(text: str) -> str:
    """One system's name."""
    if text not in SYSTEMS:
        raise argparse.ArgumentTypeError(f"unknown system {text!r}; known: {', '.join(SYSTEMS.keys())}")
    return text


def whole(name: str, minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a whole number; {name} takes {minimum} or more") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value} is not allowed; {name} takes {minimum} or more")
        return value

    return parse


def _entries(text: str, what: str, known: str, sep: str = ",") -> list[str]:
    """:func:`flatloops.registry.split_names`, its refusal as argparse's."""
    try:
        return split_names(text, what, known, sep)
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parameter_list(text: str) -> dict[str, float | str]:
    """``NAME=VALUE,NAME=VALUE`` -> ``{NAME: VALUE}`` (controller parameters; each name once,
    each value a number, or a word for a parameter that takes one, e.g. ``solver=ipopt``).
    Whether the controller takes them, and such values, is checked when it is built."""
    out = {}
    for entry in _entries(text, "parameter", "give NAME=VALUE, e.g. boundary_layer=0.1"):
        name, sep, value = entry.partition("=")
        name = name.strip()
        if not sep or not name:
            raise argparse.ArgumentTypeError(f"{entry!r} is not NAME=VALUE (e.g. boundary_layer=0.1)")
        if name in out:
            raise argparse.ArgumentTypeError(f"{text!r} sets parameter {name!r} twice; give each once")
        value = value.strip()
        if not value:
            raise argparse.ArgumentTypeError(f"{entry!r} gives no value (e.g. boundary_layer=0.1)")
        try:
            out[name] = float(value)
        except ValueError:
            out[name] = value  # a word: the controller's parameter says whether it takes one
    return out


def _spec(text: str):
    """``resolve(text)``, its refusal as argparse's."""
    try:
        return resolve(text)
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def controller_name(text: str) -> str:
    """A built-in or entry-point name, or ``module:attribute``: resolved (imported) now, so that
    a bad one fails before any run; the text itself is kept (it resolves in any process; rows
    carry the controller's label, :class:`~flatloops.controllers.ControllerSpec`)."""
    _spec(text)
    return text


def scenario_names(text: str) -> tuple[str, ...]:
    """One scenario, composed with ``+`` (:func:`flatloops.scenarios.parse_scenario`)."""
    try:
        return parse_scenario(text)
    except FlatloopsError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def gain_list(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers (e.g. 5,5,5 or 5)") from None
    bad = [v for v in values if not (math.isfinite(v) and v > 0)]
    if bad:
        raise argparse.ArgumentTypeError(f"{text!r}: entry {bad[0]:g} is not allowed; every gain must be > 0")
    return values


def controller_list(text: str) -> list[str]:
    names = _entries(text, "controller", known_controllers())
    seen: dict[str, str] = {}
    for name in names:
        label = _spec(name).label
        if label in seen:
            raise argparse.ArgumentTypeError(f"{seen[label]!r} and {name!r} are the same controller "
                                             f"(labelled {label!r}); give it once")
        seen[label] = name
    return names


def estimator_name(text: str) -> str:
    """An estimator's name or ``module:attribute``, resolved now (as :func:`controller_name`)."""
    from flatloops.estimators import resolve_estimator

    try:
        resolve_estimator(text)
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def estimator_list(text: str) -> list[str]:
    """Estimators listed with ``,``, each resolved now, none twice."""
    from flatloops.estimators import resolve_estimator
    from flatloops.estimators.loading import known_estimators

    names = _entries(text, "estimator", known_estimators())
    labels = [estimator_name(name) and resolve_estimator(name).label for name in names]
    for i, label in enumerate(labels):
        if label in labels[:i]:
            raise argparse.ArgumentTypeError(f"{text!r} names estimator {label!r} twice; give it once")
    return names


def scenario_list(text: str) -> list[str]:
    """Scenarios listed with ``,``, each composed with ``+``
    (:func:`flatloops.scenarios.parse_scenario_list`)."""
    try:
        return parse_scenario_list(text)
    except FlatloopsError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def trajectory_range(text: str) -> list[int]:
    from bench.suite import parse_trajectories

    try:
        return parse_trajectories(text)
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def system_list(text: str) -> list[str]:
    names = _entries(text, "system", f"known: {', '.join(SYSTEMS.keys())}")
    for name in names:
        if name not in SYSTEMS:
            raise argparse.ArgumentTypeError(f"unknown system {name!r}; known: {', '.join(SYSTEMS.keys())}")
    return names
