# Tagging bottom as a driller does (docs/rig.md), from sim.initial_state: off_bottom (the bit 0.5 m above the rock):
# rotating off bottom at 60 rpm, the weight indicator zeroed at 20 s, then the autodriller (hoist.controller: wob)
# eases the block in (0.001 m/s^2) and lowers it at its ROP limit of 30 m/h towards 80 kN, tags at about 94 s and
# takes the weight; at 110 s the ROP limit opens to 60 m/h (the acceleration limit to 0.2 m/s^2) for drilling. Under the force hook (hoist.model: force) the weight is slacked off over
# 20 s from 30 s instead, the bit falls onto the rock, and the drawworks' keys are refused and counted.
- {t: 0, rpm: 60, wob: 0}
- {t: 20, zero_wob: true, hoist.max_rop: 30, hoist.max_acceleration: 0.001, hoist.controller: wob}
- {t: 30, wob: 80000, ramp: 20}
- {t: 110, hoist.max_rop: 60, hoist.max_acceleration: 0.2}
