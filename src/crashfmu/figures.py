"""Figures as crash engineers read them: time in ms, acceleration in g, crush in mm.

Every function takes records with ``time`` first (a ``History``, a structured array from
fmpy or from the reference integration) and writes a PNG; none of them shows a window.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display on CI or servers
import matplotlib.pyplot as plt
import numpy as np

from .errors import InputError
from .model.dynamics import FREE, LOADING, PHASE_NAMES, UNLOADING
from .paper.closed_form import G_STANDARD

__all__ = ["VELOCITY_UNITS", "crash_figure", "role_figure", "role_lines"]

VELOCITY_UNITS = {"m/s": 1.0, "km/h": 3.6}
_PHASE_COLOURS = {LOADING: "#f4c7a1", UNLOADING: "#b9d7ea", FREE: "#e6e6e6"}
_STYLES = ("-", "--", ":", "-.")


def _column(records: Any, name: str) -> np.ndarray:
    return np.asarray(records[name] if not hasattr(records, name) else getattr(records, name),
                      dtype=float)


def _shade_phases(ax: Any, time_ms: np.ndarray, phase: np.ndarray, labelled: set[int]) -> None:
    if phase.size == 0:
        return
    edges = np.flatnonzero(np.diff(phase)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [phase.size - 1]])
    for a, b in zip(starts, ends, strict=True):
        code = int(phase[a])
        colour, label = _PHASE_COLOURS.get(code, "white"), PHASE_NAMES.get(code, "?")
        ax.axvspan(time_ms[a], time_ms[b], color=colour, alpha=0.45, lw=0,
                   label=None if code in labelled else label)
        labelled.add(code)


def crash_figure(series: Mapping[str, Any], path: str | Path, *, title: str,
                 markers: Mapping[str, float] | None = None, velocity_unit: str = "m/s",
                 phase_from: str | None = None, differences: bool = False,
                 signals: Sequence[str] = ("a", "v", "crush"),
                 ends: Mapping[str, str] | None = None,
                 note: str | None = None) -> Path:
    """Plot crash histories: one row per signal, time in ms, acceleration in g, lengths in
    mm, forces in kN.

    Parameters
    ----------
    series : mapping of label to records
        Each with ``time`` [s] and the plotted signals in SI units; the first one is the
        reference for the shading of phases and for ``differences``.
    path : path of the PNG to write.
    title : what case this is, shown on top.
    markers : mapping of label to time [s]
        Vertical lines, e.g. ``{"t_m": 0.0719, "t_end": 0.0832}``.
    velocity_unit : "m/s" or "km/h".
    phase_from : label of the series whose ``phase`` column shades the plot
        (default: the first series with one).
    differences : a second column with each series minus the first, per signal.
    signals : which columns to plot, from a, v, x, crush, F.
    ends : mapping of label to reason
        Why a series stops before the others (its last finite sample is marked and
        labelled with the reason), e.g. ``{"closed form": "it covers one impact"}``.
    note : a line under the title, for what the shading or lines alone do not say.
    """
    if velocity_unit not in VELOCITY_UNITS:
        raise InputError(f"velocity_unit must be one of {sorted(VELOCITY_UNITS)}")
    labels = list(series)
    scale = {"a": (1.0 / G_STANDARD, "acceleration [g]"),
             "v": (VELOCITY_UNITS[velocity_unit], f"velocity [{velocity_unit}]"),
             "x": (1000.0, "displacement [mm]"), "crush": (1000.0, "crush [mm]"),
             "F": (1e-3, "contact force [kN]")}
    columns = 2 if differences and len(labels) > 1 else 1
    fig, grid = plt.subplots(len(signals), columns, sharex=True, squeeze=False,
                             figsize=(8.5 if columns == 1 else 14.0, 2.4 * len(signals) + 1.0),
                             layout="constrained")
    shade_label = phase_from or next(
        (lab for lab in labels if _has(series[lab], "phase")), None)
    reference = series[labels[0]]
    t_ref_ms = _column(reference, "time") * 1000.0
    for i, signal in enumerate(signals):
        factor, ylabel = scale[signal]
        ax = grid[i, 0]
        if shade_label is not None:
            shaded = series[shade_label]
            _shade_phases(ax, _column(shaded, "time") * 1000.0,
                          np.asarray(_column(shaded, "phase")), set() if i == 0 else {0, 1, 2})
        for j, label in enumerate(labels):
            rec = series[label]
            ax.plot(_column(rec, "time") * 1000.0, _column(rec, signal) * factor,
                    _STYLES[j % len(_STYLES)], color=f"C{j}", lw=1.6 if j == 0 else 1.2,
                    label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if columns == 2:
            dax = grid[i, 1]
            ref_values = _column(reference, signal) * factor
            for j, label in enumerate(labels[1:], start=1):
                # NaN outside the other series' own span: no extrapolated differences.
                other = np.interp(t_ref_ms, _column(series[label], "time") * 1000.0,
                                  _column(series[label], signal) * factor,
                                  left=np.nan, right=np.nan)
                dax.plot(t_ref_ms, other - ref_values, _STYLES[j % len(_STYLES)],
                         color=f"C{j}", lw=1.0, label=f"{label} - {labels[0]}")
            _label_with_scale(dax, f"{ylabel.split(' [')[0]} difference",
                              ylabel.split("[")[1].rstrip("]"))
            dax.grid(True, alpha=0.3)
            if i == 0:
                dax.set_title(f"each minus {labels[0]}", fontsize=9)
    marks = dict(markers or {})
    for t_mark in marks.values():
        for ax in grid.flat:
            ax.axvline(t_mark * 1000.0, color="k", lw=0.8, ls="--")
    if marks:
        # Named on an axis of their own above the top panels, so that they cover no curve;
        # written across in two lines (an upright label makes a tall empty band above the
        # panels), a marker close to the one before it a level higher.
        span = max(float(t_ref_ms[-1] - t_ref_ms[0]), 1e-12)
        texts, level, previous = [], 0, None
        for label, t in sorted(marks.items(), key=lambda item: item[1]):
            close = previous is not None and (t - previous) * 1000.0 < 0.12 * span
            level = level + 1 if close else 0
            texts.append((t * 1000.0, f"{label}\n{t * 1000:.2f} ms" + "\n\n" * level))
            previous = t
        for ax in grid[0, :]:
            top = ax.secondary_xaxis("top")
            top.set_xticks([t for t, _ in texts], [text for _, text in texts], fontsize=8)
    taken: list[tuple[float, float]] = []
    for label, reason in (ends or {}).items():
        rec = series[label]
        t_ms = _column(rec, "time") * 1000.0
        finite = np.flatnonzero(np.isfinite(_column(rec, signals[0])))
        if finite.size == 0 or t_ms[finite[-1]] >= t_ref_ms[-1]:
            continue
        last = finite[-1]
        y = _column(rec, signals[0])[last] * scale[signals[0]][0]
        # Each note where the top panel's curves leave the most room, away from the notes
        # before it, with its arrow leaving from the side that faces its point: no note
        # covers a curve or another note, and no arrow crosses its own note.
        where = _free_spot(grid[0, 0], taken, (t_ms[last], y))
        taken.append(where)
        left = where[0] > grid[0, 0].transLimits.transform((t_ms[last], y))[0]
        grid[0, 0].annotate(f"{label} ends at {t_ms[last]:.1f} ms:\n{reason}",
                            (t_ms[last], y), xytext=where,
                            textcoords="axes fraction", fontsize=8, ha="center", va="center",
                            bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "0.7",
                                  "alpha": 0.9},
                            arrowprops={"arrowstyle": "->", "lw": 0.8,
                                        "relpos": (0.0, 0.5) if left else (1.0, 0.5)})
    handles, names = grid[0, 0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=min(len(names), 7),
               fontsize=8, frameon=False)
    for ax in grid[-1, :]:
        ax.set_xlabel("time since first contact [ms]")
    fig.suptitle(title if note is None else f"{title}\n{note}", fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: A note's box in axes fractions (width, height), and the places it may go.
_NOTE_BOX = (0.36, 0.2)
_NOTE_SPOTS = tuple((x, y) for y in (0.84, 0.62, 0.4, 0.18) for x in (0.5, 0.3, 0.7))


def _free_spot(ax: Any, taken: list[tuple[float, float]], point: tuple[float, float]
               ) -> tuple[float, float]:
    """The centre (axes fractions) of a note's box that covers the fewest samples of the
    panel's curves, apart from the boxes ``taken``; of equals, the nearest to ``point``."""
    ax.relim()
    ax.autoscale_view()
    samples = np.concatenate([ax.transLimits.transform(np.column_stack(line.get_data()))
                              for line in ax.get_lines() if len(line.get_xdata())]
                             or [np.empty((0, 2))])
    samples = samples[np.all(np.isfinite(samples), axis=1)]
    target = ax.transLimits.transform(point)
    w, h = _NOTE_BOX

    def cost(spot: tuple[float, float]) -> tuple[int, float]:
        inside = np.all(np.abs(samples - spot) < (w / 2, h / 2), axis=1)
        overlaps = any(abs(spot[0] - x) < w and abs(spot[1] - y) < h for x, y in taken)
        return (int(inside.sum()) + (10 ** 6 if overlaps else 0),
                float(np.hypot(*(np.asarray(spot) - target))))

    return min(_NOTE_SPOTS, key=cost)


