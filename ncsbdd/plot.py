"""Figures of closed-loop simulations (the paper's Figs. 3-4), with matplotlib (the `plot` extra).

`plot_report` draws, per loop: each state against time (the highlighted run's continuous
trajectory, a few other runs faintly) with the spec labels its path assigns to the samples and
the guarantee band `theta + theta_s` around them; the held input; and the realized hold counts
against `[N_min, N_max]`. It returns a `matplotlib.figure.Figure` built on the Agg canvas (a
notebook shows it; `fig.savefig` writes it), so it needs no display and leaves pyplot's global
state alone; given a path, it also writes the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import NcsbddError, ParameterError

__all__ = ["plot_report"]


def _matplotlib():
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - depends on the installation
        raise NcsbddError("plotting needs matplotlib: pip install 'ncsbdd[plot]'") from None
    return Figure, FigureCanvasAgg


def _band(report):
    """Half-width of the band around the labels, and its legend text."""
    if report.guarantee is not None:
        return report.guarantee, f"guarantee theta + theta_s = {report.guarantee:.3g}"
    return report.theta_s, f"theta_s = {report.theta_s:.3g} (no guarantee established)"


def _plot_loop(axes, report, highlight: int, others: int) -> None:
    runs = report.runs
    run = next((r for r in runs if r.run == highlight), runs[0])
    tau = report.bounds.tau
    n, m = len(report.state_names), len(report.input_names)
    shown = [r for r in runs if r is not run][:others]
    band, band_text = _band(report)
    coords = list(report.spec_coords)
    for d in range(n):
        ax = axes[d]
        for r in shown:
            ax.plot(np.arange(r.samples) * tau, r.x[:, d], color="0.75", lw=0.6, zorder=1)
        ax.plot(run.trace_t, run.trace_x[:, d], color="C0", lw=1.4, zorder=3, label=f"run {run.run}")
        ax.plot(np.arange(run.samples) * tau, run.x[:, d], "o", color="C0", ms=2.5, zorder=3)
        name = report.state_names[d]
        seen = [run.trace_x[:, d]] + [r.x[:, d] for r in shown]
        if name in coords:
            c = coords.index(name)
            t = np.arange(run.samples) * tau
            labels = [report.spec_labels[q] for q in run.spec_state]
            if all(lb.is_point for lb in labels):
                centre = np.array([lb.point[c] for lb in labels])
                ax.errorbar(t, centre, yerr=band, fmt="x", color="C1", ms=5, elinewidth=4, alpha=0.35,
                            zorder=2, label=band_text)
                if report.guarantee is not None:  # the spec precision, for scale
                    ax.errorbar(t, centre, yerr=report.theta_s, fmt="none", ecolor="C1", elinewidth=1.2,
                                capsize=2, zorder=2, label=f"theta_s = {report.theta_s:.3g}")
                ax.plot(t, centre, "x", color="C1", ms=5, zorder=4, label="spec points")
                seen.append(centre)
            else:
                # a point label among boxes is the box of points within theta_s of it
                lo = np.array([lb.point[c] - report.theta_s if lb.is_point else lb.lo[c] for lb in labels])
                hi = np.array([lb.point[c] + report.theta_s if lb.is_point else lb.hi[c] for lb in labels])
                g = report.guarantee or 0.0
                ax.vlines(t, np.maximum(lo - g, -1e300), np.minimum(hi + g, 1e300), color="C1", lw=1.0,
                          alpha=0.35, zorder=0, label=f"spec box, widened by {g:.3g}" if g else "spec box")
                ax.vlines(t, np.maximum(lo, -1e300), np.minimum(hi, 1e300), color="C1", lw=5, alpha=0.3,
                          zorder=0)
                seen += [lo[np.isfinite(lo)], hi[np.isfinite(hi)]]
        # the band may dwarf the trajectories (theta is often large): frame what was seen
        values = np.concatenate([np.ravel(v) for v in seen])
        values = values[np.isfinite(values)]
        if values.size:
            lo_v, hi_v = values.min(), values.max()
            pad = 0.15 * max(hi_v - lo_v, 1e-9)
            ax.set_ylim(lo_v - pad, hi_v + pad)
        ax.set_ylabel(name)
        ax.grid(True, lw=0.3)
    for j in range(m):
        ax = axes[n + j]
        end = run.samples * tau
        for r in shown:
            ts = np.append(r.switch_at * tau, max(end, r.switch_at[-1] * tau))
            ax.plot(ts, np.append(r.inputs[:, j], r.inputs[-1, j]), drawstyle="steps-post",
                    color="0.75", lw=0.6)
        ts = np.append(run.switch_at * tau, max(end, run.switch_at[-1] * tau))
        ax.plot(ts, np.append(run.inputs[:, j], run.inputs[-1, j]), drawstyle="steps-post", color="C2", lw=1.4)
        ax.set_ylabel(f"{report.input_names[j]} (held)")
        ax.grid(True, lw=0.3)
    ax = axes[n + m]
    b = report.bounds
    for r in shown:
        ax.plot(r.switch_at[:-1] * tau, r.holds, ".", color="0.6", ms=3, alpha=0.5)
    ax.plot(run.switch_at[:-1] * tau, run.holds, "o-", color="C3", ms=3.5, lw=0.8, label="realized N")
    bad = (run.holds < b.n_min) | (run.holds > b.n_max)
    if bad.any():
        ax.plot(run.switch_at[:-1][bad] * tau, run.holds[bad], "s", color="red", ms=6, label="outside model")
    ax.axhline(b.n_min, color="k", lw=0.8, ls="--")
    ax.axhline(b.n_max, color="k", lw=0.8, ls="--", label=f"[N_min, N_max] = [{b.n_min}, {b.n_max}]")
    ax.set_ylabel("hold count N")
    ax.set_xlabel("time [s]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=6, loc="upper right")
    for a in axes[:n]:
        a.legend(fontsize=6, loc="upper right")
    s = report.summary()
    verdict = ("no guarantee" if s["guarantee"] is None else
               f"{s['violations']} violations of {s['guarantee']:.3g}")
    axes[0].set_title(f"{report.name}: {s['runs']} runs ({report.mode}), max deviation "
                      f"{s['max_deviation']:.3g}, {verdict}"
                      + ("; OUTSIDE THE TIMING MODEL" if s["model_mismatch"] else ""), fontsize=8)


def plot_report(report, path=None, *, run: int = 0, others: int = 20, dpi: int = 120):
    """Draw a simulation report as a figure, and to an image file when `path` is given.

    Parameters
    ----------
    report : SimulationReport or SharedReport
        From `simulate` or `simulate_shared` (one column per loop).
    path : str or Path, optional
        Also write the figure there; its suffix picks the format (e.g. PNG).
    run : int
        The run drawn in full (continuous trajectory, its spec labels and hold counts).
    others : int
        How many other runs to draw faintly.
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
        One column per loop: the states, the held inputs, the realized hold counts.
    """
    Figure, FigureCanvasAgg = _matplotlib()
    reports = list(report.loops.values()) if hasattr(report, "loops") else [report]
    if not reports or not all(r.runs for r in reports):
        raise ParameterError("plot_report", "report", "has no runs to draw")
    rows = max(len(r.state_names) + len(r.input_names) + 1 for r in reports)
    fig = Figure(figsize=(6.5 * len(reports), 1.9 * rows + 0.6), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.subplots(rows, len(reports), squeeze=False, sharex="col")
    for col, rep in enumerate(reports):
        used = len(rep.state_names) + len(rep.input_names) + 1
        _plot_loop(grid[:used, col], rep, run, others)
        for ax in grid[used:, col]:
            ax.set_visible(False)
    fig.tight_layout()
    if path is not None:
        fig.savefig(Path(path))
    return fig
