"""Measured time series of a braking run, and their comparison with a simulation.

A measurement is a CSV file with a time column ``t`` (s) and any of ``F_B`` (brake force,
N), ``acc`` (lateral acceleration, m/s²), ``i`` (coil current, A), plus optionally the
vehicle speed ``v_kmh`` (km/h). :func:`load_measured` checks and resamples it to a
uniform time step. :func:`compare_windows` evaluates a measured and a simulated signal on
the same speed windows with the one windowing of the plant (plant.scenarios.speed_windows:
RMS of the oscillating part, Hann periodogram, peak frequency), so the table compares like
with like; :func:`plot_comparison` overlays both.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.errors import ParameterError
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = ["SIGNALS", "Measured", "compare_windows", "load_measured", "plot_comparison"]

SIGNALS: dict[str, str] = {"F_B": "N", "acc": "m/s^2", "i": "A"}
"""Measurable signals and their units (column names of the CSV)."""


@dataclass
class Measured:
    """A measured run on a uniform time grid.

    Attributes
    ----------
    t : numpy.ndarray
        Time (s), uniform step.
    signals : dict of str to numpy.ndarray
        Columns of :data:`SIGNALS` present in the file.
    v_kmh : numpy.ndarray or None
        Vehicle speed (km/h) if the file has it.
    source : str
        File name.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    v_kmh: np.ndarray | None = None
    source: str = ""

    @property
    def dt(self) -> float:
        """Sample time (s)."""
        return float(self.t[1] - self.t[0])


def load_measured(path: str | Path, max_points: int = 2_000_000) -> Measured:
    """Read a measured run (see module docstring).

    Raises
    ------
    ParameterError
        If the file cannot be read, has no ``t`` column or no known signal, the time is
        not strictly increasing, or a value is not a finite number (the message names
        the row and column).
    """
    p = Path(path)
    try:
        text = p.read_text("utf-8")
    except OSError as exc:
        raise ParameterError(f"measured file {str(p)!r} cannot be read: {exc}") from None
    rows = [r for r in csv.reader(io.StringIO(text)) if r and not r[0].startswith("#")]
    if len(rows) < 3:
        raise ParameterError(f"measured file {p.name!r}: needs a header and >= 2 rows")
    head = [h.strip() for h in rows[0]]
    if "t" not in head:
        raise ParameterError(f"measured file {p.name!r}: no time column 't' in {head}")
    known = [h for h in head if h in SIGNALS]
    if not known:
        raise ParameterError(f"measured file {p.name!r}: none of the signal columns "
                             f"{', '.join(SIGNALS)} in {head}")
    if len(rows) - 1 > max_points:
        raise ParameterError(f"measured file {p.name!r}: {len(rows) - 1} rows, more than "
                             f"{max_points}")
    cols = {h: i for i, h in enumerate(head)}
    data: dict[str, np.ndarray] = {}
    for name in ["t", *known, *(["v_kmh"] if "v_kmh" in cols else [])]:
        vals = np.empty(len(rows) - 1)
        for k, r in enumerate(rows[1:]):
            try:
                vals[k] = float(r[cols[name]])
            except (ValueError, IndexError):
                raise ParameterError(f"measured file {p.name!r}, row {k + 2}, column "
                                     f"{name!r}: not a number") from None
        if not np.all(np.isfinite(vals)):
            raise ParameterError(f"measured file {p.name!r}, column {name!r}: non-finite "
                                 "values")
        data[name] = vals
    t = data.pop("t")
    if np.any(np.diff(t) <= 0):
        raise ParameterError(f"measured file {p.name!r}: time must increase strictly")
    dt = float(np.median(np.diff(t)))
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    res = {k: np.interp(grid, t, v) for k, v in data.items()}
    v = res.pop("v_kmh", None)
    return Measured(grid, res, v, p.name)


@dataclass(frozen=True)
class _SpeedRun:
    """A measured run as :func:`plant.scenarios.speed_windows` reads it: time (s) and the
    speed samples (m/s); the signal itself is passed as an array."""

    t: np.ndarray
    params: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        raise KeyError(f"a measured run has no output {name!r}; pass the signal as an array")


def _windows(t: np.ndarray, v_kmh: np.ndarray, x: np.ndarray, width_kmh: float,
             t_start: float | None, t_end: float | None) -> dict:
    from plant.scenarios import speed_windows

    run = _SpeedRun(np.asarray(t), {"v": kmh_to_ms(np.asarray(v_kmh))})
    return speed_windows(run, np.asarray(x, dtype=float), width_kmh, t_start, t_end)


