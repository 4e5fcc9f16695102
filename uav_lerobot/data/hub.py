"""Push LeRobot datasets to a Hugging Face Hub and pull them back, with a project dataset card.

Both directions go through LeRobot (``LeRobotDataset.push_to_hub`` and a versioned
``LeRobotDataset(repo_id, root, revision)`` download), so what works here works with
``lerobot-train``. The Hub is ``HF_ENDPOINT`` (read by ``huggingface_hub`` at import time); when it
is a loopback URL (the project's :class:`~uav_lerobot.testing.HubServer`), the loopback-only
client is installed first, so nothing can leak to another host.

Failures raise :class:`HubError` with a one-line message, and local data is never modified by a
failed operation: a push only reads the dataset directory; a pull downloads into a staging
directory next to the destination and moves it into place only once the dataset loads.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import httpx
from huggingface_hub import HfApi, constants
from huggingface_hub.errors import (
    HfHubHTTPError,
    OfflineModeIsEnabled,
    RepositoryNotFoundError,
    RevisionNotFoundError,
)
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.utils import CompatibilityError
from lerobot.utils.constants import HF_LEROBOT_HOME

from uav_lerobot.testing.network_guard import (
    NonLoopbackRequestError,
    install_loopback_only_client,
    is_loopback_url,
)

__all__ = ["HubError", "build_dataset_card", "default_root", "pull_dataset", "push_dataset"]

CARD_TAGS = ["uav-lerobot", "uav", "indoor-exploration"]

# What a Hub operation can fail with for reasons other than a bug: HTTP and transport errors,
# offline mode, LeRobot's version-tag checks (RuntimeError / CompatibilityError), bad repo ids
# (ValueError) and file-system errors. NotImplementedError is a RuntimeError.
_FAILURES = (httpx.HTTPError, OSError, RuntimeError, ValueError, CompatibilityError)


class HubError(Exception):
    """A Hub push or pull failed; ``str(err)`` is a one-line message for the user."""


def default_root(repo_id: str) -> Path:
    """Where LeRobot keeps ``repo_id`` locally: ``$HF_LEROBOT_HOME/<repo_id>``."""
    return Path(HF_LEROBOT_HOME) / repo_id


def _one_line(text: object) -> str:
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return lines[0] if lines else ""


def _describe(
    err: BaseException, repo_id: str, revision: str | None, available: list[str] | None = None
) -> str:
    """Turn a Hub failure into one line, looking through the exception's causes.

    ``available`` (the repo's branches and tags) is appended to revision errors. LeRobot's
    version resolution fails with ``RuntimeError`` (no version tag), ``CompatibilityError``, or
    ``NotImplementedError`` (``BackwardCompatibilityError`` raises it for any major but 2.1)."""
    endpoint, rev = constants.ENDPOINT, revision or "main"
    missing_rev = f"revision '{rev}' not found in dataset '{repo_id}' on {endpoint}" + (
        f" (available: {', '.join(available) or 'none'})" if available is not None else ""
    )
    chain: list[BaseException] = []
    cur: BaseException | None = err
    while cur is not None and cur not in chain:
        chain.append(cur)
        cur = cur.__cause__ or cur.__context__
    for e in chain:
        if isinstance(e, NonLoopbackRequestError):
            return str(e)
        if isinstance(e, OfflineModeIsEnabled):
            return "Hub access is disabled (HF_HUB_OFFLINE=1): unset it to push or pull"
        if isinstance(e, httpx.TransportError):
            return (
                f"cannot reach the Hub at {endpoint} ({_one_line(e) or type(e).__name__}): "
                "is the server running and the network up?"
            )
        if isinstance(e, RevisionNotFoundError | CompatibilityError | NotImplementedError):
            return missing_rev
        if isinstance(e, RepositoryNotFoundError):
            return f"dataset '{repo_id}' not found on {endpoint} (or private and no token given)"
        if isinstance(e, HfHubHTTPError) and e.response is not None:
            status = e.response.status_code
            if status == 401:
                return (
                    f"the Hub at {endpoint} requires a token: set HF_TOKEN or run `hf auth login`"
                )
            if status == 403:
                return f"the Hub at {endpoint} refused access to '{repo_id}': check the token"
            return (
                f"the Hub at {endpoint} answered {status} for '{repo_id}': "
                f"{_one_line(e.server_message or e)}"
            )
        if "tagged with a codebase version" in str(e):
            return missing_rev
    return f"{type(err).__name__}: {_one_line(err)}"


def _prepare_client() -> None:
    if is_loopback_url(constants.ENDPOINT):
        install_loopback_only_client()


@contextlib.contextmanager
def _hub_offline() -> Iterator[None]:
    """Forbid Hub traffic while loading a local dataset: LeRobot would otherwise download into
    the dataset's own directory when it cannot read it."""
    saved = constants.HF_HUB_OFFLINE
    constants.HF_HUB_OFFLINE = True
    try:
        yield
    finally:
        constants.HF_HUB_OFFLINE = saved


def _load_local(repo_id: str, root: Path) -> LeRobotDataset:
    if not (root / "meta" / "info.json").is_file():
        raise HubError(f"no LeRobot dataset at {root} (meta/info.json is missing)")
    try:
        with _hub_offline():
            return LeRobotDataset(repo_id, root=root)
    except Exception as err:  # parquet, arrow, datasets, json...: any of them means "unreadable"
        raise HubError(f"the dataset at {root} does not load: {_one_line(err)}") from err


# -- dataset card -------------------------------------------------------------------------------
def _as_list(value: Any) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str | int | float):
        return [str(value)]
    return [str(v) for v in value]


