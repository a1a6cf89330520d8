"""The distributed drill pipe of docs/distributed.md: its grids, impedances and natural frequencies.

The pipe carries torsional and axial waves; the kernel transports their Riemann
invariants on one grid per mode with dx = v dt (Courant number 1), so the pipe
length is rounded to a whole number of nodes per mode.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .lumped import GRAVITY, Drillstring, polar_moment, tube_area
from .parameters import Value


@dataclass(frozen=True)
class PipeGrid:
    """The drill pipe on its characteristic grids, and the BHA weight it carries."""

    length: float                 # L_p as given, m
    torsional_wave_speed: float   # v_T = sqrt(G/rho), m/s
    axial_wave_speed: float       # v_A = sqrt(E/rho), m/s
    torsional_impedance: float    # Z_T = J_p sqrt(G rho), N m s/rad
    axial_impedance: float        # Z_A = A_p sqrt(E rho), N s/m
    torsional_nodes: int          # N_T: intervals of dx_T = v_T dt
    axial_nodes: int              # N_A: intervals of dx_A = v_A dt
    time_step: float              # dt, s
    weight_per_length: float      # buoyant weight w = rho A_p g (1 - rho_mud/rho), N/m
    bha_weight: float             # buoyant BHA weight W_b, N
    pipe_inertia: float           # I_pipe = rho J_p L_p, kg m^2
    torsional_damping: float      # k_t, N m s/rad per m
    axial_damping: float          # k_a, N s/m per m

    @property
    def torsional_node_length(self) -> float:
        return self.torsional_wave_speed * self.time_step

    @property
    def axial_node_length(self) -> float:
        return self.axial_wave_speed * self.time_step

    @property
    def torsional_length(self) -> float:
        """The pipe length the torsional grid carries, N_T dx_T, m."""
        return self.torsional_nodes * self.torsional_node_length

    @property
    def axial_length(self) -> float:
        return self.axial_nodes * self.axial_node_length

    @property
    def torsional_travel_time(self) -> float:
        """L/v_T on the grid: N_T steps, s."""
        return self.torsional_nodes * self.time_step

    @property
    def axial_travel_time(self) -> float:
        return self.axial_nodes * self.time_step

    @property
    def submerged_weight(self) -> float:
        """W_s = w L + W_b on the axial grid, N."""
        return self.weight_per_length * self.axial_length + self.bha_weight


def pipe_grid_from(params: Mapping[str, Value], dt: float) -> PipeGrid:
    """The pipe of ``params`` on grids of step ``dt``: the length rounded to whole nodes per mode."""
    rho = float(params["string.steel_density"])
    shear_modulus, youngs_modulus = float(params["string.shear_modulus"]), float(params["string.youngs_modulus"])
    pipe_od, pipe_id = float(params["string.pipe_outer_diameter"]), float(params["string.pipe_inner_diameter"])
    bha_od, bha_id = float(params["string.bha_outer_diameter"]), float(params["string.bha_inner_diameter"])
    length = float(params["string.pipe_length"])
    buoyancy = 1.0 - float(params["string.mud_density"]) / rho
    polar, area = polar_moment(pipe_od, pipe_id), tube_area(pipe_od, pipe_id)
    v_t, v_a = math.sqrt(shear_modulus / rho), math.sqrt(youngs_modulus / rho)
    return PipeGrid(
        length=length, torsional_wave_speed=v_t, axial_wave_speed=v_a,
        torsional_impedance=polar * math.sqrt(shear_modulus * rho), axial_impedance=area * math.sqrt(youngs_modulus * rho),
        torsional_nodes=max(1, round(length / (v_t * dt))), axial_nodes=max(1, round(length / (v_a * dt))),
        time_step=dt, weight_per_length=rho * area * GRAVITY * buoyancy,
        bha_weight=rho * tube_area(bha_od, bha_id) * float(params["string.bha_length"]) * GRAVITY * buoyancy,
        pipe_inertia=rho * polar * length,
        torsional_damping=float(params["string.pipe_torsional_damping"]),
        axial_damping=float(params["string.pipe_axial_damping"]))


def torsional_frequencies(pipe_inertia: float, bha_inertia: float, length: float, wave_speed: float,
                          count: int = 3) -> list[float]:
    """Natural frequencies (Hz) of a pipe driven at a fixed speed at the top with the BHA at the bottom:
    the roots of (k L) tan(k L) = I_pipe / I, f = k v_T / (2 pi), by bisection on each branch of tan."""
    ratio = pipe_inertia / bha_inertia
    frequencies = []
    for branch in range(count):
        low, high = branch * math.pi, branch * math.pi + 0.5 * math.pi * (1 - 1e-15)
        for _ in range(200):
            middle = 0.5 * (low + high)
            if middle * math.tan(middle) < ratio:
                low = middle
            else:
                high = middle
        frequencies.append(0.5 * (low + high) * wave_speed / (2.0 * math.pi * length))
    return frequencies


def first_torsional_frequency(string: Drillstring, grid: PipeGrid | None) -> float:
    """Hz: the string's first torsional mode, driven at a fixed speed at the top: the first root of the
    frequency equation for a pipe on its grid, sqrt(C / I) / 2 pi for the lumped spring."""
    if grid is None:
        return math.sqrt(string.torsional_stiffness / string.bha_inertia) / (2.0 * math.pi)
    return torsional_frequencies(grid.pipe_inertia, string.bha_inertia, grid.length, grid.torsional_wave_speed, 1)[0]
