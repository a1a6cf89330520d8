"""The RGD model core: numpy only, no ROS."""
