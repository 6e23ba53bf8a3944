"""vtol-sitl for pytest: start a SITL vehicle on free ports, read its releases."""
from .sitl import Sitl, binary, release_excursion, start_sitl, wait_for_release

__all__ = ["Sitl", "binary", "release_excursion", "start_sitl", "wait_for_release"]
