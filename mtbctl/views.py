"""Engineering views: Campbell diagrams and frequency responses of designed controllers.

- :func:`campbell_data` / :func:`plot_campbell`: frequency and damping ratio of every
  labelled oscillatory mode against speed, one line style per design (the Campbell view
  of rotating machinery, here over the vehicle speed; friction follows μ(v) of the
  model's characteristic at every speed).
- :func:`loop_frequency_data` / :func:`plot_loop`: Bode, Nyquist and sensitivity of the
  loop of a designed controller (state feedback or LQG) broken at a plant input, from
  python-control.

Both take an optional ``progress(done, total, label)`` callback (plant/progress.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from plant.params import BrakeParams
from plant.progress import ProgressFn, report, scaled

__all__ = ["campbell_data", "loop_frequency_data", "plot_campbell", "plot_loop"]


def _lever_modes(model, p: BrakeParams) -> list[dict]:
    from plant.stability import analyse

    ev = analyse(model, p).as_dict()["eigenvalues"]
    return [e for e in ev if e["im"] > 0 and e["label"] != "real"]


def campbell_data(model_name: str, params: BrakeParams, speeds_kmh: ArrayLike,
                  designs: Sequence[str] = ("original",),
                  progress: ProgressFn | None = None) -> dict:
    """Labelled modes over speed, per design.

    Parameters
    ----------
    model_name : str
        ``single``, ``double-*``, ``four-magnet-lever*`` or ``four-magnet``.
    params : BrakeParams
        Base parameters; ``v`` is replaced per speed, and with the linear friction law
        μ̃_G and k_μ follow the fit (2.3) at ``mu_level`` (otherwise the speed would not
        change the linearisation).
    speeds_kmh : sequence of float
        Speeds (km/h); computed from the highest down (continuation on the frame).
    designs : sequence of str
        Design variants (original, d1, d2, d3, parallel, ...).

    Returns
    -------
    dict
        ``speeds_kmh`` (ascending) and per design a dict label -> ``freq_hz``,
        ``damping_ratio``, ``re`` (lists over the speeds, NaN where the mode is absent).
    """
    from controllers.scheduling import params_at_speed
    from plant.units import kmh_to_ms

    v_sorted = sorted((float(v) for v in np.ravel(speeds_kmh)), reverse=True)
    total = len(v_sorted) * len(designs)
    out: dict = {"model": model_name, "speeds_kmh": v_sorted[::-1], "designs": {}}
    done = 0
    for design in designs:
        per_speed: list[dict[str, dict]] = []
        if model_name == "four-magnet":
            from plant.frame.model import frame_model
            from plant.frame.sweeps import speed_sweep

            m = frame_model(design, params)

            rows = speed_sweep(m, params, [kmh_to_ms(v) for v in v_sorted],
                               progress=scaled(progress, done, len(v_sorted), total, design))
            for r in rows:
                per_speed.append({md.label: {"freq_hz": md.freq_hz, "re": md.re,
                                             "damping_ratio": -md.re / abs(complex(md.re,
                                                                                   md.im))}
                                  for md in r["modes"]
                                  if md.im > 0 and md.label not in ("real", "other")})
        else:
            from plant.models import get_model

            for k, v in enumerate(v_sorted):
                p = params_at_speed(params, kmh_to_ms(v))
                m = get_model(model_name, p, design=design)
                modes: dict[str, dict] = {}
                for e in _lever_modes(m, p):
                    lab = e["label"]
                    n = 2
                    while lab in modes:  # two pairs of one pattern: number them
                        lab = f"{e['label']}-{n}"
                        n += 1
                    modes[lab] = {"freq_hz": e["freq_hz"], "re": e["re"],
                                  "damping_ratio": e["damping_ratio"]}
                per_speed.append(modes)
                report(progress, done + k + 1, total, f"{design}: {v:g} km/h")
        done += len(v_sorted)
        labels = sorted({lab for s in per_speed for lab in s})
        table = {}
        for lab in labels:
            vals = {q: [s[lab][q] if lab in s else float("nan") for s in per_speed][::-1]
                    for q in ("freq_hz", "damping_ratio", "re")}
            table[lab] = vals
        out["designs"][design] = table
    return out


def plot_campbell(data: dict, path: str | Path) -> Path:
    """Frequency (top) and damping ratio (bottom) of every labelled mode over speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plant.atomic_io import atomic_savefig

    v = np.asarray(data["speeds_kmh"])
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    styles = ["-", "--", ":", "-."]
    labels = sorted({lab for t in data["designs"].values() for lab in t})
    colors = {lab: plt.cm.tab10(i % 10) for i, lab in enumerate(labels)}
    for k, (design, table) in enumerate(data["designs"].items()):
        st = styles[k % len(styles)]
        for lab, q in table.items():
            name = f"{lab} ({design})" if len(data["designs"]) > 1 else lab
            a1.plot(v, q["freq_hz"], st, color=colors[lab], label=name)
            a2.plot(v, 100 * np.asarray(q["damping_ratio"]), st, color=colors[lab])
    a2.axhline(0, color="k", lw=0.8)
    a2.fill_between(v, a2.get_ylim()[0] if a2.get_ylim()[0] < 0 else -1, 0,
                    color="tab:red", alpha=0.08, label="unstable (ζ < 0)")
    a1.set_ylabel("damped frequency (Hz)")
    a2.set_ylabel("damping ratio ζ (%)")
    a2.set_xlabel("v (km/h)")
    a1.set_title(f"Campbell diagram, {data['model']}: labelled modes against speed "
                 f"({', '.join(data['designs'])}; line style = design)", fontsize=10)
    a1.legend(fontsize=7, ncol=3)
    a2.legend(fontsize=7, loc="lower right")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    out = atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def _loop_system(ctrl, lp, input_index: int = 0):
    """The loop broken at controlled input ``input_index`` as a python-control system
    (loop output = the controller's feedback term, negative-feedback convention)."""
    import control

    d = ctrl.design_info
    Ts = ctrl.sample_time
    if d["type"] == "lqg":
        kd = ctrl.kalman
        K = np.atleast_2d(ctrl.K)
        ctl = list(ctrl.controlled)
        F, H, L = kd.F, kd.H, kd.L
        Bd = kd.B[:, ctl]
        n = F.shape[0]
        others = [j for j in range(Bd.shape[1]) if j != input_index]
        top = np.hstack([F, -Bd[:, others] @ K[others, :] if others else np.zeros((n, n))])
        bot = np.hstack([L @ H, F - Bd @ K - L @ H])
        A = np.vstack([top, bot])
        B = np.vstack([Bd[:, [input_index]], np.zeros((n, 1))])
        C = np.hstack([np.zeros((1, n)), K[[input_index], :]])
        return control.ss(A, B, C, 0, dt=Ts)
    from controllers.lqr import discretize

    A = np.asarray(lp.sys.A)
    B = np.asarray(lp.sys.B)[:, list(ctrl.controlled)]
    if Ts:
        A, B = discretize(A, B, Ts)
    K = np.atleast_2d(ctrl.K)
    others = [j for j in range(B.shape[1]) if j != input_index]
    Ak = A - B[:, others] @ K[others, :] if others else A
    return control.ss(Ak, B[:, [input_index]], K[[input_index], :], 0, dt=Ts or 0)


