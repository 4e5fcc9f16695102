"""Human teleop pilots, headless: SDL's dummy drivers, input injected as pygame events.

The gamepad is tested twice: with a :class:`GamepadInput` fed posted ``JOY*`` events of a fake
instance id (always), and end to end through SDL's virtual joystick (a real device to pygame,
opened through the GameController API), attached with ctypes where pygame's bundled SDL
library can be found.
"""

import os

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ["SDL_AUDIODRIVER"] = "dummy"
os.environ["SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS"] = "1"

# ruff: noqa: E402 - the imports below must follow the environment block
import ctypes
import glob
from collections.abc import Iterator

import numpy as np
import pygame
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.base import EpisodeControl
from uav_lerobot.experts.teleop import (
    XBOX_JOYSTICK_LAYOUT,
    GamepadInput,
    GamepadPilot,
    KeyboardPilot,
    apply_deadzone,
    gamepad_action,
    make_teleop_pilot,
)
from uav_lerobot.experts.teleop_view import depth_to_rgb, semantic_to_rgb
from uav_lerobot.scenes.semantics import SEMANTIC_COLORS, SemanticClass

FAST = {"window_scale": 2, "poll_interval_s": 0.001}
FAKE_ID = 42


def key(key_code: int, down: bool = True) -> None:
    """Post a key press (or release)."""
    pygame.event.post(pygame.event.Event(pygame.KEYDOWN if down else pygame.KEYUP, key=key_code))


def joy_axis(axis: int, value: float, instance_id: int = FAKE_ID) -> None:
    """Post a raw joystick axis motion."""
    event = pygame.event.Event(
        pygame.JOYAXISMOTION, joy=0, instance_id=instance_id, axis=axis, value=value
    )
    pygame.event.post(event)


def joy_button(button: int, instance_id: int = FAKE_ID) -> None:
    """Post a raw joystick button press."""
    event = pygame.event.Event(pygame.JOYBUTTONDOWN, joy=0, instance_id=instance_id, button=button)
    pygame.event.post(event)


@pytest.fixture(scope="module")
def env() -> Iterator[ExploreEnv]:
    e = ExploreEnv(scene="tiny", observations="all", seed=0)
    yield e
    e.close()


@pytest.fixture
def keyboard() -> Iterator[KeyboardPilot]:
    pilot = KeyboardPilot(**FAST)
    pygame.event.clear()
    yield pilot
    pilot.close()


@pytest.fixture
def gamepad() -> Iterator[GamepadPilot]:
    pilot = GamepadPilot(gamepad=GamepadInput(XBOX_JOYSTICK_LAYOUT, FAKE_ID), **FAST)
    pygame.event.clear()
    yield pilot
    pilot.close()


def start_episode(pilot, env: ExploreEnv, start) -> dict[str, np.ndarray]:
    """Press start on the start screen, reset the env and the pilot."""
    start()
    assert pilot.wait_for_start() is True
    obs, _ = env.reset(seed=0)
    pilot.reset(env)
    return obs


# ---------------------------------------------------------------------- factory
def test_factory_kinds_and_errors() -> None:
    with pytest.raises(ValueError, match="gamepad' or 'keyboard"):
        make_teleop_pilot("joystick")
    pilot = make_teleop_pilot("keyboard", **FAST)
    try:
        assert isinstance(pilot, KeyboardPilot)
        assert (pilot.kind, pilot.realtime) == ("keyboard", True)
    finally:
        pilot.close()
    with pytest.raises(ConnectionError, match="no gamepad"):
        make_teleop_pilot("gamepad", **FAST)  # the dummy joystick driver has no device


