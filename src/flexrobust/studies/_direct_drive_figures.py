"""Figures of the direct-drive study (001 Figs. 3-6, 8-10, 12-13), from the study's results.

Private helper of :mod:`flexrobust.studies.direct_drive_mu`; matplotlib ``Figure`` objects
without pyplot (no global state), written by :func:`flexrobust.report.files.write_figures`.
"""

from __future__ import annotations

import numpy as np

from ..lti.freqresp import frd_to_array, freqresp

__all__ = ["study_figures"]

_HZ = 1.0 / (2.0 * np.pi)


def _figure(rows: int, cols: int, title: str, size=(10.0, 7.0)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).reshape(rows, cols)
    fig.suptitle(title)
    for ax in axes.ravel():
        ax.grid(True, which="both", alpha=0.3)
    return fig, axes


def _masked(values, mask):
    return np.where(mask, values, np.nan)


def _frf(design, estimates):
    j = design.joint + 1
    fig, axes = _figure(2, 1, f"Joint {j}: measured FRFs G^k (thin, faint where unreliable), "
                              "nominal G0 (bold), parametric P0 (dashed) (001 Figs. 3-4)")
    ax_m, ax_p = axes[:, 0]
    w = np.asarray(estimates[0].omega)
    f = w * _HZ
    for e in estimates:
        G = e.response[:, 0, 0]
        for ax, y in ((ax_m, np.abs(G)), (ax_p, np.degrees(np.unwrap(np.angle(G))))):
            ax.plot(f, y, color="0.75", lw=0.5)
            ax.plot(f, _masked(y, e.reliable), color="C0", lw=0.6, alpha=0.6)
    G0 = frd_to_array(design.nominal.frd)[:, 0, 0]
    P0 = freqresp(design.P0, w)[:, 0, 0]
    for G, style in ((G0, dict(color="k", lw=2.0)), (P0, dict(color="C3", ls="--", lw=1.2))):
        ax_m.plot(f, np.abs(G), **style)
        ax_p.plot(f, np.degrees(np.unwrap(np.angle(G))), **style)
    ax_m.set(xscale="log", yscale="log", ylabel="|G| (rad / (rad/s^2))")
    ax_p.set(xscale="log", xlabel="frequency (Hz)", ylabel="phase (deg)")
    return fig


def _uncertainty(designs):
    fig, axes = _figure(len(designs), 1, "Relative differences |G_k/P0 - 1| (thin), envelope "
                                         "|Delta| (bold), |W_delta| (dashed) (001 Fig. 5)")
    for ax, d in zip(axes[:, 0], designs):
        w = d.omega                      # the cover lives on the warped axis d.cover.omega
        rel = d.cover.reliable
        for r in d.cover.residuals:
            ax.plot(w * _HZ, np.abs(r[:, 0, 0]), color="0.7", lw=0.5)
        env = np.abs(frd_to_array(d.cover.residual)[:, 0, 0])
        ax.plot(w * _HZ, _masked(env, rel), color="k", lw=1.8)
        ax.plot(w * _HZ, np.abs(freqresp(d.W_delta, w)[:, 0, 0]), "C3--")
        ax.set(xscale="log", yscale="log", ylabel=f"joint {d.joint + 1}")
    axes[-1, 0].set_xlabel("frequency (Hz)")
    return fig


def _weights(designs):
    fig, axes = _figure(1, 2, "Performance weights (001 Fig. 6)", size=(10.0, 4.0))
    for d in designs:
        w = np.logspace(-1, np.log10(0.999 * np.pi / d.W_S.dt), 500)
        axes[0, 0].plot(w * _HZ, 1 / np.abs(freqresp(d.W_S, w)[:, 0, 0]),
                        label=f"1/|W_S|, joint {d.joint + 1}")
        axes[0, 1].plot(w * _HZ, 1 / np.abs(freqresp(d.W_U, w)[:, 0, 0]),
                        label=f"1/|W_U|, joint {d.joint + 1}")
    for ax in axes[0]:
        ax.set(xscale="log", yscale="log", xlabel="frequency (Hz)")
        ax.legend(fontsize="small")
    return fig


