"""Scenes run as a user runs them: small settings, JSON written with the documented keys, and
bad input ending in a one-line error with exit code 2."""

import json
import math
import os
import subprocess
import sys

import pytest

from scenes import buckling, cantilever, deflection_sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_cantilever_json_and_plot(tmp_path):
    out = tmp_path / "c.json"
    png = tmp_path / "c.png"
    code = cantilever.main(["--segments", "40", "--phi-deg", "135", "--load", "10", "--json", str(out),
                            "--plot", str(png), "--quiet"])
    assert code == 0
    d = json.loads(out.read_text())
    for key in ("load", "tip_angle_deg", "tip_position_over_L", "tip_frame", "centerline_over_L", "converged",
                "residual", "iterations", "solve_time_s", "build_time_s", "analytic", "error", "base_reaction"):
        assert key in d, key
    assert d["converged"] and d["load"] == 10.0
    assert set(d["tip_frame"]) == {"d1", "d2", "t"}
    assert len(d["centerline_over_L"]) == 41
    # N = 40: O(h²) error ≈ 0.011° (measured constant 0.0017° at N = 100, ×6.25)
    assert d["error"]["tip_angle_deg"] < 0.02
    assert png.stat().st_size > 10_000


def test_cantilever_3d_case_has_no_analytic_block(tmp_path):
    out = tmp_path / "c.json"
    code = cantilever.main(["--segments", "30", "--field-dir", "0", "1", "1", "--field-mt", "20",
                            "--magnetization-dir", "0", "1", "0", "--json", str(out), "--quiet"])
    assert code == 0
    d = json.loads(out.read_text())
    assert "analytic" not in d and d["converged"]
    assert abs(d["field_mT"] - 20.0) < 1e-12


def test_deflection_sweep_small(tmp_path):
    out = tmp_path / "s.json"
    code = deflection_sweep.main(["--segments", "30", "--phi-deg", "60", "180", "--loads", "2", "5",
                                  "--json", str(out), "--quiet"])
    assert code == 0
    d = json.loads(out.read_text())
    assert d["rod_count"] == 4 and d["converged"]
    assert d["max_error_tip_angle_deg"] < 0.05  # N = 30: O(h²) ≈ 0.03°


def test_buckling_small(tmp_path):
    out = tmp_path / "b.json"
    code = buckling.main(["--segments", "40", "--max-load", "8", "--json", str(out), "--quiet"])
    assert code == 0
    d = json.loads(out.read_text())
    lam_cr = math.pi**2 / 4
    assert abs(d["critical_load_eigen"] / lam_cr - 1) < 2e-3
    assert abs(d["critical_load_sweep"] / lam_cr - 1) < 1e-2
    # eq. 59 at M = 114 kA/m (Zhao et al. 2019; the paper's 144 kA/m is a typo): 3.90 mT, the paper's figure
    assert abs(d["critical_field_mT"] - 3.90) < 0.01
    assert all(p["error_deg"] < 0.1 for p in d["post_buckling"])


@pytest.mark.parametrize("args,name", [(["--radius", "-1"], "radius"), (["--segments", "0"], "segments"),
                                       (["--phi-deg", "nan"], "phi_deg"), (["--device", "tpu"], "device")])
def test_cli_bad_input_is_one_line_error(args, name):
    proc = subprocess.run([sys.executable, "-m", "scenes.cantilever", *args, "--quiet"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = [l for l in proc.stderr.splitlines() if l.startswith("error:")]
    assert len(lines) == 1 and name in lines[0]
    assert "Traceback" not in proc.stderr


def test_cantilever_with_a_magnet_keeps_the_keys(tmp_path):
    """A finite N52 magnet (field sampled from magpylib): the same JSON keys as the uniform case
    plus the magnet, the field at the tip, and a non-zero base reaction force (the body force);
    --torque-only drops that force, so the net reaction force is zero to round-off."""
    out = tmp_path / "m.json"
    common = ["--segments", "30", "--magnet-position", "0.02", "0.06", "0", "--magnet-remanence", "1.45",
              "--magnet-size", "0.05", "0.05", "--magnet-axis", "0", "-1", "0", "--quiet"]
    assert cantilever.main([*common, "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    for key in ("load", "tip_angle_deg", "tip_position_over_L", "tip_frame", "centerline_over_L", "converged",
                "residual", "iterations", "solve_time_s", "build_time_s", "base_reaction", "magnet",
                "field_at_tip_T", "field_gradient_at_tip_T_per_m"):
        assert key in d, key
    assert d["converged"] and "analytic" not in d
    f = d["base_reaction"]["force"]
    assert math.hypot(*f) > 1e-4  # N: the pull of the magnet on the rod
    out2 = tmp_path / "t.json"
    assert cantilever.main([*common, "--torque-only", "--json", str(out2)]) == 0
    d2 = json.loads(out2.read_text())
    assert d2["converged"]
    assert math.hypot(*d2["base_reaction"]["force"]) < 1e-9 * math.hypot(*f) + 1e-15


def test_cantilever_explicit_solver_agrees(tmp_path):
    """--solver explicit (FIRE) relaxes the same discretisation: same tip to ~1e-7 L."""
    a, b = tmp_path / "i.json", tmp_path / "e.json"
    common = ["--segments", "12", "--phi-deg", "100", "--load", "4", "--quiet"]
    assert cantilever.main([*common, "--json", str(a)]) == 0
    assert cantilever.main([*common, "--solver", "explicit", "--json", str(b)]) == 0
    da, db = json.loads(a.read_text()), json.loads(b.read_text())
    assert db["solver"] == "explicit" and db["iterations"] > 100 * da["iterations"]
    assert math.dist(da["tip_position_over_L"], db["tip_position_over_L"]) < 1e-6


def test_scenes_have_no_import_circles():
    """The scenes import each other only one way (scenes.navigate imported scenes.navigate_live,
    which imported scenes.navigate back inside run_live): the layout test's walker, over scenes/
    and analytic/ as well. Would catch a scene helper importing the scene that imports it."""
    import pathlib

    from test_layout import _cycles, _imports

    root = pathlib.Path(ROOT)
    mods = {}
    for pkg in ("scenes", "analytic"):
        for path in (root / pkg).rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    graph = {m: _imports(m, p, set(mods)) for m, p in mods.items()}
    assert "scenes.navigate_live" in graph["scenes.navigate"], "the walker missed an import"
    cycles = _cycles(graph)
    assert not cycles, "import circles: " + "; ".join(" -> ".join(c) for c in cycles)
