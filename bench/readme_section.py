"""The README's "Performance" and "Navigation" sections, generated from the committed benchmark JSON.

    python -m bench.readme_section            # print them
    python -m bench.readme_section --write    # replace those two sections in README.md (only them)

Performance reads ``bench/results/error_vs_runtime.json``, ``scaling.json`` and, where present,
``before_after.json`` and ``profile_step.json``; Navigation reads ``navigation.json``
(``python -m bench.navigation``). Every number in the sections comes from them.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import textwrap

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")


def _load(name):
    path = os.path.join(RESULTS, name)
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _ms(s):
    return f"{s * 1e3:.2f} ms" if s < 1.0 else f"{s:.1f} s"


def _row(rows, solver, phi, load, label):
    return next((r for r in rows if r["solver"] == solver and r["phi_deg"] == phi and r["load"] == load
                 and r["label"] == label), None)


def _slowest(batch) -> str:
    """Where a batch's slowest rods are (``iterations_by_field_angle`` of bench/scaling.py)."""
    bands = batch.get("iterations_by_field_angle")
    if not bands:
        return ""
    parts = [f"{b['phi_deg'][0]}–{b['phi_deg'][1]}°: {b['iterations_median']:.0f} / {b['iterations_max']}" for b in bands]
    return ("; by field angle (median / max iterations) " + ", ".join(parts) + ": the slowest rods are the "
            "near-antiparallel ones, whose straight start lies near a saddle and whose tip turns through almost 180°")


def _before_after(ab, title: str) -> list:
    """A before/after table of ``bench/before_after.py``'s JSON (best of its rounds per tree)."""
    out = [title, "", "| N | iterations before → after | time before → after | speed-up |", "| --- | --- | --- | --- |"]
    after = {r["segments"]: r for r in ab["after"]}
    for b in ab["before"]:
        a = after.get(b["segments"])
        if a:
            out.append(f"| {b['segments']} | {b['iterations']} → {a['iterations']} | {_ms(b['wall_time_s'])} → "
                       f"{_ms(a['wall_time_s'])} | {b['wall_time_s'] / a['wall_time_s']:.1f}× |")
    b100 = next((r for r in ab["before"] if r["segments"] == 100), None)
    a100 = after.get(100)
    if b100 and a100 and "warm_resolve_time_s" in a100:
        out.append(f"| 100, warm re-solve after 1° | {b100['warm_resolve_iterations']} → "
                   f"{a100['warm_resolve_iterations']} | {_ms(b100['warm_resolve_time_s'])} → "
                   f"{_ms(a100['warm_resolve_time_s'])} | "
                   f"{b100['warm_resolve_time_s'] / a100['warm_resolve_time_s']:.1f}× |")
    out.append("")
    return out


def _targets(data):
    return "\n".join(f"| {t['target']} | {'yes' if t['holds'] else '**no**'} | {t['measured']} |" for t in data["targets"])


