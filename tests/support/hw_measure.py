"""Measurements taken on the generated solids themselves (not on the layout's numbers)."""

from __future__ import annotations

from build123d import GeomType, Solid

AXLE_PIN_BORE_R_MM = 2.5 + 0.2  # the 5 mm axle pin turns in a hub bore with the clearance
AXLE_PIN_HOLE_R_MM = 2.5  # and is pressed into the fork arm's hole


def cylinder_axes(
    solid: Solid, radius: float, tol: float = 1e-3
) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """(point, direction) of every cylindrical face of the given radius."""
    axes = []
    for f in solid.faces():
        if f.geom_type == GeomType.CYLINDER and f.radius is not None and abs(f.radius - radius) < tol:
            a = f.axis_of_rotation
            axes.append((tuple(a.position), tuple(a.direction)))
    return axes


def y_axis_x(solid: Solid, radius: float) -> float:
    """X of the single Y-parallel axis of the cylinders of that radius."""
    xs = {round(p[0], 6) for p, d in cylinder_axes(solid, radius) if abs(abs(d[1]) - 1) < 1e-9}
    assert len(xs) == 1, f"expected one axis of radius {radius}, found {xs}"
    return xs.pop()
