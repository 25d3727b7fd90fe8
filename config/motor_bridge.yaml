# Parameters of the motor_bridge node(s). Loaded with --params-file by the launcher.
/**:
  ros__parameters: {}
