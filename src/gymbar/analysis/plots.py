"""Figures the book draws, one function each, so a reader can find what is behind every plot.

All take a :class:`matplotlib.axes.Axes` and a frame with the contract's marker columns
(``bar_x`` ... ``ankle_y``, metres) and a ``t`` column (s).
"""
from __future__ import annotations

import numpy as np

CHAIN = ("bar", "shoulder", "hip", "ankle")


def _chain(frame, i):
    xs = [frame[f"{m}_x"].iloc[i] for m in CHAIN]
    ys = [frame[f"{m}_y"].iloc[i] for m in CHAIN]
    return np.array(xs), np.array(ys)


def stick_figures(ax, frame, n: int = 12, cmap: str = "viridis", label_times: bool = True,
                  color=None, lw: float = 2.0, alpha: float = 1.0):
    """Chronophotograph of the swing: ``n`` stick figures (bar centre - shoulder - hip - ankle)
    evenly spaced in time, drawn in place and coloured by time."""
    import matplotlib.pyplot as plt

    idx = np.linspace(0, len(frame) - 1, n).round().astype(int)
    colors = plt.get_cmap(cmap)(np.linspace(0.0, 0.9, n)) if color is None else [color] * n
    for c, i in zip(colors, idx):
        x, y = _chain(frame, i)
        ax.plot(x, y, "-", color=c, lw=lw, alpha=alpha, solid_capstyle="round")
        ax.plot(x[1:], y[1:], "o", color=c, ms=3, alpha=alpha)
    ax.plot(0.0, 0.0, "o", ms=9, mfc="white", mec="k", zorder=5)  # the unloaded bar centre
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if label_times and color is None:
        sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(frame["t"].iloc[0], frame["t"].iloc[-1]))
        ax.figure.colorbar(sm, ax=ax, label="t (s)", shrink=0.8)
    return ax


def stick_strip(ax, frame, n: int = 10, spacing: float = 2.2, color="k", others=()):
    """Stick figures side by side (a strip for print), each shifted by ``spacing`` m; ``others`` are
    further frames (e.g. a simulation) drawn in the same slots as ``(frame, color)`` pairs."""
    idx = np.linspace(0, len(frame) - 1, n).round().astype(int)
    for slot, i in enumerate(idx):
        for fr, col, ls in [(frame, color, "-")] + [(o, c, "--") for o, c in others]:
            x, y = _chain(fr, i)
            ax.plot(x + slot * spacing, y, ls, color=col, lw=1.8)
        ax.plot(slot * spacing, 0.0, "o", ms=5, mfc="white", mec="k")
        ax.text(slot * spacing, 1.9, f"{frame['t'].iloc[i]:.2f} s", ha="center", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), each figure shifted by %.1f m" % spacing)
    ax.set_ylabel("y (m)")
    return ax


def bar_force(ax, frame, weight: float, column: str = "contact_force", **kw):
    """The hand-bar contact force in body weights against time."""
    ax.plot(frame["t"], frame[column] / weight, **kw)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("bar force (body weights)")
    ax.grid(alpha=0.3)
    return ax


