"""Every command the README documents runs, as a user runs it: a subprocess from the repository root,
with small sizes where a scene sweeps, exit code 0, and the JSON keys the README names.

The commands are parsed from README.md itself (fenced ``bash`` blocks and inline code starting with
``python -m scenes.``), so a command added to the README without an entry in :data:`CASES` fails
:func:`test_every_readme_command_has_a_case`, and one whose flags changed fails to run. The README's
Python snippets are run as written; the ``python -m bench.*`` commands (minutes each) answer ``--help``.

Size flags are appended after the README's own (argparse keeps the last value), output paths
(``out/...``) go to a temporary directory, optional parts in ``[...]`` are run both without and with
all of them, a browser scene (viser) runs ``--seconds`` with ``--port 0`` (any free port), and a
user's mesh (``arch.stl``) is the procedural aortic arch written to the temporary directory.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")

#: The guidewire navigation's JSON, as the README's ``scenes.navigate`` paragraph lists it: "reached,
#: the tip, the final centerline, penetration, clearance, retractions, increments, wall time and
#: increments per second".
NAVIGATE_KEYS = ("reached", "tip_position_m", "final_centerline_m", "max_penetration_m", "min_clearance_m",
                 "retractions", "steps", "wall_time_s", "frames_per_second")
CANTILEVER_KEYS = ("load", "field_mT", "tip_angle_deg", "tip_position_over_L", "tip_frame", "centerline_over_L",
                   "converged", "status", "residual", "iterations", "solve_time_s", "base_reaction")
SWEEP_KEYS = ("segments", "rod_count", "converged", "max_error_tip_angle_deg", "max_error_tip_position_over_L",
              "cases")
REACH_KEYS = ("reachable", "reason", "source", "target_over_L", "tip_position_over_L", "position_error_over_L",
              "field_mt", "load", "iterations")
VIEWER_RUN = ["--seconds", "2", "--port", "0"]  # a viser scene: serve for 2 s on a free port, then exit


@dataclass
class Case:
    """How the test runs one README command: ``extra`` flags appended (small sizes), the JSON
    ``keys`` the README names, checks on the JSON (``check``: key -> expected value), ``slow`` for
    the ones over ~15 s, ``xfail`` a known failure with its reason."""

    extra: list[str] = field(default_factory=list)
    keys: tuple[str, ...] = ()
    check: dict = field(default_factory=dict)
    slow: bool = False
    xfail: str | None = None


#: One entry per README command, keyed by the command as the README writes it (continuation lines
#: joined, the trailing comment dropped, whitespace collapsed).
CASES: dict[str, Case] = {
    "python -m scenes.navigate": Case(VIEWER_RUN, NAVIGATE_KEYS),
    "python -m scenes.navigate --test --viewer null": Case([], NAVIGATE_KEYS, {"reached": True}),
    "python -m scenes.deflection_sweep": Case([], SWEEP_KEYS, {"converged": True, "rod_count": 60}),
    "python -m scenes.cantilever --phi-deg 135 --load 10 --plot out/cantilever.png --json out/cantilever.json":
        Case(["--segments", "20"], CANTILEVER_KEYS + ("analytic", "error"), {"converged": True}),
    "python -m scenes.cantilever --field-dir 0 1 1 --field-mt 20 --magnetization-dir 0 1 0":
        Case(["--segments", "20"], CANTILEVER_KEYS, {"converged": True}),
    "python -m scenes.deflection_sweep --plot out/sweep": Case([], SWEEP_KEYS, {"converged": True, "rod_count": 60}),
    # The default sweep at the default N (the failure is at N = 100, not at N = 40).
    "python -m scenes.buckling --plot out/buckling":
        Case([], ("critical_load_eigen", "critical_load_sweep", "analytic_critical_load", "critical_mb_over_g",
                  "critical_field_mT", "sweep", "post_buckling"), xfail="solver fix on branch solver"),
    "python -m scenes.analytic_figures --plot out/analytic":
        Case([], ("critical_load", "critical_mb_over_g_LC20.5", "critical_field_T", "fig9", "fig10")),
    "python -m scenes.cantilever --magnet-position 0.02 0.06 0 --magnet-remanence 1.45 --magnet-size 0.05 0.05 "
    "--magnet-axis 0 -1 0 [--torque-only]":
        Case(["--segments", "20"], CANTILEVER_KEYS + ("magnet", "field_at_tip_T", "field_gradient_at_tip_T_per_m"),
             {"converged": True}),
    "python -m scenes.magnet_deflection --plot out/magnet":
        Case(["--segments", "20"], ("magnet", "field_model", "converged", "results"), {"converged": True}),
    "python -m scenes.rotating_field --plot out/rotating":
        Case(["--segments", "20"], ("load", "field_mT", "step_deg", "converged", "cases"), {"converged": True}),
    "python -m scenes.steer": Case(VIEWER_RUN + ["--segments", "20"], ("updates", "frames", "converged")),
    "python -m scenes.navigate [--source magnet] [--target branch_3] [--seed 7]": Case(VIEWER_RUN, NAVIGATE_KEYS),
    "python -m scenes.navigate --test --viewer null --json out/nav.json --plot out/nav.png":
        Case([], NAVIGATE_KEYS, {"reached": True, "max_penetration_m": 0.0}),
    # A user's open mesh in mm: run headless to the end (the README says it reaches; ~30 s).
    "python -m scenes.navigate --vessel arch.stl --units mm --inlet -42 6 0 --target-point -25 -2.3 410 "
    "--increment-mm 5":
        Case(["--test", "--viewer", "null"], NAVIGATE_KEYS, {"reached": True, "max_penetration_m": 0.0}, slow=True),
    "python -m scenes.wall_contact --phi-deg 90 --load 5 --wall-distance 0.5 --plot out/wall.png":
        Case(["--segments", "30"], ("tip_angle_deg", "tip_position_over_L", "reaction", "reference", "error",
                                    "max_penetration_m", "converged"), {"converged": True}),
    "python -m scenes.capstan --turn-deg 180 --mu 0.3 --plot out/capstan.png":
        Case(["--segments", "60"], ("force_ratio", "expected_ratio", "relative_error", "max_penetration_m",
                                    "converged"), {"converged": True}),
    "python -m scenes.workspace --plot out/ws":
        Case(["--segments", "20", "--num-phi", "4", "--num-loads", "4", "--directions", "8", "--loads-3d", "2",
              "--magnet-grid", "2", "2", "--magnet-tilts", "1"], ("planar", "uniform_3d", "magnet", "wall_time_s")),
    "python -m scenes.workspace --parts planar --num-phi 100 --num-loads 100 --workers 2":
        Case(["--segments", "20", "--num-phi", "4", "--num-loads", "4"], ("planar", "wall_time_s")),
    "python -m scenes.reach_target --target-over-L -0.55 0.55 0":
        Case(["--segments", "20"], REACH_KEYS + ("phi_deg",), {"reachable": True}),
    "python -m scenes.reach_target --target-over-L 0.98 0.049 0.178 --magnetization-dir 0 1 0":
        Case(["--segments", "20"], REACH_KEYS + ("field_direction",), {"reachable": True}),
    "python -m scenes.reach_target --target-over-L 0.39 -0.81 -0.17 --source magnet":
        Case(["--segments", "20"], REACH_KEYS + ("magnet",), {"reachable": True}),
}


def _readme() -> str:
    with open(README, encoding="utf-8") as f:
        return f.read()


def _logical_lines(block: str) -> list[str]:
    """A bash block's commands: continuation lines joined, comments dropped, ``&&`` chains split."""
    out = []
    for line in block.replace("\\\n", " ").splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        out += [" ".join(part.split()) for part in line.split("&&") if part.strip()]
    return out


