"""Push a policy folder to the loopback Hub and pull it back (the demo's Hub stage).

    python -m uav_lerobot.pipeline.policy_hub push --repo-id=NS/NAME --folder=DIR
    python -m uav_lerobot.pipeline.policy_hub pull --repo-id=NS/NAME --local-dir=DIR

The same as ``HfApi().upload_folder(repo_id, folder_path=DIR)`` and
``snapshot_download(repo_id, local_dir=DIR)`` with ``huggingface_hub``'s own client, but it
refuses to run unless ``HF_ENDPOINT`` is a loopback URL, and installs the project's
loopback-only client first, so nothing can reach another host. (The ``hf upload`` CLI would do
the same transfer, but it also asks PyPI for a newer version.) Exit status 1 with
``error: <message>`` on failure.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path


def _client():
    from huggingface_hub import constants

    from uav_lerobot.testing.network_guard import install_loopback_only_client, is_loopback_url

    if not is_loopback_url(constants.ENDPOINT):
        raise RuntimeError(
            f"HF_ENDPOINT={constants.ENDPOINT} is not a loopback URL: this tool only talks to "
            "a local Hub (uav-hub serve)"
        )
    install_loopback_only_client()
    from huggingface_hub import HfApi

    return HfApi()


def push(repo_id: str, folder: Path) -> str:
    """Create the model repo ``repo_id`` (if missing) and upload ``folder`` into it."""
    if not (folder / "config.json").is_file():
        raise RuntimeError(f"{folder} is not a policy folder (no config.json)")
    api = _client()
    api.create_repo(repo_id, repo_type="model", exist_ok=True)
    info = api.upload_folder(
        repo_id=repo_id,
        folder_path=folder,
        repo_type="model",
        commit_message="uav-demo: fine-tuned uav_sac policy",
    )
    return str(getattr(info, "commit_url", "") or f"{api.endpoint}/{repo_id}")


def pull(repo_id: str, local_dir: Path) -> Path:
    """Download the newest revision of ``repo_id`` into ``local_dir`` (which must be empty or
    missing); the client's ``.cache/huggingface`` bookkeeping is removed afterwards."""
    if local_dir.exists() and any(local_dir.iterdir()):
        raise RuntimeError(f"{local_dir} is not empty")
    _client()
    from huggingface_hub import snapshot_download

    snapshot_download(repo_id, repo_type="model", local_dir=local_dir)
    shutil.rmtree(local_dir / ".cache", ignore_errors=True)
    return local_dir


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m uav_lerobot.pipeline.policy_hub")
    sub = parser.add_subparsers(dest="command", required=True)
    p_push = sub.add_parser("push", help="upload a policy folder")
    p_push.add_argument("--repo-id", "--repo_id", required=True)
    p_push.add_argument("--folder", type=Path, required=True)
    p_pull = sub.add_parser("pull", help="download a policy repo")
    p_pull.add_argument("--repo-id", "--repo_id", required=True)
    p_pull.add_argument("--local-dir", "--local_dir", type=Path, required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "push":
            print(f"pushed {args.folder} to {push(args.repo_id, args.folder)}")
        else:
            print(f"pulled {args.repo_id} into {pull(args.repo_id, args.local_dir)}")
    except Exception as err:  # one line for the user, whatever failed (HTTP, files, refusal)
        print(f"error: {type(err).__name__}: {err}".splitlines()[0], file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    os.environ.setdefault("HF_HUB_DISABLE_XET", "1")
    sys.exit(main())
