"""Parsers of command-line values: each turns a bad value into a one-line message that names
it and says what is allowed (argparse prefixes the option)."""

from __future__ import annotations

import argparse
import math

from flatloops.controllers import resolve
from flatloops.controllers.loading import known_controllers
from flatloops.errors import InvalidParameter
from flatloops.scenarios import SCENARIOS
from flatloops.systems import SYSTEMS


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


def controller_name(text: str) -> str:
    """A built-in or entry-point name, or ``module:attribute``: resolved (imported) now, so that
    a bad one fails before any run."""
    try:
        return resolve(text).label
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def scenario_names(text: str) -> tuple[str, ...]:
    names = tuple(x.strip() for x in text.split(",") if x.strip())
    unknown = [x for x in names if x not in SCENARIOS]
    if unknown or not names:
        what = f"unknown scenario {unknown[0]!r}" if unknown else "no scenario given"
        raise argparse.ArgumentTypeError(f"{what}; known: {', '.join(SCENARIOS.keys())}")
    return names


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
    names = [x for x in text.split(",") if x]
    if not names:
        raise argparse.ArgumentTypeError(f"no controller given; {known_controllers()}")
    return [controller_name(x) for x in names]


def scenario_list(text: str) -> list[str]:
    entries = [x for x in text.split(",") if x]
    if not entries:
        raise argparse.ArgumentTypeError(f"no scenario given; known: {', '.join(SCENARIOS.keys())}")
    return ["+".join(scenario_names(entry.replace("+", ","))) for entry in entries]


def trajectory_range(text: str) -> list[int]:
    from bench.suite import parse_trajectories

    try:
        return parse_trajectories(text)
    except InvalidParameter as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def system_list(text: str) -> list[str]:
    names = [x for x in text.split(",") if x]
    for name in names:
        if name not in SYSTEMS:
            raise argparse.ArgumentTypeError(f"unknown system {name!r}; known: {', '.join(SYSTEMS.keys())}")
    if not names:
        raise argparse.ArgumentTypeError(f"no system given; known: {', '.join(SYSTEMS.keys())}")
    return names