def _label_with_scale(ax: Any, name: str, unit: str) -> None:
    """Label a panel of small numbers with their scale in the label itself ("[mm x 1e-12]"),
    instead of matplotlib's offset text, which sits over the label and reads as a unit."""
    lines = [line for line in ax.get_lines() if len(line.get_ydata())]
    peak = max((float(np.nanmax(np.abs(line.get_ydata()))) for line in lines
                if np.any(np.isfinite(line.get_ydata()))), default=0.0)
    # Plain numbers read best from 0.01 to 1000; beyond, a power of 1000 goes in the label.
    readable = not (peak > 0 and np.isfinite(peak)) or 1e-2 <= peak < 1e3
    power = 0 if readable else 3 * int(np.floor(np.log10(peak) / 3))
    if power:
        for line in lines:
            line.set_ydata(np.asarray(line.get_ydata(), dtype=float) / 10.0 ** power)
        ax.relim()
        ax.autoscale_view()
    ax.ticklabel_format(axis="y", style="plain", useOffset=False)
    ax.set_ylabel(f"{name}\n[{unit} x 1e{power}]" if power else f"{name}\n[{unit}]")


def _has(records: Any, name: str) -> bool:
    if hasattr(records, name):
        return True
    names = getattr(getattr(records, "dtype", None), "names", None)
    return bool(names and name in names)


