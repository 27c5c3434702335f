"""What the subcommands share: argument types (numbers finite and within range, or refused
before anything runs), sizes, seeds, and options common to several commands."""

from __future__ import annotations

import argparse
import difflib
import math
import re
import sys
from collections.abc import Callable
from typing import Any, NoReturn

DEFAULT_MATERIAL = "beetle"


class Parser(argparse.ArgumentParser):
    """argparse's parser that names the nearest option or choice to a mistyped one: an option
    this parser does not know (nor abbreviates) is refused with the closest of its options, an
    invalid choice (a subcommand, ``--basis``) with the closest choice. Subcommands' parsers
    are of this class too (``add_subparsers`` makes them of the parent's class)."""

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        args = sys.argv[1:] if args is None else list(args)
        self._check_options([str(a) for a in args])
        return super().parse_known_args(args, namespace)

    def _check_options(self, args: list[str]) -> None:
        known = [o for o in self._option_string_actions if o.startswith("--")]
        for token in args:
            if token == "--":
                break
            if not token.startswith("-"):
                if self._subparsers is not None:
                    break  # the rest is the subcommand's
                continue
            name = token.split("=", 1)[0]
            if not name.startswith("--") or any(o.startswith(name) for o in known):
                continue
            near = difflib.get_close_matches(name, known, n=1, cutoff=0.6)
            hint = f"did you mean {near[0]}?" if near else f"see {self.prog} --help"
            self.error(f"unrecognized option {name}; {hint}")

    def error(self, message: str) -> NoReturn:
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if m:
            choices = re.findall(r"'([^']*)'", m[2])
            near = difflib.get_close_matches(m[1], choices, n=1, cutoff=0.6)
            if near:
                message += f"; did you mean {near[0]!r}?"
        super().error(message)


def bounded(
    kind: type[int] | type[float],
    lo: float | None = None,
    hi: float | None = None,
    *,
    above: bool = False,
) -> Callable[[str], Any]:
    """An argparse type: a finite ``kind`` (int or float) in [lo, hi], or (lo, hi] with
    ``above``; ``nan`` and ``inf`` are refused."""
    noun = "an integer" if kind is int else "a number"
    if lo is not None and hi is not None:
        want = f"{noun} {'>' if above else '>='} {lo:g} and <= {hi:g}"
        if kind is int and not above:
            want = f"{noun} from {int(lo)} to {int(hi)}"
    elif lo is not None:
        want = f"{noun} {'>' if above else '>='} {lo:g}"
    elif hi is not None:
        want = f"{noun} <= {hi:g}"
    else:
        want = "a finite number" if kind is float else noun

    def parse(text: str) -> Any:
        try:
            x = kind(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if isinstance(x, float) and not math.isfinite(x):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        if (lo is not None and (x <= lo if above else x < lo)) or (hi is not None and x > hi):
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}")
        return x

    parse.__name__ = kind.__name__
    return parse


#: Seeds: what ``numpy.random.default_rng`` takes, kept to 32 bits (JSON and the browser too).
MAX_SEED = 2**32 - 1
SEED = bounded(int, 0, MAX_SEED)
COUNT = bounded(int, 1)  # frames, candidates, channels, ...
NONNEGATIVE = bounded(int, 0)


def size(text: str) -> tuple[int, int]:
    """``256`` or ``512x256`` (width x height) to (rows, cols)."""
    try:
        w, _, h = text.lower().partition("x")
        return (int(h or w), int(w))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or WxH, got {text!r}") from None


def add_any_sample(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--any-sample",
        action="store_true",
        help="use a --qmap made from another sample than this bundle's material (its "
        "sample_hash differs; refused otherwise)",
    )


def add_environment(p: argparse.ArgumentParser, env_help: str) -> None:
    """The options of environment lighting (``render``, ``view``, ``export``); ``--env`` says
    what the command does with it."""
    p.add_argument("--env", metavar="NAME|FILE", help=env_help)
    p.add_argument(
        "--env-rotation",
        type=bounded(float, -1e6, 1e6),
        default=0.0,
        metavar="DEG",
        help="turn the environment about +y, from +z towards +x (default 0)",
    )
    p.add_argument(
        "--env-intensity",
        type=bounded(float, 0, 1e12, above=True),
        default=1.0,
        metavar="X",
        help="multiply the environment's radiance (default 1)",
    )
    p.add_argument(
        "--background", action="store_true", help="show the environment behind the object"
    )
