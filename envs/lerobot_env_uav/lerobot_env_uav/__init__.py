"""LeRobot env plugin for uav-lerobot. The `uav_explore` EnvConfig lands with the BC-policy issue."""
