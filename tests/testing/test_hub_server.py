"""The loopback Hub server, driven by the real ``huggingface_hub`` client, and the network guard."""

import asyncio
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import httpx
import pytest
from huggingface_hub import DatasetCard, HfApi, hf_hub_download, snapshot_download
from huggingface_hub.errors import (
    EntryNotFoundError,
    HfHubHTTPError,
    RepositoryNotFoundError,
    RevisionNotFoundError,
)
from huggingface_hub.hf_api import RepoFile, RepoFolder
from huggingface_hub.utils import get_async_session, get_session

from uav_lerobot.testing import HubServer, NonLoopbackRequestError, is_loopback_url

TOKEN = "any-token"
REPO = "alice/flights"
BIG = os.urandom(3000) + b"\0"  # binary: goes through LFS


def _api(hub: HubServer, token: str | bool = TOKEN) -> HfApi:
    return HfApi(endpoint=hub.url, token=token)


def _download(hub: HubServer, tmp: Path, filename: str, revision: str, **kw: object) -> bytes:
    path = hf_hub_download(
        REPO,
        filename,
        repo_type="dataset",
        revision=revision,
        endpoint=hub.url,
        cache_dir=tmp / "cache",
        **kw,
    )
    return Path(path).read_bytes()


@pytest.fixture
def repo(hub_env: HubServer, tmp_path: Path) -> tuple[HubServer, list[str]]:
    """A dataset repo with two commits: notes.txt (regular), then data/x.bin (LFS)."""
    api = _api(hub_env)
    api.create_repo(REPO, repo_type="dataset")
    first = api.upload_file(
        path_or_fileobj=b"v1 notes\n", path_in_repo="notes.txt", repo_id=REPO, repo_type="dataset"
    ).oid
    second = api.upload_file(
        path_or_fileobj=BIG, path_in_repo="data/x.bin", repo_id=REPO, repo_type="dataset"
    ).oid
    return hub_env, [first, second]


def test_create_repo_conflict_answers_409_with_url(hub_env: HubServer) -> None:
    body = {"name": "flights", "organization": "alice", "type": "dataset"}
    headers = {"authorization": f"Bearer {TOKEN}"}
    first = httpx.post(f"{hub_env.url}/api/repos/create", json=body, headers=headers)
    again = httpx.post(f"{hub_env.url}/api/repos/create", json=body, headers=headers)
    assert first.status_code == 200 and again.status_code == 409
    assert again.json()["url"] == first.json()["url"] == f"{hub_env.url}/datasets/{REPO}"
    assert _api(hub_env).create_repo(REPO, repo_type="dataset", exist_ok=True).repo_id == REPO


def test_writes_need_a_token(hub_env: HubServer) -> None:
    with pytest.raises(HfHubHTTPError) as err:
        _api(hub_env, token=False).create_repo(REPO, repo_type="dataset")
    assert err.value.response.status_code == 401
    _api(hub_env).create_repo(REPO, repo_type="dataset")
    with pytest.raises(HfHubHTTPError) as err:
        _api(hub_env, token=False).upload_file(
            path_or_fileobj=b"x", path_in_repo="x.txt", repo_id=REPO, repo_type="dataset"
        )
    assert err.value.response.status_code == 401


def test_info_tree_and_paths_info(repo: tuple[HubServer, list[str]]) -> None:
    hub, (first, second) = repo
    api = _api(hub)
    info = api.dataset_info(REPO, files_metadata=True)
    assert info.sha == second and info.private is False
    siblings = {s.rfilename: s for s in info.siblings}
    assert set(siblings) == {".gitattributes", "notes.txt", "data/x.bin"}
    assert siblings["data/x.bin"].lfs.size == len(BIG) and siblings["notes.txt"].lfs is None
    assert api.dataset_info(REPO, revision=first).sha == first
    assert {s.rfilename for s in api.dataset_info(REPO, revision=first).siblings} == {
        ".gitattributes",
        "notes.txt",
    }
    tree = list(api.list_repo_tree(REPO, repo_type="dataset", recursive=True))
    assert {(type(e), e.path) for e in tree} == {
        (RepoFolder, "data"),
        (RepoFile, ".gitattributes"),
        (RepoFile, "notes.txt"),
        (RepoFile, "data/x.bin"),
    }
    assert [e.path for e in api.list_repo_tree(REPO, "data", repo_type="dataset")] == ["data/x.bin"]
    assert {e.path for e in api.list_repo_tree(REPO, repo_type="dataset")} == {
        "data",
        ".gitattributes",
        "notes.txt",
    }
    infos = api.get_paths_info(REPO, ["data", "notes.txt", "missing"], repo_type="dataset")
    assert [(type(e), e.path) for e in infos] == [(RepoFolder, "data"), (RepoFile, "notes.txt")]
    assert [c.commit_id for c in api.list_repo_commits(REPO, repo_type="dataset")][:2] == [
        second,
        first,
    ]
    with pytest.raises(RepositoryNotFoundError):
        api.dataset_info("alice/nothing-here")
    with pytest.raises(RevisionNotFoundError):
        api.dataset_info(REPO, revision="no-such-branch")


