"""Fixed-step integration of the RGD model for one trajectory (DESIGN §1).

The state is the bit depth U, its rate V, the bit angle Phi, its rate Omega, the
string twist Phi_top - Phi, whether the bit is stuck, and the rock surface left
by the blades over one blade sector. The surface lives on a uniform grid of
angles in a ring buffer indexed by absolute angle node: node k holds the deepest
U any blade reached at angle k*delta (mod 2 pi / n). Reading the previous
blade's surface at Phi means reading nodes k - N and k + 1 - N (N nodes per
sector), so the ring has N + 1 slots and the current blade never overwrites
what it is about to read. Work per step is O(1), memory constant, and stick (no
sweep) and bouncing (d <= 0, max(old, U)) need no special case.

The bit touches the rock when d >= 0 (at d = 0 the wear flats can carry load
but nothing is cut) and is off bottom when d < 0.

The set-valued wear-flat contact and the one-sided rotation are resolved at the
velocity level each step, without smoothing: try full friction (g = 1), then
none (g = 0), else V = 0 with the balancing g; Omega = max(0, ...).

The loop in ``advance`` is written with local floats on purpose: it is the hot
path of every tool, and attribute look-ups would double its cost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

from .lumped import (
    RPM_TO_RAD_S,
    BitRock,
    Drillstring,
    bit_rock_from,
    characteristic_time,
    drillstring_from,
    steady_state,
)
from .parameters import Value

CUTTING, STICK, CONTACT_LOST, OFF_BOTTOM = 0, 1, 2, 3
MODE_NAMES = ("cutting", "stick", "contact_lost", "off_bottom")

MIN_CELLS_PER_SECTOR = 64
MAX_CELLS_PER_SECTOR = 16384
MIN_GRID_SPEED = 30.0 * RPM_TO_RAD_S  # rad/s, so that a slow start still gets a fine grid


@dataclass(frozen=True)
class TopDrive:
    """A PI speed loop on an inertia: I_TD dOmega_top/dt = tau_m - C (Phi_top - Phi)."""

    inertia: float      # I_TD, kg m^2
    kp: float           # N m s/rad
    ki: float           # N m/rad
    max_torque: float   # N m
    min_torque: float   # N m


def top_drive_from(params: Mapping[str, Value], string: Drillstring) -> TopDrive | None:
    """None for the ideal drive (surface speed = setpoint); defaults Kp = 50 zeta_p, Ki = 5 I_TD."""
    if params["top_drive.model"] != "pi":
        return None
    inertia = float(params["top_drive.inertia"])
    return TopDrive(inertia=inertia, kp=float(params["top_drive.kp"]) or 50.0 * string.pipe_impedance,
                    ki=float(params["top_drive.ki"]) or 5.0 * inertia,
                    max_torque=float(params["top_drive.max_torque"]),
                    min_torque=float(params["top_drive.min_torque"]))


def time_step(params: Mapping[str, Value], string: Drillstring) -> float:
    """The fixed step: sim.time_step (or 1e-3 t*), rounded down to divide one publish period."""
    requested = float(params["sim.time_step"]) or 1e-3 * characteristic_time(string)
    period = 1.0 / float(params["sim.publish_rate"])
    return period / math.ceil(period / requested - 1e-9)


def cells_per_sector(blades: int, surface_speed: float, dt: float) -> int:
    """About one grid node per step at the initial surface speed, within fixed bounds."""
    sector = 2.0 * math.pi / blades
    cells = math.ceil(sector / (max(surface_speed, MIN_GRID_SPEED) * dt))
    return min(MAX_CELLS_PER_SECTOR, max(MIN_CELLS_PER_SECTOR, cells))


class Stepper:
    """One RGD trajectory advanced with a fixed time step.

    ``rigid_torsion`` imposes Omega = Omega_o (an infinitely stiff string): the
    axial delay equation at fixed Omega, used to check the axial stability bound.
    """

    def __init__(self, params: Mapping[str, Value], rigid_torsion: bool = False) -> None:
        self.params = dict(params)
        self.bit: BitRock = bit_rock_from(params)
        self.string: Drillstring = drillstring_from(params)
        self.rigid_torsion = rigid_torsion
        self.dt = time_step(params, self.string)
        self.steps_per_sample = round(1.0 / (float(params["sim.publish_rate"]) * self.dt))
        self.cells = cells_per_sector(self.bit.blades, float(params["surface.rpm"]) * RPM_TO_RAD_S, self.dt)
        self.delta = 2.0 * math.pi / (self.bit.blades * self.cells)
        self.top_drive = top_drive_from(params, self.string)
        self.reset()

    # --- setpoints and runtime parameters -------------------------------------------------
    def set_surface_rpm(self, rpm: float) -> None:
        self.surface_speed = rpm * RPM_TO_RAD_S

    def set_applied_weight(self, weight: float) -> None:
        self.applied_weight = weight

    def set_hook_load(self, hook_load: float) -> None:
        self.applied_weight = self.string.submerged_weight - hook_load

    @property
    def motor_torque(self) -> float:
        """Top-drive motor torque: the PI output, or for the ideal drive the string torque it holds."""
        if self.top_drive is None:
            return self.string.torsional_stiffness * self.twist
        return self.last_motor_torque

    @property
    def hook_load(self) -> float:
        return self.string.submerged_weight - self.applied_weight

    def set_rock(self, **properties: float) -> None:
        """A new formation from the next step on, e.g. ``set_rock(intrinsic_specific_energy=120e6)``."""
        self.bit = replace(self.bit, **properties)

    # --- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Back to the initial state of sim.initial_state at the initial setpoints, time 0."""
        self.step_index = 0
        self.set_surface_rpm(float(self.params["surface.rpm"]))
        self.set_applied_weight(float(self.params["surface.wob"]))
        ring = [0.0] * (self.cells + 1)
        self.depth = 0.0
        self.bit_angle = 0.0
        self.last_torque = self.last_weight = self.last_depth_of_cut = 0.0
        self.last_contact_fraction = 0.0
        self.speed_error_integral = 0.0
        self.last_motor_torque = 0.0
        if self.params["sim.initial_state"] == "rest":
            self.rate_of_penetration = 0.0
            self.angular_velocity = 0.0
            self.top_speed = 0.0 if self.top_drive is not None else self.surface_speed
            self.twist = 0.0
            self.stuck = True
        else:
            steady = steady_state(self.bit, self.applied_weight, self.surface_speed)
            helix_pitch = steady.rate_of_penetration / self.surface_speed if self.surface_speed > 0 else 0.0
            for node in range(-self.cells, 1):
                ring[node % len(ring)] = helix_pitch * node * self.delta
            self.rate_of_penetration = steady.rate_of_penetration
            self.angular_velocity = self.surface_speed * (1.0 + float(self.params["sim.perturbation"]))
            self.twist = steady.torque / self.string.torsional_stiffness
            self.top_speed = self.surface_speed
            if self.top_drive is not None:  # the integrator already holds the steady torque
                self.speed_error_integral = steady.torque / self.top_drive.ki
                self.last_motor_torque = steady.torque
            self.stuck = self.surface_speed <= 0.0
            self.last_torque, self.last_weight = steady.torque, steady.weight
            self.last_depth_of_cut = steady.depth_of_cut
            self.last_contact_fraction = steady.contact_fraction
        self.surface = ring

    @property
    def time(self) -> float:
        return self.step_index * self.dt

    @property
    def mode(self) -> int:
        if self.stuck:
            return STICK
        if self.last_depth_of_cut < 0.0:
            return OFF_BOTTOM
        return CONTACT_LOST if self.last_contact_fraction == 0.0 else CUTTING

    # --- integration ---------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Advance ``steps`` fixed steps at the current setpoints."""
        bit, string, dt = self.bit, self.string, self.dt
        blades = float(bit.blades)
        cut_w, cut_t = bit.cutting_weight_per_depth, bit.cutting_torque_per_depth
        flat_w, flat_t = bit.friction_weight, bit.friction_torque
        stiffness = string.torsional_stiffness
        dt_m, dt_i = dt / string.bha_mass, dt / string.bha_inertia
        c_t, c_a = string.torsional_damping, string.axial_damping
        w_o, omega_o, rigid = self.applied_weight, self.surface_speed, self.rigid_torsion
        ring, cells, delta = self.surface, self.cells, self.delta
        slots, inv_delta = cells + 1, 1.0 / delta
        u, v, phi, omega, twist, stuck = (self.depth, self.rate_of_penetration, self.bit_angle,
                                          self.angular_velocity, self.twist, self.stuck)
        drive = self.top_drive
        omega_top, integral, tau_m = self.top_speed, self.speed_error_integral, self.last_motor_torque
        if drive is None:
            omega_top = omega_o
        else:
            kp, ki, tau_max, tau_min = drive.kp, drive.ki, drive.max_torque, drive.min_torque
            dt_td = dt / drive.inertia
        w = t = d = g = 0.0
        for _ in range(steps):
            if drive is not None:
                # PI speed loop with conditional integration (no wind-up while the torque is clipped)
                error = omega_o - omega_top
                tau_m = kp * error + ki * integral
                if tau_m > tau_max:
                    tau_m = tau_max
                    if error < 0.0:
                        integral += error * dt
                elif tau_m < tau_min:
                    tau_m = tau_min
                    if error > 0.0:
                        integral += error * dt
                else:
                    integral += error * dt
                omega_top += dt_td * (tau_m - stiffness * twist)
            x = phi * inv_delta
            k0 = int(x)
            z0 = ring[(k0 - cells) % slots]
            d = blades * (u - z0 - (x - k0) * (ring[(k0 + 1 - cells) % slots] - z0))
            string_torque = stiffness * twist
            if d > 0.0:
                w_c, t_c, w_f, t_f = cut_w * d, cut_t * d, flat_w, flat_t
            elif d == 0.0:  # touching: the wear flats can carry load, nothing is cut
                w_c, t_c, w_f, t_f = 0.0, 0.0, flat_w, flat_t
            else:
                w_c = t_c = w_f = t_f = 0.0
            if stuck and string_torque <= t_c + t_f:
                # Stuck: the bit holds the string torque; on bottom U is frozen and W = W_o.
                t = string_torque
                if d >= 0.0:
                    v, w, g = 0.0, w_o, 1.0
                else:
                    v += dt_m * (w_o - c_a * v)
                    u += v * dt
                    w = g = 0.0
                twist += omega_top * dt
                continue
            v_free = v + dt_m * (w_o - w_c - c_a * v)
            if w_f > 0.0:
                v_full = v_free - dt_m * w_f
                if v_full > 0.0:
                    g, v_new = 1.0, v_full
                elif v_free < 0.0:
                    g, v_new = 0.0, v_free
                else:
                    g, v_new = v_free / (dt_m * w_f), 0.0
            else:
                g, v_new = 0.0, v_free
            w = w_c + g * w_f
            t = t_c + g * t_f
            if rigid:
                omega_new, stuck = omega_o, False
            else:
                omega_new = omega + dt_i * (string_torque - t - c_t * omega)
                stuck = omega_new <= 0.0
                if stuck:
                    omega_new = 0.0
                    if d >= 0.0:
                        v_new = 0.0
            u_new = u + v_new * dt
            phi_new = phi + omega_new * dt
            twist += (omega_top - omega_new) * dt
            k1 = int(phi_new * inv_delta)
            if k1 > k0:
                slope = (u_new - u) / (phi_new - phi)
                for k in range(k0 + 1, k1 + 1):
                    crossing = u + (k * delta - phi) * slope
                    previous = ring[(k - cells) % slots]
                    ring[k % slots] = crossing if crossing > previous else previous
            u, v, phi, omega = u_new, v_new, phi_new, omega_new
        if steps > 0:
            self.last_torque, self.last_weight, self.last_depth_of_cut, self.last_contact_fraction = t, w, d, g
        self.depth, self.rate_of_penetration, self.bit_angle = u, v, phi
        self.angular_velocity, self.twist, self.stuck = omega, twist, stuck
        self.top_speed, self.speed_error_integral, self.last_motor_torque = omega_top, integral, tau_m
        self.step_index += steps
