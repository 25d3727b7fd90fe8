# Parameters of the lip_footstep_planner node(s). Loaded with --params-file by the launcher.
/**:
  ros__parameters: {}
