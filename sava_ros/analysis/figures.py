"""Figures of the paper (Figs. 5-10, 12-15) from results: each function takes results, returns a figure.

No function here runs a simulation or opens a file; matplotlib is imported inside (Agg backend, no
pyplot state), so importing this module costs nothing and works headless.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from sava_ros.analysis.metrics import FloatArray, Transfer
from sava_ros.control.base import Case
from sava_ros.sim.result import SimResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Line style of each case, shared by every figure so the cases read the same everywhere.
CASE_STYLE: dict[Case, dict[str, object]] = {
    Case.PASSIVE: {"color": "black", "linestyle": "-", "label": "1 passive susp. / passive seat"},
    Case.SEAT: {"color": "tab:blue", "linestyle": "--", "label": "2 passive susp. / SAVA seat"},
    Case.SUSPENSION: {"color": "tab:orange", "linestyle": "-.", "label": "3 SAVA susp. / passive seat"},
    Case.BOTH: {"color": "tab:green", "linestyle": ":", "label": "4 SAVA susp. / SAVA seat"},
}
FIGSIZE = (7.0, 4.2)


def _axes(title: str) -> tuple[Figure, Axes]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE)
    # Fixed margins: an automatic layout engine costs more than drawing these plots.
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.12, top=0.92)
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    return fig, ax


def time_response_figure(
    runs: Mapping[Case, SimResult], column: str, *, title: str, ylabel: str, window: tuple[float, float] | None = None
) -> Figure:
    """Time response of ``column`` for every case (Figs. 5, 6, 12, 13); ``ylabel`` includes the unit."""
    fig, ax = _axes(title)
    for case, r in runs.items():
        t = r.t
        mask = np.ones(t.shape, dtype=bool) if window is None else (t >= window[0]) & (t <= window[1])
        ax.plot(t[mask], r[column][mask], linewidth=1.0, **CASE_STYLE[case])  # type: ignore[arg-type]
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    return fig


def transmissibility_figure(
    transfers: Mapping[Case, Transfer], *, title: str, ylabel: str, band: tuple[float, float]
) -> Figure:
    """|H(f)| from road velocity for every case on log-log axes, the analysis band shaded
    (Figs. 8-10, 14, 15)."""
    fig, ax = _axes(title)
    lo, hi = band
    for case, tr in transfers.items():
        keep = (tr.f >= lo / 2) & (tr.f <= 1.5 * hi)
        ax.loglog(tr.f[keep], tr.magnitude[keep], linewidth=1.0, **CASE_STYLE[case])
    ax.axvspan(lo, hi, color="grey", alpha=0.08, label=f"analysis band {lo:g}-{hi:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    return fig


def road_spectrum_figure(f: FloatArray, psd: FloatArray, *, title: str, band: tuple[float, float]) -> Figure:
    """Spectrum of the white-noise road velocity (Fig. 7): flat inside the road's band (shown to 5x the
    analysis band's upper edge, where the road's roll-off is already many decades down)."""
    fig, ax = _axes(title)
    keep = (f > 0) & (f <= 5 * band[1])
    ax.loglog(f[keep], psd[keep], color="black", linewidth=1.0, label="road velocity (Welch PSD)")
    ax.axvspan(band[0], band[1], color="grey", alpha=0.08, label=f"analysis band {band[0]:g}-{band[1]:g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("velocity PSD [(m/s)^2/Hz]")
    ax.legend(fontsize=8)
    return fig
