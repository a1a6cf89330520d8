# Start-up off bottom: from rest, the surface ramped to the setpoint over 10 s, the bit hanging off bottom.
- {t: 0, rpm: 0}
- {t: 1, rpm: 60, ramp: 10}
