# Tagging bottom: rotating off bottom at 60 rpm, then the string slacked off over 20 s to 80 kN of applied
# weight (hook load W_s - 80 kN); the bit tags bottom and drilling follows with the drag between hook and bit.
- {t: 0, rpm: 60, wob: 0}
- {t: 30, wob: 80000, ramp: 20}
