"""sb3-mavsn: multi-agent embodied visual semantic navigation for Stable-Baselines3."""

__version__ = "0.1.0"
