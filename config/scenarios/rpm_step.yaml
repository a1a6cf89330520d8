# Stick-slip at 60 rpm and 80 kN on the default field case, then the rpm raised to 180 over 5 s.
# Sticking ends after the step; the model has no damping, so a torsional oscillation remains.
- {t: 0, rpm: 60, wob: 80000}
- {t: 30, rpm: 180, ramp: 5}
