"""A minimal LeRobot policy plugin (type ``uav_evaltest``) to test checkpoint loading end to end."""
