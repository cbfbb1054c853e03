"""The window of ``render_mode="human"``: each frame of the ``rgb_array`` renderer shown with
pygame, an optional dependency (``pip install "quadenv[human]"``), at the env's ``render_fps``."""

from __future__ import annotations

import importlib.util

import numpy as np
from gymnasium.error import DependencyNotInstalled

HINT = 'render_mode="human" shows frames with pygame: pip install "quadenv[human]" (or pygame)'


def check_window() -> None:
    """``DependencyNotInstalled`` unless pygame can be imported (checked when the env is made,
    so that a missing window never surfaces at the first reset)."""
    if importlib.util.find_spec("pygame") is None:
        raise DependencyNotInstalled(f"pygame is not installed; {HINT}, or use render_mode='rgb_array'")


class Window:
    """A pygame window of the frames' size, shown at ``fps`` frames per second."""

    def __init__(self, shape: tuple[int, ...], fps: int) -> None:
        import pygame

        self._pygame = pygame
        pygame.display.init()
        self._surface = pygame.display.set_mode((shape[1], shape[0]))
        pygame.display.set_caption("quadenv")
        self._clock = pygame.time.Clock()
        self._fps = fps

    def show(self, frame: np.ndarray) -> None:
        pygame = self._pygame
        self._surface.blit(pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2))), (0, 0))
        pygame.event.pump()
        self._clock.tick(self._fps)
        pygame.display.flip()

    def close(self) -> None:
        self._pygame.display.quit()
