"""mccb: Multi-Coordinate Cost Balancing (Ravichandar et al., ICRA 2019).

Learn a point-to-point skill from a few demonstrations and reproduce it under
new start, goal and via points, keeping its shape in Cartesian, tangent and
Laplacian coordinates at once.
"""

from __future__ import annotations

__version__ = "0.1.0"