def loop_frequency_data(ctrl, lp, f_hz: np.ndarray | None = None) -> dict:
    """Loop L(jω), sensitivity S = 1/(1 + L) and T = L/(1 + L) at every controlled input.

    Returns per input ``f_hz``, ``L_mag_db``, ``L_phase_deg``, ``S_mag_db``,
    ``T_mag_db``, ``L_re``, ``L_im`` and ``Ms`` (peak |S|).
    """
    import control

    Ts = ctrl.sample_time
    f_max = 0.45 / Ts if Ts else 1e3
    f = np.logspace(-1, np.log10(f_max), 3000) if f_hz is None else np.asarray(f_hz)
    out = {}
    names = [lp.input_names[i] for i in ctrl.controlled]
    for k, name in enumerate(names):
        sys = _loop_system(ctrl, lp, k)
        resp = control.frequency_response(sys, 2 * np.pi * f)
        Lc = np.asarray(resp.complex).ravel()
        S = 1.0 / (1.0 + Lc)
        T = Lc * S
        out[name] = {"f_hz": f.tolist(), "L_mag_db": (20 * np.log10(np.abs(Lc))).tolist(),
                     "L_phase_deg": np.degrees(np.unwrap(np.angle(Lc))).tolist(),
                     "S_mag_db": (20 * np.log10(np.abs(S))).tolist(),
                     "T_mag_db": (20 * np.log10(np.abs(T))).tolist(),
                     "L_re": Lc.real.tolist(), "L_im": Lc.imag.tolist(),
                     "Ms": float(np.max(np.abs(S)))}
    return out


def plot_loop(data: dict, path: str | Path, title: str) -> Path:
    """Bode of L, Nyquist of L and |S|, |T| per controlled input."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plant.atomic_io import atomic_savefig

    n = len(data)
    fig, axes = plt.subplots(n, 3, figsize=(14, 3.8 * n), squeeze=False)
    for row, (name, d) in zip(axes, data.items()):
        f = np.asarray(d["f_hz"])
        ax = row[0]
        ax.semilogx(f, d["L_mag_db"], color="tab:blue", label="|L| (dB)")
        ax.set_ylabel("|L| (dB)", color="tab:blue")
        ax.axhline(0, color="0.5", lw=0.8)
        axp = ax.twinx()
        axp.semilogx(f, d["L_phase_deg"], color="tab:orange", lw=0.8)
        axp.set_ylabel("phase of L (deg)", color="tab:orange")
        ax.set_xlabel("f (Hz)")
        ax.set_title(f"Bode of the loop at {name}", fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax = row[1]
        re, im = np.asarray(d["L_re"]), np.asarray(d["L_im"])
        ax.plot(re, im, color="tab:blue", label="L(jω), ω > 0")
        ax.plot(re, -im, color="tab:blue", ls=":", lw=0.8, label="ω < 0")
        ax.plot([-1], [0], "r+", ms=12, mew=2, label="−1")
        ax.add_patch(plt.Circle((-1, 0), 1 / d["Ms"], fill=False, ls="--", color="tab:red",
                                label=f"1/Ms = {1 / d['Ms']:.2f}"))
        lim = max(2.5, 1.2 / d["Ms"] + 1)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("Re L (-)")
        ax.set_ylabel("Im L (-)")
        ax.set_title(f"Nyquist at {name} (zoomed on −1)", fontsize=10)
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(alpha=0.3)
        ax = row[2]
        ax.semilogx(f, d["S_mag_db"], label="|S| = |1/(1+L)|")
        ax.semilogx(f, d["T_mag_db"], label="|T| = |L/(1+L)|")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel("f (Hz)")
        ax.set_ylabel("magnitude (dB)")
        ax.set_title(f"sensitivity at {name}: Ms = {d['Ms']:.2f} "
                     f"({20 * np.log10(d['Ms']):.1f} dB)", fontsize=10)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(title)
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