def stick_animation(panels, n_frames: int = 30, interval: int = 80, size=(9.0, 4.2), dpi: int = 60):
    """An animation of stick figures, one panel per ``(frame, title, color)`` in ``panels`` (all the
    same length and times), each with the ankle's path so far.  Returns a matplotlib
    ``FuncAnimation``; ``IPython.display.HTML(anim.to_jshtml())`` plays it in the rendered book
    (the frames are embedded: no network, no video codec)."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    fig, axes = plt.subplots(1, len(panels), figsize=size, dpi=dpi, sharex=True, sharey=True)
    axes = np.atleast_1d(axes)
    allx = np.concatenate([p[0][[f"{m}_x" for m in CHAIN]].to_numpy().ravel() for p in panels])
    ally = np.concatenate([p[0][[f"{m}_y" for m in CHAIN]].to_numpy().ravel() for p in panels])
    idx = np.linspace(0, len(panels[0][0]) - 1, n_frames).round().astype(int)
    lines, paths, stamps = [], [], []
    for ax, (frame, title, color) in zip(axes, panels):
        ax.plot(0.0, 0.0, "o", ms=8, mfc="white", mec="k", zorder=5)
        (line,) = ax.plot([], [], "-o", color=color, lw=2.5, ms=4)
        (path,) = ax.plot([], [], "-", color=color, lw=0.8, alpha=0.5)
        lines.append(line)
        paths.append(path)
        stamps.append(ax.text(0.02, 0.95, "", transform=ax.transAxes, fontsize=9, va="top"))
        ax.set(xlim=(allx.min() - 0.1, allx.max() + 0.1), ylim=(ally.min() - 0.1, ally.max() + 0.1),
               xlabel="x (m)", title=title, aspect="equal")
    axes[0].set_ylabel("y (m)")
    fig.tight_layout()

    def draw(k):
        i = idx[k]
        for (frame, _, _), line, path, stamp in zip(panels, lines, paths, stamps):
            x, y = _chain(frame, i)
            line.set_data(x, y)
            path.set_data(frame["ankle_x"].iloc[: i + 1], frame["ankle_y"].iloc[: i + 1])
            stamp.set_text(f"t = {frame['t'].iloc[i]:.2f} s")
        return lines + paths + stamps

    anim = FuncAnimation(fig, draw, frames=len(idx), interval=interval, blit=False)
    plt.close(fig)
    return anim


def residual_traces(axes, residuals: dict, columns, scale: float = 1e3, unit: str = "mm", noise=None):
    """Residual traces (measured minus simulated) of ``columns``, one axis each, every trial of
    ``residuals`` (trial -> frame with ``t``) overlaid; ``noise`` draws the +-noise band."""
    for ax, col in zip(np.atleast_1d(axes), columns):
        for k, (name, fr) in enumerate(residuals.items()):
            ax.plot(fr["t"], scale * fr[col], lw=0.7, color=f"C{k}", label=name)
        if noise is not None:
            ax.axhspan(-scale * noise, scale * noise, color="0.85", zorder=0)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set(xlabel="t from the first frame (s)", ylabel=f"{col} residual ({unit})")
        ax.grid(alpha=0.3)
    return axes


def noise_spectrum(ax, trials, model, pair=(4, 6), label: str = "hip-ankle distance"):
    """The periodograms of a rigid distance (every trial, grey; their mean, black) with the fitted
    noise model's spectrum (:class:`gymbar.analysis.noise.NoiseModel`), per coordinate, mm^2/Hz."""
    from gymbar.analysis.noise import distance_spectra

    spectra = distance_spectra(trials, pair)
    for f, p, _ in spectra:
        ax.semilogy(f, 1e6 * p, color="0.75", lw=0.6)
    n = min(len(f) for f, _, _ in spectra)
    f0 = spectra[0][0][:n]
    ax.semilogy(f0, 1e6 * np.mean([p[:n] for _, p, _ in spectra], axis=0), color="k", lw=1.2,
                label=f"{label}: mean periodogram")
    ax.semilogy(f0, 1e6 * model.psd(f0), color="C3", lw=2, label="fitted noise model")
    ax.set(xlabel="frequency (Hz)", ylabel="PSD per coordinate (mm$^2$/Hz)")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    return ax


def animation_html(anim, name: str = "swing", **kw) -> str:
    """``anim.to_jshtml(**kw)`` with matplotlib's random element id replaced by ``name``, so that a
    notebook re-run gives the same bytes (matplotlib draws a fresh ``uuid4`` for every call)."""
    import re

    html = anim.to_jshtml(**kw)
    m = re.search(r"_anim_img([0-9a-f]{32})", html)
    return html.replace(m.group(1), name) if m else html
