"""Many RGD trajectories advanced at once with numpy (the same physics as ``Stepper``).

Member m has its own parameters, rock-surface ring buffer (row m of a 2-D array, of
its own length), stick state and top drive; all share one time step. The formulas
and their order are those of ``Stepper.advance``, so a member equals the single
run to round-off (a test checks 1e-9).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .parameters import Value
from .stepper import CONTACT_LOST, CUTTING, OFF_BOTTOM, STICK, Stepper


@dataclass
class EnsembleStatistics:
    """Per-member sums over the samples since ``start``, for the sweep's table."""

    count: int
    speed_sum: np.ndarray
    speed_max: np.ndarray
    speed_min: np.ndarray
    stuck: np.ndarray
    rate_sum: np.ndarray
    torque_sum: np.ndarray
    depth_of_cut_sum: np.ndarray
    power_sum: np.ndarray


class Ensemble:
    """K parameter sets stepped together; ``dt`` is the first member's unless given."""

    def __init__(self, param_sets: Sequence[Mapping[str, Value]], dt: float | None = None) -> None:
        rates = {float(params["sim.publish_rate"]) for params in param_sets}
        if len(rates) != 1:
            raise ValueError("every member needs the same sim.publish_rate")
        self.publish_rate = rates.pop()
        self.dt = dt if dt is not None else Stepper(param_sets[0]).dt
        # each member as a single run with sim.time_step = the shared step would be
        members = [Stepper({**params, "sim.time_step": self.dt}) for params in param_sets]
        self.steps_per_sample = members[0].steps_per_sample
        self.size = len(members)
        f = lambda values: np.array(values, dtype=float)  # noqa: E731
        self.blades = f([m.bit.blades for m in members])
        self.cut_w = f([m.bit.cutting_weight_per_depth for m in members])
        self.cut_t = f([m.bit.cutting_torque_per_depth for m in members])
        self.flat_w = f([m.bit.friction_weight for m in members])
        self.flat_t = f([m.bit.friction_torque for m in members])
        self.stiffness = f([m.string.torsional_stiffness for m in members])
        self.dt_m = f([self.dt / m.string.bha_mass for m in members])
        self.dt_i = f([self.dt / m.string.bha_inertia for m in members])
        self.c_t = f([m.string.torsional_damping for m in members])
        self.c_a = f([m.string.axial_damping for m in members])
        self.submerged_weight = f([m.string.submerged_weight for m in members])
        self.bit_radius = f([m.bit.bit_radius for m in members])
        self.cells = np.array([m.cells for m in members], dtype=np.int64)
        self.slots = self.cells + 1
        self.delta = f([m.delta for m in members])
        self.inv_delta = 1.0 / self.delta
        self.ring = np.zeros((self.size, int(self.slots.max())))
        for row, member in enumerate(members):
            self.ring[row, : member.cells + 1] = member.surface
        self.rows = np.arange(self.size)
        self.row_start = self.rows * self.ring.shape[1]  # rows of the ring, flattened
        drives = [m.top_drive for m in members]
        self.pi = np.array([d is not None for d in drives])
        self.kp = f([d.kp if d else 0.0 for d in drives])
        self.ki = f([d.ki if d else 0.0 for d in drives])
        self.tau_max = f([d.max_torque if d else 0.0 for d in drives])
        self.tau_min = f([d.min_torque if d else 0.0 for d in drives])
        self.dt_td = f([self.dt / d.inertia if d else 0.0 for d in drives])
        self.w_o = f([m.applied_weight for m in members])
        self.omega_o = f([m.surface_speed for m in members])
        self.u = f([m.depth for m in members])
        self.v = f([m.rate_of_penetration for m in members])
        self.phi = f([m.bit_angle for m in members])
        self.omega = f([m.angular_velocity for m in members])
        self.twist = f([m.twist for m in members])
        self.stuck = np.array([m.stuck for m in members])
        self.omega_top = f([m.top_speed for m in members])
        self.integral = f([m.speed_error_integral for m in members])
        self.tau_m = f([m.last_motor_torque for m in members])
        self.torque = f([m.last_torque for m in members])
        self.weight = f([m.last_weight for m in members])
        self.depth_of_cut = f([m.last_depth_of_cut for m in members])
        self.contact = f([m.last_contact_fraction for m in members])
        self.step_index = 0

    @property
    def time(self) -> float:
        return self.step_index * self.dt

    @property
    def mode(self) -> np.ndarray:
        modes = np.where(self.contact == 0.0, CONTACT_LOST, CUTTING)
        modes = np.where(self.depth_of_cut < 0.0, OFF_BOTTOM, modes)
        return np.where(self.stuck, STICK, modes)

    def advance(self, steps: int) -> None:
        """``steps`` steps of every member: Stepper.advance, one numpy operation per formula."""
        flat, rows, cells, slots, delta, inv_delta = (self.ring.reshape(-1), self.rows, self.cells, self.slots,
                                                      self.delta, self.inv_delta)
        row_start = self.row_start
        blades, cut_w, cut_t, flat_w, flat_t = self.blades, self.cut_w, self.cut_t, self.flat_w, self.flat_t
        stiffness, dt_m, dt_i, c_t, c_a, dt = self.stiffness, self.dt_m, self.dt_i, self.c_t, self.c_a, self.dt
        w_o, omega_o = self.w_o, self.omega_o
        u, v, phi, omega, twist, stuck = self.u, self.v, self.phi, self.omega, self.twist, self.stuck
        any_pi = bool(self.pi.any())
        omega_top, integral, tau_m = self.omega_top, self.integral, self.tau_m
        if not any_pi:
            omega_top = omega_o
        zero = np.zeros(self.size)
        w = t = d = g = zero
        for _ in range(steps):
            if any_pi:
                omega_top, integral, tau_m = self._top_drive(omega_top, integral, twist)
            x = phi * inv_delta
            k0 = x.astype(np.int64)
            behind = k0 - cells
            z0 = flat.take(row_start + behind % slots)
            d = blades * (u - z0 - (x - k0) * (flat.take(row_start + (behind + 1) % slots) - z0))
            string_torque = stiffness * twist
            cut = np.maximum(d, 0.0)  # cutting only for d > 0: the same values as a branch
            touching = d >= 0.0
            w_c = cut_w * cut
            t_c = cut_t * cut
            w_f = flat_w * touching
            t_f = flat_t * touching
            stay = stuck & (string_torque <= t_c + t_f)
            # moving (or slipping) members
            v_free = v + dt_m * (w_o - w_c - c_a * v)
            v_full = v_free - dt_m * w_f
            with np.errstate(divide="ignore", invalid="ignore"):
                balancing = v_free / (dt_m * w_f)
            has_flats = w_f > 0.0
            full = has_flats & (v_full > 0.0)
            lost = ~has_flats | (v_free < 0.0)
            g = np.where(full, 1.0, np.where(lost, 0.0, balancing))
            v_new = np.where(full, v_full, np.where(lost, v_free, 0.0))
            w = w_c + g * w_f
            t = t_c + g * t_f
            omega_new = omega + dt_i * (string_torque - t - c_t * omega)
            sticks = omega_new <= 0.0
            omega_new = np.where(sticks, 0.0, omega_new)
            v_new = np.where(sticks & touching, 0.0, v_new)
            # stuck members: the bit holds the string torque; on bottom U is frozen and W = W_o
            if stay.any():
                v_air = v + dt_m * (w_o - c_a * v)
                v_stay = np.where(touching, 0.0, v_air)
                t = np.where(stay, string_torque, t)
                w = np.where(stay, np.where(touching, w_o, 0.0), w)
                g = np.where(stay, np.where(touching, 1.0, 0.0), g)
                v_new = np.where(stay, v_stay, v_new)
                omega_new = np.where(stay, omega, omega_new)
                sticks = sticks | stay
                u_new = np.where(stay, np.where(touching, u, u + v_stay * dt), u + v_new * dt)
            else:
                u_new = u + v_new * dt
            phi_new = phi + omega_new * dt
            twist = twist + (omega_top - omega_new) * dt
            k1 = (phi_new * inv_delta).astype(np.int64)
            count = k1 - k0
            most = int(count.max())
            if most > 0:
                moved = count > 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    slope = (u_new - u) / (phi_new - phi)
                for j in range(1, most + 1):
                    sweep = rows[count >= j] if most > 1 else rows[moved]
                    k = k0[sweep] + j
                    crossing = u[sweep] + (k * delta[sweep] - phi[sweep]) * slope[sweep]
                    start, width = row_start[sweep], slots[sweep]
                    previous = flat.take(start + (k - cells[sweep]) % width)
                    flat[start + k % width] = np.maximum(crossing, previous)
            u, v, phi, omega, stuck = u_new, v_new, phi_new, omega_new, sticks
        if steps > 0:
            self.torque, self.weight, self.depth_of_cut, self.contact = t, w, d, g
        self.u, self.v, self.phi, self.omega, self.twist, self.stuck = u, v, phi, omega, twist, stuck
        self.omega_top, self.integral, self.tau_m = omega_top, integral, tau_m
        self.step_index += steps

    def _top_drive(self, omega_top: np.ndarray, integral: np.ndarray, twist: np.ndarray):
        """One step of the PI top drives (ideal members keep the setpoint)."""
        error = self.omega_o - omega_top
        raw = self.kp * error + self.ki * integral
        high, low = raw > self.tau_max, raw < self.tau_min
        tau = np.where(high, self.tau_max, np.where(low, self.tau_min, raw))
        integrate = ~(high | low) | (high & (error < 0.0)) | (low & (error > 0.0))
        integral = np.where(integrate, integral + error * self.dt, integral)
        omega_top = np.where(self.pi, omega_top + self.dt_td * (tau - self.stiffness * twist), self.omega_o)
        return omega_top, integral, tau

    def run(self, samples: int) -> dict[str, np.ndarray]:
        """Every member's outputs at each sample: arrays of shape (samples, K)."""
        names = ("time", "torque", "weight", "angular_velocity", "depth_of_cut", "rate_of_penetration", "depth",
                 "surface_torque", "surface_speed", "mode")
        out = {name: np.empty((samples, self.size)) for name in names}
        for i in range(samples):
            self.advance(self.steps_per_sample)
            out["time"][i] = self.time
            out["torque"][i], out["weight"][i] = self.torque, self.weight
            out["angular_velocity"][i], out["depth_of_cut"][i] = self.omega, self.depth_of_cut
            out["rate_of_penetration"][i], out["depth"][i] = self.v, self.u
            out["surface_torque"][i] = self.stiffness * self.twist
            out["surface_speed"][i] = self.omega_top if self.pi.any() else self.omega_o
            out["mode"][i] = self.mode
        return out

    def statistics(self, samples: int, start: int, progress=None) -> EnsembleStatistics:
        """Run ``samples`` samples and keep per-member sums over those from ``start`` on."""
        k = self.size
        stats = EnsembleStatistics(0, np.zeros(k), np.full(k, -math.inf), np.full(k, math.inf), np.zeros(k),
                                   np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k))
        for i in range(samples):
            self.advance(self.steps_per_sample)
            if i >= start:
                omega = self.omega
                stats.count += 1
                stats.speed_sum += omega
                np.maximum(stats.speed_max, omega, out=stats.speed_max)
                np.minimum(stats.speed_min, omega, out=stats.speed_min)
                stats.stuck += self.stuck
                stats.rate_sum += self.v
                stats.torque_sum += self.torque
                stats.depth_of_cut_sum += self.depth_of_cut
                stats.power_sum += self.weight * self.v + self.torque * omega
            if progress is not None:
                progress((i + 1) / samples)
        return stats