def section() -> str:
    ev = _load("error_vs_runtime.json")
    sc = _load("scaling.json")
    ab = _load("before_after.json")
    pr = _load("profile_step.json")
    m = ev["machine"]
    load = m.get("load_average")
    out = ["## Performance", ""]
    out.append(f"Measured on this project's CI machine class: {m['cpu_count']} cores of an {m.get('cpu', 'x86 CPU')} "
               f"(no GPU), warp-lang {m['warp']}, Python {m['python']}, float64, `device=\"cpu\"` (Warp's CPU kernels "
               "are single-threaded), shared with other jobs"
               + (f" (load average {load[0]:.1f} during the error-vs-run-time run)" if load else "")
               + ". Wall time to equilibrium (residual 1e-8) after a warm-up, best of several runs, from the "
               "straight rod at full load; errors against the closed form. Reproduce with")
    out += ["", "```bash",
            "pip install -e '.[bench]' && python -m bench.error_vs_runtime && python -m bench.scaling",
            "python -m bench.readme_section --write   # this section, from bench/results/*.json", "```", "",
            "(JSON and PNG land in `bench/results/`; the numbers below are `bench/results/*.json` as committed.)", ""]
    rows = ev["rows"]
    out += ["**Error against run time** (`bench/error_vs_runtime.py`, φ = 135°, Λ = 10; full table in the JSON):", "",
            "| solver | N / tol | time | iterations / steps | tip-angle error | tip error |",
            "| --- | --- | --- | --- | --- | --- |"]
    for solver, label in [("warp_rods implicit", f"N={n}") for n in (25, 100, 400, 2000)] + [
            ("warp_rods FIRE", "N=100"), ("PyElastica (shifted clamp)", "N=100"), ("PyElastica (default clamp)", "N=50"),
            ("scipy solve_bvp", "tol 0.001"), ("scipy solve_bvp", "tol 1e-07"),
            ("scipy solve_bvp (closed-form start)", "tol 1e-06")]:
        r = _row(rows, solver, 135.0, 10.0, label)
        if r:
            out.append(f"| {solver} | {label} | {_ms(r['wall_time_s'])} | {r['iterations']:,} | "
                       f"{r['tip_angle_error_deg']:.1e}° | {r['tip_position_error_L']:.1e} L |")
    out += ["", "![error against run time](bench/results/error_vs_runtime.png)", "",
            "Targets (printed by the benchmark):", "", "| target | holds | measured |", "| --- | --- | --- |",
            _targets(ev), ""]
    ours = _row(rows, "warp_rods implicit", 135.0, 10.0, "N=100")
    if ours and "warm_resolve_time_s" in ours:
        spread = ""
        if len(ours.get("wall_time_s_instances", [])) > 1:
            cold, warm = ours["wall_time_s_instances"], ours["warm_resolve_time_s_instances"]
            spread = (f" The times are the median of {len(cold)} solver instances (each the best of calls spread over "
                      f"0.5 s): cold {_ms(min(cold))}–{_ms(max(cold))}, warm {_ms(min(warm))}–{_ms(max(warm))}; an "
                      "instance's time depends on where its arrays land in memory (the same code after other "
                      "instances were built, as in the before/after probe below, ran up to ~25 % slower).")
        out.append(f"A warm re-solve after a 1° turn of the field (steering) takes {_ms(ours['warm_resolve_time_s'])} "
                   f"({ours['warm_resolve_iterations']} iterations).{spread} `solve_bvp` is the better tool for the *planar* "
                   "problem (a 1D ODE with 4th-order adaptive collocation) and is what `analytic/` checks against; "
                   "the rod simulator is for what it cannot do (3D, twist, non-uniform fields, contact, batches). "
                   "FIRE relaxes the same discretisation to the same answer orders of magnitude slower: the explicit "
                   "step is bounded by the axial wave speed.")
        out.append("")
    singles = sc["single"]
    out += ["**Scaling** (`bench/scaling.py`): iterations and time per solve against N:", "",
            "| N | " + " | ".join(str(s["segments"]) for s in singles) + " |",
            "| --- |" + " --- |" * len(singles),
            "| iterations | " + " | ".join(str(s["iterations"]) for s in singles) + " |",
            "| time | " + " | ".join(_ms(s["wall_time_s"]) for s in singles) + " |",
            "| per iteration | " + " | ".join(f"{s['time_per_iteration_s'] * 1e3:.3f} ms" for s in singles) + " |", "",
            "Batches of N = 50 rods with random field angles (10–180°) and loads (0.5–20), one launch per term for "
            "the whole batch (a batch runs until its slowest rod converges; converged rods idle):", "",
            "| rods | time | rods / s | set-up | iterations (median / max) | memory |", "| --- | --- | --- | --- | --- | --- |"]
    for b in sc["batch"]:
        out.append(f"| {b['rods']:,} | {_ms(b['wall_time_s'])} | {b['rods_per_second']:.0f} | {b['setup_time_s']:.2f} s | "
                   f"{b['iterations_median']:.0f} / {b['iterations_max']} | {b['memory_bytes'] / 2**20:.1f} MB |")
    for b in sc.get("batch_sharded", []):
        out.append(f"| {b['rods']:,} as {b['shards']} shards, {b['shards']} threads (`relax_parallel`) | "
                   f"{_ms(b['wall_time_s'])} | {b['rods_per_second']:.0f} | | {b['iterations_median']:.0f} / "
                   f"{b['iterations_max']} | |")
    build = sc["kernel_build"]
    out += ["", "| target | holds | measured |", "| --- | --- | --- |", _targets(sc), "",
            f"Warp kernel build: {build['cold']['build_and_first_step_s']:.1f} s cold (empty kernel cache, set-up + "
            f"first step of a cantilever), {build['warm']['build_and_first_step_s']:.2f} s warm (cache hit"
            + (f"; {build['warm']['module_hashing_s']:.2f} s of it Warp hashing the modules to find them in the cache: "
               "kernels whose `wp.static` expressions depend on loop variables — the unrolled LDLᵀ, Hessian pull-back "
               "and magnetic Hessian — are code-generated to be hashed, once per process"
               if "module_hashing_s" in build["warm"] else "") + "). The "
            "relaxation step is recorded once as a Warp graph and replayed (CPU capture works in Warp 1.19). Warp's "
            "CPU kernels are single-threaded, but launches release the GIL: independent shards of a batch relax in "
            "parallel threads (`RodBuilder.finalize_shards`, `wr.relax_parallel`). No GPU was available to this "
            "project's sessions so far: no CUDA number is claimed; `bench/cuda_check.sh` is the prepared run for a "
            "machine with one.", ""]
    if ab:
        out += _before_after(ab, "**Before/after issue #13** (`bench/before_after.py`, both trees in one run, "
                             f"alternating; load average {ab['load_average'][0]:.1f}): analytic bend–twist and "
                             "magnetic Hessians, a mass-like pseudo-time metric (iterations flat in N), a faster "
                             "banded LDLᵀ, fewer launches and copies per relax:")
    ab18 = _load("before_after_18.json")
    if ab18:
        out += _before_after(ab18, "**Before/after the second #18 pass** (`bench/before_after.py --baseline` a "
                             "checkout of c522e7d, both trees in one run, alternating; load average "
                             f"{ab18['load_average'][0]:.1f}): the Hessian pull-back and the banded LDLᵀ unrolled with "
                             "constant indices, the stencil geometry computed once for gradient and Hessian, prepare "
                             "and the final residual replayed as graphs, μ raised inside the factorisation at "
                             "saddles:")
    missed = [t["target"] for t in ev["targets"] + sc["targets"] if not t["holds"]]
    if pr:
        top = sorted(pr["kernels_us"].items(), key=lambda kv: -kv[1])[:5]
        out.append(f"Profile of one iteration (`bench/profile_step.py`, N = {pr['segments']}, kernels alone, CPU time): "
                   + ", ".join(f"`{k}` {v:.0f} µs" for k, v in top)
                   + f" of {pr['kernel_sum_us']:.0f} µs ({pr['launches_per_iteration']} launches); a whole relax "
                   f"{pr['relax_ms']:.2f} ms = " + ", ".join(f"{k} {v:.2f} ms" for k, v in pr["parts_ms"].items())
                   + " + copies and status reads.")
        bvp_missed = [t for t in missed if "solve_bvp" in t]
        missed = [t for t in missed if "solve_bvp" not in t]
        bvp = _row(rows, "scipy solve_bvp", 135.0, 10.0, "tol 0.001")
        if bvp_missed and bvp and ours:
            out.append("")
            out.append(f"Not reached: {'; '.join(bvp_missed)}. On this smooth planar problem `solve_bvp` at tol 1e-3 "
                       f"needs {bvp['iterations']} collocation nodes and reaches {bvp['tip_angle_error_deg']:.1e}° in "
                       f"{_ms(bvp['wall_time_s'])}, against our N = 100 rod's {ours['tip_angle_error_deg']:.1e}° in "
                       f"{_ms(ours['wall_time_s'])}: the rod is a second-order 3D discretisation, collocation is "
                       "4th order in 1D. Earlier runs of this bench timed the peers under `tracemalloc` (which slows "
                       "their Python several-fold) and had `solve_bvp` slower; they are now timed without it, the memory "
                       "from a separate run.")
        if missed:
            out.append("")
            big = max(sc["batch"], key=lambda b: b["rods"])
            ldlt = pr["kernels_us"].get("ldlt_step_kernel", 0.0)
            share = (pr["kernels_us"].get("bend_twist_eval_kernel", 0.0) + ldlt) \
                / pr["kernel_sum_us"]
            per_it = pr["parts_ms"].get("graph replays", 0.0) / max(1, pr["iterations"])
            out.append(f"Not reached: {'; '.join(missed)}. What bounds them is the time per iteration "
                       f"({per_it:.2f} ms replayed at N = {pr['segments']}; the bend–twist term with its "
                       f"closed-form Hessian, 8 forward-mode directions per node, and the banded LDLᵀ are "
                       f"{100 * share:.0f} % of the kernel time) times the iterations a cold start needs from "
                       f"the straight rod at full load ({pr['iterations']} here, flat in N); a batch runs as many "
                       f"iterations as its slowest rod ({big['iterations_max']}, median "
                       f"{big['iterations_median']:.0f}, for {big['rods']:,} random fields up to antiparallel)"
                       + _slowest(big) + ".")
        out.append("")
    out += ["![scaling](bench/results/scaling.png)", ""]
    return "\n".join(_wrap(line) for line in out)