# ---------------------------------------------------------------------- keyboard
def test_keyboard_hold_forward_and_turn(keyboard: KeyboardPilot, env: ExploreEnv) -> None:
    obs = start_episode(keyboard, env, lambda: key(pygame.K_SPACE))
    key(pygame.K_w)
    actions = [keyboard.act(env, obs) for _ in range(3)]
    assert all(a.dtype == np.float32 and a.shape == (2,) for a in actions)
    assert [float(a[0]) for a in actions] == [0.5, 1.0, 1.0]  # ramp 0.5 per step
    key(pygame.K_a)
    assert keyboard.act(env, obs)[1] == pytest.approx(0.5)  # A turns left: positive
    assert keyboard.act(env, obs)[1] == pytest.approx(1.0)
    key(pygame.K_a, down=False)
    key(pygame.K_RIGHT)
    assert keyboard.act(env, obs)[1] == pytest.approx(0.5)  # ramps through zero
    assert keyboard.act(env, obs)[1] == pytest.approx(0.0)
    assert keyboard.act(env, obs)[1] == pytest.approx(-0.5)
    key(pygame.K_s)
    assert keyboard.act(env, obs)[0] == 0.0  # brake: at once
    key(pygame.K_s, down=False)
    key(pygame.K_w, down=False)
    key(pygame.K_RIGHT, down=False)
    np.testing.assert_array_equal(keyboard.act(env, obs), [0.0, -0.5])  # released: ramps down
    np.testing.assert_array_equal(keyboard.act(env, obs), [0.0, 0.0])
    key(pygame.K_UP)
    pygame.event.post(pygame.event.Event(pygame.WINDOWFOCUSLOST))
    assert keyboard.act(env, obs)[0] == 0.0  # focus lost: held keys forgotten


def test_keyboard_episode_controls(keyboard: KeyboardPilot, env: ExploreEnv) -> None:
    start_episode(keyboard, env, lambda: key(pygame.K_RETURN))
    assert keyboard.control() is EpisodeControl.CONTINUE  # the start key is not a save
    key(pygame.K_RETURN)
    assert keyboard.control() is EpisodeControl.SAVE
    assert keyboard.control() is EpisodeControl.CONTINUE  # consumed
    key(pygame.K_BACKSPACE)
    assert keyboard.control() is EpisodeControl.DISCARD
    key(pygame.K_ESCAPE)
    assert keyboard.control() is EpisodeControl.QUIT
    assert keyboard.control() is EpisodeControl.QUIT  # sticky
    assert keyboard.wait_for_start() is False


def test_keyboard_start_screen_ignores_flight_keys(keyboard: KeyboardPilot) -> None:
    key(pygame.K_BACKSPACE)
    key(pygame.K_w)
    pygame.event.post(pygame.event.Event(pygame.QUIT))  # the window's close button
    assert keyboard.wait_for_start() is False
    assert keyboard.control() is EpisodeControl.QUIT


# ---------------------------------------------------------------------- gamepad
def test_deadzone_and_sign_conventions() -> None:
    assert apply_deadzone(0.05, 0.1) == 0.0
    assert apply_deadzone(-0.1, 0.1) == 0.0
    assert apply_deadzone(0.55, 0.1) == pytest.approx(0.5)  # continuous at the edge
    assert apply_deadzone(-1.00003, 0.1) == -1.0
    assert gamepad_action(-1.0, 0.0, 0.1) == (1.0, 0.0)  # stick up: full forward
    assert gamepad_action(1.0, 0.0, 0.1)[0] == 0.0  # pulled back: clipped to 0
    assert gamepad_action(0.0, 1.0, 0.1) == (0.0, -1.0)  # right: turn right (negative)
    assert gamepad_action(0.0, -0.55, 0.1)[1] == pytest.approx(0.5)
    assert gamepad_action(-0.08, 0.09, 0.1) == (0.0, 0.0)
    with pytest.raises(ValueError, match="deadzone"):
        GamepadInput(XBOX_JOYSTICK_LAYOUT, FAKE_ID, deadzone=1.0)