def readme_commands(prefix: str = "python -m scenes.") -> list[str]:
    """The README's commands starting with ``prefix``: in fenced bash blocks and in inline code."""
    text = _readme()
    found = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        found += [c for c in _logical_lines(block) if c.startswith(prefix)]
    prose = re.sub(r"```.*?```", "", text, flags=re.S)
    found += [" ".join(c.split()) for c in re.findall(r"`([^`\n]+)`", prose) if c.startswith(prefix)]
    return list(dict.fromkeys(found))


def readme_snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", _readme(), flags=re.S)


def _variants(command: str) -> list[list[str]]:
    """Without the optional ``[...]`` parts, and (if there are any) with all of them."""
    bare = shlex.split(re.sub(r"\[[^\]]*\]", " ", command))
    full = shlex.split(command.replace("[", " ").replace("]", " "))
    return [bare] if bare == full else [bare, full]


def _params():
    out, seen = [], set()
    for command in readme_commands():
        case = CASES.get(command)
        if case is None:
            continue  # test_every_readme_command_has_a_case says which
        for k, argv in enumerate(_variants(command)):
            if tuple(argv) in seen:  # e.g. the headline "python -m scenes.navigate" without its options
                continue
            seen.add(tuple(argv))
            marks = []
            if case.slow:
                marks.append(pytest.mark.slow)
            if case.xfail:
                marks.append(pytest.mark.xfail(strict=True, reason=case.xfail))
            name = " ".join(argv[2:])[:70] + (" [all options]" if k else "")
            out.append(pytest.param(command, argv, id=name, marks=marks))
    return out


