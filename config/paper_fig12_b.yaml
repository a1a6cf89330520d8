# SPE 77616 Fig. 12 (B): W_o = 8, beta = 0.276, psi = 63.1, n = 6, lambda = 0.9, omega_o = 7.
# SI values chosen so that t* = sqrt(I/C) = 1 s (simulated seconds are dimensionless time) and
# L* = 2C/(eps a^2) = 1/300 m, hence zeta eps a L* = 12 kN:
#   W_o = 8 * 12 kN = 96 kN; M = zeta eps a I / (psi C) = 3.6e6 / 63.1 kg;
#   l_n = lambda * zeta eps L* / sigma = lambda * 2 mm; mu = beta / (gamma zeta) = 0.46;
#   rpm = omega_o * 60 / (2 pi).
/**:
  ros__parameters:
    bit:
      radius: 0.1
      blades: 6
      wear_flat_length_per_blade: 1.8e-3
      geometry_factor: 1.0
      force_ratio: 0.6
    rock:
      intrinsic_specific_energy: 60.0e6
      contact_stress: 60.0e6
      friction_coefficient: 0.46
    string:
      mass: 57052.29793977813
      inertia: 1000.0
      torsional_stiffness: 1000.0
      submerged_weight: 500000.0
    surface:
      rpm: 66.84507609859604
      wob: 96000.0
    sim:
      initial_state: steady
      perturbation: 1.0e-3
