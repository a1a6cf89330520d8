# 3000 m of the same 5" drill pipe as a wave-carrying body (docs/distributed.md) on the default collars and bit,
# at 120 rpm and 80 kN: the pipe's inertia (280 kg m^2) is twice the BHA's, the first torsional mode is
# 0.21 Hz. The mud damps the pipe lightly (0.01 N m s/rad per m: a torsional wave keeps
# exp(-0.01 * 3000 / (2 * 295.94)) = 95 % of its amplitude over one travel), and the string starts
# from rest, as a connection does: under the ideal drive it then sticks and keeps sticking (a limit
# cycle; from the steady start this damped string drills smoothly). A lossless pipe defeats any
# torque feedback that lags its measurement (README, "The 3000 m string under torque feedback").
# config/scenarios/controller_3000m.yaml drives the controller test.
/**:
  ros__parameters:
    bit:
      radius: 0.108
      blades: 6
      wear_flat_length_per_blade: 1.2e-3
      geometry_factor: 1.0
      force_ratio: 0.6
    rock:
      intrinsic_specific_energy: 60.0e6
      contact_stress: 60.0e6
      friction_coefficient: 0.6
    string:
      pipe_outer_diameter: 0.127
      pipe_inner_diameter: 0.1086
      pipe_length: 3000.0
      bha_outer_diameter: 0.17145
      bha_inner_diameter: 0.0714
      bha_length: 200.0
      steel_density: 7850.0
      shear_modulus: 79.0e9
      mud_density: 1200.0
      mass: 0.0
      inertia: 0.0
      torsional_stiffness: 0.0
      submerged_weight: 0.0
      torsional_damping: 0.0
      axial_damping: 0.0
      model: distributed
      youngs_modulus: 207.0e9
      pipe_torsional_damping: 0.01
      pipe_axial_damping: 0.0
    surface:
      rpm: 120.0
      wob: 80000.0
    sim:
      time_step: 0.0
      publish_rate: 100.0
      real_time_factor: 1.0
      initial_state: rest
      perturbation: 1.0e-3
    limits:
      max_rpm: 400.0
      max_hook_load: 0.0
    record:
      path: ""
    top_drive:
      model: ideal
      inertia: 2900.0
      kp: 0.0
      ki: 0.0
      max_torque: 60000.0
      min_torque: -60000.0
