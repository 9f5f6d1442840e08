"""The overhead of a controller written in Python, per call of its `step`.

Case 3 of the paper's design (20 s, 2000 control instants at 10 ms) is run with a Python
controller whose `step` does nothing but return Vc = 0 for each controlled machine, so
the time inside the calls is the overhead of the bridge itself: taking the GIL, building
the measurement dicts, calling `step`, reading its result back. It is measured inside
Rust around each call (`summary["controller_diagnostics"]["python_call_s"]`), and the
whole run's wall time is set beside the AVR's (the same plant with Vc ≡ 0, integrated
without the control instants' restarts) and the built-in sampled analytic MPC's at the
same period (`mpc`, `sample_dt=0.01`: the same restarts, its law in Rust).

    python python/examples/bench_controller.py [--reps 20]
"""

from __future__ import annotations

import argparse
import statistics

import excite


class Zero:
    name = "python-zero"

    def __init__(self, n: int) -> None:
        self.vc = [0.0] * n

    def step(self, t, measurements):
        return self.vc


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--design", default="designs/paper.toml")
    ap.add_argument("--reps", type=int, default=20)
    args = ap.parse_args()
    study = excite.Study(args.design)
    n = len(study.controlled_machines())
    per_call, walls, calls = [], [], 0
    for _ in range(args.reps):
        r = study.run(case="case3", controller=Zero(n), sample_dt=0.01)
        d = r.summary["controller_diagnostics"]
        calls = d["python_calls"]
        per_call.append(d["python_call_s"] / calls)
        walls.append(r.summary["wall_s"])
    avr = [study.run(case="case3").summary["wall_s"] for _ in range(args.reps)]
    mpc = [study.run(case="case3", controller="mpc", sample_dt=0.01).summary["wall_s"] for _ in range(args.reps)]
    med = statistics.median
    print(f"Python controller, case3, {calls} calls of step ({n} machines), median of {args.reps} runs:")
    print(f"  per call (GIL, measurement dicts, call, result): {med(per_call) * 1e6:.1f} µs (min {min(per_call) * 1e6:.1f} µs)")
    print(f"  run wall time: {med(walls) * 1e3:.2f} ms; AVR alone {med(avr) * 1e3:.2f} ms; built-in sampled MPC (10 ms) {med(mpc) * 1e3:.2f} ms")
    print(f"  run wall time over the sampled MPC's, per call: {(med(walls) - med(mpc)) / calls * 1e6:.1f} µs")


if __name__ == "__main__":
    main()
