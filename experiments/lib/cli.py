"""The experiments' command lines: argparse types, the shared parser, parsing with defaults.

Every figure and study follows the same shape::

    parser = cli.make_parser("fig2_rastrigin_max", __doc__, module=__spec__.name,
                             runs=100, evaluations=200_000)
    args = cli.parse_args(parser, argv, defaults={...}, quick={...})

``module`` is the module's import path (``__spec__.name``), from which the recorded command
``python -m <module> ...`` is made.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

from jpgpe import presets

from experiments import paper
from tools.compile_cache import use_compile_cache

from . import records

#: values of --shard: ``jpgpe.optimize``'s ``shard`` layouts, "none" for one device
SHARD_CHOICES = ("none", "runs", "pairs")


# --------------------------------------------------------------------------- types


def positive_int(text: str) -> int:
    """argparse type: an integer > 0 (accepts 2e5, 200_000)."""
    try:
        value = float(str(text).replace("_", ""))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if not math.isfinite(value) or value != int(value) or value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return int(value)


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    if str(text).strip() == "0":
        return 0
    return positive_int(text)


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _split(text: Any, what: str) -> list[str]:
    if isinstance(text, (list, tuple)):
        return [str(t) for t in text]
    items = [t for t in str(text).replace(" ", "").split(",") if t]
    if not items:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of {what}")
    return items


def float_list(text: Any) -> list[float]:
    """argparse type: comma-separated positive floats, e.g. ``0.2,0.1`` (or a sequence)."""
    return [positive_float(t) for t in _split(text, "numbers")]


def int_list(text: Any) -> list[int]:
    """argparse type: comma-separated positive integers, e.g. ``20,200,2000`` (or a sequence)."""
    return [positive_int(t) for t in _split(text, "integers")]


def algorithm_list(allowed: Sequence[str] = tuple(presets.ALGORITHMS)):
    """An argparse type: comma-separated algorithm names, any spelling, out of ``allowed``.

    The names come back canonical (:func:`jpgpe.presets.algorithm_name`), in the order given.
    """
    def parse(text: str) -> list[str]:
        names = []
        for item in _split(text, "algorithms"):
            try:
                name = presets.algorithm_name(item)
            except ValueError:
                name = None
            if name not in allowed:
                raise argparse.ArgumentTypeError(
                    f"unknown algorithm {item!r}; choose from {', '.join(allowed)}")
            if name in names:
                raise argparse.ArgumentTypeError(f"{item!r} is given twice")
            names.append(name)
        return names

    parse.__name__ = "algorithm list"  # argparse names the type in its messages
    return parse


# --------------------------------------------------------------------------- the parser


def make_parser(experiment: str, description: str | None = None, *, module: str,
                runs: int, evaluations: int, log_points: int = 200) -> argparse.ArgumentParser:
    """An argument parser with the options every experiment shares.

    Args:
      experiment: the experiment's name; results go to ``results/<experiment>/`` by default.
      description: help text (the module's docstring).
      module: the module's import path (``__spec__.name``), for the recorded command.
      runs, evaluations, log_points: the paper-size defaults.
    """
    p = argparse.ArgumentParser(
        prog=f"python -m {module}", description=description,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(experiment=experiment, module=module)
    p.add_argument("--quick", action="store_true",
                   help="a tiny version (small sizes, few runs) finishing in seconds")
    p.add_argument("--seed", type=nonnegative_int, default=0, help="PRNG seed (default 0)")
    p.add_argument("--out", type=Path, default=None,
                   help=f"output folder (default results/{experiment}/, "
                        f"results/_scratch/{experiment}/ with --quick)")
    p.add_argument("--runs", type=positive_int, default=None,
                   help=f"independent runs per algorithm (default {runs})")
    p.add_argument("--evaluations", type=positive_int, default=None,
                   help=f"fitness evaluations per run (default {evaluations:g})")
    p.add_argument("--log-points", type=positive_int, default=None,
                   help=f"log points per curve (default {log_points})")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--shard", choices=SHARD_CHOICES, default="none",
                   help="spread each run set over all local devices (jpgpe.optimize's shard): "
                        "'runs' (whole runs per device; --runs divisible by the device count), "
                        "'pairs' (every update's samples split over the devices, for few runs "
                        "with many pairs) or 'none' (default)")
    add_compile_cache_option(p)
    p.add_argument("--unroll", type=positive_int, default=1,
                   help="updates per iteration of the compiled loop (jpgpe.optimize's unroll; "
                        "8 is faster on a GPU, same results)")
    p.set_defaults(_defaults=dict(runs=runs, evaluations=evaluations, log_points=log_points))
    return p


def add_compile_cache_option(parser: argparse.ArgumentParser) -> None:
    """``--compile-cache DIR``: keep XLA executables in DIR (see
    :func:`tools.compile_cache.use_compile_cache`)."""
    parser.add_argument("--compile-cache", type=Path, default=None, metavar="DIR",
                        help="keep compiled XLA programs in DIR (JAX's persistent "
                             "compilation cache): a second run with the same shapes loads "
                             "them instead of compiling; results are unchanged")


def figure_parser(figure: paper.Figure, experiment: str, description: str | None, *,
                  module: str) -> argparse.ArgumentParser:
    """:func:`make_parser` with a figure's paper-size runs, evaluations and log points."""
    return make_parser(experiment, description, module=module, runs=figure.runs,
                       evaluations=figure.evaluations, log_points=figure.log_points)


def add_dims_option(parser: argparse.ArgumentParser, figure: paper.Figure) -> None:
    """``--dims``: the Rastrigin dimension n (the figure's, or its --quick size)."""
    parser.add_argument("--dims", type=positive_int, default=None,
                        help=f"Rastrigin dimension n (default {figure.num_params}; "
                             f"{figure.quick['dims']} with --quick)")


def add_mixture_options(parser: argparse.ArgumentParser, *, init_std: bool = True) -> None:
    """``--components`` (K, default the paper's) and, if ``init_std``, ``--init-std``."""
    if init_std:
        parser.add_argument("--init-std", type=positive_float, default=None,
                            help="initial sigma of every mixture component (default: the "
                                 "library's near-uniform mixture, width / (K sqrt 2))")
    parser.add_argument("--components", type=positive_int, default=paper.NUM_COMPONENTS,
                        help=f"Gaussians per parameter of the mixtures (default "
                             f"{paper.NUM_COMPONENTS})")


def parse_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None, *,
               defaults: Mapping[str, Any] | None = None,
               quick: Mapping[str, Any] | None = None) -> argparse.Namespace:
    """Parse, fill defaults (the ``quick`` values under --quick), resolve and create --out
    (not with ``--analyse DIR``, which writes into DIR).

    Options left unset (``None``) on the command line take the paper's default (those given
    to :func:`make_parser` and ``defaults``), or the value in ``quick`` when --quick is
    given; an explicit option always wins. ``args.argv`` keeps the command line.
    """
    args = parser.parse_args(None if argv is None else list(argv))
    defaults = {**args._defaults, **(defaults or {})}
    del args._defaults
    if args.quick and quick:
        defaults.update(quick)
    for key, value in defaults.items():
        if getattr(args, key, None) is None:
            setattr(args, key, value)
    if args.out is None:
        base = records.RESULTS_ROOT / "_scratch" if args.quick else records.RESULTS_ROOT
        args.out = base / args.experiment
    args.out = Path(args.out)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} exists and is not a folder")
    if getattr(args, "analyse", None) is None:  # --analyse DIR reports into DIR
        args.out.mkdir(parents=True, exist_ok=True)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    use_compile_cache(getattr(args, "compile_cache", None))
    return args


def shard_layout(args: argparse.Namespace) -> str | None:
    """``jpgpe.optimize``'s ``shard`` for ``--shard`` (None for "none" or no such option)."""
    value = getattr(args, "shard", "none")
    return None if value == "none" else value


def progress_enabled(args: argparse.Namespace) -> bool:
    """Whether to show progress bars (off with --no-progress)."""
    return not getattr(args, "no_progress", False)
