# The 3000 m distributed string at 120 rpm / 80 kN (config/field_3000m_distributed.yaml), started from
# rest: stick-slip under the ideal drive. drill_sim_controller --mode torque_feedback comes on at 60 s
# (-p enable_at_time:=60.0 in the README's recipe); the same setpoint holds to 150 s.
- {t: 0, rpm: 120, wob: 80000}
- {t: 150, rpm: 120}
