"""The teleoperation window: what the human pilot sees while flying.

As in the thesis, the pilot sees only the drone's forward camera, limited to the 4 m sensor
range: the depth image in false colour (near = warm, far or nothing within range = dark blue)
and the semantic image in the :data:`SEMANTIC_COLORS` palette, side by side and upscaled, with a
HUD (scene, sim time, coverage, the action being flown, a colour legend and the controls).
Between episodes the window shows a start screen. No RGB view: the ray-cast camera has none and
a GL renderer is not assumed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import pygame

from uav_lerobot.scenes.semantics import SEMANTIC_COLORS, SEMANTIC_NAMES

Color = tuple[int, int, int]
_PALETTE = np.array(SEMANTIC_COLORS, dtype=np.uint8)
_BACKGROUND: Color = (20, 20, 24)
_TEXT: Color = (235, 235, 235)
_DIM: Color = (160, 160, 170)
_WARN: Color = (255, 90, 70)
_FONT_PX = 20
_LINE_PX = 22
_PAD = 8
_MIN_WIDTH = 760  # room for the HUD's help line at small scales


def depth_to_rgb(depth: np.ndarray, max_range: float = 4.0) -> np.ndarray:
    """False-colour ``(H, W, 3)`` uint8 RGB for a depth image in metres (turbo, near = red)."""
    nearness = 1.0 - np.clip(depth / max_range, 0.0, 1.0)
    bgr = cv2.applyColorMap(np.round(nearness * 255.0).astype(np.uint8), cv2.COLORMAP_TURBO)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def semantic_to_rgb(semantic: np.ndarray) -> np.ndarray:
    """False-colour ``(H, W, 3)`` uint8 RGB for a class-id image (``SEMANTIC_COLORS``)."""
    return _PALETTE[semantic]


def _to_surface(rgb: np.ndarray, scale: int) -> pygame.Surface:
    big = np.ascontiguousarray(np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1))
    return pygame.image.frombuffer(big.tobytes(), (big.shape[1], big.shape[0]), "RGB")


@dataclass(frozen=True)
class FlightHud:
    """What the HUD reports during a flight step."""

    scene: str
    episode: int
    time_s: float
    coverage: float
    forward: float
    yaw_rate: float
    warning: str = ""

    def status_line(self) -> str:
        """One line: scene, episode, sim time, coverage and the action (yaw + = left)."""
        side = "left" if self.yaw_rate > 0 else "right" if self.yaw_rate < 0 else "straight"
        return (
            f"{self.scene}  episode {self.episode}  t {self.time_s:6.1f} s  "
            f"coverage {100.0 * self.coverage:5.1f} %  forward {self.forward:4.2f}  "
            f"yaw {self.yaw_rate:+5.2f} ({side})"
        )


class TeleopView:
    """A pygame window showing the camera view, the HUD, or the start screen.

    Args:
        scale: integer upscaling of the 64x48 camera images.
        help_lines: the device's controls, printed under the view and on the start screen.
        title: the window caption.
        max_range: depth at which the depth colour map saturates (the sensor range).
        image_shape: ``(height, width)`` of the camera images.
    """

    def __init__(
        self,
        scale: int = 8,
        help_lines: Sequence[str] = (),
        title: str = "uav-lerobot teleop",
        max_range: float = 4.0,
        image_shape: tuple[int, int] = (48, 64),
    ) -> None:
        if scale < 1:
            raise ValueError(f"window scale must be an integer >= 1, got {scale}")
        self.scale = int(scale)
        self.help_lines = tuple(help_lines)
        self.max_range = float(max_range)
        self.panel_size = (image_shape[1] * self.scale, image_shape[0] * self.scale)
        self.panel_top = _LINE_PX + _PAD
        hud_lines = 2 + len(self.help_lines)  # status, legend, help
        width = max(2 * self.panel_size[0] + _PAD, _MIN_WIDTH)
        height = self.panel_top + self.panel_size[1] + _PAD + hud_lines * _LINE_PX + _PAD
        pygame.display.init()
        pygame.font.init()
        self.surface = pygame.display.set_mode((width, height))
        pygame.display.set_caption(title)
        self._font = pygame.font.Font(None, _FONT_PX)
        self._big_font = pygame.font.Font(None, 2 * _FONT_PX)

    @property
    def depth_origin(self) -> tuple[int, int]:
        """Top-left pixel of the depth panel in the window."""
        return (0, self.panel_top)

    @property
    def semantic_origin(self) -> tuple[int, int]:
        """Top-left pixel of the semantic panel in the window."""
        return (self.panel_size[0] + _PAD, self.panel_top)

    def _text(
        self, text: str, pos: tuple[int, int], color: Color = _TEXT, big: bool = False
    ) -> int:
        """Draw one line of text; returns its width in pixels."""
        rendered = (self._big_font if big else self._font).render(text, True, color)
        self.surface.blit(rendered, pos)
        return rendered.get_width()

    def _legend(self, y: int) -> None:
        x = _PAD
        x += self._text("depth: near", (x, y), _DIM) + 4
        ramp = depth_to_rgb(np.linspace(0.0, self.max_range, 64, dtype=np.float32)[None, :])
        bar = pygame.transform.scale(_to_surface(ramp, 1), (96, _FONT_PX - 6))
        self.surface.blit(bar, (x, y + 2))
        x += 100
        x += self._text(f"{self.max_range:g} m", (x, y), _DIM) + 24
        for name, color in zip(SEMANTIC_NAMES, SEMANTIC_COLORS, strict=True):
            pygame.draw.rect(self.surface, color, (x, y + 2, 14, 14))
            pygame.draw.rect(self.surface, _DIM, (x, y + 2, 14, 14), 1)
            x += 18 + self._text(name, (x + 18, y), _DIM) + 14

    def draw_flight(self, depth: np.ndarray, semantic: np.ndarray, hud: FlightHud) -> None:
        """Show the depth and semantic views side by side with the HUD under them."""
        self.surface.fill(_BACKGROUND)
        self._text(f"depth (0-{self.max_range:g} m)", (_PAD, _PAD // 2), _DIM)
        self._text("semantics", (self.semantic_origin[0] + _PAD, _PAD // 2), _DIM)
        depth_rgb = depth_to_rgb(depth, self.max_range)
        self.surface.blit(_to_surface(depth_rgb, self.scale), self.depth_origin)
        self.surface.blit(_to_surface(semantic_to_rgb(semantic), self.scale), self.semantic_origin)
        y = self.panel_top + self.panel_size[1] + _PAD
        self._text(hud.status_line(), (_PAD, y))
        if hud.warning:
            self._text(hud.warning, (_PAD, self.panel_top + _PAD), _WARN, big=True)
        y += _LINE_PX
        self._legend(y)
        for line in self.help_lines:
            y += _LINE_PX
            self._text(line, (_PAD, y), _DIM)
        pygame.display.flip()

    def draw_start(self, title: str, lines: Sequence[str]) -> None:
        """Show the between-episodes screen: a title, status lines and the controls."""
        self.surface.fill(_BACKGROUND)
        y = self.panel_top + _PAD
        self._text(title, (2 * _PAD, y), big=True)
        y += 2 * _LINE_PX
        for line in lines:
            self._text(line, (2 * _PAD, y))
            y += _LINE_PX
        for line in self.help_lines:
            y += _LINE_PX
            self._text(line, (2 * _PAD, y), _DIM)
        pygame.display.flip()

    def close(self) -> None:
        """Close the window."""
        pygame.display.quit()
