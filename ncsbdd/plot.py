"""Figures of closed-loop simulations (the paper's Figs. 3-4), with matplotlib (the `plot` extra).

`plot_report` draws, per loop of a delta-GAS simulation: each state against time (the highlighted run's continuous
trajectory, a few other runs faintly) with the spec labels its path assigns to the samples and
the guarantee band `theta + theta_s` around them; the held input; and the realized hold counts
against `[N_min, N_max]`; for a growth-bound controller (a `FeedbackReport`) the runs in the plane
of the first two state coordinates over the spec's boxes, with the highlighted run's tube boxes.
It returns a `matplotlib.figure.Figure` built on the Agg canvas (a
notebook shows it; `fig.savefig` writes it), so it needs no display and leaves pyplot's global
state alone; given a path, it also writes the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import NcsbddError, ParameterError

__all__ = ["plot_report", "plot_inputs"]


def _figure(width: float, height: float, dpi: int):
    """A figure of `width` x `height` inches on the Agg canvas, with fixed margins in inches:
    room for the tick labels, the y label and the title (a layout engine measures every text at
    each save, two fifths of the save's time)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - depends on the installation
        raise NcsbddError("plotting needs matplotlib: pip install 'ncsbdd[plot]'") from None
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.8 / width, right=1 - 0.15 / width, bottom=0.5 / height,
                        top=1 - 0.3 / height, hspace=0.25, wspace=1.0 / 6.5)
    return fig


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


def plot_report(report, path=None, *, run: int | None = None, others: int = 20, dpi: int = 120):
    """Draw a simulation report as a figure, and to an image file when `path` is given.

    Parameters
    ----------
    report : SimulationReport, SharedReport or FeedbackReport
        From `simulate` or `simulate_shared` (one column per loop); a `FeedbackReport` (a
        growth-bound controller) is drawn as trajectories in the first two state coordinates
        over the spec's boxes (`_plot_feedback`).
    path : str or Path, optional
        Also write the figure there; its suffix picks the format (e.g. PNG).
    run : int, optional
        The run drawn in full (continuous trajectory, its spec labels and hold counts); default
        the first run (for a `FeedbackReport`: the longest).
    others : int
        How many other runs to draw faintly.
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
        One column per loop: the states, the held inputs, the realized hold counts (for a
        `FeedbackReport`: one plane).
    """
    if getattr(report, "mode", None) == "feedback":  # a growth-bound controller's FeedbackReport
        fig = _plot_feedback(report, run, others, dpi)
        if path is not None:
            fig.savefig(Path(path))
        return fig
    reports = list(report.loops.values()) if hasattr(report, "loops") else [report]
    if not reports or not all(r.runs for r in reports):
        raise ParameterError("plot_report", "report", "has no runs to draw")
    rows = max(len(r.state_names) + len(r.input_names) + 1 for r in reports)
    fig = _figure(6.5 * len(reports), 1.9 * rows + 0.6, dpi)
    grid = fig.subplots(rows, len(reports), squeeze=False, sharex="col")
    for col, rep in enumerate(reports):
        used = len(rep.state_names) + len(rep.input_names) + 1
        _plot_loop(grid[:used, col], rep, run, others)
        for ax in grid[used:, col]:
            ax.set_visible(False)
    if path is not None:
        fig.savefig(Path(path))
    return fig


def _projected(label, coords, names, pair, box, theta_s):
    """`(lo, hi)` of a label in the plane of state coordinates `pair` (X's range where the label
    does not constrain a coordinate or is unbounded), and its avoid boxes alike."""
    lo, hi = np.array([box[0][i] for i in pair], float), np.array([box[1][i] for i in pair], float)

    def clip(l_lo, l_hi):
        out_lo, out_hi = lo.copy(), hi.copy()
        for d, i in enumerate(pair):
            if names[i] in coords:
                c = coords.index(names[i])
                out_lo[d], out_hi[d] = max(lo[d], l_lo[c]), min(hi[d], l_hi[c])
        return out_lo, out_hi

    if label.is_point:
        p = np.asarray(label.point, float)
        return clip(p - theta_s, p + theta_s), []
    return clip(np.asarray(label.lo, float), np.asarray(label.hi, float)), \
        [clip(np.asarray(a, float), np.asarray(b, float)) for a, b in label.avoid]


