"""The per-step Python of the three critical-chain nodes, with warm and with evicted caches.

    ./with-venv python bench/bench_cold_step.py [--scenario dou_circle] [--steps 1500] [--evict-mb 32]

In the lockstep graph each of plant, pmac and dsp wakes once or twice per step, after
the other processes of the chain have run on the same two cores; its code and data are
then no longer in the CPU caches. This measures the per-step work each node does
around DDS (the commands' or measurement's bytes decoded through the topics' fast
layouts, the numerical core's step, the outgoing messages encoded), with no DDS and no
executor, twice: back to back (warm caches), and with ``--evict-mb`` of memory touched
before each step (caches evicted, as after a context switch to another process). CPU
time of this thread (``time.thread_time_ns``), medians and p90 over ``--steps`` steps,
and the ratio evicted / warm.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def plant_step(scenario: str):
    from pusupu_scenarios.scenario_files import resolve
    from pusupu_ros import lockstep as ls
    from pusupu_dynamics.kinematics import pose_position_quaternion
    from pusupu_plant_sim.scenario_spec import plant_from_scenario_file
    plant, _, _ = plant_from_scenario_file(resolve(scenario), 1e-3)
    t_joint, t_cell, t_pose = (ls.template_of(t) for t in (ls.TOPIC_JOINT_STATES, ls.TOPIC_LOAD_CELL,
                                                            ls.TOPIC_PLATFORM_POSE))
    t_pmac, t_dsp = ls.template_of(ls.TOPIC_PMAC_COMMAND), ls.template_of(ls.TOPIC_DSP_COMMAND)
    pmac_bytes = t_pmac.encode(0, 0, 0, 1, [0.0] * 5)
    dsp_bytes = t_dsp.encode(0, 0, 0, 2, [0.0])

    def step():       # what PlantNode does per step: two commands in, one period, three messages out
        speed, torque = t_pmac.decode(pmac_bytes)[4], t_dsp.decode(dsp_bytes)[4]
        plant.step(np.asarray(speed, dtype=float), float(torque[0]))
        m = plant.measure()
        sec, nsec = divmod(m.step * 1_000_000, 1_000_000_000)
        t_joint.encode(sec, nsec, m.encoder_position_m.tolist(), m.encoder_velocity_m_s.tolist(),
                       m.branch_force_N.tolist())
        t_cell.encode(sec, nsec, float(m.load_cell_N))
        t_pose.encode(sec, nsec, *pose_position_quaternion(m.pose))
        plant.overload(m)
    return step


def pmac_step():
    from pusupu_ros import lockstep as ls
    from pusupu_position_ctrl import make_position_controller
    from pusupu_position_ctrl.role import PmacRole
    role = PmacRole(make_position_controller("imc", 1e-3, n_axes=5))
    t_in, t_out = ls.template_of(ls.TOPIC_JOINT_STATES), ls.template_of(ls.TOPIC_PMAC_COMMAND)
    data = t_in.encode(0, 1_000_000, [0.1] * 6, [0.0] * 6, [100.0] * 6)

    def step():       # ControllerRoleNode._on_input for pmac: decode, check, compute, encode
        v = ls.decode_strict(t_in, ls.TOPIC_JOINT_STATES, data)
        meas = np.array(v.position[:5])
        tick = role.step(meas + 1e-5, meas)
        t_out.encode(0, 1_000_000, 1, 1, tick.speed_rad_s.tolist())
    return step


def dsp_step():
    from pusupu_ros import lockstep as ls
    from pusupu_force_ctrl.factory import make_force_controller
    from pusupu_force_ctrl.role import DspRole
    role = DspRole(make_force_controller("fofpid", 1e-3), True)
    t_in, t_out = ls.template_of(ls.TOPIC_LOAD_CELL), ls.template_of(ls.TOPIC_DSP_COMMAND)
    data = t_in.encode(0, 1_000_000, 101.0)

    def step():
        v = ls.decode_strict(t_in, ls.TOPIC_LOAD_CELL, data)
        torque = role.step(100.0, float(v.wrench_force_z))
        t_out.encode(0, 1_000_000, 1, 2, [float(torque)])
    return step


def measure(step, n: int, evict: np.ndarray | None) -> np.ndarray:
    out = np.empty(n)
    for i in range(n):
        if evict is not None:
            evict[::8] += 1.0            # one write per 64-byte line
        t0 = time.thread_time_ns()
        step()
        out[i] = time.thread_time_ns() - t0
    return out / 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="dou_circle")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--evict-mb", type=float, default=32.0)
    args = ap.parse_args()
    if args.steps < 10 or not args.evict_mb > 0:
        ap.error("--steps must be >= 10 and --evict-mb > 0")
    evict = np.zeros(int(args.evict_mb * 2**20) // 8)
    print(f"per-step Python of each node around DDS [us of CPU], {args.steps} steps; "
          f"evicted: {args.evict_mb:g} MB touched before each step")
    for name, step in (("plant", plant_step(args.scenario)), ("pmac (imc)", pmac_step()), ("dsp (fofpid)", dsp_step())):
        for _ in range(300):
            step()                        # compiled kernels and first-call paths out of the way
        warm, cold = measure(step, args.steps, None), measure(step, args.steps, evict)
        print(f"  {name}: warm median {np.median(warm):.1f} (p90 {np.percentile(warm, 90):.1f}), evicted median "
              f"{np.median(cold):.1f} (p90 {np.percentile(cold, 90):.1f}), ratio {np.median(cold) / np.median(warm):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
