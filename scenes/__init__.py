"""Virtual environments rendered by the haptic loop (walls, dampers, a steer-by-wire wheel).

Each scene will be an MJCF file plus a small Python module; none exists yet.
"""