def _features_table(features: Mapping[str, Mapping[str, Any]]) -> str:
    rows = ["| feature | dtype | shape | names |", "|---|---|---|---|"]
    for key, ft in features.items():
        shape = "x".join(str(d) for d in ft.get("shape") or ()) or "scalar"
        names = ft.get("names")
        names_text = (
            ", ".join(map(str, names))
            if isinstance(names, list)
            else ""
            if names is None
            else json.dumps(names)
        )
        rows.append(f"| `{key}` | {ft.get('dtype')} | {shape} | {names_text} |")
    return "\n".join(rows)


def build_dataset_card(
    meta: LeRobotDatasetMetadata, repo_id: str, provenance: Mapping[str, Any] | None = None
) -> str:
    """Markdown description of a dataset for its Hub card.

    Args:
        meta: the dataset's LeRobot metadata (``meta/info.json``, episodes, tasks).
        repo_id: the Hub repo id used in the training snippet.
        provenance: optional recording provenance. Recognised keys: ``scenes``, ``experts``
            (lists or strings) and ``augmentation`` (a string or a mapping of settings); any
            other key is listed under "Provenance". Without it, scenes and experts read
            "not recorded".

    Returns:
        The card's description section: provenance, the episode tasks, counts and fps, the
        features table and a ``lerobot-train`` snippet.
    """
    prov = dict(provenance or {})
    scenes = _as_list(prov.pop("scenes", prov.pop("scene", None)))
    experts = _as_list(prov.pop("experts", prov.pop("expert", None)))
    augmentation = prov.pop("augmentation", None)
    if isinstance(augmentation, Mapping):
        augmentation = ", ".join(f"{k}={v}" for k, v in augmentation.items()) or "none"
    tasks: list[str] = []
    if meta.episodes is not None:
        for ep_tasks in meta.episodes["tasks"]:
            tasks += [t for t in _as_list(ep_tasks) if t not in tasks]
    lengths = [int(n) for n in meta.episodes["length"]] if meta.episodes is not None else []
    info = meta.info.to_dict()
    lines = [
        f"UAV indoor-exploration dataset `{repo_id}`, recorded with uav-lerobot in MuJoCo floor "
        "plans (LeRobot dataset format).",
        "",
        "### Provenance",
        "",
        f"- **Scenes:** {', '.join(scenes) if scenes else 'not recorded'}",
        f"- **Expert kinds:** {', '.join(experts) if experts else 'not recorded'}",
        f"- **Augmentation:** {augmentation if augmentation else 'none recorded'}",
        *(f"- **{key}:** {value}" for key, value in prov.items()),
        f"- **Episode tasks:** {'; '.join(tasks) if tasks else 'none'}",
        "",
        "### Size",
        "",
        f"- **Episodes:** {meta.total_episodes}",
        f"- **Frames:** {meta.total_frames}",
        f"- **FPS:** {meta.fps}",
        "- **Episode length (frames):** "
        + (
            f"min {min(lengths)}, max {max(lengths)}, mean {sum(lengths) / len(lengths):.1f}"
            if lengths
            else "n/a"
        ),
        f"- **Codebase version:** {info.get('codebase_version')}",
        "",
        "### Features",
        "",
        _features_table(meta.features),
        "",
        "### How to train on it",
        "",
        "```bash",
        f"uav-hub pull --repo-id={repo_id} --root=data/{repo_id}",
        f"lerobot-train --policy.type=uav_bc --dataset.repo_id={repo_id} \\",
        f"    --dataset.root=data/{repo_id} --dataset.use_imagenet_stats=false \\",
        "    --policy.observations=O4 --steps=2000 --policy.device=cpu --policy.push_to_hub=false",
        "```",
    ]
    return "\n".join(lines)


