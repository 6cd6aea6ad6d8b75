"""The paper's three plants: 3D pendulum, spherical pendulum, quadrotor-load."""

from .pendulum3d import Pendulum3D
from .quadrotor_load import QuadrotorLoad
from .spherical_pendulum import SphericalPendulum

__all__ = ["Pendulum3D", "SphericalPendulum", "QuadrotorLoad"]