def navigation_section() -> str:
    """The Navigation section from ``bench/results/navigation.json``."""
    from bench.navigation import anatomy_table

    d = _load("navigation.json")
    nav, ips, rob, an = d["default_navigation"], d["increments_per_second"], d["robustness"], d.get("anatomies")
    m = d.get("machine", {})
    load = m.get("load_average")
    out = ["## Navigation (bench/navigation.py)", ""]
    out.append(f"Measured on the same {m.get('cpu_count', 2)}-core CPU"
               + (f" (load average {load[0]:.1f} at the end of the run)" if load else "")
               + " with `python -m bench.navigation` (JSON and PNG in `bench/results/`; this section is "
               "`python -m bench.readme_section --write` of that JSON). Increments per second are increments "
               "over the navigation's wall time (solver, warm start, wall checks, controller).")
    out += ["", "| what | target | measured |", "| --- | --- | --- |"]
    out.append(f"| default navigation (`scenes.navigate --test --viewer null`: phantom seed 0, aneurysm, "
               f"{nav['route_length_m'] * 1e3:.0f} mm route, {nav['segments']} edges) | ≤ {nav['target_s']:.0f} s | "
               f"**{nav['wall_time_s']:.1f} s** navigating ({nav['steps']} increments, {nav['retractions']} retractions, "
               f"{nav['iterations_per_step']:.1f} iterations per increment), {nav['total_time_s']:.1f} s with set-up |")
    runs = nav.get("frames_per_second_runs")
    spread = (f" (best of {len(runs)} runs of the same trajectory: " + ", ".join(f"{v:.0f}" for v in runs) + " /s)"
              if runs and len(runs) > 1 else "")
    out.append(f"| increments per second, default (the same run) | ≥ {nav.get('target_increments_per_s', 100.0):.0f} /s "
               f"(issue 18) | **{nav['frames_per_second']:.0f} /s**{spread} |")
    out.append(f"| increments per second, N = {ips['segments']} edges, over the increments in contact "
               f"({ips['increments_in_contact']} of {ips['increments']}; {ips['contact_samples']} contact samples) | "
               f"≥ {ips['target_per_s']:.0f} /s (issue 18) | "
               f"**{ips['increments_per_second']:.0f} /s** (median {ips['median_iterations']:.0f} iterations per "
               f"increment, {ips['ms_per_iteration']:.1f} ms per iteration) |")
    rows = rob["rows"]
    seeds = sorted({r["seed"] for r in rows})
    times = [r["time_s"] for r in rows]
    retr = sum(int(r.get("retractions") or 0) for r in rows)
    out.append(f"| robustness: phantoms of seeds {seeds[0]}–{seeds[-1]} (never used by the tests) × {{aneurysm, the "
               f"farthest branch end}} | ≥ {rob['target_fraction'] * 100:.0f} % reached, none with a node outside | "
               f"**{rob['reached']} / {rob['cases']} reached, {rob['cases_with_a_node_outside']} with a node outside** "
               f"({retr} retractions in all; {min(times):.1f}–{max(times):.1f} s per case) |")
    live = _load("viewer_fps_navigate.json")
    if live and live.get("navigate"):
        rows_live = live["navigate"]
        paced = [r for r in rows_live if r["requested_per_s"] is not None]
        free = next((r for r in rows_live if r["requested_per_s"] is None), None)
        kept = ", ".join(f"{r['redraws_per_s']:.1f} of {r['requested_per_s']:g} /s" for r in paced)
        where = "headless Chromium connected" if live.get("browser") else "server side"
        text = f"**{kept}**" + ("" if all(r["kept"] for r in paced) else " (not all kept)")
        if free is not None:
            tick = free["update_ms_median"] + free["increment_ms_median"]
            text += (f"; unpaced {free['redraws_per_s']:.0f} /s, `viewer.update` {free['update_ms_median']:.1f} ms "
                     f"of a {tick:.1f} ms tick")
        if live.get("browser"):
            msgs = ", ".join(f"{r['browser_ws_messages_per_s']:.0f}" for r in rows_live)
            text += f"; websocket messages reaching the page per second: {msgs}"
        out.append(f"| live viewer while navigating (`python -m bench.viewer_fps --navigate --browser`: the "
                   f"live loop of `scenes.navigate`, {where}) | keeps the requested redraw rate (≥ 90 %) | {text} |")
    if an:
        slow = [r for r in an["rows"] if (r.get("increments_per_s") or 0.0) < an["target_increments_per_s"]]
        out.append(f"| real anatomies and user-style meshes (`--part anatomies`, below) | all reached, no sample "
                   f"outside; ≥ {an['target_increments_per_s']:.0f} increments/s (issue 18) | **{an['reached']} / "
                   f"{an['cases']} reached, {an['cases_with_a_sample_outside']} with a sample outside**; "
                   f"{an['cases'] - len(slow)} / {an['cases']} at ≥ {an['target_increments_per_s']:.0f} /s |")
        out += ["", "Each anatomy row runs `scenes.navigate` with `--case NAME` (and `--target T`) and `--test --viewer null` "
                "(cases in `warp_rods/navigation/cases.py`: the two real meshes of `shared/anatomies` — a closed "
                "abdominal aorta in mm, cut open at its inlet, and an open carotid bifurcation in cm — and "
                "generated user-style meshes: the phantom with capped ends, an arch open only at its descending "
                "aorta in m, a coarse open aortic arch in mm, the phantom subdivided to ≥ 300k triangles):", "", anatomy_table(an["rows"])]
    prof = _load("profile_navigation.json")
    if prof and "before" in prof and "after" in prof:
        b, a = prof["before"], prof["after"]
        names = ("command", "warm start", "prepare", "graph replays (iterations)", "result", "clearance check", "record")

        def parts(x):
            p = x["host"]["parts"]
            return ", ".join(f"{n} {p[n]['ms_per_increment']:.1f}" for n in names if n in p)

        out += ["", f"Where an increment's time goes (`bench/profile_navigation.py`, the default navigation, before / "
                f"after the speed pass, interleaved runs, best of 3): the full run {b['full_run']['frames_per_second']:.1f} "
                f"→ **{a['full_run']['frames_per_second']:.1f} increments/s** ({b['full_run']['steps']} / "
                f"{a['full_run']['steps']} increments, including the first increment's one-time graph capture); "
                f"increments 4–63 {b['host']['ms_per_increment']:.1f} → {a['host']['ms_per_increment']:.1f} ms each "
                f"({b['host']['increments_per_s']:.0f} → {a['host']['increments_per_s']:.0f} /s), "
                f"{b['host']['iterations_per_increment']:.1f} → {a['host']['iterations_per_increment']:.1f} solver "
                f"iterations at {b['host']['ms_per_iteration_replay']:.2f} → {a['host']['ms_per_iteration_replay']:.2f} ms "
                f"per replayed iteration. Per increment [ms], before: {parts(b)}; after: {parts(a)}."]
    out.append("")
    return "\n".join(_wrap(line) for line in out)