# -- push / pull --------------------------------------------------------------------------------
def push_dataset(
    repo_id: str,
    root: Path | str | None = None,
    private: bool = False,
    *,
    tags: list[str] | None = None,
    license: str = "apache-2.0",
    push_videos: bool = True,
    upload_large_folder: bool = False,
    branch: str | None = None,
    provenance: Mapping[str, Any] | None = None,
) -> str:
    """Upload a local LeRobot dataset with ``LeRobotDataset.push_to_hub`` and a project card.

    Args:
        repo_id: ``namespace/name`` on the Hub.
        root: the dataset directory; default ``$HF_LEROBOT_HOME/<repo_id>``.
        private: create the repo private (an existing public repo is made private too).
        tags: extra card tags (``LeRobot`` and the project's tags are always added).
        license: card license id.
        push_videos: upload ``videos/`` as well.
        upload_large_folder: use ``HfApi.upload_large_folder`` (resumable, many commits).
        branch: push to this branch (created if missing) instead of ``main``.
        provenance: recording provenance for the card (see :func:`build_dataset_card`).

    Returns:
        The dataset's URL on the Hub. LeRobot also tags the pushed revision ``v3.0``.

    Raises:
        HubError: the dataset does not load locally, its card does not pass the Hub's check,
            or the Hub refused / could not be reached. The local directory is only read. The
            card is checked (the Hub's ``validate-yaml``, which ``LeRobotDataset.push_to_hub``
            reaches only after uploading every data file) before anything is uploaded, and a
            repo this call created is deleted again when the push fails part-way, so no repo
            is left without its card and its ``v3.0`` tag.
    """
    root = Path(root) if root is not None else default_root(repo_id)
    dataset = _load_local(repo_id, root)
    card = build_dataset_card(dataset.meta, repo_id, provenance)
    card_tags = CARD_TAGS + list(tags or [])
    _prepare_client()
    api = HfApi()
    try:
        _check_card(dataset, repo_id, card_tags, license, card)
        created = not api.repo_exists(repo_id, repo_type="dataset")
    except _FAILURES as err:
        raise HubError(_describe(err, repo_id, branch)) from err
    try:
        if branch:
            # LeRobot branches off its own revision ("v3.0"), which a new repo lacks: branch
            # off main first, so LeRobot's create_branch(exist_ok=True) finds it in place.
            api.create_repo(repo_id, repo_type="dataset", private=private, exist_ok=True)
            api.create_branch(repo_id, branch=branch, repo_type="dataset", exist_ok=True)
        dataset.push_to_hub(
            branch=branch,
            tags=card_tags,
            license=license,
            push_videos=push_videos,
            private=private,
            upload_large_folder=upload_large_folder,
            dataset_description=card,
        )
        if private:
            api.update_repo_settings(repo_id, private=True, repo_type="dataset")
    except _FAILURES as err:
        message = _describe(err, repo_id, branch)
        if not created:
            message += "; the repo existed before and keeps what was uploaded: push again"
        else:
            with contextlib.suppress(*_FAILURES):
                api.delete_repo(repo_id, repo_type="dataset", missing_ok=True)
                message += "; the half-pushed repo was deleted"
        raise HubError(message) from err
    return f"{constants.ENDPOINT}/datasets/{repo_id}"


