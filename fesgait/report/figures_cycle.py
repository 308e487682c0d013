"""Figures over the normalised gait cycle: mean +- sd activation, EMG overlays, variations against the baseline."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fesgait.model.muscleset import title_of
from fesgait.report.cycle import cycle_grid_pct
from fesgait.report.emg import EmgComparison
from fesgait.report.figures import bottom_row, channel_colour, channel_grid, grid_height
from fesgait.report.patterns import PatternSet
from fesgait.report.timing import MeanSd

if TYPE_CHECKING:  # imported where used: slow to import, not needed at start-up
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def _events(ax: Axes, toe_off: MeanSd) -> None:
    """Heel strike at 0 and 100 %, toe-off at its mean with +- sd shaded."""
    for x in (0.0, 100.0):
        ax.axvline(x, color="0.3", lw=0.8)
    if np.isfinite(toe_off.mean):
        ax.axvspan(toe_off.mean - toe_off.sd, toe_off.mean + toe_off.sd, color="0.85", lw=0)
        ax.axvline(toe_off.mean, color="0.3", lw=0.8, ls="--")
    ax.set_xlim(0, 100)


def _event_labels(ax: Axes, toe_off: MeanSd) -> None:
    top = ax.get_ylim()[1]
    ax.text(0.5, top, "heel strike", fontsize=7, va="top", ha="left", color="0.3")
    if np.isfinite(toe_off.mean):
        ax.text(toe_off.mean + 0.5, top, "toe-off", fontsize=7, va="top", ha="left", color="0.3")


def _cycle_legend(fig: Figure, spread: bool, threshold: float, toe_off: bool) -> None:
    """One legend below the panels (a legend inside a panel covered the toe-off label and the curves), in grey
    because each panel draws its own channel's colour."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles: list[Line2D | Patch] = [Line2D([], [], color="0.35", lw=1.5, label="mean (the channel's colour)"
                                            if spread else "the stride (the channel's colour)")]
    if spread:
        handles.append(Patch(color="0.35", alpha=0.3, lw=0, label="± sd"))
    handles.append(Line2D([], [], color="0.4", lw=0.6, ls=":", label=f"threshold {threshold:g}"))
    if toe_off:
        handles.append(Line2D([], [], color="0.3", lw=0.8, ls="--", label="toe-off (mean, ± sd shaded)"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7, frameon=False)


def toe_off_text(toe: MeanSd, n: int) -> str:
    """``toe-off 65.2 ± 0.4 %``; ``toe-off 65.0 % in every stride`` when the strides do not differ (a session that
    walks one recording again and again), never ``± 0.0``."""
    if not np.isfinite(toe.mean):
        return "no toe-off"
    if n > 1 and toe.sd > 0.05:
        return f"toe-off {toe.mean:.1f} ± {toe.sd:.1f} %"
    return f"toe-off {toe.mean:.1f} %" + (" in every stride" if n > 1 else "")


def session_cycle_figure(parts: list[tuple[str, PatternSet]], threshold: float) -> Figure:
    """A fatigue session's mean ± sd activation over the gait cycle, its fresh strides against its tired ones
    (one line style per part), per channel on one shared scale."""
    from matplotlib.figure import Figure

    first = parts[0][1]
    channels = first.channels
    fig = Figure(figsize=(9, grid_height(len(channels))), layout="constrained")
    axes = channel_grid(fig, len(channels), sharex=True, sharey=True)
    toe = MeanSd.of(first.events.toe_off_pct[first.events.used])
    top = 0.1
    for _, p in parts:
        upper = p.mean + p.sd
        top = max(top, float(np.nanmax(upper)) if np.isfinite(upper).any() else 0.0)
    styles = ("-", "--")
    for k, (ax, c) in enumerate(zip(axes, channels, strict=True)):
        _events(ax, toe)
        for (label, p), ls in zip(parts, styles, strict=False):
            grid = cycle_grid_pct(p.mean.shape[0])
            ax.fill_between(grid, np.maximum(p.mean[:, k] - p.sd[:, k], 0), p.mean[:, k] + p.sd[:, k],
                            color=channel_colour(k), alpha=0.15, lw=0)
            ax.plot(grid, p.mean[:, k], color=channel_colour(k) if ls == "-" else "0.15", lw=1.4, ls=ls,
                    label=label)
        ax.axhline(threshold, color="0.4", lw=0.6, ls=":")
        ax.set_ylim(0, top * 1.15)
        _event_labels(ax, toe)
        ax.set_title(title_of(c), fontsize=9)
        ax.set_ylabel(f"{first.signal} [0-1]")
    for ax in bottom_row(axes):
        ax.set_xlabel("gait cycle [% from heel strike]")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="0.35" if ls == "-" else "0.15", ls=ls, lw=1.4, label=f"{label}, mean ± sd")
               for (label, _), ls in zip(parts, styles, strict=False)]
    handles.append(Line2D([], [], color="0.4", lw=0.6, ls=":", label=f"threshold {threshold:g}"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=7, frameon=False)
    fig.suptitle(f"{first.signal.capitalize()} over the gait cycle: the session's fresh strides against its tired "
                 f"ones ({toe_off_text(toe, int(first.events.used.sum()))})", fontsize=10)
    return fig


def cycle_figure(p: PatternSet, threshold: float) -> Figure:
    """Stride-normalised mean +- sd activation of each channel over 0-100 % of the gait cycle.

    All panels (one per channel) share one activation scale, so that a taller curve means a stronger activation
    whichever channel it is; with one stride there is no spread, and the figure says so instead of drawing a zero
    band.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, grid_height(len(p.channels))), layout="constrained")
    axes = channel_grid(fig, len(p.channels), sharex=True, sharey=True)
    grid = cycle_grid_pct(p.mean.shape[0])
    toe = MeanSd.of(p.events.toe_off_pct[p.events.used])
    n = int(p.events.used.sum())
    spread = n > 1
    upper = p.mean + (p.sd if spread else 0.0)
    finite = upper[np.isfinite(upper)]
    top = max(0.1, float(np.max(finite)) if finite.size else 0.0) * 1.15
    for k, (ax, c) in enumerate(zip(axes, p.channels, strict=True)):
        _events(ax, toe)
        if spread:
            ax.fill_between(grid, np.maximum(p.mean[:, k] - p.sd[:, k], 0), p.mean[:, k] + p.sd[:, k],
                            color=channel_colour(k), alpha=0.3, lw=0, label="± sd")
        ax.plot(grid, p.mean[:, k], color=channel_colour(k), lw=1.5, label="mean" if spread else "the stride")
        ax.axhline(threshold, color="0.4", lw=0.6, ls=":", label=f"threshold {threshold:g}")
        ax.set_ylim(0, top)
        _event_labels(ax, toe)
        ax.set_title(title_of(c), fontsize=9)
        ax.set_ylabel(f"{p.signal} [0-1]")
    for ax in bottom_row(axes):
        ax.set_xlabel("gait cycle [% from heel strike]")
    _cycle_legend(fig, spread, threshold, np.isfinite(toe.mean))
    if spread:
        title = (f"{p.signal.capitalize()} over the gait cycle, mean ± sd of {n} strides "
                 f"({toe_off_text(toe, n)})")
    else:
        title = f"{p.signal.capitalize()} over the gait cycle of the one stride ({toe_off_text(toe, n)})"
    fig.suptitle(title, fontsize=10)
    return fig


def emg_figure(p: PatternSet, comparisons: list[EmgComparison]) -> Figure:
    """Each EMG envelope (normalised to its mean's peak, right axis) over its channel's activation (left axis)."""
    from matplotlib.figure import Figure
    n = len(comparisons)
    fig = Figure(figsize=(9, 2.6 * n + 0.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    grid = cycle_grid_pct(p.mean.shape[0])
    toe = MeanSd.of(p.events.toe_off_pct[p.events.used])
    for ax, cmp in zip(axes, comparisons, strict=True):
        k = p.channels.index(cmp.channel)
        _events(ax, toe)
        ax.fill_between(grid, np.maximum(p.mean[:, k] - p.sd[:, k], 0), p.mean[:, k] + p.sd[:, k],
                        color=channel_colour(k), alpha=0.25, lw=0)
        ax.plot(grid, p.mean[:, k], color=channel_colour(k), lw=1.5, label=f"{title_of(cmp.channel)} activation")
        ax.set_ylim(0, max(0.1, float(np.nanmax(p.mean[:, k] + p.sd[:, k]))) * 1.15)
        ax.set_ylabel("activation [0-1]")
        right = ax.twinx()
        right.fill_between(grid, np.maximum(cmp.emg_mean - cmp.emg_sd, 0), cmp.emg_mean + cmp.emg_sd, color="0.5",
                           alpha=0.2, lw=0)
        right.plot(grid, cmp.emg_mean, color="0.2", lw=1.2, ls="--", label=f"EMG {cmp.name}")
        right.set_ylim(0, max(1.0, float(np.nanmax(cmp.emg_mean + cmp.emg_sd))) * 1.15)
        right.set_ylabel("EMG [1 = peak of mean]")
        diffs = ", ".join(f"{pr.onset_difference_pct:+.1f}" for pr in cmp.pairs if np.isfinite(pr.onset_difference_pct))
        ax.set_title(f"{cmp.name} vs {title_of(cmp.channel)}: r = {cmp.correlation:.2f}; onset activation - EMG "
                     f"[% cycle]: {diffs or 'none'}", fontsize=9)
        lines = ax.get_legend_handles_labels()[0] + right.get_legend_handles_labels()[0]
        ax.legend(lines, [str(ln.get_label()) for ln in lines], fontsize=7, loc="upper center")
    axes[-1].set_xlabel("gait cycle [% from heel strike]")
    return fig


#: Up to this many variations (besides the baseline) are drawn as lines; more as a heat map of the change.
MAX_LINE_VARIATIONS = 6


def comparison_figure(sets: list[PatternSet], labels: list[str]) -> Figure:
    """Each variation's mean activation against the first set, the baseline.

    With up to :data:`MAX_LINE_VARIATIONS` variations, per channel one line each (the baseline thick, black); with
    more, per channel a heat map: one row per variation, the change of its mean activation from the baseline's
    over the gait cycle [activation, -1 to 1], on one diverging colour scale shared by all channels.
    """
    from matplotlib.figure import Figure

    if len(sets) - 1 > MAX_LINE_VARIATIONS:
        return _comparison_heat_map(sets, labels)
    base = sets[0]
    fig = Figure(figsize=(9, grid_height(len(base.channels), extra=0.5)), layout="constrained")
    axes = channel_grid(fig, len(base.channels), sharex=True, sharey=True)
    toe = MeanSd.of(base.events.toe_off_pct[base.events.used])
    top = 0.1
    for p in sets:
        finite = p.mean[np.isfinite(p.mean)]
        top = max(top, float(np.max(finite)) if finite.size else 0.0)
    for k, (ax, c) in enumerate(zip(axes, base.channels, strict=True)):
        _events(ax, toe)
        for i, (p, label) in enumerate(zip(sets, labels, strict=True)):
            grid = cycle_grid_pct(p.mean.shape[0])
            style = dict(color="black", lw=2.0, zorder=5) if i == 0 else dict(color=f"C{(i - 1) % 10}", lw=1.0)
            ax.plot(grid, p.mean[:, k], label=label, **style)
        ax.set_ylim(0, top * 1.15)
        _event_labels(ax, toe)
        ax.set_title(title_of(c), fontsize=9)
        ax.set_ylabel("mean activation [0-1]")
    for ax in bottom_row(axes):
        ax.set_xlabel("gait cycle [% from heel strike]")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncols=min(3, len(names)), fontsize=7)
    fig.suptitle("Stride-normalised mean activation of each variation (black: baseline)", fontsize=10)
    return fig


def _comparison_heat_map(sets: list[PatternSet], labels: list[str]) -> Figure:
    base = sets[0]
    rows = sets[1:]
    n = len(rows)
    grid = cycle_grid_pct(base.mean.shape[0])
    change = np.stack([p.mean - base.mean for p in rows])  # (variations, points, channels)
    finite = np.abs(change[np.isfinite(change)])
    scale = max(0.05, float(np.max(finite)) if finite.size else 0.0)
    height = min(14.0, 3.0 + 0.16 * n * 2)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, height * ((len(base.channels) + 1) // 2) / 2), layout="constrained")
    axes = channel_grid(fig, len(base.channels), sharex=True, sharey=True)
    toe = MeanSd.of(base.events.toe_off_pct[base.events.used])
    image = None
    for k, (ax, c) in enumerate(zip(axes, base.channels, strict=True)):
        image = ax.imshow(change[:, :, k], aspect="auto", cmap="RdBu_r", vmin=-scale, vmax=scale,
                          extent=(float(grid[0]), 100.0, n - 0.5, -0.5), interpolation="nearest")
        if np.isfinite(toe.mean):
            ax.axvline(toe.mean, color="0.2", lw=0.8, ls="--")
        ax.set_title(title_of(c), fontsize=9)
        ax.set_xlim(0, 100)
    tick_step = max(1, int(np.ceil(n / 25)))
    ticks = np.arange(0, n, tick_step)
    for ax in axes[::2]:
        ax.set_yticks(ticks, [labels[i + 1] for i in ticks], fontsize=6)
    for ax in bottom_row(axes):
        ax.set_xlabel("gait cycle [% from heel strike]")
    assert image is not None
    fig.colorbar(image, ax=list(axes), shrink=0.8, label="change of mean activation from the baseline [-]")
    fig.suptitle(f"Change of the mean activation over the gait cycle, {n} variations against the baseline "
                 "(red: more, blue: less; dashed: baseline toe-off)", fontsize=10)
    return fig