def test_every_readme_command_has_a_case():
    """A README command without an entry here would be documented but never run."""
    commands = readme_commands()
    assert len(commands) >= 15, commands  # the parser found the scene list
    missing = [c for c in commands if c not in CASES]
    stale = [c for c in CASES if c not in commands]
    assert not missing, f"README commands with no test case in CASES: {missing}"
    assert not stale, f"CASES entries the README no longer has (update them): {stale}"


def _localise(argv: list[str], tmp_path) -> list[str]:
    """Output paths into ``tmp_path``; ``arch.stl`` (the README's user mesh) written there."""
    out = []
    for a in argv:
        if a.startswith("out/"):
            a = str(tmp_path / a[len("out/"):])
        elif a == "arch.stl":
            from warp_rods.vessels.anatomy import make_aortic_arch

            a = str(tmp_path / "arch.stl")
            make_aortic_arch(a)
        out.append(a)
    return out


def _run(argv: list[str], timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable if a == "python" else a for a in argv], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("command,argv", _params())
def test_readme_command(command, argv, tmp_path):
    """Exit code 0 and the README's JSON keys. Would catch: a scene whose default fails (the
    buckling sweep exits 1 today), a flag renamed or dropped, a key renamed in the JSON, a user
    mesh command whose points no longer match the mesh, a scene that has no small size."""
    case = CASES[command]
    argv = _localise(argv, tmp_path)
    if "--json" in argv:
        path = argv[argv.index("--json") + 1]
    else:
        path = str(tmp_path / "readme.json")
        argv += ["--json", path]
    argv += case.extra + ["--quiet"]
    if "--map-cache" not in argv and "scenes.reach_target" in argv:
        argv += ["--map-cache", str(tmp_path / "maps")]  # not the user's ~/.cache
    proc = _run(argv, timeout=600)
    assert proc.returncode == 0, f"{' '.join(argv)} exited {proc.returncode}:\n{proc.stdout[-2000:]}\n{proc.stderr[-3000:]}"
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    missing = [k for k in case.keys if k not in data]
    assert not missing, f"JSON of {command!r} lacks {missing}; has {sorted(data)}"
    for key, want in case.check.items():
        assert data[key] == want, (key, data[key], want, data.get("message"))


@pytest.mark.parametrize("k", range(len(readme_snippets())))
def test_readme_python_snippet(k, tmp_path):
    """The README's library snippet as written: exit 0 and a converged relaxation (the snippet
    prints the summary and the status). Would catch a renamed public name or argument, or a
    default that no longer converges."""
    code = readme_snippets()[k]
    proc = _run(["python", "-c", code], timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "converged" in proc.stdout and "not converged" not in proc.stdout, proc.stdout


def _bench_modules() -> list[str]:
    return sorted(set(re.findall(r"python -m (bench(?:\.\w+)+)", _readme())))


def test_readme_bench_commands_found():
    assert {"bench.error_vs_runtime", "bench.scaling", "bench.readme_section", "bench.navigation"} <= set(_bench_modules())


@pytest.mark.parametrize("module", _bench_modules())
def test_readme_bench_command_exists(module):
    """The README's benchmarks take minutes: each must exist and parse its flags (``--help``); the
    numbers they produced are checked in tests/test_readme_claims.py. Would catch a benchmark the
    README names that was renamed or removed."""
    proc = _run(["python", "-m", module, "--help"], timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "usage" in proc.stdout.lower()