def test_tags_branches_and_revisions(repo: tuple[HubServer, list[str]], tmp_path: Path) -> None:
    hub, (first, second) = repo
    api = _api(hub)
    api.create_tag(REPO, tag="v1.0", revision=first, repo_type="dataset")
    api.create_branch(REPO, branch="feature/slash", revision="v1.0", repo_type="dataset")
    api.upload_file(
        path_or_fileobj=b"v2 notes\n",
        path_in_repo="notes.txt",
        repo_id=REPO,
        repo_type="dataset",
        revision="feature/slash",
    )
    refs = api.list_repo_refs(REPO, repo_type="dataset")
    assert {b.name for b in refs.branches} == {"main", "feature/slash"}
    assert [(t.name, t.target_commit) for t in refs.tags] == [("v1.0", first)]
    # branch (%-encoded "/"), tag, sha and main each resolve to their own content
    assert _download(hub, tmp_path, "notes.txt", "feature/slash") == b"v2 notes\n"
    assert _download(hub, tmp_path, "notes.txt", "v1.0") == b"v1 notes\n"
    assert _download(hub, tmp_path, "data/x.bin", second) == BIG
    with pytest.raises(EntryNotFoundError):
        _download(hub, tmp_path, "data/x.bin", "v1.0")
    with pytest.raises(HfHubHTTPError) as err:
        api.create_tag(REPO, tag="v1.0", repo_type="dataset")
    assert err.value.response.status_code == 409
    api.create_tag(REPO, tag="v1.0", repo_type="dataset", exist_ok=True)
    api.delete_tag(REPO, tag="v1.0", repo_type="dataset")
    with pytest.raises(RevisionNotFoundError):  # what LeRobot's push suppresses
        api.delete_tag(REPO, tag="v1.0", repo_type="dataset")
    api.delete_branch(REPO, branch="feature/slash", repo_type="dataset")
    with pytest.raises(RevisionNotFoundError):
        api.delete_branch(REPO, branch="feature/slash", repo_type="dataset")
    with pytest.raises(RevisionNotFoundError):
        _download(hub, tmp_path, "notes.txt", "feature/slash", force_download=True)


def test_resolve_headers_and_ranges(repo: tuple[HubServer, list[str]]) -> None:
    hub, (_, second) = repo
    url = f"{hub.url}/datasets/{REPO}/resolve/main/data/x.bin"
    head = httpx.head(url)
    assert head.status_code == 200 and head.headers["X-Repo-Commit"] == second
    assert head.headers["Content-Length"] == str(len(BIG))
    assert head.headers["ETag"] == head.headers["X-Linked-Etag"] != ""
    assert httpx.get(url, headers={"Range": "bytes=10-19"}).content == BIG[10:20]
    part = httpx.get(url, headers={"Range": "bytes=-5"})
    assert part.status_code == 206 and part.content == BIG[-5:]
    assert part.headers["Content-Range"] == f"bytes {len(BIG) - 5}-{len(BIG) - 1}/{len(BIG)}"
    assert httpx.get(url, headers={"Range": f"bytes={len(BIG)}-"}).status_code == 416
    regular = httpx.head(f"{hub.url}/datasets/{REPO}/resolve/main/notes.txt")
    assert "X-Linked-Etag" not in regular.headers
    assert (
        httpx.get(f"{hub.url}/datasets/{REPO}/resolve/main/nope").headers["X-Error-Code"]
        == "EntryNotFound"
    )


def test_snapshot_survives_restart_and_deletions(
    repo: tuple[HubServer, list[str]], tmp_path: Path
) -> None:
    hub, (_, second) = repo
    hub.stop()
    with HubServer(hub.store.root) as again:
        api = _api(again)
        assert api.dataset_info(REPO).sha == second
        out = snapshot_download(
            REPO, repo_type="dataset", endpoint=again.url, local_dir=tmp_path / "snap"
        )
        assert (Path(out) / "data" / "x.bin").read_bytes() == BIG
        api.delete_file("notes.txt", REPO, repo_type="dataset")
        api.delete_folder("data", REPO, repo_type="dataset")
        assert api.list_repo_files(REPO, repo_type="dataset") == [".gitattributes"]
        assert api.list_repo_files(REPO, repo_type="dataset", revision=second) == [
            ".gitattributes",
            "data/x.bin",
            "notes.txt",
        ]


