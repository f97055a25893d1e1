"""The bench report of :func:`warp_rover.bench.run_bench` as a plain-text table."""

from __future__ import annotations

import math

from .targets import rollout_rate

__all__ = ["format_table"]


def _num(x, fmt=".2f", none="-"):
    return none if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _terrain_lines(report) -> list[str]:
    t, chk = report["terrain"], report["terrain_check"]
    lines = [
        "Terrain step [M particle-steps/s]  (dt 1 ms, float32 Warp vs float64 numpy)",
        f"  {'particles':>9}  {'B x n':>11}  {'Warp 1 thr':>10}  {'Warp 2 thr':>10}"
        f"  {'numpy':>7}  {'1 thr/np':>8}  {'2 thr/np':>8}  {'2 thr/1':>7}  {'cpu/wall':>8}"
        f"  {'asleep':>7}",
    ]
    for c in t["cases"]:
        r, s = c["particle_steps_per_s"], c["speedup_vs_numpy"]
        lines.append(
            f"  {c['particles']:>9}  {c['rollouts']:>4} x {c['particles_per_rollout']:<5.0f}"
            f"  {r['warp_1_thread'] / 1e6:>10.1f}  {r['warp_2_thread'] / 1e6:>10.1f}"
            f"  {r['numpy_float64'] / 1e6:>7.2f}  {s['warp_1_thread']:>7.1f}x"
            f"  {s['warp_2_thread']:>7.1f}x  {c['scaling_2_vs_1_thread']:>6.2f}x"
            f"  {c['cpu_s_per_wall_s']['warp_2_thread']:>8.2f}"
            f"  {r['warp_1_thread_all_asleep'] / 1e6:>7.0f}"
        )
    lines.append(
        "  cpu/wall: CPU seconds per wall second of the 2-thread run (near 2: both cores ran); "
        "asleep: 1 thread, every particle asleep"
    )
    diff = ", ".join(f"{k} {v:.1e} m" for k, v in chk["max_abs_diff_m"].items())
    lines.append(
        f"  cross-check vs numpy, {chk['rollouts']} x {chk['particles'] // chk['rollouts']}"
        f" particles, {chk['steps']} steps: max |dq| {diff} (tol {chk['tolerance_m']:.0e})"
        f" -> {'AGREE' if chk['agree'] else 'DISAGREE'}"
    )
    return lines


def _rollout_lines(report) -> list[str]:
    ro = report["rollouts"]
    sc, ed = ro["scene"], ro["edges"]
    cp = ed["corridor_particles"]
    lines = [
        f"Rollouts  ({sc['size_m'][0]:.0f} x {sc['size_m'][1]:.0f} m procedural, hills "
        f"{sc['hill_amplitude_m']} m, dt {sc['dt_s'] * 1e3:g} ms; {ed['length_m']} m edges at "
        f"{ed['cruise_speed_mps']} m/s; corridor {cp['mean']:.0f} particles mean "
        f"({cp['min']}-{cp['max']}))",
        f"  {'threads':>7}  {'batch':>5}  {'edges':>5}  {'wall s':>7}  {'veh-s/s':>8}"
        f"  {'rollouts/s':>10}  {'step loop':>9}  {'occupancy':>9}  {'cpu/wall':>8}  outcomes",
    ]
    for r in ro["runs"]:
        oc = " ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        lines.append(
            f"  {r['threads']:>7}  {r['batch']:>5}  {r['edges']:>5}  {r['wall_s']:>7.2f}"
            f"  {r['vehicle_seconds_per_wall_s']:>8.2f}  {r['rollouts_per_s']:>10.2f}"
            f"  {100 * r['step_loop_share']:>8.1f}%  {100 * r['batch_occupancy']:>8.1f}%"
            f"  {r['cpu_s_per_wall_s']:>8.2f}  {oc}"
        )
    b = ro["ratio_batch"]
    bvs = ", ".join(f"{t} thr {v:.2f}x" for t, v in ro["batch_vs_serial"].items())
    ts = ro["thread_scaling"]
    lines.append(f"  batch {b} vs batch 1 (the same {b} edges one at a time): {bvs}")
    lo, hi = ts["threads"]
    lines.append(f"  {hi} threads vs {lo} at batch {b}: {ts['ratio']:.2f}x")
    fl = ro.get("five_launches")
    if fl:
        runs = ", ".join(
            f"{r['threads']} thr {r['vehicle_seconds_per_wall_s']:.2f}" for r in fl["runs"]
        )
        agree = all(a["agree"] for a in fl["fused_vs_five_launches"].values())
        worst = max(a["max_body_position_diff_m"] for a in fl["fused_vs_five_launches"].values())
        lines.append(
            f"  the five launches of every step instead of the fused step loop, batch {b}:"
            f" {runs} veh-s/s; results {'AGREE' if agree else 'DISAGREE'} (max {worst:.1e} m)"
        )
    kp = ro["kernel_profile"]
    parts = ", ".join(
        f"{k} {100 * kp['kernel_share'][k]:.0f}% ({kp['us_per_step'][k]:.0f} us/step, idle "
        f"{kp['idle_us_per_step'][k]:.0f})"
        for k in kp["kernel_share"]
    )
    lines.append(f"  kernels (1 thread, batch {kp['rollouts']}, {kp['steps']} steps): {parts}")
    if kp.get("terrain_us_per_vehicle_s") is not None:
        act = kp["active_set"]
        lines.append(
            f"  terrain: {kp['terrain_us_per_vehicle_s']:.0f} us per simulated vehicle-s; active"
            f" set {act['particles_stepped_per_rollout']:.0f} of"
            f" {act['corridor_particles_per_rollout']:.0f} corridor particles per running"
            f" rollout and step ({100 * act['stepped_share']:.0f}%)"
        )
    lines.append(
        "  step loop: share of the wall in the recorded step_loop launches, the rest is Python "
        "(corridors, load, results); occupancy: vehicle-s over the slot-s stepped (a batch "
        "runs until its last rollout ends)"
    )
    cc = ro["cross_check"]
    lines.append(
        "  cross-check: batched = serial "
        f"{'AGREE' if cc['batched_vs_serial']['agree'] else 'DISAGREE'} "
        f"(max {cc['batched_vs_serial']['max_body_position_diff_m']:.1e} m), 2 threads = 1 "
        f"{'AGREE' if cc['threads']['agree'] else 'DISAGREE'} "
        f"(max {cc['threads']['max_body_position_diff_m']:.1e} m)"
    )
    return lines


