# A hard stringer on the default field case: drilling at 60 rpm and 80 kN, the bit meets rock twice as hard
# (intrinsic specific energy and contact stress doubled) at 40 s for 10 s, then the formation of before.
- {t: 0, rpm: 60, wob: 80000}
- {t: 40, rock.intrinsic_specific_energy: 120.0e6, rock.contact_stress: 120.0e6}
- {t: 50, rock.intrinsic_specific_energy: 60.0e6, rock.contact_stress: 60.0e6}
