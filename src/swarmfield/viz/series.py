"""Metrics over time (``DIR/metrics.png``): one panel per group of related metrics.

Input is the per-frame table of :func:`swarmfield.metrics.time_series` (indexed by t), whose
band numbers are measured against the formation in force at each frame. Every panel marks the
scenario's event times with vertical lines. Panels whose metrics are absent (e.g. obstacle
clearance without obstacles) say so instead of drawing nothing. A formation that circles a
fixed point gets :data:`CIRCLING_PANELS`: the path-tracking panels (cross/along track, long
axis against the path) are replaced by the ring radius against r* and the angular gaps. A 3D
ring replaces the shape panel by its distance from the plane; a shell replaces the gap
panels by its nearest-neighbour distances; a run whose centre is estimated replaces the speed
panel by the robots' centre-estimate errors, on a log scale (:func:`panels_for`). With several
groups, the
formation and spacing panels add each group's band error and separation, dashed in the
group's colour.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarmfield.viz.formation import PlotResult, new_axes

#: (panel title, y label, [(column, legend label), …]) in drawing order.
PANELS: tuple[tuple[str, str, tuple[tuple[str, str], ...]], ...] = (
    (
        "formation",
        "ft",
        (
            ("band_error_rms_ft", "band error rms"),
            ("band_error_max_ft", "band error max"),
            ("center_distance_mean_ft", "mean dist. to centre"),
        ),
    ),
    (
        "spacing",
        "ft",
        (("min_separation_ft", "min separation"), ("min_clearance_ft", "min obstacle clearance")),
    ),
    (
        "band occupancy, gap uniformity",
        "–",
        (("band_fraction", "fraction in band"), ("angular_gap_cv", "angular gap CV")),
    ),
    ("path tracking", "ft", (("cross_track_ft", "cross-track"), ("along_track_ft", "along-track"))),
    ("shape", "–", (("shape_ratio", "principal-axis ratio"),)),
    ("long axis vs. path", "deg", (("shape_long_axis_deg", "0 along, 90 across"),)),
    ("speed", "ft/s", (("speed_mean_ft_s", "mean"), ("speed_max_ft_s", "max"))),
    (
        "at the limits",
        "fraction of robots",
        (("speed_limit_fraction", "speed"), ("turn_limit_fraction", "steering")),
    ),
)
#: A 3D ring: its robots' distance from the ring's plane.
PLANE_PANEL = (
    "off the ring's plane",
    "ft",
    (("plane_offset_max_ft", "max |offset|"), ("plane_offset_rms_ft", "rms")),
)
#: A shell: the spread of nearest-neighbour distances.
NN_PANEL = (
    "nearest-neighbour distance",
    "ft",
    (
        ("nn_distance_min_ft", "min"),
        ("nn_distance_mean_ft", "mean"),
        ("nn_distance_max_ft", "max"),
    ),
)
NN_CV_PANEL = (
    "band occupancy, spacing uniformity",
    "–",
    (("band_fraction", "fraction in band"), ("nn_distance_cv", "neighbour distance CV")),
)
#: A shell: where the swarm's centroid is against the centre.
CENTROID_PANEL = (
    "centroid",
    "ft",
    (("centroid_offset_ft", "centroid to centre"), ("vertical_offset_ft", "mean height")),
)
#: An estimated centre: how far the robots' estimates are from the true centre (log scale).
ESTIMATE_PANEL = (
    "centre estimate error",
    "ft",
    (("center_estimate_error_max_ft", "max"), ("center_estimate_error_mean_ft", "mean")),
)
#: The panels of a formation circling a fixed point (no path to track).
CIRCLING_PANELS: tuple[tuple[str, str, tuple[tuple[str, str], ...]], ...] = (
    PANELS[0],
    PANELS[1],
    PANELS[2],
    (
        "ring radius",
        "ft",
        (("radius_mean_ft", "mean formation radius"), ("ring_radius_target_ft", "r* in force")),
    ),
    ("shape", "–", (("shape_ratio", "principal-axis ratio"),)),
    (
        "angular gaps",
        "deg",
        (
            ("angular_gap_min_deg", "min"),
            ("angular_gap_max_deg", "max"),
            ("band_coverage_gap_max_deg", "max, near the band"),
        ),
    ),
    PANELS[6],
    PANELS[7],
)


def panels_for(series: pd.DataFrame, path: bool = True, long_axis: bool | None = None) -> tuple:
    """The panels for ``series``: :data:`PANELS` (``path``) or :data:`CIRCLING_PANELS`, the
    angular gaps instead of the long axis for a round formation (``long_axis`` False; None:
    a formation whose long axis was never measured,
    :data:`swarmfield.metrics.frame.ELONGATED_RATIO`); a 3D
    ring's :data:`PLANE_PANEL` replaces the shape panel; a shell's :data:`NN_CV_PANEL`,
    :data:`NN_PANEL` and :data:`CENTROID_PANEL` replace the gap-uniformity, angular-gap (or
    long-axis) and shape panels, which mean nothing on a surface; an estimated centre's
    :data:`ESTIMATE_PANEL` replaces the speed panel."""
    panels = list(PANELS if path else CIRCLING_PANELS)
    titles = [p[0] for p in panels]
    if long_axis is None:  # from the data: a long axis measured in some frame
        long_axis = "shape_ratio" not in series or _measured(series, "shape_long_axis_deg")
    if path and not long_axis:
        panels[titles.index("long axis vs. path")] = CIRCLING_PANELS[5]
        titles = [p[0] for p in panels]
    if "plane_offset_max_ft" in series:
        panels[titles.index("shape")] = PLANE_PANEL
    if "nn_distance_cv" in series:
        panels[titles.index("band occupancy, gap uniformity")] = NN_CV_PANEL
        gaps = "long axis vs. path" if "long axis vs. path" in titles else "angular gaps"
        panels[titles.index(gaps)] = NN_PANEL
        if "plane_offset_max_ft" not in series:
            panels[titles.index("shape")] = CENTROID_PANEL
    if "center_estimate_error_max_ft" in series:
        panels[titles.index("speed")] = ESTIMATE_PANEL
    return tuple(panels)


def _measured(series: pd.DataFrame, column: str) -> bool:
    return column in series and bool(np.isfinite(series[column].to_numpy(float)).any())


@dataclass
class SeriesPlot:
    """What :func:`plot_metrics` drew: one axes per panel."""

    figure: Figure
    axes: list[Axes]
    lines: list[Any] = field(default_factory=list)
    event_lines: list[Any] = field(default_factory=list)


def plot_metric(
    series: pd.DataFrame,
    columns: Sequence[tuple[str, str]] | Sequence[str],
    *,
    events: Sequence[float] = (),
    ax: Axes | None = None,
    title: str | None = None,
    ylabel: str | None = None,
) -> PlotResult:
    """One panel: the given columns of ``series`` against t, event times as vertical lines.

    ``columns`` are names or (name, label) pairs; absent or all-NaN columns are skipped
    (with none left the panel says "not measured"). Event lines go to ``markers``.
    """
    fig, ax = new_axes(ax, size=(6.0, 3.0))
    res = PlotResult(fig, ax)
    t = series.index.to_numpy(dtype=np.float64) if not series.empty else np.zeros(0)
    drawn = 0
    for item in columns:
        name, label = (item, item) if isinstance(item, str) else item
        if name not in series:
            continue
        y = series[name].to_numpy(dtype=np.float64)
        y = np.where(np.isfinite(y), y, np.nan)
        if not np.isfinite(y).any():
            continue
        res.lines.append(ax.plot(t, y, lw=1.0, label=label)[0])
        drawn += 1
    for at in events:
        res.markers.append(ax.axvline(float(at), color="C3", ls="--", lw=0.8, alpha=0.8))
    if drawn == 0:
        ax.text(0.5, 0.5, "not measured", ha="center", va="center", transform=ax.transAxes)
    elif drawn > 1 or not isinstance(columns[0], str):
        ax.legend(loc="best", fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    return res


def plot_metrics(
    series: pd.DataFrame,
    *,
    events: Sequence[float] = (),
    band_tol: float | None = None,
    title: str | None = None,
    axes: Sequence[Axes] | None = None,
    path: bool = True,
    groups: Mapping[str, pd.DataFrame] | None = None,
    long_axis: bool | None = None,
) -> SeriesPlot:
    """Every panel of :func:`panels_for` (:data:`PANELS`, or with ``path=False``
    :data:`CIRCLING_PANELS`) on a grid, or on the given ``axes``, one per panel.

    ``events`` are times (s) marked on every panel. The tolerance of "in the band" is drawn
    on the formation panel: the series' ``band_tol_ft`` (that of the r* in force at each
    frame) or, for a series without it, the constant ``band_tol`` (ft). ``groups`` (each
    group's series, :func:`swarmfield.metrics.group_series`) adds every group's band error
    rms to the formation panel and its min separation to the spacing panel, dashed in the
    group's colour (:func:`swarmfield.viz.formation.group_styles`). ``long_axis``: whether
    the formation is elongated (see :func:`panels_for`).
    """
    panels = panels_for(series, path, long_axis)
    if axes is None:
        # A fixed layout: the panels' labels are short and alike, and constrained layout cost
        # most of the time of writing metrics.png.
        fig = Figure(figsize=(10.0, 9.0))
        fig.subplots_adjust(left=0.07, right=0.985, bottom=0.055, top=0.94, wspace=0.2, hspace=0.3)
        grid = fig.subplots(4, 2, sharex=True)
        axs = list(np.asarray(grid).ravel())
    else:
        axs = list(axes)
        if len(axs) != len(panels):
            raise ValueError(f"axes: need {len(panels)} axes, one per panel; got {len(axs)}")
        fig = axs[0].figure  # type: ignore[assignment]
    out = SeriesPlot(fig, axs)
    for ax, (name, unit, cols) in zip(axs, panels, strict=True):
        r = plot_metric(series, cols, events=events, ax=ax, title=name, ylabel=unit)
        if name == ESTIMATE_PANEL[0] and r.lines:
            ax.set_yscale("log", nonpositive="mask")
        out.lines.extend(r.lines)
        out.event_lines.extend(r.markers)
    if "band_tol_ft" in series and np.isfinite(series["band_tol_ft"].to_numpy(float)).any():
        t = series.index.to_numpy(dtype=np.float64)
        tol = series["band_tol_ft"].to_numpy(dtype=np.float64)
        out.lines.append(axs[0].plot(t, tol, color="0.5", ls=":", lw=0.8, label="band tol.")[0])
    elif band_tol is not None:
        out.lines.append(axs[0].axhline(band_tol, color="0.5", ls=":", lw=0.8))
    if groups:
        out.lines.extend(_group_lines(axs[0], axs[1], groups))
    for ax in axs[-2:]:
        ax.set_xlabel("t (s)", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return out


def _group_lines(formation: Axes, spacing: Axes, groups: Mapping[str, pd.DataFrame]) -> list:
    """Each group's band error rms (``formation``) and min separation (``spacing``)."""
    from swarmfield.viz.formation import group_styles

    styles = group_styles(list(groups))
    lines = []
    for name, s in groups.items():
        if s.empty:
            continue
        t = s.index.to_numpy(dtype=np.float64)
        color = styles[name][0]
        for ax, col, what in (
            (formation, "band_error_rms_ft", "band error rms"),
            (spacing, "min_separation_ft", "min separation"),
        ):
            if col in s and np.isfinite(s[col].to_numpy(dtype=np.float64)).any():
                y = s[col].to_numpy(dtype=np.float64)
                label = f"{name}: {what}"
                lines.append(ax.plot(t, y, "--", color=color, lw=0.8, label=label)[0])
                ax.legend(loc="best", fontsize=6)
    return lines
