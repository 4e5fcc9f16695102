"""Human pilots: fly the drone with a gamepad or the keyboard through a pygame window.

Both pilots implement :class:`~uav_lerobot.experts.base.Pilot` with ``realtime = True`` (the
recorder paces the simulation to 4 Hz wall-clock) and share :class:`TeleopPilot`, which owns the
window (:mod:`uav_lerobot.experts.teleop_view`), the event pump and the episode controls. All
input comes from pygame events, so tests drive the pilots headless (``SDL_VIDEODRIVER=dummy``)
with ``pygame.event.post``.

Why not LeRobot's teleoperators (``lerobot.teleoperators.gamepad`` / ``keyboard``):

- ``KeyboardTeleop`` and ``gamepad_utils.KeyboardController`` read keys through ``pynput``, a
  global listener that needs an X11 display (not Wayland, not headless, Accessibility permission
  on macOS) and cannot be driven by injected events. The pilot already has a focused pygame
  window that receives key-down/up events, so keys are read from it. The episode keys follow
  LeRobot's convention: Enter = success (save), Backspace = failure (discard), Esc = quit.
- ``GamepadController`` opens ``Joystick(0)`` with raw axis numbers (which differ between
  Linux and Windows drivers for the right stick), consumes every pygame event in ``update()``
  with its own button meanings (Y success, A failure, X re-record), and its ``stop()`` calls
  ``pygame.quit()``, which would close this window. Here SDL's GameController API maps any
  known pad to the Xbox layout; raw joysticks fall back to the Linux Xbox numbering. The
  deadzone default (0.1) is LeRobot's, rescaled so the action does not jump at its edge.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # before pygame is first imported

import numpy as np  # noqa: E402

with warnings.catch_warnings():  # pygame 2.6's pkgdata imports the deprecated pkg_resources
    warnings.filterwarnings("ignore", "pkg_resources is deprecated", UserWarning)
    import pygame
from pygame._sdl2 import controller as sdl_controller  # noqa: E402

from uav_lerobot.experts.base import EpisodeControl, Pilot  # noqa: E402
from uav_lerobot.experts.teleop_view import FlightHud, TeleopView  # noqa: E402

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv

#: The recorder's pacing is 4 Hz; the start screen polls input at about 30 Hz.
DEFAULT_POLL_INTERVAL_S = 1.0 / 30.0
_AXIS_MAX = 32767.0  # SDL GameController axes are int16


class Command(Enum):
    """What a key or button press asks for."""

    START = "start"
    SAVE = "save"
    DISCARD = "discard"
    QUIT = "quit"


@dataclass(frozen=True)
class Bindings:
    """Which key or button codes start, save, discard and quit."""

    start: tuple[int, ...]
    save: tuple[int, ...]
    discard: tuple[int, ...]
    quit: tuple[int, ...]

    def resolve(self, code: int, waiting: bool) -> Command | None:
        """The command a press means: START or QUIT on the start screen, SAVE, DISCARD or QUIT
        in flight; ``None`` when it means nothing there (a code may be in several groups)."""
        if code in self.quit:
            return Command.QUIT
        if waiting:
            return Command.START if code in self.start else None
        if code in self.discard:
            return Command.DISCARD
        if code in self.save:
            return Command.SAVE
        return None


class TeleopPilot(ABC):
    """Shared part of the human pilots: window, event pump, start screen, episode controls.

    Subclasses set ``kind``, ``bindings``, ``help_lines`` and ``start_hint`` and implement
    :meth:`_handle` (update their input state from one event, returning the key or button
    pressed, if any) and :meth:`_next_action`.
    """

    kind = "teleop"
    realtime = True
    bindings: Bindings
    help_lines: tuple[str, ...]
    start_hint: str

    def __init__(
        self, window_scale: int = 8, poll_interval_s: float = DEFAULT_POLL_INTERVAL_S
    ) -> None:
        self.poll_interval_s = float(poll_interval_s)
        self.view = TeleopView(
            window_scale, self.help_lines, title=f"uav-lerobot teleop ({self.kind})"
        )
        self.episodes = 0
        self._waiting = False
        self._start = False
        self._quit = False
        self._control = EpisodeControl.CONTINUE
        self._last_episode: tuple[float, float] | None = None  # (time_s, coverage)

    # ------------------------------------------------------------------ device hooks
    @abstractmethod
    def _handle(self, event: pygame.event.Event) -> int | None:
        """Update the input state from one event; the key or button code pressed, if any."""

    @abstractmethod
    def _next_action(self) -> tuple[float, float]:
        """``(forward, yaw_rate)`` for this step from the input state."""

    @abstractmethod
    def _reset_input(self) -> None:
        """Forget per-episode input state (action smoothing)."""

    def _warning(self) -> str:
        """A problem to show over the view (a disconnected device); empty if none."""
        return ""

    # ------------------------------------------------------------------ events
    def _pump(self) -> None:
        """Process every pending pygame event."""
        for event in pygame.event.get():
            if event.type == pygame.QUIT:  # the window was closed
                self._quit = True
                continue
            code = self._handle(event)
            command = None if code is None else self.bindings.resolve(code, self._waiting)
            if command is Command.QUIT:
                self._quit = True
            elif command is Command.START:
                self._start = True
            elif command is not None:
                self._control = EpisodeControl(command.value)

    # ------------------------------------------------------------------ Pilot protocol
    def wait_for_start(self) -> bool:
        """Show the start screen and poll input until start (True) or quit (False)."""
        self._waiting, self._start = True, False
        title = f"Episode {self.episodes + 1}: {self.start_hint}"
        lines: list[str] = []
        if self._last_episode is not None:
            t, coverage = self._last_episode
            lines.append(f"last episode: {t:.1f} s, coverage {100.0 * coverage:.1f} %")
        try:
            while True:
                self._pump()
                if self._quit:
                    return False
                if self._start:
                    return True
                self.view.draw_start(title, lines)
                time.sleep(self.poll_interval_s)
        finally:
            self._waiting = False

    def reset(self, env: ExploreEnv) -> None:
        """Start a new episode: drop stale requests and ramp the action from rest."""
        self._control = EpisodeControl.CONTINUE
        self._reset_input()
        self.episodes += 1

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """Read the input, redraw the camera view and HUD, and return ``(forward, yaw_rate)``."""
        self._pump()
        forward, yaw_rate = self._next_action()
        action = np.array(
            [np.clip(forward, 0.0, 1.0), np.clip(yaw_rate, -1.0, 1.0)], dtype=np.float32
        )
        rt = env.runtime
        # The env exposes no public step counter; its episode state is the time source.
        time_s = env.elapsed_s
        coverage = rt.grid.coverage
        self._last_episode = (time_s, coverage)
        depth, semantic = env.camera_image()
        hud = FlightHud(
            rt.name,
            self.episodes,
            time_s,
            coverage,
            float(action[0]),
            float(action[1]),
            self._warning(),
        )
        self.view.draw_flight(depth, semantic, hud)
        return action

    def control(self) -> EpisodeControl:
        """The latest save/discard request since the last call, or QUIT (sticky)."""
        self._pump()
        if self._quit:
            return EpisodeControl.QUIT
        control, self._control = self._control, EpisodeControl.CONTINUE
        return control

    def close(self) -> None:
        """Close the window."""
        self.view.close()


# ---------------------------------------------------------------------- keyboard
def _ramp(value: float, target: float, step: float) -> float:
    """Move ``value`` towards ``target`` by at most ``step``."""
    return value + float(np.clip(target - value, -step, step))


class KeyboardPilot(TeleopPilot):
    """Fly with the keyboard (the window must have focus); held keys ramp the action.

    W / Up: forward; A / Left and D / Right: turn left / right; S / Down: brake (forward drops
    to 0 at once). Space or Enter: start an episode; in flight Enter saves it, Backspace
    discards it; Esc (or closing the window) quits.

    Args:
        window_scale: upscaling of the camera view.
        ramp: change of each action component per step while a key is held or released
            (0.5: full speed after two 0.25 s steps); 1 disables smoothing.
        poll_interval_s: start-screen polling interval.
    """

    kind = "keyboard"
    bindings = Bindings(
        start=(pygame.K_SPACE, pygame.K_RETURN, pygame.K_KP_ENTER),
        save=(pygame.K_RETURN, pygame.K_KP_ENTER),
        discard=(pygame.K_BACKSPACE,),
        quit=(pygame.K_ESCAPE,),
    )
    FORWARD_KEYS = frozenset((pygame.K_w, pygame.K_UP))
    BRAKE_KEYS = frozenset((pygame.K_s, pygame.K_DOWN))
    LEFT_KEYS = frozenset((pygame.K_a, pygame.K_LEFT))
    RIGHT_KEYS = frozenset((pygame.K_d, pygame.K_RIGHT))
    help_lines = (
        "W / Up: forward   A / Left, D / Right: turn   S / Down: brake",
        "Space / Enter: start   Enter: save   Backspace: discard   Esc: quit",
    )
    start_hint = "press Space or Enter to fly"

    def __init__(
        self,
        window_scale: int = 8,
        ramp: float = 0.5,
        poll_interval_s: float = DEFAULT_POLL_INTERVAL_S,
    ) -> None:
        if not 0.0 < ramp <= 1.0:
            raise ValueError(f"ramp must be in (0, 1], got {ramp}")
        self.ramp = float(ramp)
        self._held: set[int] = set()
        self._forward = 0.0
        self._yaw_rate = 0.0
        super().__init__(window_scale, poll_interval_s)

    def _handle(self, event: pygame.event.Event) -> int | None:
        if event.type == pygame.KEYDOWN:
            self._held.add(event.key)
            if event.key in self.BRAKE_KEYS:
                self._forward = 0.0  # a tap between two steps still brakes
            return event.key
        if event.type == pygame.KEYUP:
            self._held.discard(event.key)
        elif event.type == pygame.WINDOWFOCUSLOST:
            self._held.clear()  # key-up events are not delivered to an unfocused window
        return None

    def _next_action(self) -> tuple[float, float]:
        held = self._held
        braking = bool(held & self.BRAKE_KEYS)
        forward_target = 1.0 if held & self.FORWARD_KEYS and not braking else 0.0
        yaw_target = float(bool(held & self.LEFT_KEYS)) - float(bool(held & self.RIGHT_KEYS))
        self._forward = 0.0 if braking else _ramp(self._forward, forward_target, self.ramp)
        self._yaw_rate = _ramp(self._yaw_rate, yaw_target, self.ramp)
        return self._forward, self._yaw_rate

    def _reset_input(self) -> None:
        self._forward = self._yaw_rate = 0.0


# ---------------------------------------------------------------------- gamepad
def apply_deadzone(value: float, deadzone: float) -> float:
    """Zero inside ``deadzone``, then rescaled so ``|value|`` runs 0..1 outside it."""
    magnitude = min(abs(value), 1.0)
    if magnitude <= deadzone:
        return 0.0
    return math.copysign((magnitude - deadzone) / (1.0 - deadzone), value)


def gamepad_action(forward_axis: float, yaw_axis: float, deadzone: float) -> tuple[float, float]:
    """``(forward, yaw_rate)`` from the left stick's vertical and right stick's horizontal axes.

    SDL axes are -1 up / left and +1 down / right: pushing up flies forward (pulling back is
    clipped to 0, forward is in [0, 1]); pushing right turns right, a negative yaw rate.
    """
    forward = max(0.0, apply_deadzone(-forward_axis, deadzone))
    return forward, -apply_deadzone(yaw_axis, deadzone)


@dataclass(frozen=True)
class GamepadLayout:
    """Axis and button numbers of a gamepad, and whether they are SDL GameController numbers
    (events ``CONTROLLER*``, int16 axes) or raw joystick numbers (events ``JOY*``)."""

    controller_api: bool
    forward_axis: int
    yaw_axis: int
    bindings: Bindings


#: Any pad in SDL's controller database, mapped to the Xbox layout (all platforms).
XBOX_CONTROLLER_LAYOUT = GamepadLayout(
    controller_api=True,
    forward_axis=pygame.CONTROLLER_AXIS_LEFTY,
    yaw_axis=pygame.CONTROLLER_AXIS_RIGHTX,
    bindings=Bindings(
        start=(pygame.CONTROLLER_BUTTON_A, pygame.CONTROLLER_BUTTON_START),
        save=(pygame.CONTROLLER_BUTTON_X, pygame.CONTROLLER_BUTTON_Y),
        discard=(pygame.CONTROLLER_BUTTON_B,),
        quit=(pygame.CONTROLLER_BUTTON_BACK,),
    ),
)
#: A raw joystick with the Linux ``xpad`` Xbox numbering (A0 B1 X2 Y3 Back6 Start7; LY 1, RX 3).
XBOX_JOYSTICK_LAYOUT = GamepadLayout(
    controller_api=False,
    forward_axis=1,
    yaw_axis=3,
    bindings=Bindings(start=(0, 7), save=(2, 3), discard=(1,), quit=(6,)),
)


class GamepadInput:
    """Stick state of one gamepad, updated from pygame events of its instance id.

    Args:
        layout: axis and button numbers (which also select the event family).
        instance_id: the device's SDL instance id; events of other devices are ignored.
        deadzone: stick deadzone in [0, 1).
        device: the opened pygame ``Joystick`` or ``Controller`` (kept open, closed by
            :meth:`close`); ``None`` when events come from elsewhere (tests).
    """

    def __init__(
        self, layout: GamepadLayout, instance_id: int, deadzone: float = 0.1, device: Any = None
    ) -> None:
        if not 0.0 <= deadzone < 1.0:
            raise ValueError(f"deadzone must be in [0, 1), got {deadzone}")
        self.layout = layout
        self.instance_id = instance_id
        self.deadzone = float(deadzone)
        self.device = device
        self.connected = True
        if layout.controller_api:
            self._axis_event, self._button_event = (
                pygame.CONTROLLERAXISMOTION,
                pygame.CONTROLLERBUTTONDOWN,
            )
            self._axis_scale = 1.0 / _AXIS_MAX
        else:
            self._axis_event, self._button_event = pygame.JOYAXISMOTION, pygame.JOYBUTTONDOWN
            self._axis_scale = 1.0
        self._axes = {layout.forward_axis: 0.0, layout.yaw_axis: 0.0}

    @classmethod
    def open(
        cls, device_index: int = 0, deadzone: float = 0.1, layout: GamepadLayout | None = None
    ) -> GamepadInput:
        """Open a connected gamepad; ``ConnectionError`` if there is none at ``device_index``.

        Without ``layout``, a pad SDL recognises as a game controller uses
        :data:`XBOX_CONTROLLER_LAYOUT`, any other joystick :data:`XBOX_JOYSTICK_LAYOUT`.
        """
        # Keep stick events flowing when the terminal, not the window, has the focus.
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        pygame.joystick.init()
        sdl_controller.init()
        count = pygame.joystick.get_count()
        if device_index >= count:
            raise ConnectionError(
                f"no gamepad at index {device_index}: {count} joystick(s) connected. Connect a "
                "gamepad (an Xbox-layout pad is expected) or use --expert=keyboard."
            )
        use_controller = sdl_controller.is_controller(device_index)
        if layout is None:
            layout = XBOX_CONTROLLER_LAYOUT if use_controller else XBOX_JOYSTICK_LAYOUT
        if layout.controller_api:
            device = sdl_controller.Controller(device_index)
            instance_id = device.as_joystick().get_instance_id()
        else:
            device = pygame.joystick.Joystick(device_index)
            instance_id = device.get_instance_id()
        return cls(layout, instance_id, deadzone, device)

    def handle(self, event: pygame.event.Event) -> int | None:
        """Update the sticks from one event; returns the button pressed, if it is one."""
        if getattr(event, "instance_id", None) != self.instance_id:
            return None
        if event.type == self._axis_event and event.axis in self._axes:
            self._axes[event.axis] = float(np.clip(event.value * self._axis_scale, -1.0, 1.0))
        elif event.type == self._button_event:
            return event.button
        elif event.type in (pygame.JOYDEVICEREMOVED, pygame.CONTROLLERDEVICEREMOVED):
            self.connected = False
            self._axes = dict.fromkeys(self._axes, 0.0)
        return None

    def action(self) -> tuple[float, float]:
        """``(forward, yaw_rate)`` from the current stick positions."""
        layout = self.layout
        return gamepad_action(
            self._axes[layout.forward_axis], self._axes[layout.yaw_axis], self.deadzone
        )

    def close(self) -> None:
        """Close the device, if this input opened one."""
        if self.device is not None:
            self.device.quit()
            self.device = None


class GamepadPilot(TeleopPilot):
    """Fly with an Xbox-layout gamepad, as in the thesis.

    Left stick up: forward (proportional); right stick left / right: turn left / right. A or
    Start: start an episode; in flight X or Y saves it, B discards it; Back (or closing the
    window) quits.

    Args:
        window_scale: upscaling of the camera view.
        device_index: which joystick to open.
        deadzone: stick deadzone in [0, 1).
        layout: axis/button numbers; default chosen by :meth:`GamepadInput.open`.
        gamepad: an already made :class:`GamepadInput` (then nothing is opened).
        poll_interval_s: start-screen polling interval.
    """

    kind = "gamepad"
    help_lines = (
        "Left stick up: forward   Right stick left / right: turn",
        "A / Start: start   X or Y: save   B: discard   Back: quit",
    )
    start_hint = "press A or Start to fly"

    def __init__(
        self,
        window_scale: int = 8,
        device_index: int = 0,
        deadzone: float = 0.1,
        layout: GamepadLayout | None = None,
        gamepad: GamepadInput | None = None,
        poll_interval_s: float = DEFAULT_POLL_INTERVAL_S,
    ) -> None:
        self.gamepad = gamepad or GamepadInput.open(device_index, deadzone, layout)
        self.bindings = self.gamepad.layout.bindings
        super().__init__(window_scale, poll_interval_s)

    def _handle(self, event: pygame.event.Event) -> int | None:
        return self.gamepad.handle(event)

    def _next_action(self) -> tuple[float, float]:
        return self.gamepad.action()

    def _reset_input(self) -> None:
        """The sticks report where they physically are: nothing to forget."""

    def _warning(self) -> str:
        if self.gamepad.connected:
            return ""
        return "gamepad disconnected: hovering (close the window to quit)"

    def close(self) -> None:
        """Close the window and the gamepad."""
        super().close()
        self.gamepad.close()


def make_teleop_pilot(kind: str, window_scale: int = 8, **kwargs: Any) -> Pilot:
    """A human pilot: ``kind`` is ``"gamepad"`` or ``"keyboard"``; ``kwargs`` go to its class."""
    if kind == "gamepad":
        return GamepadPilot(window_scale=window_scale, **kwargs)
    if kind == "keyboard":
        return KeyboardPilot(window_scale=window_scale, **kwargs)
    raise ValueError(f"unknown teleop kind {kind!r}: expected 'gamepad' or 'keyboard'")
