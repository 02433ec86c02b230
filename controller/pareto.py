"""The analysis of a sweep: settings, their worst cases, the Pareto front, one recommendation.

Pure functions of the sweep's rows (one dict per run, see `sweep.METRIC_COLUMNS`). A
*setting* is one solver with one point of the grid; it was run on every scenario of the sweep.
Its two objectives, both minimised, are worst cases over the scenarios:

- tracking error: the largest `error_metric` (default `pos_error_rms_m`, the RMS tool position
  error [m]) over the scenarios;
- peak joint speed: the largest peak commanded joint speed `qdot_peak_rad_s` [rad/s].
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

SPEED_TOLERANCE = 1e-9  # [-] relative: a solver that clips to the limit exactly is within it

ERROR_METRICS = ("pos_error_rms_m", "pos_error_max_m", "rot_error_rms_rad", "rot_error_max_rad")

RULE = ("recommended: among the settings that completed every scenario with no solver failure and kept the "
        "peak commanded speed of every joint within its velocity limit on every scenario, the one with the "
        "smallest worst-case tracking error (ties: lower worst-case peak joint speed, then grid order); "
        "if none qualifies, the setting with the lowest worst-case peak joint speed")


@dataclass(frozen=True)
class Setting:
    """One solver at one grid point, summarised over the scenarios it ran on.

    error: worst-case tracking error (unit of the error metric: m or rad); speed: worst-case
    peak commanded joint speed [rad/s]; speed_ratio: worst case of max_j peak_j / limit_j [-];
    healthy: every run completed with no solver failure; within_limit: speed_ratio <= 1.
    """

    solver: str
    label: str
    error: float
    speed: float
    speed_ratio: float
    healthy: bool
    runs: int
    pareto: bool = False
    accel: float = 0.0  # worst-case peak joint acceleration qddot_peak_rad_s2 [rad/s^2]

    @property
    def key(self) -> tuple[str, str]:
        return (self.solver, self.label)

    @property
    def within_limit(self) -> bool:
        return self.speed_ratio <= 1.0 + SPEED_TOLERANCE

    @property
    def qualifies(self) -> bool:
        return self.healthy and self.within_limit

    @property
    def name(self) -> str:
        return f"{self.solver} {self.label}"


def pareto_mask(points: Sequence[tuple[float, float]]) -> list[bool]:
    """For each (a, b) point, both minimised: True when no other point is at least as good in
    both and strictly better in one. Equal points are all kept; NaN points are never optimal."""
    out = []
    for i, (a, b) in enumerate(points):
        if math.isnan(a) or math.isnan(b):
            out.append(False)
            continue
        dominated = any(j != i and a2 <= a and b2 <= b and (a2 < a or b2 < b) for j, (a2, b2) in enumerate(points))
        out.append(not dominated)
    return out


def settings(rows: Sequence[Mapping[str, Any]], error_metric: str = "pos_error_rms_m") -> list[Setting]:
    """One Setting per (solver, setting label), in the order the rows first name them."""
    if error_metric not in ERROR_METRICS:
        raise ValueError(f"error_metric must be one of {', '.join(ERROR_METRICS)}, not {error_metric!r}")
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["solver"], r["setting"]), []).append(r)
    out = []
    for (solver, label), rs in groups.items():
        out.append(Setting(
            solver=solver, label=label,
            error=max(float(r[error_metric]) for r in rs),
            speed=max(float(r["qdot_peak_rad_s"]) for r in rs),
            speed_ratio=max(float(r["qdot_limit_ratio"]) for r in rs),
            healthy=all(bool(r["completed"]) and int(r["solver_failures"]) == 0 for r in rs),
            runs=len(rs),
            accel=max(float(r.get("qddot_peak_rad_s2", 0.0)) for r in rs),
        ))
    mask = pareto_mask([(s.error, s.speed) for s in out])
    return [replace(s, pareto=m) for s, m in zip(out, mask)]


def recommend(sets: Sequence[Setting], accel_limit: float | None = None) -> tuple[int | None, str]:
    """Index of the recommended setting by `RULE`, and a sentence saying why. With
    `accel_limit` [rad/s^2], a qualifying setting must also keep the worst-case peak joint
    acceleration at or below it."""
    if not sets:
        return None, "no settings"
    good = [i for i, s in enumerate(sets) if s.qualifies and (accel_limit is None or s.accel <= accel_limit)]
    if good:
        i = min(good, key=lambda k: (sets[k].error, sets[k].speed, k))
        extra = f" and the {accel_limit:g} rad/s^2 acceleration limit" if accel_limit is not None else ""
        return i, f"{sets[i].name}: smallest worst-case tracking error among the {len(good)} setting(s) within the joint speed limits{extra}"
    i = min(range(len(sets)), key=lambda k: (sets[k].speed, sets[k].error, k))
    within = " and within the acceleration limit" if accel_limit is not None else ""
    return i, (f"no setting kept every joint within its speed limit{within} on every scenario with no failure; "
               f"{sets[i].name} has the lowest worst-case peak joint speed")


def error_scale(error_metric: str) -> tuple[float, str]:
    """Display factor and unit: mm for positions, mrad for orientations."""
    return (1e3, "mm") if error_metric.endswith("_m") else (1e3, "mrad")


def settings_table(sets: Sequence[Setting], recommended: int | None, error_metric: str) -> str:
    scale, unit = error_scale(error_metric)
    head = ["", "solver", "setting", f"worst {error_metric} [{unit}]", "worst peak qdot [rad/s]", "peak / limit",
            "worst peak qddot [rad/s2]", "runs", "ok"]
    body = []
    for i, s in enumerate(sets):
        mark = ("R" if i == recommended else " ") + ("*" if s.pareto else " ")
        body.append([mark, s.solver, s.label, f"{s.error * scale:.3f}", f"{s.speed:.3f}", f"{s.speed_ratio:.2f}", f"{s.accel:.1f}", str(s.runs),
                     "yes" if s.healthy else "NO"])
    lines = _columns([head] + body)
    return "\n".join(lines + ["(* Pareto-optimal in worst-case tracking error vs worst-case peak joint speed; R recommended)"])


def runs_table(rows: Sequence[Mapping[str, Any]]) -> str:
    head = ["#", "scenario", "solver", "setting", "pos rms/max [mm]", "rot rms/max [mrad]", "peak qdot [rad/s]",
            "peak qddot [rad/s2]", "min sigma", "fail", "viol [rad]", "done"]
    body = []
    for r in rows:
        body.append([str(r["index"]), r["scenario"], r["solver"], r["setting"],
                     f"{r['pos_error_rms_m'] * 1e3:.3f}/{r['pos_error_max_m'] * 1e3:.3f}",
                     f"{r['rot_error_rms_rad'] * 1e3:.3f}/{r['rot_error_max_rad'] * 1e3:.3f}",
                     f"{r['qdot_peak_rad_s']:.3f}", f"{r['qddot_peak_rad_s2']:.1f}", f"{r['sigma_min_min']:.3g}",
                     str(r["solver_failures"]), f"{r['position_limit_violation_rad']:.2g}", "yes" if r["completed"] else "NO"])
    return "\n".join(_columns([head] + body))


def _columns(table: list[list[str]]) -> list[str]:
    widths = [max(len(row[c]) for row in table) for c in range(len(table[0]))]
    return ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in table]
