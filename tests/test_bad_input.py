"""Bad input fails early and clearly.

Library: a ``ValueError`` (or subclass) whose message names the parameter, shows its value and states
the valid range, raised while the input is checked — before any Warp kernel is launched (the
``no_kernels`` fixture makes any ``wp.launch`` fail the test). CLI: ``python -m scenes.cantilever``
with a bad flag exits with code 2 and one ``error: ...`` line on stderr, no traceback.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import warp as wp

import analytic
import warp_rods as wr
from warp_rods import fields, validation
from warp_rods.rod.presets import CantileverSpec, cantilever_model

ROOT = Path(__file__).resolve().parents[1]
NAN, INF = float("nan"), float("inf")


@pytest.fixture
def no_kernels(monkeypatch):
    """Any kernel launch while the bad input is being checked fails the test."""

    def launch(kernel, *args, **kwargs):
        raise AssertionError(f"kernel {getattr(kernel, 'key', kernel)!r} launched before the input was rejected")

    monkeypatch.setattr(wp, "launch", launch)


def _rod(builder=None, **overrides):
    """Add one otherwise valid rod with ``overrides`` applied; returns the builder."""
    b = wr.RodBuilder() if builder is None else builder
    kw = dict(length=0.0246, segments=8, section=wr.CircularSection(0.4e-3), youngs_modulus=909e3,
              magnetization=(0.0, 0.0, 144e3))
    kw.update(overrides)
    b.add_rod(**kw)
    return b


# (id, call, substrings the message must contain: parameter name, value, valid range)
CASES = [
    ("length<0", lambda: _rod(length=-1.0), ["length", "-1.0", "> 0"]),
    ("length=0", lambda: _rod(length=0.0), ["length", "0.0", "> 0"]),
    ("length=nan", lambda: _rod(length=NAN), ["length", "nan", "finite"]),
    ("radius<0", lambda: wr.CircularSection(-1e-3), ["radius", "-0.001", "> 0"]),
    ("radius=0", lambda: wr.CircularSection(0.0), ["radius", "0.0", "> 0"]),
    ("width<0", lambda: wr.RectangularSection(width=-1e-3, thickness=1e-4), ["width", "-0.001", "> 0"]),
    ("thickness=0", lambda: wr.RectangularSection(width=1e-3, thickness=0.0), ["thickness", "0.0", "> 0"]),
    ("youngs_modulus=0", lambda: _rod(youngs_modulus=0.0), ["youngs_modulus", "0.0", "> 0"]),
    ("youngs_modulus<0", lambda: _rod(youngs_modulus=-2e6), ["youngs_modulus", "-2000000.0", "> 0"]),
    ("density=0", lambda: _rod(density=0.0), ["density", "0.0", "> 0"]),
    ("density<0", lambda: _rod(density=-5.0), ["density", "-5.0", "> 0"]),
    ("segments=0", lambda: _rod(segments=0), ["segments", "0", ">= 1"]),
    ("segments<0", lambda: _rod(segments=-3), ["segments", "-3", ">= 1"]),
    ("segments=2.5", lambda: _rod(segments=2.5), ["segments", "2.5", "integer"]),
    ("segments=str", lambda: _rod(segments="10"), ["segments", "'10'", "integer"]),
    ("poisson=0.6", lambda: _rod(poisson_ratio=0.6), ["poisson_ratio", "0.6", "(-1.0, 0.5]"]),
    ("poisson=0.5001", lambda: _rod(poisson_ratio=0.5001), ["poisson_ratio", "0.5001", "(-1.0, 0.5]"]),
    ("poisson=-1", lambda: _rod(poisson_ratio=-1.0), ["poisson_ratio", "-1.0", "(-1.0, 0.5]"]),
    ("poisson=nan", lambda: _rod(poisson_ratio=NAN), ["poisson_ratio", "nan", "(-1.0, 0.5]"]),
    ("magnetization=nan", lambda: _rod(magnetization=(0.0, NAN, 0.0)), ["magnetization", "nan", "finite"]),
    ("magnetization=inf", lambda: _rod(magnetization=(0.0, 0.0, INF)), ["magnetization", "inf", "finite"]),
    ("magnetization-per-edge=nan",
     lambda: _rod(magnetization=np.vstack([np.zeros((7, 3)), [[0.0, 0.0, NAN]]])), ["magnetization", "nan", "finite"]),
    ("field=nan", lambda: wr.UniformField([NAN, 0.0, 0.0]), ["field", "nan", "finite"]),
    ("field=inf", lambda: wr.UniformField([0.0, -INF, 0.0]), ["field", "inf", "finite"]),
    ("field.set=nan", lambda: wr.UniformField([0.0, 0.0, 0.0]).set([0.0, 0.0, NAN]), ["field", "nan", "finite"]),
    ("field magnitude=nan", lambda: wr.UniformField.from_angle(NAN, 1.0), ["magnitude", "nan", ">= 0"]),
    ("field magnitude<0", lambda: wr.UniformField.from_angle(-1e-3, 1.0), ["magnitude", "-0.001", ">= 0"]),
    ("field phi=inf", lambda: wr.UniformField.from_angle(1e-3, INF), ["phi", "inf", "finite"]),
    ("base_position=nan", lambda: _rod(base_position=(0.0, NAN, 0.0)), ["base_position", "nan", "finite"]),
    ("base_position=inf", lambda: _rod(base_position=(INF, 0.0, 0.0)), ["base_position", "inf", "finite"]),
    ("rest_curvature=nan", lambda: _rod(rest_curvature=(NAN, 0.0)), ["rest_curvature", "nan", "finite"]),
    ("rest_curvature=inf", lambda: _rod(rest_curvature=(0.0, INF)), ["rest_curvature", "inf", "finite"]),
    ("rest_twist=nan", lambda: _rod(rest_twist=NAN), ["rest_twist", "nan", "finite"]),
    ("field_dir=0", lambda: fields.direction((0.0, 0.0, 0.0)), ["field_dir", "(0.0, 0.0, 0.0)", "nonzero"]),
    ("field_dir=nan", lambda: fields.direction((1.0, NAN, 0.0)), ["field_dir", "nan", "finite"]),
    ("magnetization_dir=0", lambda: cantilever_model(CantileverSpec(magnetization_dir=(0.0, 0.0, 0.0))),
     ["magnetization_dir", "[0. 0. 0.]", "nonzero"]),
    ("inverse below x axis", lambda: analytic.inverse((0.5, -0.2)), ["target", "(0.5, -0.2)", "workspace"]),
    ("inverse outside circle", lambda: analytic.inverse((1.5, 0.3)), ["target", "(1.5, 0.3)", "unit circle"]),
    ("inverse under phi=pi trajectory", lambda: analytic.inverse((0.3, 0.01)), ["target", "(0.3, 0.01)", "workspace"]),
    ("device cuda:7 (check_device)", lambda: validation.check_device("cuda:7"), ["device", "'cuda:7'", "one of"]),
    ("device gpu (check_device)", lambda: validation.check_device("gpu"), ["device", "'gpu'", "one of"]),
    ("device cuda:7 (finalize)", lambda: _rod().finalize(device="cuda:7"), ["device", "'cuda:7'", "one of"]),
    ("base_frame=2I", lambda: _rod(base_frame=2.0 * np.eye(3)), ["base_frame", "2.", "rotation"]),
    ("base_frame reflection", lambda: _rod(base_frame=np.diag([1.0, 1.0, -1.0])), ["base_frame", "-1.", "rotation"]),
    ("base_frame shear", lambda: _rod(base_frame=[[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
     ["base_frame", "0.5", "rotation"]),
    ("base_frame shape", lambda: _rod(base_frame=np.eye(2)), ["base_frame", "(2, 2)", "3x3"]),
    ("base_frame=nan", lambda: _rod(base_frame=np.full((3, 3), NAN)), ["base_frame", "nan", "finite"]),
]


@pytest.mark.parametrize("call, needles", [pytest.param(c, n, id=i) for i, c, n in CASES])
def test_bad_input_raises_value_error_naming_it(call, needles, no_kernels):
    """The message must let a user fix the input without reading code: name, value, valid range."""
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    missing = [s for s in needles if s not in msg]
    assert not missing, f"message {msg!r} lacks {missing}"


def test_unknown_device_on_empty_builder_names_the_device(no_kernels):
    with pytest.raises(ValueError, match=r"device must be one of .*'cuda:7'"):
        wr.RodBuilder().finalize(device="cuda:7")


def test_unknown_device_on_empty_builder_still_raises_value_error(no_kernels):
    with pytest.raises(ValueError):
        wr.RodBuilder().finalize(device="cuda:7")


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize("v", [(1e-200, 1e-200, 0.0), (1e200, 1e200, 0.0)], ids=["tiny", "huge"])
def test_direction_of_tiny_or_huge_vector_is_valid(v):
    """A direction is a direction whatever its length (only zero and non-finite vectors are bad input)."""
    np.testing.assert_allclose(fields.direction(v), [math.sqrt(0.5), math.sqrt(0.5), 0.0], rtol=1e-15)


def test_stl_not_watertight(tmp_path, no_kernels):
    """An open tube (planar end loops) is accepted and capped; a non-planar end loop loads as an outlet
    flagged ``planar=False`` (a real cerebral mesh has one; refusing it refused the whole mesh), and
    two bodies are refused, naming the file."""
    import trimesh

    from warp_rods.vessels import load_lumen

    t = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    ring = lambda z: np.stack([2 * np.cos(t), 2 * np.sin(t), z + 0 * t], 1)  # noqa: E731 (mm)
    v = np.vstack([ring(0.0), ring(10.0)])
    i = np.arange(16)
    f = np.vstack([np.stack([i, (i + 1) % 16, (i + 1) % 16 + 16], 1), np.stack([i, (i + 1) % 16 + 16, i + 16], 1)])
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "tube.stl")
    assert len(load_lumen(tmp_path / "tube.stl", units="mm").openings) == 2
    bent = v.copy()
    bent[16:, 2] += 1.5 * np.sin(2 * t)  # the far loop is a saddle: a hole, not an opening
    trimesh.Trimesh(bent, f, process=False).export(tmp_path / "saddle.stl")
    saddle = load_lumen(tmp_path / "saddle.stl", units="mm")
    assert sorted(o.planar for o in saddle.openings) == [False, True]
    trimesh.Trimesh(np.vstack([v, v + 9.0]), np.vstack([f, f + 32]), process=False).export(tmp_path / "two.stl")
    with pytest.raises(ValueError, match="two.stl.*2 disjoint bodies"):
        load_lumen(tmp_path / "two.stl", units="mm")


# ----------------------------------------------------------------------------------------- CLI
def _scene(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.setdefault("PYTHONIOENCODING", "utf-8")
    return subprocess.run([sys.executable, "-m", "scenes.cantilever", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


def _warp_init_is_noisy() -> bool:
    """Whether ``wp.init()`` itself writes to stderr here (Warp's 'Could not find or load the NVIDIA CUDA
    driver' warning on a driverless machine: log_level does not hide it, see /work/shared/TOOLCHAIN.md)."""
    out = subprocess.run([sys.executable, "-c", "import warp; warp.init()"], capture_output=True, text=True,
                         timeout=120)
    return bool(out.stderr.strip())


_NOISY_INIT = _warp_init_is_noisy()
CLI_CASES = [
    pytest.param(["--radius", "-1"], ["radius", "-1.0", "> 0"], id="radius=-1"),
    pytest.param(["--segments", "0"], ["segments", "0", ">= 1"], id="segments=0"),
    pytest.param(["--phi-deg", "nan"], ["phi_deg", "nan", "finite"], id="phi-deg=nan"),
]


@pytest.mark.parametrize("args, needles", CLI_CASES)
def test_cli_bad_flag_exits_2_with_one_error_line(args, needles):
    """Exit code 2, no traceback, nothing on stdout, exactly one ``error: ...`` line naming the flag's
    parameter, value and range. Warp's own driver warning (printed by wp.init() on machines without a
    CUDA driver) is the only other stderr line tolerated here; see the strict test below."""
    out = _scene(*args)
    assert out.returncode == 2, (out.returncode, out.stderr)
    assert "Traceback" not in out.stderr
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1, out.stderr
    missing = [s for s in needles if s not in errors[0]]
    assert not missing, f"{errors[0]!r} lacks {missing}"
    others = [line for line in lines if line not in errors]
    assert all(line.startswith("Warp CUDA warning") for line in others), others


@pytest.mark.parametrize("args, needles", CLI_CASES)
def test_cli_bad_flag_stderr_is_exactly_the_error_line(args, needles):
    """Bad rod/field flags are rejected before Warp is even initialised: stderr is the one error line."""
    out = _scene(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), out.stderr
