"""The identified rig file and its report: fitted values, residuals, frequency response.

:func:`write_identification` writes, for ``--out identified.toml``:

* ``identified.toml``: the identified rig (``RigSpec.to_toml``: a complete file);
* ``identified.md``: the fitted values with their 95 % intervals against the data sheet,
  the free-hub modes of both models, the residual RMS per output, the warnings;
* ``identified_frf.png``: per test, the data's empirical frequency response (the ratio of
  the FFTs of the differenced output and input over the test) against the identified and
  the data-sheet models' sampled responses;
* ``identified_fit.png``: the outputs against time, measured, identified, data sheet.

Plots only read the result and the data (nothing is fitted again).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fem_plant.rig import INPUT_NAMES
from studies.identification import GreyBoxModel, IdentificationResult, damped_modes
from studies.measurement import Measurement

__all__ = ["empirical_response", "write_identification"]


def empirical_response(
    data: Measurement,
    start: float,
    end: float,
    input_name: str,
    output_name: str,
    bins: int = 60,
) -> tuple[np.ndarray, np.ndarray]:
    """The data's transfer estimate from one input to one output over one test.

    The FFTs ``U``, ``Y`` of the differenced input and output over the samples in
    ``[start, end)`` (differencing multiplies both by ``1 - z^-1``, which cancels in the
    ratio, and removes a step's leakage), averaged over ``bins`` log-spaced frequency
    bands as ``H = sum(Y conj(U)) / sum(|U|^2)`` (the least-squares ratio of the band,
    which weights each line by the input's power), over the lines where the input's
    spectrum is within 1 % of its peak (elsewhere the ratio is noise).

    Returns
    -------
    omega : ndarray
        Band centres (power-weighted), rad/s, above 0 and below the Nyquist frequency.
    H : ndarray, complex
        Output unit per input unit (V/V).
    """
    keep = (data.time >= start) & (data.time < end)
    u = np.diff(data.signals[input_name][keep])
    y = np.diff(data.signals[output_name][keep])
    fu, fy = np.fft.rfft(u), np.fft.rfft(y)
    omega = 2 * math.pi * np.fft.rfftfreq(u.size, data.Ts)
    good = (np.abs(fu) > 1e-2 * np.abs(fu).max()) & (omega > 0) & (omega < math.pi / data.Ts)
    if good.sum() < 2:
        return np.zeros(0), np.zeros(0, dtype=complex)
    edges = np.geomspace(omega[good].min(), omega[good].max() * (1 + 1e-9), bins + 1)
    which = np.digitize(omega, edges) - 1
    centres, ratios = [], []
    for b in range(bins):
        lines = good & (which == b)
        if not lines.any():
            continue
        power = np.abs(fu[lines]) ** 2
        centres.append(float(np.sum(omega[lines] * power) / power.sum()))
        ratios.append(np.sum(fy[lines] * np.conj(fu[lines])) / power.sum())
    return np.array(centres), np.array(ratios)


def _tests(data: Measurement, inputs: tuple[str, ...]) -> list[tuple[str, float, float, str]]:
    """(test, start, end, the input it moves) for each test that moves exactly one input."""
    segments = data.segments() or [("record", float(data.time[0]), float(data.time[-1]) + data.Ts)]
    out = []
    for name, start, end in segments:
        keep = (data.time >= start) & (data.time < end)
        moving = [n for n in inputs if np.ptp(data.signals[n][keep]) > 0.0]
        if len(moving) == 1:
            out.append((name, start, end, moving[0]))
    return out


def _inputs(data: Measurement) -> np.ndarray:
    u = np.zeros((data.time.size, len(INPUT_NAMES)))
    for j, name in enumerate(INPUT_NAMES):
        if name in data.signals:
            u[:, j] = data.signals[name]
    return u


def _figures(result: IdentificationResult, data: Measurement, stem: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fitted, sheet = result.model(), result.model(result.datasheet)
    inputs = tuple(n for n in INPUT_NAMES if n in data.signals)
    tests = _tests(data, inputs)
    names = []
    if tests:
        fig, axes = plt.subplots(
            len(result.outputs), len(tests), figsize=(4.5 * len(tests), 3.2 * len(result.outputs)),
            squeeze=False,
        )  # fmt: skip
        for col, (test, start, end, u_name) in enumerate(tests):
            j = INPUT_NAMES.index(u_name)
            for row, y_name in enumerate(result.outputs):
                ax = axes[row][col]
                omega, h = empirical_response(data, start, end, u_name, y_name)
                if omega.size:
                    grid = np.geomspace(omega.min(), omega.max(), 400)
                    ax.loglog(omega, np.abs(h), "o", ms=3, color="0.4", label="data (FFT)")
                    for model, style, label in (
                        (fitted, "-", "identified"),
                        (sheet, "--", "data sheet"),
                    ):
                        g = model.frequency_response(grid)[:, row, j]
                        ax.loglog(grid, np.abs(g), style, label=label)
                ax.set_title(f"{test}: {u_name} -> {y_name}", fontsize=9)
                ax.set_xlabel("omega, rad/s")
                ax.set_ylabel(f"|H|, {data.units.get(y_name, 'V')}/V")
                ax.grid(True, which="both", alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.tight_layout()
        path = stem.with_name(stem.name + "_frf.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        names.append(path.name)
    u = _inputs(data)
    y_fit, y_sheet = fitted.simulate(u), sheet.simulate(u)
    offsets = {p.name[7:]: v for p, v in zip(result.parameters, result.values, strict=True)
               if p.name.startswith("offset.")}  # fmt: skip
    fig, axes = plt.subplots(len(result.outputs), 1, figsize=(10, 2.8 * len(result.outputs)))
    for row, name in enumerate(result.outputs):
        ax = np.atleast_1d(axes)[row]
        off = offsets.get(name, 0.0)
        ax.plot(data.time, data.signals[name], color="0.6", lw=0.8, label="measured")
        ax.plot(data.time, y_fit[:, row] + off, lw=1.0, label="identified")
        ax.plot(data.time, y_sheet[:, row], "--", lw=0.8, label="data sheet")
        ax.set_ylabel(f"{name}, {data.units.get(name, 'V')}")
        ax.grid(True, alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("time, s")
    fig.tight_layout()
    path = stem.with_name(stem.name + "_fit.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    names.append(path.name)
    return names


def _modes(model: GreyBoxModel) -> tuple[np.ndarray, np.ndarray]:
    a, *_ = model.model.state_space()
    return damped_modes(a)


def _markdown(
    result: IdentificationResult, data: Measurement, source: str, rig_file: str, figures: list[str]
) -> str:
    s = result.settings
    lines = [
        "# Identified rig",
        "",
        f"From `{source}` ({data.time.size} samples at Ts = {s['Ts']:g} s, "
        f"{data.time[-1] - data.time[0] + s['Ts']:g} s) and the data sheet `{rig_file}`.",
        "",
        f"Model: {s['n_modes']} assumed modes, {s['damping']} damping (G7), static correction "
        f"{'on' if s['static_correction'] else 'off'} (S1), loop delay {s['delay']:g} s (I1), "
        "the rig's amplifier lags (I3, slew left out) and sensor high-pass (I7). Estimator: "
        "output error, maximum likelihood with each output's noise level estimated from the "
        f"residuals; {result.n_evaluations} model evaluations; residual variance "
        f"{s['residual_variance']:.3f} of the whitened noise. Intervals: 95 % from the Fisher "
        "information (log scale for the positive parameters).",
        "",
        "| parameter | unit | data sheet | identified | 95 % interval | change |",
        "|---|---|---|---|---|---|",
    ]
    for i, p in enumerate(result.parameters):
        v, v0 = result.values[i], result.initial[i]
        change = f"{100 * (v / v0 - 1):+.2f} %" if p.log and v0 else ""
        sheet = f"{v0:.5g}" if p.log else "0"
        lines.append(
            f"| {p.label} (`{p.name}`) | {p.unit} | {sheet} | {v:.5g} | "
            f"[{result.lower[i]:.5g}, {result.upper[i]:.5g}] | {change} |"
        )
    w_fit, z_fit = _modes(result.model())
    w_ds, z_ds = _modes(result.model(result.datasheet))
    lines += [
        "",
        "Free-hub modes of the reduced model (rad/s, damping ratio):",
        "",
        "| mode | data sheet omega | identified omega | data sheet zeta | identified zeta |",
        "|---|---|---|---|---|",
    ]
    for k in range(min(3, w_fit.size, w_ds.size)):
        lines.append(
            f"| {k + 1} | {w_ds[k]:.4f} | {w_fit[k]:.4f} | {z_ds[k]:.5f} | {z_fit[k]:.5f} |"
        )
    lines += [
        "",
        "| output | unit | residual RMS | signal RMS | noise level used |",
        "|---|---|---|---|---|",
    ]
    for name in result.outputs:
        signal = float(np.sqrt(np.mean(data.signals[name] ** 2)))
        lines.append(
            f"| {name} | {data.units.get(name, 'V')} | {result.residual_rms[name]:.4g} | "
            f"{signal:.4g} | {result.noise[name]:.4g} |"
        )
    if result.warnings:
        lines += ["", "Warnings:", ""] + [f"* {w}" for w in result.warnings]
    lines += [""] + [f"![{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)


def write_identification(
    result: IdentificationResult,
    data: Measurement,
    out: str | Path,
    *,
    source: str = "data",
    rig_file: str = "the paper's rig",
) -> list[Path]:
    """Write the identified rig, its report and figures (module docstring).

    Parameters
    ----------
    result : IdentificationResult
    data : Measurement
        The data it was fitted to.
    out : str or Path
        The rig file to write (``.toml``); the report is ``<stem>.md`` beside it.
    source, rig_file : str
        Names of the measurement file and the data-sheet rig, for the report.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    result.rig.to_toml(out)
    stem = out.with_suffix("")
    figures = _figures(result, data, stem)
    report = stem.with_suffix(".md")
    report.write_text(_markdown(result, data, source, rig_file, figures), encoding="utf-8")
    return [out, report, *(out.parent / f for f in figures)]
