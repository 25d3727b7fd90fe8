"""Shared pieces of the MIT Humanoid walking stack: contract, robot configuration, launcher."""
