"""The cockpit's scene as plain arrays (numpy only, no viser, no rclpy): tube, chambers, rings, arrows, colours.

Everything is in `flop_base` [m]. The backbone is the driver's `backbone` (n points evenly spaced in
reference arc length over equal modules, DESIGN.md section 2), so module k spans the fractional
indices k (n - 1) / n_modules to (k + 1) (n - 1) / n_modules. The section frames are rotation-minimising
frames transported from R = I at the base (the published Path carries positions only; the twist about
the backbone is not drawn). Chamber i of a module runs at radius `chamber_offset` and angle
0, +120, -120 degrees about the local z axis measured from local x, as the pressure inputs do.
"""

from __future__ import annotations

import math
from typing import cast

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
CHAMBER_ANGLES = np.deg2rad([0.0, 120.0, -120.0])
#: colour of zero pressure (blue) and of pressure_max (red), RGB in [0, 1]; modules without data are grey
LOW_COLOR = np.array([0.20, 0.30, 0.80])
HIGH_COLOR = np.array([0.85, 0.10, 0.10])
NO_DATA_COLOR = np.array([0.7, 0.7, 0.7])


def checked_points(points: Array, what: str = 'backbone') -> Array:
    """Points as float64 (n, 3), n >= 2, all finite; ValueError naming `what` otherwise."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2:
        msg = f'`{what}` must have shape (n >= 2, 3), got {pts.shape}'
        raise ValueError(msg)
    if not np.all(np.isfinite(pts)):
        msg = f'`{what}` has non-finite entries'
        raise ValueError(msg)
    return pts


def section_frames(points: Array) -> Array:
    """Transported section frames along a polyline, shape (n, 3, 3): columns local x, y, z; z the tangent.

    Local x starts as the base x axis made normal to the first tangent (R = I for an arm starting
    along +z) and is carried along by projection onto each next normal plane (a rotation-minimising
    frame to first order in the turn between neighbouring points); y = z x x. Tangents are central
    differences (one-sided at the ends). A plain-float loop: ~30 us for the driver's 21 points.
    """
    pts = checked_points(points)
    tangents = np.gradient(pts, axis=0)
    norms = np.linalg.norm(tangents, axis=1, keepdims=True)
    tangents = np.where(norms > 1e-12, tangents / np.maximum(norms, 1e-12), np.array([0.0, 0.0, 1.0]))
    xs = []
    x = (1.0, 0.0, 0.0)
    rows = cast(list[list[float]], tangents.tolist())
    for tx, ty, tz in rows:
        dot = x[0] * tx + x[1] * ty + x[2] * tz
        px, py, pz = x[0] - dot * tx, x[1] - dot * ty, x[2] - dot * tz
        norm = math.sqrt(px * px + py * py + pz * pz)
        if norm < 1e-9:  # the tangent turned onto x (a 90 degree kink): any normal will do
            px, py, pz = (ty, -tx, 0.0) if abs(tz) < 0.9 else (0.0, tz, -ty)
            norm = math.sqrt(px * px + py * py + pz * pz)
        x = (px / norm, py / norm, pz / norm)
        xs.append(x)
    x_axes = np.array(xs)
    frames = np.empty((len(pts), 3, 3))
    frames[:, :, 0] = x_axes
    frames[:, :, 1] = np.cross(tangents, x_axes)
    frames[:, :, 2] = tangents
    return frames


def tube_mesh(points: Array, radius: float, sides: int = 16,
              frames: Array | None = None) -> tuple[Array, NDArray[np.uint32]]:
    """A closed-sided tube of `radius` [m] along the backbone: vertices (n sides, 3) [m], faces (2 (n-1) sides, 3).

    Vertex j of ring i is points[i] + radius (cos(2 pi j / sides) x_i + sin(2 pi j / sides) y_i) with
    x_i, y_i the section frame's axes (`frames`, as section_frames(points) returns; computed when None);
    faces wind counter-clockwise seen from outside.
    """
    pts = checked_points(points)
    if not (radius > 0 and sides >= 3):
        msg = f'tube needs radius > 0 and sides >= 3, got {radius!r}, {sides!r}'
        raise ValueError(msg)
    frames = section_frames(pts) if frames is None else frames
    angles = np.linspace(0.0, 2.0 * np.pi, sides, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (sides, 2)
    vertices = pts[:, None, :] + radius * np.einsum('sk,nck->nsc', ring, frames[:, :, :2])
    n = len(pts)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(sides), indexing='ij')
    a = i * sides + j
    b = i * sides + (j + 1) % sides
    c = a + sides
    d = b + sides
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    return vertices.reshape(-1, 3), faces.astype(np.uint32)


def resample(points: Array, fractions: Array) -> Array:
    """Points at fractional indices along the polyline (linear between points), shape (len(fractions), 3)."""
    pts = checked_points(points)
    f = np.clip(np.asarray(fractions, dtype=np.float64), 0.0, len(pts) - 1.0)
    low = np.minimum(np.floor(f).astype(int), len(pts) - 2)
    w = (f - low)[:, None]
    out: Array = (1.0 - w) * pts[low] + w * pts[low + 1]
    return out


def module_boundaries(n_points: int, n_modules: int) -> Array:
    """Fractional backbone indices of the module junctions and ends, shape (n_modules + 1,): 0, ..., n_points - 1."""
    if n_modules < 1 or n_points < 2:
        msg = f'need n_modules >= 1 and n_points >= 2, got {n_modules}, {n_points}'
        raise ValueError(msg)
    return np.linspace(0.0, n_points - 1.0, n_modules + 1)


def rings(points: Array, n_modules: int, radius: float, sides: int = 24, frames: Array | None = None) -> Array:
    """Line segments of a circle of `radius` at every module boundary (base, junctions, tip): (k sides, 2, 3) [m]."""
    pts = checked_points(points)
    where = module_boundaries(len(pts), n_modules)
    centres = resample(pts, where)
    frames = (section_frames(pts) if frames is None else frames)[np.rint(where).astype(int)]
    angles = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    circle = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    loops = centres[:, None, :] + radius * np.einsum('sk,nck->nsc', circle, frames[:, :, :2])
    return np.stack([loops[:, :-1], loops[:, 1:]], axis=2).reshape(-1, 2, 3)


def chamber_lines(points: Array, n_modules: int, offset: float,
                  frames: Array | None = None) -> tuple[Array, NDArray[np.int64]]:
    """The chamber axes as polylines at radius `offset` [m]: segments (m, 2, 3) [m] and each one's input index (m,).

    The input index is 3 k + i for chamber i of module k, the index into the flattened pressures.
    """
    pts = checked_points(points)
    frames = section_frames(pts) if frames is None else frames
    where = module_boundaries(len(pts), n_modules)
    segments, inputs = [], []
    for k in range(n_modules):
        lo, hi = int(np.floor(where[k])), int(np.ceil(where[k + 1]))
        for i, angle in enumerate(CHAMBER_ANGLES):
            local = offset * np.array([np.cos(angle), np.sin(angle), 0.0])
            line = pts[lo:hi + 1] + frames[lo:hi + 1] @ local
            segments.append(np.stack([line[:-1], line[1:]], axis=1))
            inputs.append(np.full(len(line) - 1, 3 * k + i))
    return np.concatenate(segments), np.concatenate(inputs)


def pressure_colors(pressures: Array, pressure_max: float) -> Array:
    """RGB in [0, 1] per pressure [Pa], shape (n, 3): blue at 0 to red at pressure_max (clipped), linear between."""
    if not pressure_max > 0:
        msg = f'`pressure_max` must be > 0, got {pressure_max!r}'
        raise ValueError(msg)
    p = np.asarray(pressures, dtype=np.float64)
    s = np.clip(np.nan_to_num(p, nan=0.0) / pressure_max, 0.0, 1.0)[:, None]
    out: Array = LOW_COLOR + (HIGH_COLOR - LOW_COLOR) * s
    return out


def module_colors(pressures: Array, n_modules: int, pressure_max: float) -> Array:
    """One RGB per module: the colour of its largest chamber pressure, shape (n_modules, 3)."""
    p = np.asarray(pressures, dtype=np.float64)
    if p.size != 3 * n_modules:
        return np.tile(NO_DATA_COLOR, (n_modules, 1))
    return pressure_colors(p.reshape(n_modules, 3).max(axis=1), pressure_max)


def arrow(origin: Array, force: Array, scale: float) -> Array:
    """Line segments of an arrow from origin [m] along force [N] * scale [m/N] with a two-barb head: (3, 2, 3).

    A zero force gives three zero-length segments at the origin (drawn as nothing).
    """
    o = np.asarray(origin, dtype=np.float64)
    v = np.nan_to_num(np.asarray(force, dtype=np.float64)) * scale
    end = o + v
    length = float(np.linalg.norm(v))
    if length < 1e-9:
        return np.stack([np.stack([o, o])] * 3)
    d = v / length
    side = np.cross(d, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-6:
        side = np.cross(d, [1.0, 0.0, 0.0])
    side /= np.linalg.norm(side)
    head = 0.25 * length
    barb1 = end - head * d + 0.5 * head * side
    barb2 = end - head * d - 0.5 * head * side
    return np.array([[o, end], [end, barb1], [end, barb2]])


def trail_colors(n: int, color: Array) -> Array:
    """Per-vertex colours (n - 1, 2, 3) of a trail polyline of n points fading from white (oldest) to color (newest)."""
    fade = np.linspace(0.0, 1.0, max(n, 2))[:, None]
    per_point = (1.0 - fade) + fade * np.asarray(color, dtype=np.float64)[None, :]
    return np.stack([per_point[:-1], per_point[1:]], axis=1)[: max(n - 1, 0)]