def test_gamepad_axes_to_actions(gamepad: GamepadPilot, env: ExploreEnv) -> None:
    obs = start_episode(gamepad, env, lambda: joy_button(0))  # A
    assert gamepad.kind == "gamepad" and gamepad.realtime
    joy_axis(1, -1.0)  # left stick fully up
    joy_axis(3, 0.55)  # right stick half right
    joy_axis(0, 0.9)  # left stick horizontal: unused
    joy_axis(1, 1.0, instance_id=FAKE_ID + 1)  # another device: ignored
    action = gamepad.act(env, obs)
    assert action.dtype == np.float32
    np.testing.assert_allclose(action, [1.0, -0.5], atol=1e-6)
    joy_axis(1, 0.7)  # pulled back
    joy_axis(3, -0.05)  # inside the deadzone
    np.testing.assert_array_equal(gamepad.act(env, obs), [0.0, 0.0])
    joy_axis(1, -0.5)
    pygame.event.post(pygame.event.Event(pygame.JOYDEVICEREMOVED, instance_id=FAKE_ID))
    np.testing.assert_array_equal(gamepad.act(env, obs), [0.0, 0.0])  # unplugged: hover
    assert "disconnected" in gamepad._warning()


def test_gamepad_buttons(gamepad: GamepadPilot, env: ExploreEnv) -> None:
    joy_button(1)  # B on the start screen: nothing
    start_episode(gamepad, env, lambda: joy_button(7))  # Start
    joy_button(0)  # A in flight: nothing
    assert gamepad.control() is EpisodeControl.CONTINUE
    joy_button(2)  # X
    assert gamepad.control() is EpisodeControl.SAVE
    joy_button(3)  # Y
    assert gamepad.control() is EpisodeControl.SAVE
    joy_button(1)  # B
    assert gamepad.control() is EpisodeControl.DISCARD
    joy_button(6)  # Back
    assert gamepad.control() is EpisodeControl.QUIT
    assert gamepad.wait_for_start() is False


class VirtualPad:
    """An SDL virtual game controller (SDL standard layout: axes LX LY RX RY LT RT, buttons
    A B X Y Back Guide Start ...), attached through pygame's own SDL library."""

    def __init__(self) -> None:
        libs = glob.glob(
            os.path.join(os.path.dirname(pygame.__file__), "..", "pygame.libs", "libSDL2-2*")
        )
        if not libs:
            pytest.skip("pygame's bundled SDL library was not found (virtual joystick)")
        self.sdl = sdl = ctypes.CDLL(libs[0])
        sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
        sdl.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
        sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        pygame.joystick.init()
        self.index = sdl.SDL_JoystickAttachVirtual(1, 6, 15, 0)  # 1: game controller type
        assert self.index >= 0
        self.handle = sdl.SDL_JoystickOpen(self.index)

    def axis(self, axis: int, value: int) -> None:
        """Move an axis (int16)."""
        assert self.sdl.SDL_JoystickSetVirtualAxis(self.handle, axis, value) == 0

    def press(self, button: int) -> None:
        """Press and release a button (one press event each side of a pump)."""
        assert self.sdl.SDL_JoystickSetVirtualButton(self.handle, button, 1) == 0
        pygame.event.pump()
        assert self.sdl.SDL_JoystickSetVirtualButton(self.handle, button, 0) == 0

    def close(self) -> None:
        """Detach the device."""
        self.sdl.SDL_JoystickClose(self.handle)
        self.sdl.SDL_JoystickDetachVirtual(self.index)


@pytest.fixture
def virtual_pad() -> Iterator[VirtualPad]:
    pad = VirtualPad()
    yield pad
    pad.close()


def test_gamepad_virtual_controller_end_to_end(virtual_pad: VirtualPad, env: ExploreEnv) -> None:
    pilot = make_teleop_pilot("gamepad", **FAST)
    try:
        assert pilot.gamepad.layout.controller_api  # recognised as an Xbox-layout controller
        obs = start_episode(pilot, env, lambda: virtual_pad.press(pygame.CONTROLLER_BUTTON_A))
        virtual_pad.axis(pygame.CONTROLLER_AXIS_LEFTY, -32768)
        virtual_pad.axis(pygame.CONTROLLER_AXIS_RIGHTX, -32768)  # full left
        np.testing.assert_allclose(pilot.act(env, obs), [1.0, 1.0])
        virtual_pad.press(pygame.CONTROLLER_BUTTON_Y)
        assert pilot.control() is EpisodeControl.SAVE
        virtual_pad.press(pygame.CONTROLLER_BUTTON_BACK)
        assert pilot.control() is EpisodeControl.QUIT
    finally:
        pilot.close()


