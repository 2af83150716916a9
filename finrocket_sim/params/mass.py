"""The rocket's mass model: its parts, each with a mass and a geometry, and what they add
up to (total mass, centre of mass, inertia tensor about it), in SI units."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # only for the annotations: schema imports this module
    from finrocket_sim.params.schema import Params

__all__ = ["FIN_SPAN_AXES", "combine_parts", "mass_properties", "rocket_parts"]

# outward span axis of fin i in body axes: mounted at roll angle (i-1)*90 deg (exact values,
# so that no round-off leaks products of inertia into the model)
FIN_SPAN_AXES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def rocket_parts(p: Params) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """The rocket's parts as (name, mass [kg], centre (3,) [m], inertia about own centre (3,3)).

    Tube: thin-walled cylinder. Fins: thin rectangular plates in their mount planes.
    Servos: point masses. Roll race: thin ring about x at x=0. Ballast: point on the axis.
    """
    b, f, m = p.body, p.fins, p.parts
    out = []
    r = b.width / 2
    xc = b.x_nose - b.length / 2
    jt = b.tube_mass
    out.append(("tube", jt, np.array([xc, 0, 0.0]),
                np.diag([jt * r**2, jt * (r**2 / 2 + b.length**2 / 12),
                         jt * (r**2 / 2 + b.length**2 / 12)])))
    for i, rad in enumerate(FIN_SPAN_AXES):
        # thin plate: chord extent along x, span extent along `rad`; its mass sits at the CP
        jc, js = f.mass * f.chord**2 / 12, f.mass * f.span**2 / 12
        inertia = (jc * (np.eye(3) - np.outer([1.0, 0, 0], [1.0, 0, 0]))  # chord extent
                   + js * (np.eye(3) - np.outer(rad, rad)))  # span extent
        out.append((f"fin{i + 1}", f.mass, np.array([f.x_cp, 0, 0]) + f.r_cp * rad, inertia))
        out.append((f"servo{i + 1}", m.servo_mass,
                    np.array([m.servo_x, 0, 0]) + m.servo_r * rad, np.zeros((3, 3))))
    jr = m.race_mass * m.race_radius**2
    out.append(("roll_race", m.race_mass, np.zeros(3), np.diag([jr, jr / 2, jr / 2])))
    out.append(("ballast", m.ballast_mass, np.array([m.ballast_x, 0, 0]), np.zeros((3, 3))))
    return out


def mass_properties(p: Params) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass [kg], CM (3,) [m] and inertia (3,3) about the CM [kg m^2] of the rocket."""
    return combine_parts(rocket_parts(p))


def combine_parts(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], CM (3,) [m] and inertia about the CM (3,3) [kg m^2] of `rocket_parts` rows."""
    mass = sum(pm for _, pm, _, _ in parts)
    cm = sum(pm * c for _, pm, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for _, pm, c, jc in parts:
        d = c - cm
        inertia += jc + pm * (d @ d * np.eye(3) - np.outer(d, d))
    # mirror-image parts cancel only to round-off: clear what is below 1e-12 of the trace
    # (so that exact symmetries, e.g. zero products of inertia, stay exact downstream)
    inertia[np.abs(inertia) < 1e-12 * np.trace(inertia)] = 0.0
    cm[np.abs(cm) < 1e-12] = 0.0
    return mass, cm, inertia
