# Parameters of the rl_locomotion_policy node(s). Loaded with --params-file by the launcher.
/**:
  ros__parameters: {}