def compare_windows(meas: Measured, sim, signal: str, *, width_kmh: float = 5.0,
                    t_start: float | None = None, t_end: float | None = None) -> dict:
    """RMS and PSD peak per speed window, measured against simulated.

    Parameters
    ----------
    meas : Measured
        The measurement; without a speed column it is taken to follow the simulation's
        speed profile in time.
    sim : SimResult
        A simulated run with a scheduled speed ``v``.
    signal : str
        ``F_B``, ``acc`` (compared with the simulation's first ``acc_y*`` output) or
        ``i``.
    width_kmh : float
        Window width (km/h).
    t_start, t_end : float, optional
        Evaluation time range (brake active).

    Returns
    -------
    dict
        ``rows``: per window present in both, ``v_kmh``, ``rms_meas``, ``rms_sim``,
        ``peak_hz_meas``, ``peak_hz_sim``; plus ``signal``, ``unit`` and the two window
        sets (``measured``, ``simulated``).
    """
    if signal not in meas.signals:
        raise ParameterError(f"signal {signal!r} is not in the measured file "
                             f"({', '.join(meas.signals)})")
    sim_name = signal
    if signal == "acc":
        acc = [c for c in sim.columns if c.startswith("acc_y")]
        if not acc:
            raise ParameterError("the simulated model has no acceleration output acc_y*; "
                                 "use F_B or i")
        sim_name = acc[0]
    if sim_name not in sim.columns:
        raise ParameterError(f"the simulated model has no output {sim_name!r}")
    v_sim = ms_to_kmh(np.asarray(sim.params["v"]))
    v_meas = meas.v_kmh if meas.v_kmh is not None else np.interp(meas.t, sim.t, v_sim)
    wm = _windows(meas.t, v_meas, meas.signals[signal], width_kmh, t_start, t_end)
    ws = _windows(sim.t, v_sim, sim[sim_name], width_kmh, t_start, t_end)
    rows = []
    for k, vc in enumerate(wm["v_kmh"]):
        j = np.flatnonzero(np.isclose(ws["v_kmh"], vc))
        if j.size:
            jj = int(j[0])
            rows.append({"v_kmh": float(vc), "rms_meas": float(wm["rms"][k]),
                         "rms_sim": float(ws["rms"][jj]),
                         "peak_hz_meas": float(wm["peak_frequency_hz"][k]),
                         "peak_hz_sim": float(ws["peak_frequency_hz"][jj])})
    return {"signal": signal, "simulated_signal": sim_name, "unit": SIGNALS[signal],
            "width_kmh": width_kmh, "rows": rows, "measured": wm, "simulated": ws,
            "v_meas_kmh": v_meas}


def plot_comparison(meas: Measured, sim, cmp: dict, path: str | Path) -> Path:
    """Overlay of the time histories, RMS and PSD peak per speed window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plant.atomic_io import atomic_savefig

    sig, unit = cmp["signal"], cmp["unit"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 9))
    ax = axes[0]
    ax.plot(meas.t, meas.signals[sig], lw=0.5, label=f"measured ({meas.source})")
    ax.plot(sim.t, sim[cmp["simulated_signal"]], lw=0.5, alpha=0.8,
            label=f"simulated ({sim.model_name})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"{sig} ({unit})")
    ax.set_title(f"{sig}: measured and simulated", fontsize=10)
    ax.legend(fontsize=7)
    rows = cmp["rows"]
    v = [r["v_kmh"] for r in rows]
    ax = axes[1]
    ax.semilogy(v, [max(r["rms_meas"], 1e-12) for r in rows], "o-", label="measured")
    ax.semilogy(v, [max(r["rms_sim"], 1e-12) for r in rows], "s--", label="simulated")
    ax.set_ylabel(f"RMS of the {sig} vibration ({unit})")
    ax.set_title(f"vibration level per {cmp['width_kmh']:g} km/h window", fontsize=10)
    ax = axes[2]
    ax.plot(v, [r["peak_hz_meas"] for r in rows], "o-", label="measured")
    ax.plot(v, [r["peak_hz_sim"] for r in rows], "s--", label="simulated")
    ax.set_ylabel("PSD peak frequency (Hz)")
    ax.set_title("dominant frequency per window", fontsize=10)
    for ax in axes[1:]:
        ax.set_xlabel("v (km/h)")
        ax.invert_xaxis()
        ax.legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
