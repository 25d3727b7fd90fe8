# Parameters of the mujoco_sim_bridge node(s). Loaded with --params-file by the launcher.
/**:
  ros__parameters: {}
