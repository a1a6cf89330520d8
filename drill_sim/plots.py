"""Pictures of a run and of a sweep (matplotlib, Agg backend: no screen needed)."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from drill_sim.model.lumped import RPM_TO_RAD_S, bit_rock_from  # noqa: E402
from drill_sim.model.parameters import Value  # noqa: E402
from drill_sim.model.stepper import MODE_NAMES  # noqa: E402

PANELS = ("speed", "torque", "wob", "depth_of_cut", "mode", "es")
MODE_COLOURS = ("#4c9a2a", "#d62728", "#ff7f0e", "#7f7f7f")  # cutting, stick, contact lost, off bottom
DPI = 100


def plot_run(rows: np.ndarray, params: Mapping[str, Value], path: Path, size: tuple[int, int],
             panels: Sequence[str] = PANELS, title: str = "") -> None:
    """Time traces on a shared axis (speeds, torques, WOB, depth of cut, mode band) and the E-S diagram."""
    time_panels = [p for p in PANELS[:-1] if p in panels]
    with_es = "es" in panels
    figure = plt.figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI)
    grid = figure.add_gridspec(max(1, len(time_panels)), 2 if with_es else 1,
                               width_ratios=[2.2, 1] if with_es else [1], hspace=0.12, wspace=0.25)
    t = rows["time"]
    axes = []
    for index, panel in enumerate(time_panels):
        axis = figure.add_subplot(grid[index, 0], sharex=axes[0] if axes else None)
        axes.append(axis)
        if panel == "speed":
            axis.plot(t, rows["surface_speed"] / RPM_TO_RAD_S, label="surface", lw=0.8)
            axis.plot(t, rows["angular_velocity"] / RPM_TO_RAD_S, label="bit", lw=0.8)
            axis.set_ylabel("rpm")
        elif panel == "torque":
            axis.plot(t, rows["torque"] / 1e3, label="on bit", lw=0.8)
            axis.plot(t, rows["surface_torque"] / 1e3, label="surface", lw=0.8)
            axis.set_ylabel("torque, kN m")
        elif panel == "wob":
            axis.plot(t, rows["weight"] / 1e3, lw=0.8, color="C2")
            axis.set_ylabel("WOB, kN")
        elif panel == "depth_of_cut":
            axis.plot(t, rows["depth_of_cut"] * 1e3, lw=0.8, color="C4")
            axis.set_ylabel("d, mm/rev")
        else:
            axis.imshow(rows["mode"][np.newaxis, :], aspect="auto", cmap=ListedColormap(MODE_COLOURS),
                        vmin=-0.5, vmax=3.5, extent=(t[0], t[-1], 0, 1), interpolation="nearest")
            axis.set_yticks([])
            axis.set_ylabel("mode")
            axis.legend(handles=[Patch(color=c, label=n.replace("_", " ")) for c, n in zip(MODE_COLOURS, MODE_NAMES)],
                        loc="upper right", ncol=4, fontsize="x-small")
        if panel in ("speed", "torque"):
            axis.legend(loc="upper right", fontsize="x-small")
        axis.grid(alpha=0.3)
    if axes:
        for axis in axes[:-1]:
            axis.tick_params(labelbottom=False)
        axes[-1].set_xlabel("simulated time, s")
    if with_es:
        es_diagram(figure.add_subplot(grid[:, 1]), rows, params)
    if title:
        figure.suptitle(title)
    figure.savefig(path, dpi=DPI)
    plt.close(figure)


def es_diagram(axis: plt.Axes, rows: np.ndarray, params: Mapping[str, Value]) -> None:
    """E = 2T/(a^2 d) against S = W/(a d), the cutting point (zeta eps, eps) and the friction line."""
    bit = bit_rock_from(params)
    a, epsilon, zeta = bit.bit_radius, bit.intrinsic_specific_energy, bit.force_ratio
    beta = bit.friction_coefficient * bit.geometry_factor * zeta
    cutting = rows["depth_of_cut"] > 1e-6
    specific = rows["weight"][cutting] / (a * rows["depth_of_cut"][cutting])
    energy = 2 * rows["torque"][cutting] / (a ** 2 * rows["depth_of_cut"][cutting])
    axis.plot(specific / 1e6, energy / 1e6, ".", ms=1.5, alpha=0.4, label="run")
    high = max(float(np.percentile(specific, 99)) if len(specific) else 0.0, 2 * zeta * epsilon)
    line = np.linspace(zeta * epsilon, high, 50)
    axis.plot(line / 1e6, ((1 - beta) * epsilon + bit.friction_coefficient * bit.geometry_factor * line) / 1e6,
              "k--", lw=1, label="friction line")
    axis.plot([zeta * epsilon / 1e6], [epsilon / 1e6], "ko", label="cutting point (ζε, ε)")
    axis.set_xlabel("S = W/(a d), MPa")
    axis.set_ylabel("E = 2T/(a² d), MPa")
    axis.set_title("E–S diagram", fontsize="small")
    axis.legend(fontsize="x-small", loc="upper left")
    axis.grid(alpha=0.3)


SWEEP_PANELS = (("severity", "stick-slip severity"), ("stick_fraction", "stick fraction"),
                ("mean_rop_m_per_h", "mean ROP, m/h"))


def _axis_label(name: str) -> str:
    return {"surface.rpm": "surface rpm", "surface.wob": "WOB, kN"}.get(name, name)


def _axis_values(name: str, values: Sequence[float]) -> np.ndarray:
    return np.asarray(values) / (1e3 if name == "surface.wob" else 1.0)


def sweep_picture_data(axes: Sequence, table: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """What the sweep picture draws: each panel's values over the first two axes (the first value of any
    further axis; cases run first axis slowest), or along the only axis."""
    stride = int(np.prod([len(axis.values) for axis in axes[2:]], dtype=int))
    shape = tuple(len(axis.values) for axis in axes[:2])
    return {column: np.asarray(table[column])[::stride].reshape(shape) for column, _ in SWEEP_PANELS}


def plot_sweep(axes: Sequence, table: Mapping[str, np.ndarray], critical_rpm: float, path: Path) -> None:
    """Heat maps over the first two axes (severity, stick fraction with the axial bound, mean ROP),
    or curves along a single axis."""
    data = sweep_picture_data(axes, table)
    figure, panels = plt.subplots(1, 3, figsize=(15, 4.5), dpi=DPI, constrained_layout=True)
    x = _axis_values(axes[0].name, axes[0].values)
    for panel, (column, label) in zip(panels, SWEEP_PANELS):
        if len(axes) >= 2:
            y = _axis_values(axes[1].name, axes[1].values)
            image = panel.imshow(data[column].T, origin="lower", aspect="auto", extent=(x[0], x[-1], y[0], y[-1]),
                                 cmap="viridis" if column == "mean_rop_m_per_h" else "magma")
            figure.colorbar(image, ax=panel, label=label)
            panel.set_ylabel(_axis_label(axes[1].name))
        else:
            panel.plot(x, data[column], "o-", ms=3)
            panel.set_ylabel(label)
            panel.grid(alpha=0.3)
        if axes[0].name == "surface.rpm" and column != "mean_rop_m_per_h" and x[0] <= critical_rpm <= x[-1]:
            panel.axvline(critical_rpm, color="w" if len(axes) >= 2 else "k", ls="--", lw=1.5,
                          label=f"ψ = nω_o²/8 ({critical_rpm:.0f} rpm)")
            panel.legend(fontsize="x-small", loc="upper right")
        panel.set_xlabel(_axis_label(axes[0].name))
        panel.set_title(label)
    figure.savefig(path, dpi=DPI)
    plt.close(figure)


def plot_samples(values: Sequence[float], name: str, table: Mapping[str, np.ndarray], probability: float,
                 interval: tuple[float, float], path: Path) -> None:
    """A Monte Carlo sweep: severity and stick fraction against the first sampled input, and the
    histogram of severity with the probability of stick-slip."""
    figure, panels = plt.subplots(1, 3, figsize=(15, 4.5), dpi=DPI, constrained_layout=True)
    for panel, (column, label) in zip(panels[:2], SWEEP_PANELS[:2]):
        panel.plot(values, table[column], ".", ms=4, alpha=0.6)
        panel.set_xlabel(name)
        panel.set_ylabel(label)
        panel.grid(alpha=0.3)
    panels[2].hist(table["severity"], bins=30, color="C3")
    panels[2].set_xlabel("stick-slip severity")
    panels[2].set_ylabel("cases")
    panels[2].set_title(f"P(stick-slip) = {probability:.2f} (95 %: {interval[0]:.2f} to {interval[1]:.2f})",
                        fontsize="small")
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