def _wrap(line: str, width: int = 104) -> str:
    """Prose lines wrapped like the rest of the README; tables, headings, code and images as they are."""
    if len(line) <= width or line.startswith(("|", "#", "!", "`", "pip ", "python ")):
        return line
    # a `code span` is never split across lines (the README's command parsers read them whole)
    nbsp = "\u00a0"
    kept = re.sub(r"`[^`]*`", lambda m: m.group(0).replace(" ", nbsp), line)
    return textwrap.fill(kept, width=width, break_long_words=False, break_on_hyphens=False).replace(nbsp, " ")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="replace the section in README.md")
    args = p.parse_args(argv)
    sections = {"Performance": section(), "Navigation": navigation_section()}
    if not args.write:
        print("\n".join(sections.values()))
        return 0
    path = os.path.join(ROOT, "README.md")
    with open(path, encoding="utf-8") as f:
        readme = f.read()
    for name, text in sections.items():
        readme, count = re.subn(r"## " + name + r"\b[^\n]*\n.*?(?=\n## )", lambda _: text.rstrip("\n") + "\n", readme,
                                flags=re.S)
        if count != 1:
            raise SystemExit(f"README.md has no single '## {name}' section followed by another '## ' section")
    with open(path, "w", encoding="utf-8") as f:
        f.write(readme)
    print(f"wrote the Performance and Navigation sections of {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
