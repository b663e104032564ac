"""Boat-side code: drivers (simulator, MAVLink) and the on-board node.

The driver interface and the nodes arrive with the boats issue; this package
is part of the build so that ``hqp-caging boat`` can live here.
"""

__all__: list[str] = []
