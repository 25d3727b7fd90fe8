"""MuJoCo simulation of the MIT Humanoid with the 1 kHz joint PD loop, behind the hardware bridge's interface."""
