# The default field case at 150 rpm (above the axial instability bound of 126 rpm): the weight
# is raised from 60 kN to 100 kN over 2 s; mean WOB follows, depth of cut and torque rise.
- {t: 0, rpm: 150, wob: 60000}
- {t: 30, wob: 100000, ramp: 2}
