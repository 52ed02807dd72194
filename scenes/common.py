"""The command-line interface every scene shares.

Each scene builds its parser with :func:`create_parser`, which adds the common flags
(``--device``, ``--json PATH``, ``--plot PATH``, ``--quiet``), and finishes with
:func:`run_scene`, which turns a :class:`ValueError` into a one-line message and a
non-zero exit instead of a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np


def create_parser(description: str) -> argparse.ArgumentParser:
    """Return an ``ArgumentParser`` with the flags common to all scenes (kebab-case)."""
    parser = argparse.ArgumentParser(
        description=description,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--device", default="cpu", help='Warp device, e.g. "cpu" or "cuda:0"')
    parser.add_argument("--json", metavar="PATH", default=None, help="write the results as JSON to PATH")
    parser.add_argument(
        "--plot",
        metavar="PATH",
        default=None,
        help="write figures: a directory, or a .png file for single-figure scenes",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bars or tables")
    return parser


def _to_jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating,)):
        obj = float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no NaN/Inf; None says "not available"
    return obj


def write_json(path: str | None, data: dict) -> None:
    """Write ``data`` as indented JSON to ``path`` (no-op when ``path`` is None)."""
    if path is None:
        return
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    with open(path, "w", encoding="utf-8") as f:
        json.dump(_to_jsonable(data), f, indent=2)
        f.write("\n")


def plot_path(plot: str | None, default_name: str) -> str | None:
    """Resolve ``--plot``: a ``.png`` path is used as is, anything else is a directory."""
    if plot is None:
        return None
    if plot.lower().endswith(".png"):
        os.makedirs(os.path.dirname(os.path.abspath(plot)), exist_ok=True)
        return plot
    os.makedirs(plot, exist_ok=True)
    return os.path.join(plot, default_name)


def print_table(headers: list[str], rows: list[list[Any]], file=None) -> None:
    """Print a plain aligned table (strings are printed as given, floats with 6 significant digits)."""
    file = file or sys.stdout

    def fmt(v: Any) -> str:
        if isinstance(v, (float, np.floating)):
            return f"{float(v):.6g}"
        return str(v)

    cells = [[fmt(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(headers)]
    print("  ".join(h.rjust(w) for h, w in zip(headers, widths)), file=file)
    print("  ".join("-" * w for w in widths), file=file)
    for r in cells:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)), file=file)


def run_scene(main: Callable[[list[str] | None], int | None], argv: list[str] | None = None) -> None:
    """Run ``main(argv)``; bad input (``ValueError``) ends with a one-line message and exit code 2."""
    try:
        code = main(argv)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    raise SystemExit(code or 0)


def add_rod_arguments(parser: argparse.ArgumentParser, *, segments: int = 100) -> None:
    """Geometry, material and solver flags of the reference cantilever (SI units)."""
    from warp_rods.rod.presets import (
        DEFAULT_LENGTH,
        DEFAULT_MAGNETIZATION,
        DEFAULT_RADIUS,
        DEFAULT_YOUNGS_MODULUS,
    )
    from warp_rods.rod.builder import DEFAULT_DENSITY

    g = parser.add_argument_group("rod (SI units)")
    g.add_argument("--segments", type=int, default=segments, help="number of edges N")
    g.add_argument("--length", type=float, default=DEFAULT_LENGTH, help="rod length L [m]")
    g.add_argument("--radius", type=float, default=DEFAULT_RADIUS, help="circular section radius [m]")
    g.add_argument("--width", type=float, default=None, help="rectangular section width along d2 [m]")
    g.add_argument("--thickness", type=float, default=None, help="rectangular section thickness along d1 [m]")
    g.add_argument("--youngs-modulus", type=float, default=DEFAULT_YOUNGS_MODULUS, help="E [Pa]")
    g.add_argument("--poisson-ratio", type=float, default=0.5, help="nu in (-1, 0.5]")
    g.add_argument("--density", type=float, default=DEFAULT_DENSITY, help="rho [kg/m^3]")
    g.add_argument("--magnetization", type=float, default=DEFAULT_MAGNETIZATION,
                   help="remanent magnetisation magnitude |M| [A/m]")
    g.add_argument("--magnetization-dir", type=float, nargs=3, default=(0.0, 0.0, 1.0), metavar=("A", "B", "C"),
                   help="magnetisation direction in the material frame (d1, d2, t)")
    s = parser.add_argument_group("solver")
    s.add_argument("--tolerance", type=float, default=1e-8,
                   help="residual tolerance (largest force / (EI/L^2), moment / (EI/L))")
    s.add_argument("--max-iterations", type=int, default=500, help="cap on implicit pseudo-time steps")


def spec_from_args(args: argparse.Namespace):
    """A :class:`warp_rods.rod.presets.CantileverSpec` from the parsed rod flags."""
    from warp_rods.rod.presets import CantileverSpec
    from warp_rods.validation import check_int_at_least, check_positive

    check_int_at_least("segments", args.segments, 1)
    check_positive("length", args.length, "m")
    rect = args.width is not None or args.thickness is not None
    if not rect:
        check_positive("radius", args.radius, "m")
    return CantileverSpec(
        length=args.length,
        segments=args.segments,
        radius=None if rect else args.radius,
        width=args.width,
        thickness=args.thickness,
        youngs_modulus=check_positive("youngs_modulus", args.youngs_modulus, "Pa"),
        poisson_ratio=args.poisson_ratio,
        magnetization=check_positive("magnetization", args.magnetization, "A/m"),
        magnetization_dir=tuple(args.magnetization_dir),
        density=args.density,
    )