def test_private_repos_and_models(hub_env: HubServer, tmp_path: Path) -> None:
    api = _api(hub_env)
    api.create_repo("alice/secret", repo_type="dataset", private=True)
    assert api.dataset_info("alice/secret").private is True
    with pytest.raises(RepositoryNotFoundError):
        _api(hub_env, token=False).dataset_info("alice/secret")
    api.update_repo_settings("alice/secret", private=False, repo_type="dataset")
    assert _api(hub_env, token=False).dataset_info("alice/secret").private is False

    api.create_repo("alice/policy")  # a model repo: URLs without a type prefix
    api.upload_file(path_or_fileobj=BIG, path_in_repo="model.safetensors", repo_id="alice/policy")
    path = hf_hub_download(
        "alice/policy", "model.safetensors", endpoint=hub_env.url, cache_dir=tmp_path / "cache"
    )
    assert Path(path).read_bytes() == BIG
    assert api.model_info("alice/policy").sha is not None
    assert not api.repo_exists("alice/policy", repo_type="dataset")


def test_module_entry_point_serves(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "uav_lerobot.testing.hub", "--port", "0", "--data", str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        url = line.split(" at ")[1].split()[0]
        assert is_loopback_url(url)
        assert httpx.get(f"{url}/api/datasets/a/b").headers["X-Error-Code"] == "RepoNotFound"
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_guard_refuses_other_hosts_without_traffic(monkeypatch: pytest.MonkeyPatch) -> None:
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_OFFLINE", False)  # the guard, not offline mode, refuses
    calls: list[object] = []

    def record(*args: object, **kwargs: object) -> None:
        calls.append(args)
        raise AssertionError("network access attempted")

    monkeypatch.setattr(socket, "getaddrinfo", record)
    monkeypatch.setattr(socket.socket, "connect", record)
    monkeypatch.setattr(socket, "create_connection", record)
    with pytest.raises(NonLoopbackRequestError, match="only loopback hosts"):
        get_session().get("https://example.com/index.html")
    with pytest.raises(NonLoopbackRequestError):
        HfApi(endpoint="https://huggingface.co", token=TOKEN).dataset_info("lerobot/pusht")
    with pytest.raises(NonLoopbackRequestError):
        HfApi(endpoint="http://10.0.0.1", token=TOKEN).create_repo("a/b")

    async def fetch() -> None:
        async with get_async_session() as client:
            await client.get("https://huggingface.co/api/models")

    with pytest.raises(NonLoopbackRequestError):
        asyncio.run(fetch())
    assert calls == []


def test_guard_routes_card_validation_to_loopback(hub_env: HubServer) -> None:
    DatasetCard("---\nlicense: mit\n---\n# a card\n").validate(repo_type="dataset")
    assert ("POST", "/api/validate-yaml") in hub_env.hits
    unclosed = {"content": "---\nlicense: mit\n# never closed\n", "repoType": "dataset"}
    answer = httpx.post(f"{hub_env.url}/api/validate-yaml", json=unclosed)
    assert answer.status_code == 400 and "not closed" in answer.json()["error"]


@pytest.mark.parametrize("path", ["../outside.txt", "/abs.txt", "data/../../x", "a/../b", ""])
def test_a_commit_path_outside_the_repo_is_refused_and_changes_nothing(
    repo: tuple[HubServer, list[str]], tmp_path: Path, path: str
) -> None:
    """The real Hub refuses ``..`` and a leading ``/`` (huggingface_hub's own client does not
    send them, so the request is written by hand); stored, such a path breaks every download."""
    hub, (_, second) = repo
    lines = [
        {"key": "header", "value": {"summary": "escape"}},
        {"key": "file", "value": {"path": "fine.txt", "content": "aGk=", "encoding": "base64"}},
        {"key": "file", "value": {"path": path, "content": "aGk=", "encoding": "base64"}},
    ]
    answer = httpx.post(
        f"{hub.url}/api/datasets/{REPO}/commit/main",
        content="\n".join(json.dumps(line) for line in lines),
        headers={"authorization": f"Bearer {TOKEN}", "content-type": "application/x-ndjson"},
    )
    assert answer.status_code == 400 and "Invalid path in commit" in answer.text
    assert _api(hub).dataset_info(REPO).sha == second  # nothing committed, not even fine.txt
    out = snapshot_download(REPO, repo_type="dataset", endpoint=hub.url, local_dir=tmp_path / "s")
    assert (Path(out) / "data/x.bin").read_bytes() == BIG and (Path(out) / "notes.txt").is_file()
    assert not (Path(out) / "fine.txt").exists()
