"""The model layer's error: a robot, URDF or description that cannot be used."""


class RobotError(ValueError):
    """A robot, URDF or description that cannot be used; the message says what and how to fix it."""