def _check_card(
    dataset: LeRobotDataset, repo_id: str, tags: list[str], license: str, description: str
) -> None:
    """Validate the card ``LeRobotDataset.push_to_hub`` will write, the way its upload will
    (``RepoCard.validate``: the Hub's ``validate-yaml``, on loopback when the Hub is)."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    card = create_lerobot_dataset_card(
        tags=tags,
        dataset_info=dataset.meta.info,
        license=license,
        repo_id=repo_id,
        dataset_description=description,
    )
    card.validate(repo_type="dataset")


def _verify(dataset: LeRobotDataset) -> None:
    """Check the frame count and decode the first and last frames with every feature."""
    n = len(dataset)
    if n != dataset.meta.total_frames:
        raise HubError(
            f"pulled dataset has {n} frames, its metadata says {dataset.meta.total_frames}"
        )
    for index in sorted({0, n - 1} if n else set()):
        try:
            missing = set(dataset.meta.features) - set(dataset[index])
        except Exception as err:  # any decoding failure means the download is unusable
            raise HubError(f"pulled frame {index} does not decode: {_one_line(err)}") from err
        if missing:
            raise HubError(f"pulled frame {index} lacks features {sorted(missing)}")


def pull_dataset(
    repo_id: str, root: Path | str | None = None, revision: str = "v3.0", *, overwrite: bool = False
) -> Path:
    """Download a dataset the way LeRobot does (versioned: ``v3.0`` resolves to the newest
    compatible version tag or branch) and check that it loads.

    Args:
        repo_id: ``namespace/name`` on the Hub.
        root: destination directory; default ``$HF_LEROBOT_HOME/<repo_id>``.
        revision: a LeRobot version (``v3.0``), a branch, a tag or a commit sha.
        overwrite: replace a non-empty ``root`` (only after the download succeeded).

    Returns:
        ``root``, holding the dataset.

    Raises:
        HubError: ``root`` is not empty and ``overwrite`` is false, or the repo/revision is
            missing, the Hub refused / could not be reached, or the data does not load. ``root``
            is left untouched in every failure.
    """
    root = Path(root) if root is not None else default_root(repo_id)
    if root.exists() and not root.is_dir():
        raise HubError(f"{root} exists and is not a directory")
    if root.is_dir() and any(root.iterdir()) and not overwrite:
        raise HubError(f"{root} is not empty: pass overwrite=True (--overwrite=true) to replace it")
    _prepare_client()
    root.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{root.name}.pull-", dir=root.parent))
    try:
        fresh = staging / "dataset"
        try:
            refs = HfApi().list_repo_refs(repo_id, repo_type="dataset")
        except _FAILURES as err:
            raise HubError(_describe(err, repo_id, revision)) from err
        available = sorted(ref.name for ref in refs.branches + refs.tags)
        try:
            dataset = LeRobotDataset(repo_id, root=fresh, revision=revision)
        except _FAILURES as err:
            raise HubError(_describe(err, repo_id, revision, available)) from err
        _verify(dataset)
        # snapshot_download's bookkeeping: LeRobot takes a root holding it for a legacy mirror
        # and re-downloads it whenever the dataset is opened without an explicit root.
        shutil.rmtree(fresh / ".cache" / "huggingface", ignore_errors=True)
        with contextlib.suppress(OSError):
            (fresh / ".cache").rmdir()
        previous = staging / "previous"
        if root.exists():
            root.rename(previous)
        try:
            fresh.rename(root)
        except OSError as err:
            if previous.exists():
                previous.rename(root)
            raise HubError(f"cannot move the pulled dataset to {root}: {_one_line(err)}") from err
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return root
