"""What early return of FMI 3.0 gives a master: the events, where they happen.

A drop weight (20 kg at 2 m/s onto a structure of 50 mm maximum crush, e = 0.4, gravity
9.81 m/s^2) hits, separates, flies and comes back. fmpy runs the FMI 3.0 CrashPulse at
fixed communication steps, with and without early return. Without it, a master learns of
a separation or re-contact at the first communication point after it (up to one step
late) and sees the state there; with it, fmi3DoStep stops at the event and the master has
the time and the state of the event itself. Both are held against the exact solution
with gravity (``crashfmu.paper.drop_weight.exact_drop_weight``).

Run: ``python examples/fmi3_early_return.py [OUT_DIR]`` (writes the FMU, a table and a
figure; docs/fmu.md shows both).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from crashfmu import CrashParameters
from crashfmu.fmu import simulate_crashpulse
from crashfmu.fmu.native3 import build_native3
from crashfmu.paper.drop_weight import exact_drop_weight

DROP = CrashParameters(mass=20.0, speed=2.0, x_max=0.05, e=0.4, g=9.81)
STEPS = (0.7e-3, 3e-3, 7e-3)  # communication steps [s], none a divisor of the events
STOP = 0.3  # [s]: past the second contact


def _events(run: np.ndarray) -> tuple[float, float, float]:
    """Separation time [s], velocity there [m/s] and re-contact time [s], as a master
    that reads the outputs after each step finds them: the first free sample, and the
    first sample in contact after it."""
    free = run["phase"] == 0
    separation = int(np.argmax(free))
    back = separation + int(np.argmax(~free[separation:]))
    return (float(run["time"][separation]), float(run["v"][separation]),
            float(run["time"][back]))


def main(out_dir: str = "out/fmi3_early_return", show: bool = False) -> dict[str, Any]:
    """Run the comparison; returns the table's rows and writes table and figure."""
    out = Path(out_dir)
    fmu = build_native3("CrashPulse", out)
    _, exact = exact_drop_weight(DROP, [0.0])
    rows = []
    runs = {}
    for step in STEPS:
        for early in (False, True):
            run = simulate_crashpulse(fmu, DROP, stop_time=STOP, step=step,
                                      early_return_allowed=early)
            runs[step, early] = run
            t_sep, v_sep, t_back = _events(run)
            rows.append({"step_ms": step * 1e3, "early_return": early,
                         "separation_error_s": t_sep - exact.t_separation,
                         "rebound_speed_error": v_sep - exact.v_separation,
                         "recontact_error_s": t_back - exact.t_second_contact,
                         "steps": int(run.size - 1)})
    lines = ["| step | early return | separation seen late by | rebound velocity error | "
             "re-contact seen late by | doStep calls |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['step_ms']:g} ms | {'yes' if r['early_return'] else 'no'} | "
                     f"{r['separation_error_s'] * 1e3:.3g} ms | "
                     f"{r['rebound_speed_error']:.3g} m/s | "
                     f"{r['recontact_error_s'] * 1e3:.3g} ms | {r['steps']} |")
    table = "\n".join(lines) + "\n"
    (out / "fmi3_early_return.md").write_text(table)
    print(f"exact: separation at {exact.t_separation * 1e3:.4f} ms with "
          f"{exact.v_separation:.4f} m/s, re-contact at {exact.t_second_contact * 1e3:.4f} ms")
    print(table)
    _figure(runs, out / "fmi3_early_return.png", show)
    return {"rows": rows, "exact": exact}


def _figure(runs: dict[tuple[float, bool], np.ndarray], path: Path, show: bool) -> None:
    import matplotlib

    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    step = STEPS[-1]
    t = np.linspace(0.0, STOP, 3001)
    history, exact = exact_drop_weight(DROP, t)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.4), sharex=True)
    for ax, name, unit, scale in ((axes[0], "x", "mm", 1e3), (axes[1], "v", "m/s", 1.0)):
        ax.plot(t * 1e3, getattr(history, name) * scale, color="0.6", lw=1,
                label="exact solution (until the second contact)")
        plain, early = runs[step, False], runs[step, True]
        ax.plot(plain["time"] * 1e3, plain[name] * scale, ls="none", marker="o", ms=6,
                mfc="none", color="C0",
                label=f"{step * 1e3:g} ms steps, no early return: events seen a step late")
        # The samples of the run with early return that the run without it does not have.
        at_event = np.min(np.abs(early["time"][:, None] - plain["time"][None, :]),
                          axis=1) > 1e-9
        ax.plot(early["time"][at_event] * 1e3, early[name][at_event] * scale, ls="none",
                marker="D", ms=7, color="C3",
                label="with early return: the samples fmi3DoStep returns at the events")
        for event in (exact.t_separation, exact.t_second_contact):
            ax.axvline(event * 1e3, color="0.3", ls=":", lw=1)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].set_title("Drop weight through the FMI 3.0 CrashPulse in fmpy: separation, "
                      "re-contact (dotted), separation again", fontsize=10)
    axes[1].set_xlabel("time since first contact [ms]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=1, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.12, 1.0, 1.0))
    fig.savefig(path, dpi=110)
    if show:
        plt.show()
    plt.close(fig)


if __name__ == "__main__":
    main(*(sys.argv[1:2]), show=False)
