# The 3000 m distributed string at 120 rpm / 80 kN (config/field_3000m_distributed.yaml): stick-slip
# under the ideal drive. Held for 120 s, which is where drill_sim_controller --mode torque_feedback
# is switched on (-p enable_at_time:=60.0 in the README's recipe), then the same setpoints to 240 s.
- {t: 0, rpm: 120, wob: 80000}
- {t: 240, rpm: 120}