def role_lines(layout: Any) -> list[tuple[str, str, str]]:
    """What ``role_figure`` draws for a layout (``crashfmu.systems.roles.Layout``), panel
    by panel: (panel, label, record column). Panels: ``deceleration`` (the vehicle and
    each body), ``restraint force`` (each restraint, on the body it holds) and
    ``excursion`` (each body's displacement, drawn relative to the vehicle's)."""
    return [("deceleration", "vehicle", layout.a_vehicle),
            *(("deceleration", body.name, body.a) for body in layout.bodies),
            *(("restraint force", f"{r.component} (on the {r.body})", r.force)
              for r in layout.restraints),
            *(("excursion", body.name, body.x) for body in layout.bodies)]


def role_figure(run: Any, layout: Any, path: str | Path, *, title: str,
                seated: float | None = None) -> Path:
    """A coupled run laid out by role (``crashfmu.systems.roles.Layout``): the vehicle's
    and each body's deceleration [g], each restraint's force [kN], and each body's
    excursion relative to the vehicle [mm], over time [ms]: the lines of
    ``role_lines(layout)``. Every system's figure: a restraint added to a system gets its
    line from its role and connections alone. ``seated``: the seated position [m,
    relative to the vehicle] that a body goes behind (``systems.metrics.behind_the_seat``),
    whose band below is greyed and named (the models have no seat back); None: none."""
    t_ms = _column(run, "time") * 1000.0
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8.5, 8.5), layout="constrained")
    panels = dict(zip(("deceleration", "restraint force", "excursion"), axes, strict=True))
    drawn = dict.fromkeys(panels, 0)
    for panel, label, column in role_lines(layout):
        i = drawn[panel]  # the panel's i-th line: its colour and style
        drawn[panel] += 1
        ax = panels[panel]
        if panel == "deceleration":  # the vehicle grey, each body in its excursion's colour
            ax.plot(t_ms, -_column(run, column) / G_STANDARD, lw=1.2 if i == 0 else 1.4,
                    color="0.4" if i == 0 else f"C{2 + i}", label=label)
        elif panel == "restraint force":
            ax.plot(t_ms, _column(run, column) * 1e-3, _STYLES[i % len(_STYLES)],
                    color=f"C{i}", lw=1.4, label=label)
        else:
            ax.plot(t_ms, (_column(run, column) - _column(run, layout.x_vehicle)) * 1000.0,
                    color=f"C{3 + i}", lw=1.4, label=label)
    if seated is not None:  # (after the lines: the band spans the panel's lower part)
        low, high = panels["excursion"].get_ylim()
        panels["excursion"].axhspan(low, seated * 1000.0, color="0.85", alpha=0.6, lw=0,
                                    zorder=0, label="behind the seated position\n"
                                                    "(no seat back in the model)")
        panels["excursion"].set_ylim(low, high)
    panels["deceleration"].set_ylabel("deceleration [g]")
    panels["restraint force"].set_ylabel("restraint force [kN]")
    panels["excursion"].set_ylabel("excursion relative\nto the vehicle [mm]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        # (where the lines leave room: upper right lay over a load limiter's flat top)
        ax.legend(fontsize=8, loc="best", frameon=False)
    panels["excursion"].set_xlabel("time since first contact [ms]")
    fig.suptitle(title, fontsize=11)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
