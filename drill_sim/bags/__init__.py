"""rosbag2 bags in MCAP: writing, reading, and the simulator's own records in them."""
