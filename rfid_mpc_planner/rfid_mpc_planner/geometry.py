"""Geometry of one straight drive relative to a target, vectorised (ROS-free, numpy only).

A window turns the robot by ``h`` and then drives ``d`` straight. Seen from the robot after
the turn, a target at range ``r`` and bearing ``b`` lies at ``rel = b - h``: ``along`` it the
distance ``r cos(rel)`` and ``cross`` it ``r sin(rel)``. These are the only formulas the
solver, its candidates and the robust mode use for circles round the target (the stop
circle, the stand-off, the clearance), so each is written here once. Every function
broadcasts over numpy arrays.
"""

from __future__ import annotations

import numpy as np


def track(r: np.ndarray, rel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Along-track distance and squared cross-track distance of a target at ``rel``."""
    return r * np.cos(rel), (r * np.sin(rel)) ** 2


def entry_distance(along: np.ndarray, cross2: np.ndarray, rho: float) -> np.ndarray:
    """Drive after which the robot first comes ``rho`` from the target.

    Where the line misses the circle of radius ``rho`` this is the along-track distance
    (the closest point of the line).
    """
    return along - np.sqrt(np.maximum(rho * rho - cross2, 0.0))


def closest_approach(r: np.ndarray, rel: np.ndarray, d: np.ndarray,
                     r_end: np.ndarray) -> np.ndarray:
    """Smallest range to the target along a drive of ``d`` that ends at range ``r_end``."""
    along = r * np.cos(rel)
    return np.where(along <= 0.0, r, np.where(along >= d, r_end, r * np.abs(np.sin(rel))))


def band_edges(r: np.ndarray, b: np.ndarray, d: np.ndarray | float,
               rho: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """The two turns after which a drive of ``d`` ends exactly ``rho`` from the target.

    Both are ``b`` itself where no turn does (no drive of ``d`` from range ``r`` can end on
    that circle, or ``r`` or ``d`` is zero): aiming at the target is then the candidate.
    """
    with np.errstate(divide='ignore', invalid='ignore'):
        c = (r * r + d * d - rho * rho) / (2.0 * r * d)
    valid = np.abs(c) <= 1.0   # false for nan and inf too
    rel = np.where(valid, np.arccos(np.where(valid, c, 1.0)), 0.0)
    return b - rel, b + rel


def tangents(r: np.ndarray, b: np.ndarray, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """The two headings whose straight line passes ``rho`` from the target (``b`` if inside)."""
    valid = r > rho
    rel = np.arcsin(np.where(valid, rho / np.where(valid, r, 1.0), 0.0))
    return b - rel, b + rel
