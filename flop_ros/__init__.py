"""flop_ros: a ROS 2 emulator of the STIFF-FLOP soft pneumatic continuum manipulator."""
