"""uav-viz arguments, source selection and the local web viewer."""

import contextlib
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from uav_lerobot.viz.cli import VizConfig, build_episode, main, normalise_args
from uav_lerobot.viz.viewer import display_available, web_url


def test_lerobot_and_dashed_spellings_are_accepted() -> None:
    args = ["--repo-id=a/b", "--policy.path", "ckpt", "--policy.path=other", "--grid-every=2"]
    assert normalise_args(args) == [
        "--repo_id=a/b", "--policy_path=ckpt", "--policy_path=other", "--grid_every=2"
    ]  # fmt: skip


def test_help_explains_both_modes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for option in ("--repo_id", "--episode", "--policy", "--policy.path", "--save", "--seconds"):
        assert option in out


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        (VizConfig(), "either --repo-id"),
        (VizConfig(repo_id="a/b", policy="random"), "either --repo-id"),
        (VizConfig(policy="random", grid_every=0), "grid_every"),
    ],
)
def test_source_must_be_exactly_one(cfg: VizConfig, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build_episode(cfg)


def test_bad_options_exit_with_a_message(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit, match="uav-viz: --viewer must be one of"):
        main(["--policy=random", "--viewer=window"])


def test_no_display_means_web(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert not display_available()
    monkeypatch.setenv("DISPLAY", ":0")
    assert display_available()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_web_viewer_is_served_on_loopback() -> None:
    web, grpc = _free_port(), _free_port()
    cmd = [
        sys.executable, "-m", "uav_lerobot.viz.cli", "--policy=random", "--scene=tiny",
        "--seconds=2", "--viewer=web", f"--web-port={web}", f"--grpc-port={grpc}",
    ]  # fmt: skip
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True) as p:
        try:
            lines = iter(p.stdout.readline, "")
            url_line = next(line for line in lines if line.startswith("web viewer:"))
            assert web_url(web, grpc) in url_line
            assert url_line.split()[2].startswith("http://127.0.0.1:")
            page = None
            for _ in range(50):  # the server starts right after the URL is printed
                with contextlib.suppress(OSError):
                    page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=5)
                    break
                p.poll()
                assert p.returncode is None
                time.sleep(0.2)
            assert page is not None and page.status == 200
        finally:
            p.send_signal(signal.SIGINT)
            p.wait(timeout=30)
    assert p.returncode == 0