def _mujoco_lines(report) -> list[str]:
    mj = report["mujoco"]
    if "skipped" in mj:
        return [f"MuJoCo peer: skipped ({mj['skipped']})"]
    lines = [
        f"MuJoCo peer  (mujoco {mj['mujoco_version']}, rigid {mj['ground']}, batch {mj['batch']}"
        f", {mj['seconds']:.1f} s straight at {mj['speed_command_mps']:g} m/s, dt "
        f"{mj['dt_s'] * 1e3:g} ms, same height grid)",
        f"  {'threads':>7}  {'veh-s/s':>8}  {'warp_rover veh-s/s':>18}  {'warp_rover/MuJoCo':>17}",
    ]
    ratios = mj.get("ratio_warp_rover_to_mujoco", {})
    for r in mj["runs"]:
        t = r["threads"]
        ours = rollout_rate(report["rollouts"], t, mj["batch"])
        lines.append(
            f"  {t:>7}  {r['vehicle_seconds_per_wall_s']:>8.2f}  {_num(ours):>18}"
            f"  {_num(ratios.get(str(t)), '.3f'):>16}x"
        )
    return lines


def _planner_lines(report) -> list[str]:
    lines = [
        "Planner  (wall: search + validation; physics share of that wall)",
        f"  {'scene':<20}  {'physics':>7}  {'status':>8}  {'valid':>5}  {'cost s':>7}"
        f"  {'wall s':>7}  {'phys %':>6}  {'expans':>6}  {'rollouts':>8}  {'batches':>7}  expect",
    ]
    for s in report["planner"]["scenes"]:
        if "skipped" in s:
            lines.append(f"  {s['name']:<20}  skipped: {s['skipped']}")
            continue
        for r in s["runs"]:
            if "error" in r:
                lines.append(f"  {s['name']:<20}  {r['physics']:>7}  ERROR {r['error']}")
                continue
            expect = "ok" if not r["expect_problems"] else "; ".join(r["expect_problems"])
            lines.append(
                f"  {s['name']:<20}  {r['physics']:>7}  {r['status']:>8}"
                f"  {'yes' if r['validated'] else 'no':>5}  {_num(r['cost_s'], '.1f'):>7}"
                f"  {r['wall_s']:>7.1f}  {100 * r['physics_share']:>5.0f}%"
                f"  {r['expansions']:>6}  {r['rollouts']:>8}  {r['batches']:>7}  {expect}"
            )
    return lines


def _target_lines(report) -> list[str]:
    lines = ["Targets  (reported, never enforced)"]
    for t in report["targets"]:
        v = t["value"]
        if v is None or not math.isfinite(v):
            value = "-" if v is None else "not validated"
        elif t["unit"] == "particle-steps/s":
            value = f"{v / 1e6:.1f} M"
        else:
            value = f"{v:.2f}"
        if t["unit"] == "particle-steps/s":
            want = f"{t['comparison']} {t['threshold'] / 1e6:g} M particle-steps/s"
        else:
            want = f"{t['comparison']} {t['threshold']:g} {t['unit']}".rstrip()
        where = f"  [{t['where']}]" if t["where"] else ""
        lines.append(f"  {t['status']:<4}  {t['target']:<50} {value:>13}  {want}{where}")
    return lines


def format_table(report: dict) -> str:
    """The report of :func:`run_bench` as a plain-text table."""
    m, load = report["machine"], report["load"]
    head = (
        f"warp-rover bench{' --quick' if report['quick'] else ''}: {m['cpu_model']}, "
        f"{m['cpu_usable']} of {m['cpu_count']} cores usable, Warp {m['warp']} on "
        f"{m['device']}, Python {m['python']}; load average "
        f"{' '.join(f'{x:.2f}' for x in load['start'])} at start, "
        f"{' '.join(f'{x:.2f}' for x in load.get('end', []))} at end"
    )
    checks = report.get("cross_checks", {})
    bad = [k for k, ok in checks.items() if not ok]
    blocks = [
        [head],
        _terrain_lines(report),
        _rollout_lines(report),
        _mujoco_lines(report),
        _planner_lines(report),
        _target_lines(report),
        [
            f"Cross-checks: {'all agree' if not bad else 'FAILED: ' + ', '.join(bad)} "
            f"({', '.join(checks)}); total {report['wall_s']['total']:.0f} s wall"
        ],
    ]
    if report.get("errors"):
        blocks.append(["Errors:", *(f"  {e}" for e in report["errors"])])
    return "\n\n".join("\n".join(b) for b in blocks)
