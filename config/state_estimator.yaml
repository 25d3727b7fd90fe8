# Parameters of the state_estimator node(s). Loaded with --params-file by the launcher.
/**:
  ros__parameters: {}