def _plot_feedback(report, highlight: int, others: int, dpi: int):
    """Runs of a growth-bound controller in the plane of the first two state coordinates (a
    one-state plant: against time), over X, the spec's boxes and the avoid boxes; the
    highlighted run's tube boxes around its samples."""
    from matplotlib.patches import Rectangle

    runs = report.runs
    if not runs:
        raise ParameterError("plot_report", "report", "has no runs to draw")
    longest = max(runs, key=lambda r: r.samples)
    run = next((r for r in runs if r.run == highlight), longest)
    shown = [r for r in runs if r is not run][:others]
    names, coords = report.state_names, list(report.spec_coords)
    fig = _figure(6.5, 5.8, dpi)
    ax = fig.subplots()
    if len(names) == 1:  # x against time
        for r in shown:
            ax.plot(np.arange(r.samples) * report.tau, r.x[:, 0], color="0.7", lw=0.6)
        ax.plot(run.trace_t, run.trace_x[:, 0], color="C0", lw=1.4, label=f"run {run.run}")
        t = np.arange(run.samples) * report.tau
        ax.errorbar(t, run.box_c[:, 0], yerr=run.box_r[:, 0], fmt="none", ecolor="C1", alpha=0.5,
                    label="tube boxes")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(names[0])
    else:
        pair = (0, 1)
        box = report.state_box
        ax.add_patch(Rectangle((box[0][0], box[0][1]), box[1][0] - box[0][0], box[1][1] - box[0][1],
                               fill=False, ls="--", lw=0.8, ec="k", label="X"))
        drawn_avoid = set()
        for label, final in zip(report.spec_labels, report.spec_final):
            (lo, hi), avoid = _projected(label, coords, names, pair, box, report.theta_s)
            unbounded = np.allclose(lo, [box[0][i] for i in pair]) and np.allclose(hi, [box[1][i] for i in pair])
            if not unbounded and np.all(hi >= lo):
                ax.add_patch(Rectangle(lo, *(hi - lo), fc="C2" if final else "C9", alpha=0.3,
                                       ec="C2" if final else "C9", label="target" if final else "spec box"))
            for a_lo, a_hi in avoid:
                key = (tuple(a_lo), tuple(a_hi))
                if key not in drawn_avoid and np.all(a_hi >= a_lo):
                    ax.add_patch(Rectangle(a_lo, *(a_hi - a_lo), fc="C3", alpha=0.6, ec="none",
                                           label=None if drawn_avoid else "avoid"))
                    drawn_avoid.add(key)
        for r in shown:
            ax.plot(r.x[:, 0], r.x[:, 1], color="0.6", lw=0.5, alpha=0.7)
        for c, rad in zip(run.box_c[1:], run.box_r[1:]):
            if np.all(np.isfinite(c)):
                ax.add_patch(Rectangle(c[:2] - rad[:2], *(2 * rad[:2]), fill=False, ec="C1", lw=0.5, alpha=0.6))
        ax.plot([], [], color="C1", lw=0.5, label="tube boxes (run)")
        ax.plot(run.trace_x[:, 0], run.trace_x[:, 1], color="C0", lw=1.3, label=f"run {run.run}")
        ax.plot(run.x[:, 0], run.x[:, 1], "o", color="C0", ms=2)
        ax.plot([r.x0[0] for r in [run] + shown], [r.x0[1] for r in [run] + shown], "k^", ms=3, label="x0")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=6, loc="best")
    s = report.summary()
    net = "ideal network" if report.ideal else f"N = {report.n_min}..{report.n_max}"
    reached = f", reached {s['reached']}" if s["reached"] is not None else ""
    ax.set_title(f"{report.name}: {s['runs']} runs, {net}; {s['violations']} violations{reached}, "
                 f"{s['soundness_failures']} samples outside their boxes", fontsize=8)
    return fig


def plot_inputs(tab, choice=None, path=None, *, dims=(0, 1), fixed: dict | None = None, dpi: int = 120):
    """A 2-D slice of the winning domain, each state coloured by its chosen input.

    Parameters
    ----------
    tab : ncsbdd.controller.export.Table
        The controller's export table (`export.table(ctrl)`).
    choice : ndarray (rows,), optional
        The input of each row (`export.choose(tab, rule)`); default the smallest enabled one.
    path : str or Path, optional
        Save the figure there (PNG).
    dims : pair of int
        The two state dimensions on the axes.
    fixed : dict, optional
        Values (grid integers from 0, by coordinate name of `tab.names`) of the other
        coordinates; default, each the value most rows have.

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = list(tab.names)
    axes_names = [f"x{d}" for d in dims]
    if len(set(dims)) != 2 or any(a not in names for a in axes_names):
        raise ParameterError("plot_inputs", "dims", f"expected two state dimensions of {names}, got {dims}")
    cols = [names.index(a) for a in axes_names]
    choice = np.argmax(tab.enabled, axis=1) if choice is None else np.asarray(choice)
    keep = np.ones(tab.rows, dtype=bool)
    fixed = dict(fixed or {})
    for j, name in enumerate(names):
        if j in cols:
            continue
        if name not in fixed:
            vals, counts = np.unique(tab.x[keep, j], return_counts=True)
            fixed[name] = int(vals[np.argmax(counts)]) if vals.size else 0
        keep &= tab.x[:, j] == int(fixed[name])
    if not keep.any():
        raise ParameterError("plot_inputs", "fixed", f"no winning state in the slice {fixed}")
    gx, gu = tab.grid_x, tab.grid_u
    k = tab.x[keep][:, cols] + gx.k_lo[list(dims)]
    pts = k * gx.mu[list(dims)]
    used, colour = np.unique(choice[keep], return_inverse=True)
    fig = _figure(6.5, 5.0, dpi)  # imports matplotlib, or says how to install it
    from matplotlib import colormaps

    ax = fig.add_subplot(1, 1, 1)
    cmap = colormaps["tab20" if used.size <= 20 else "viridis"]
    w, h = gx.mu[dims[0]], gx.mu[dims[1]]
    for c, u in enumerate(used):
        sel = colour == c
        value = gu.points(gu.unflat(np.array([u])))[0]
        ax.scatter(pts[sel, 0], pts[sel, 1], s=max(4.0, 900.0 / max(gx.shape[dims[0]], gx.shape[dims[1]])),
                   marker="s", color=cmap(c / max(used.size - 1, 1)), label=", ".join(f"{v:g}" for v in value))
    ax.set_xlim(gx.box.lo[dims[0]] - w, gx.box.hi[dims[0]] + w)
    ax.set_ylim(gx.box.lo[dims[1]] - h, gx.box.hi[dims[1]] + h)
    ax.set_xlabel(axes_names[0])
    ax.set_ylabel(axes_names[1])
    rest = ", ".join(f"{n}={v}" for n, v in fixed.items())
    ax.set_title(f"chosen input over {int(keep.sum())} winning states" + (f" ({rest})" if rest else ""), fontsize=9)
    if used.size <= 20:
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="input", title_fontsize=7)
        fig.subplots_adjust(right=0.78)
    if path is not None:
        fig.savefig(path)
    return fig