# ---------------------------------------------------------------------- window
def test_false_colour_maps() -> None:
    depth = np.array([[0.2, 3.9, 4.0, 9.0]], np.float32)
    rgb = depth_to_rgb(depth)
    assert rgb.shape == (1, 4, 3) and rgb.dtype == np.uint8
    assert rgb[0, 0, 0] > rgb[0, 0, 2] and rgb[0, 1, 2] > rgb[0, 1, 0]  # near warm, far cold
    np.testing.assert_array_equal(rgb[0, 2], rgb[0, 3])  # clipped at the 4 m range
    sem = np.array([[SemanticClass.WALL, SemanticClass.UNKNOWN]], np.uint8)
    np.testing.assert_array_equal(semantic_to_rgb(sem)[0], [SEMANTIC_COLORS[0], (0, 0, 0)])


def test_window_shows_the_camera_view(keyboard: KeyboardPilot, env: ExploreEnv) -> None:
    obs = start_episode(keyboard, env, lambda: key(pygame.K_SPACE))
    keyboard.act(env, obs)
    depth, semantic = env.camera_image()
    view = keyboard.view
    pixels = pygame.surfarray.array3d(view.surface).transpose(1, 0, 2)  # (H, W, 3)
    s = view.scale
    for origin, rgb in (
        (view.semantic_origin, semantic_to_rgb(semantic)),
        (view.depth_origin, depth_to_rgb(depth)),
    ):
        x, y = origin
        panel = pixels[y : y + 48 * s, x : x + 64 * s]
        np.testing.assert_array_equal(panel, np.repeat(np.repeat(rgb, s, 0), s, 1))
    colours = {tuple(c) for c in pixels.reshape(-1, 3)}
    for cls in np.unique(semantic):
        assert SEMANTIC_COLORS[cls] in colours
    assert len(colours) > 50  # text and colour map, not a blank screen


def test_start_screen_is_drawn(keyboard: KeyboardPilot) -> None:
    key(pygame.K_ESCAPE)
    keyboard.view.surface.fill((255, 0, 0))
    assert keyboard.wait_for_start() is False  # quit before any frame: nothing drawn
    keyboard._quit = False
    pygame.event.clear()
    keyboard.view.draw_start("Episode 1: press Space", ["last episode: 1.0 s"])
    pixels = pygame.surfarray.array3d(keyboard.view.surface)
    assert (pixels == (255, 0, 0)).all(axis=-1).sum() == 0
    assert len({tuple(c) for c in pixels.reshape(-1, 3)}) > 2  # background and text


# ---------------------------------------------------------------------- full loop
def test_mini_episode_with_the_pilot_protocol(keyboard: KeyboardPilot, env: ExploreEnv) -> None:
    """The recorder's loop (experts/base.py), driven by injected keys, ends with SAVE."""
    pilot = keyboard
    key(pygame.K_RETURN)
    episodes, frames = [], []
    while pilot.wait_for_start():
        obs, info = env.reset(seed=1)
        pilot.reset(env)
        key(pygame.K_w)
        key(pygame.K_a)
        steps = 0
        while True:
            action = pilot.act(env, obs)
            assert env.action_space.contains(action)
            frames.append(action)
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            if steps == 2:
                key(pygame.K_w, down=False)  # then turn on the spot
            if steps == 6:
                key(pygame.K_RETURN)
            control = pilot.control()
            if control is not EpisodeControl.CONTINUE or terminated or truncated:
                break
        episodes.append((control, steps, info["time_s"]))
        key(pygame.K_ESCAPE)
    assert episodes == [(EpisodeControl.SAVE, 6, 1.5)]
    np.testing.assert_array_equal(frames, [[0.5, 0.5], [1, 1], [0.5, 1], [0, 1], [0, 1], [0, 1]])
    assert info["coverage"] > 0.0
    assert pilot.episodes == 1
