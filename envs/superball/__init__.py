"""The SUPERball six-bar tensegrity robot."""

from envs.superball.params import HARDWARE, HEAVY, LAGGED, NORMAL, ROBOTS, SuperBallParams

__all__ = ["SuperBallParams", "NORMAL", "HEAVY", "HARDWARE", "LAGGED", "ROBOTS"]
