"""drill_sim: a ROS 2 simulator of drilling dynamics after the RGD bit-rock model (SPE 77616)."""
