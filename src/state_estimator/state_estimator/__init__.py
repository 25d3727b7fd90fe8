"""Contact-aware linear Kalman filter for the base state of a biped."""
