# A connection (docs/rig.md), for a params file with the drawworks (hoist.model: drawworks) and, if it has them, the
# pumps (pumps.model: hydraulics; without them the flow keys are refused and counted). Drilling on the autodriller at
# 60 rpm and 80 kN, the driller picks the bit up 1 m off bottom (at 0.05 m/s for 20 s), stops the rotation over
# 10 s and the pumps, sets the slips for the 120 s of a connection (the added stand is not modelled: the string keeps
# its length), releases them, starts the pumps, restarts the rotation off bottom over 60 s (the start-up of a field
# connection), lowers the block at 30 m/h onto bottom (the autodriller's ROP limit) and the autodriller takes the
# weight; the ROP limit opens to 60 m/h once on bottom.
- {t: 0, rpm: 60, wob: 80000, flow: 2000, hoist.controller: wob}
- {t: 30, hoist.controller: none, block_velocity: -0.05}
- {t: 50, block_velocity: 0}
- {t: 50, rpm: 0, ramp: 10}
- {t: 65, flow: 0}
- {t: 80, slips: true}
- {t: 200, slips: false}
- {t: 205, flow: 2000}
- {t: 235, rpm: 60, ramp: 60}
- {t: 300, zero_wob: true, hoist.max_rop: 30, hoist.controller: wob}
- {t: 460, hoist.max_rop: 60}
