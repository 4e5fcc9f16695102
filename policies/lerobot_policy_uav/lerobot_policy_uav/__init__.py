"""LeRobot policy plugin for uav-lerobot. `uav_bc` and `uav_sac` land with their issues."""
