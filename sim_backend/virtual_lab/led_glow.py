"""The robots' LED glow on a colour frame: a Gaussian spot per robot, added for all at once.

Each spot holds the energy of its channel's level (``ArenaScene.led_level_energy`` floor-white
x mm^2 per kilolib level at full duty) spread by the LED's own spot and the sensor's blur,
scaled by the sensor's light field and the channel's white balance, and clipped at 255 (a
bright LED on a white margin saturates, as glare does). Spots are summed where they overlap.
"""

from __future__ import annotations

import numpy as np

SPOT_REACH = 3.5  # a spot is drawn out to this many standard deviations


def add_glows(
    image: np.ndarray, centres_px: np.ndarray, sigma_px: np.ndarray, energy: np.ndarray
) -> None:
    """Add spots to a uint8 colour image (H x W x C, in place): centres (N, 2) px, sigmas
    (N,) px, energy (N, C) grey levels x px^2; no loop over robots."""
    lit = np.flatnonzero(energy.max(axis=1) > 0)
    if len(lit) == 0:
        return
    centres, sigma, energy = centres_px[lit], sigma_px[lit], energy[lit]
    h, w, depth = image.shape
    reach = int(np.ceil(SPOT_REACH * sigma.max()))
    steps = np.arange(-reach, reach + 1)
    xs = np.rint(centres[:, 0])[:, None, None] + steps[None, None, :]
    ys = np.rint(centres[:, 1])[:, None, None] + steps[None, :, None]
    dx, dy = xs - centres[:, 0, None, None], ys - centres[:, 1, None, None]
    s2 = (sigma**2)[:, None, None]
    spot = np.exp(-(dx**2 + dy**2) / (2 * s2)) / (2 * np.pi * s2)  # (N, P, P), unit energy
    inside = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    inside = np.broadcast_to(inside, spot.shape)
    flat = (ys * w + xs).astype(np.int64)
    flat = np.broadcast_to(flat, spot.shape)[inside]
    pixels, where = np.unique(flat, return_inverse=True)
    view = image.reshape(-1, depth)
    for c in range(depth):
        values = (spot * energy[:, c, None, None])[inside]
        added = np.bincount(where, weights=values, minlength=len(pixels))
        view[pixels, c] = np.clip(np.rint(view[pixels, c] + added), 0, 255).astype(np.uint8)