def _mu(designs):
    fig, axes = _figure(1, 1, "Upper bound of the structured singular value of H_i "
                              "(001 Fig. 8)", size=(8.0, 4.0))
    ax = axes[0, 0]
    for d in designs:
        mu = d.synthesis.mu
        ax.plot(np.asarray(mu.omega) * _HZ, mu.upper,
                label=f"joint {d.joint + 1}: peak {d.mu_peak:.3f}")
    ax.axhline(1.0, color="k", ls=":")
    ax.set(xscale="log", xlabel="frequency (Hz)", ylabel="mu")
    ax.legend()
    return fig


def _closed_loop(design, check):
    j = design.joint + 1
    fig, axes = _figure(3, 1, f"Joint {j}: |T|, |S|, |U| on the measured FRFs (thin) and for "
                              "P0 (bold), bounds dashed (001 Figs. 9-10)", size=(9.0, 9.0))
    f = check.omega * _HZ
    rows = (("|T|", check.T, check.T0, check.bound_T), ("|S|", check.S, check.S0, check.bound_S),
            ("|U|", check.U, check.U0, check.bound_U))
    for ax, (label, X, X0, bound) in zip(axes[:, 0], rows):
        for x, m in zip(X, check.reliable):
            ax.plot(f, _masked(np.abs(x), m), color="C0", lw=0.5, alpha=0.6)
        ax.plot(f, np.abs(X0), "k", lw=1.6)
        ax.plot(f, bound, "C3--")
        ax.set(xscale="log", yscale="log", ylabel=label)
    axes[-1, 0].set_xlabel("frequency (Hz)")
    return fig


def _tracking(mu_run, pd_run):
    fig, axes = _figure(3, 1, "Tracking errors, pi rad in 1 s: mu controllers (black), best "
                              "PD (gray) (001 Fig. 12)", size=(8.0, 8.0))
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(pd_run.t, pd_run.error[:, j], color="0.6", label="PD")
        ax.plot(mu_run.t, mu_run.error[:, j], color="k", label="mu")
        ax.set_ylabel(f"e{j + 1} (rad)")
    axes[0, 0].legend()
    axes[-1, 0].set_xlabel("time (s)")
    return fig


def _spectrum(designs, ratios):
    fig, axes = _figure(len(designs), 1, "|E/Q_r| of the mu loops (solid) below 1/|W_S| "
                                         "(dashed) (001 Fig. 13)", size=(8.0, 8.0))
    for ax, d, (w, ratio) in zip(axes[:, 0], designs, ratios):
        ax.plot(w * _HZ, ratio, "k.", ms=2)
        ax.plot(w * _HZ, 1 / np.abs(freqresp(d.W_S, w)[:, 0, 0]), "C3--")
        ax.set(xscale="log", yscale="log", ylabel=f"joint {d.joint + 1}")
    axes[-1, 0].set_xlabel("frequency (Hz)")
    return fig


def _trade_off(designs):
    fig, axes = _figure(1, 1, "Trade-off: certified mu peak against the bandwidth of W_S",
                        size=(7.0, 4.0))
    ax = axes[0, 0]
    for d in designs:
        bw, mu = np.array(sorted(d.trade_off)).T
        ax.plot(bw, mu, "o-", label=f"joint {d.joint + 1}")
    ax.axhline(1.0, color="k", ls=":")
    ax.set(xscale="log", yscale="log", xlabel="bandwidth of W_S (Hz)", ylabel="mu peak")
    ax.legend()
    return fig


def study_figures(designs, estimates, checks, mu_run, pd_run, ratios) -> dict:
    """All figures of the study, by name."""
    figs = {f"frf_joint{d.joint + 1}": _frf(d, e) for d, e in zip(designs, estimates)}
    figs["uncertainty"] = _uncertainty(designs)
    figs["weights"] = _weights(designs)
    figs["mu"] = _mu(designs)
    figs["trade_off"] = _trade_off(designs)
    figs.update({f"closed_loop_joint{d.joint + 1}": _closed_loop(d, c)
                 for d, c in zip(designs, checks)})
    figs["tracking_errors"] = _tracking(mu_run, pd_run)
    figs["spectrum_ratio"] = _spectrum(designs, ratios)
    return figs
