"""The supermarket tables' model (the twin builds it; navigation's maps and docking match it):
a top of the scenario's size on four cylindrical legs."""

TABLE_TOP_THICKNESS_M = 0.04
"""Thickness of a table top, m."""
TABLE_LEG_RADIUS_M = 0.025
"""Radius of a table leg, m."""
TABLE_LEG_INSET_M = 0.06
"""Distance of a leg's axis inside the top's corner along both table axes, m."""
