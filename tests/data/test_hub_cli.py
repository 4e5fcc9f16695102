"""``uav-hub`` and ``uav_lerobot.data.hub`` against the loopback Hub with the real client.

The round trip runs the installed ``uav-hub`` script in subprocesses whose environment points
``huggingface_hub`` at the server before it is imported (the honest path); error paths run
in-process through ``hub_env``.
"""

import hashlib
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from huggingface_hub import HfApi

from uav_lerobot.data.hub import HubError, build_dataset_card, pull_dataset, push_dataset
from uav_lerobot.testing import HubServer

UAV_HUB = str(Path(sys.executable).parent / "uav-hub")
REPO = "alice/uav_tiny"


def _uav_hub(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([UAV_HUB, *args], env=env, capture_output=True, text=True, timeout=120)


def _snapshot(root: Path) -> dict[str, str]:
    """Every path under root (files hashed, directories too), to prove nothing changed."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        if p.is_file()
        else "dir"
        for p in sorted(root.rglob("*"))
    }


def _frames(root: Path) -> list[dict[str, object]]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(REPO, root=root)
    return [dataset[i] for i in range(len(dataset))]


@pytest.mark.slow
def test_cli_push_then_pull_round_trip(
    make_tiny_dataset: Callable[..., Path],
    hub_subprocess_env: dict[str, str],
    hub_env: HubServer,
    tmp_path: Path,
) -> None:
    hub_server = hub_env  # also lets this process inspect the server with HfApi
    root = make_tiny_dataset(REPO)
    before = _snapshot(root)
    pushed = _uav_hub(hub_subprocess_env, "push", f"--repo-id={REPO}", f"--root={root}")
    assert pushed.returncode == 0, pushed.stderr
    assert f"{hub_server.url}/datasets/{REPO}" in pushed.stdout
    assert _snapshot(root) == before  # a push only reads the dataset

    refs = HfApi(endpoint=hub_server.url).list_repo_refs(REPO, repo_type="dataset")
    assert [t.name for t in refs.tags] == ["v3.0"]

    dest = tmp_path / "pulled"
    pulled = _uav_hub(
        hub_subprocess_env, "pull", f"--repo-id={REPO}", "--revision=v3.0", f"--root={dest}"
    )
    assert pulled.returncode == 0, pulled.stderr
    assert not (dest / ".cache").exists()  # else LeRobot takes it for a legacy mirror
    assert [p.name for p in dest.parent.iterdir() if p.name.startswith(".")] == []

    original, copy = _frames(root), _frames(dest)
    assert len(copy) == len(original) == 10
    for a, b in zip(original, copy, strict=True):
        assert a.keys() == b.keys()
        for key, value in a.items():
            if isinstance(value, torch.Tensor):
                assert torch.equal(value, b[key]), key
            else:
                assert value == b[key], key

    card = (dest / "README.md").read_text()
    for text in (
        "- LeRobot",
        "- uav-lerobot",
        "**Episodes:** 2",
        "**Frames:** 10",
        "**FPS:** 4",
        "**Episode tasks:** explore",
        "| `observation.images.front` | image | 48x64x3 | height, width, channels |",
        "| `observation.state` | float32 | 3 |",
        f"lerobot-train --policy.type=uav_bc --dataset.repo_id={REPO}",
    ):
        assert text in card, text

    used = {route for _, route in hub_server.hits}
    assert {
        "/api/repos/create",
        "/api/datasets/{id}/preupload/{rev}",
        "/datasets/{id}.git/info/lfs/objects/batch",
        "/lfs-upload/{oid}",
        "/api/datasets/{id}/commit/{rev}",
        "/api/validate-yaml",
        "/api/datasets/{id}/tag/{rev}",
        "/api/datasets/{id}/refs",
        "/api/datasets/{id}/revision/{rev}",
        "/api/datasets/{id}/tree/{rev}[/{path}]",
        "/datasets/{id}/resolve/{rev}/{path}",
    } <= used


@pytest.mark.slow
def test_cli_reports_unreachable_hub(
    hub_subprocess_env: dict[str, str], hub_server: HubServer, tmp_path: Path
) -> None:
    hub_server.stop()  # connection refused from now on
    result = _uav_hub(hub_subprocess_env, "pull", f"--repo-id={REPO}", f"--root={tmp_path / 'x'}")
    assert result.returncode == 1
    assert (
        result.stderr.strip()
        .splitlines()[-1]
        .startswith(f"error: cannot reach the Hub at {hub_server.url}")
    )
    assert not (tmp_path / "x").exists()


def test_cli_rejects_unknown_command() -> None:
    from uav_lerobot.data.hub_cli import main

    assert main(["frobnicate"]) == 1
    assert main([]) == 1


def test_push_without_token_leaves_dataset_untouched(
    make_tiny_dataset: Callable[..., Path], hub_env: HubServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = make_tiny_dataset(REPO)
    before = _snapshot(root)
    monkeypatch.delenv("HF_TOKEN")
    with pytest.raises(HubError, match="requires a token: set HF_TOKEN"):
        push_dataset(REPO, root)
    assert _snapshot(root) == before


def test_push_errors(
    make_tiny_dataset: Callable[..., Path], hub_env: HubServer, tmp_path: Path
) -> None:
    with pytest.raises(HubError, match="no LeRobot dataset at"):
        push_dataset(REPO, tmp_path / "nothing")
    root = make_tiny_dataset(REPO)
    before = _snapshot(root)
    hub_env.stop()
    with pytest.raises(HubError, match=f"cannot reach the Hub at {hub_env.url}"):
        push_dataset(REPO, root)
    assert _snapshot(root) == before
    data = root / "data" / "chunk-000" / "file-000.parquet"
    data.write_bytes(data.read_bytes()[:-20])  # footer lost, as after a crash
    broken = _snapshot(root)
    with pytest.raises(HubError, match="does not load"):  # and LeRobot must not re-download it
        push_dataset(REPO, root)
    assert _snapshot(root) == broken


def test_private_push_and_pull_errors(
    make_tiny_dataset: Callable[..., Path],
    hub_env: HubServer,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    push_dataset(REPO, make_tiny_dataset(REPO), private=True)
    api = HfApi(endpoint=hub_env.url)
    assert api.dataset_info(REPO).private is True

    existing = make_tiny_dataset(REPO, root=tmp_path / "local")
    before = _snapshot(existing)
    with pytest.raises(HubError, match="is not empty: pass overwrite=True"):
        pull_dataset(REPO, existing)
    for revision in ("v9.9", "no-such-branch"):
        with pytest.raises(HubError, match=f"revision '{revision}' not found in dataset '{REPO}'"):
            pull_dataset(REPO, existing, revision=revision, overwrite=True)
    with pytest.raises(HubError, match="dataset 'alice/missing' not found"):
        pull_dataset("alice/missing", existing, overwrite=True)
    monkeypatch.delenv("HF_TOKEN")  # a private repo without a token looks missing
    with pytest.raises(HubError, match=f"dataset '{REPO}' not found"):
        pull_dataset(REPO, existing, overwrite=True)
    assert _snapshot(existing) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["datasets", "hub", "local"]  # no staging

    monkeypatch.setenv("HF_TOKEN", "t")
    assert pull_dataset(REPO, existing, revision="main", overwrite=True) == existing
    assert (existing / "README.md").is_file() and len(_frames(existing)) == 10


def test_push_to_new_branch_with_large_folder_upload(
    make_tiny_dataset: Callable[..., Path], hub_env: HubServer, tmp_path: Path
) -> None:
    push_dataset(REPO, make_tiny_dataset(REPO), branch="dev", upload_large_folder=True)
    api = HfApi(endpoint=hub_env.url)
    refs = api.list_repo_refs(REPO, repo_type="dataset")
    dev = next(b.target_commit for b in refs.branches if b.name == "dev")
    assert [(t.name, t.target_commit) for t in refs.tags] == [("v3.0", dev)]
    assert api.list_repo_files(REPO, repo_type="dataset") == [".gitattributes"]  # main untouched
    assert len(_frames(pull_dataset(REPO, tmp_path / "dev", revision="dev"))) == 10


def test_card_uses_provenance(make_tiny_dataset: Callable[..., Path]) -> None:
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata(REPO, root=make_tiny_dataset(REPO))
    card = build_dataset_card(
        meta,
        REPO,
        {
            "scenes": ["train_1", "train_2"],
            "experts": "frontier",
            "augmentation": {"flip": True, "action_noise": 0.05},
            "seed": 7,
        },
    )
    assert "**Scenes:** train_1, train_2" in card and "**Expert kinds:** frontier" in card
    assert "**Augmentation:** flip=True, action_noise=0.05" in card and "**seed:** 7" in card
    assert "**Scenes:** not recorded" in build_dataset_card(meta, REPO)


def test_a_card_the_hub_refuses_stops_the_push_before_any_upload(
    make_tiny_dataset: Callable[..., Path], hub_env: HubServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``LeRobotDataset.push_to_hub`` checks its card only after uploading every data file;
    ``push_dataset`` checks the same card first, so a refusal leaves no repo behind."""
    from uav_lerobot.testing import hub as loopback

    def refuse(handler: object) -> None:
        raise loopback.HubRequestError(400, "card refused for this test")

    monkeypatch.setattr(loopback._Handler, "_validate_yaml", refuse)
    with pytest.raises(HubError, match="card refused for this test"):
        push_dataset(REPO, make_tiny_dataset(REPO))
    assert not HfApi(endpoint=hub_env.url).repo_exists(REPO, repo_type="dataset")


def test_a_push_that_fails_part_way_deletes_the_repo_it_created(
    make_tiny_dataset: Callable[..., Path], hub_env: HubServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The data files are up when the v3.0 tag fails: a repo without its tag is not left
    behind; one that existed before is kept."""
    root = make_tiny_dataset(REPO)
    api = HfApi(endpoint=hub_env.url)

    def no_tag(*args: object, **kwargs: object) -> None:
        raise RuntimeError("tag refused for this test")

    monkeypatch.setattr(HfApi, "create_tag", no_tag)
    with pytest.raises(HubError, match="tag refused.*the half-pushed repo was deleted"):
        push_dataset(REPO, root)
    assert not api.repo_exists(REPO, repo_type="dataset")
    api.create_repo(REPO, repo_type="dataset")
    with pytest.raises(HubError, match="tag refused.*existed before.*push again"):
        push_dataset(REPO, root)
    assert api.repo_exists(REPO, repo_type="dataset")
