# A soft top drive, tuned the SoftSpeed way for the default field string (config/default.yaml):
#   Kp = 4 zeta_p            = 4 * 295.94 N m s/rad           = 1183.76 N m s/rad
#   Ki = (2 pi f_t)^2 I_TD   with f_t = 1 / (2 pi t*), t* = 0.37094 s:  2900 / 0.37094^2 = 21076.3 N m/rad
# The other parameters keep their defaults (the field case); layer it on another file with a
# second --params-file for the node. Its measured effect is in the README ("Testing a controller").
/**:
  ros__parameters:
    top_drive:
      model: pi
      inertia: 2900.0
      kp: 1183.76
      ki: 21076.3
      max_torque: 60000.0
      min_torque: -60000.0
