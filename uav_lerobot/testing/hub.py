"""A git-less Hugging Face Hub protocol server bound to 127.0.0.1.

The real ``huggingface_hub`` client (and LeRobot on top of it) talks to this server in tests and
in offline labs: set ``HF_ENDPOINT`` to :attr:`HubServer.url`, ``HF_HUB_DISABLE_XET=1`` and any
``HF_TOKEN``. It implements the part of the Hub's HTTP API that ``LeRobotDataset.push_to_hub``,
``snapshot_download``, ``hf_hub_download`` and LeRobot's versioned pulls use: repo create/delete/
settings/info, preupload, the git-LFS batch API with single-part PUT uploads, ndjson commits,
branches, tags, refs, commit history, tree listings, paths-info, YAML validation and ``resolve``
downloads with ``Range`` support.

Storage (under ``data_dir``, survives restarts)::

    blobs/<sha256>                            file contents, content-addressed
    repos/<type>s/<ns>/<name>/repo.json       {"private", "createdAt", "branches", "tags"}
    repos/<type>s/<ns>/<name>/commits/<sha1>.json
        {"id", "parents", "title", "message", "date",
         "files": {path: {"sha256", "size", "lfs", "oid"}}}

Every commit is a full manifest, so a branch, a tag or a commit sha resolves to a file list at
once. Auth: any ``Bearer`` token may write; writes without a token get 401. Private repos are
invisible (401 ``RepoNotFound``) without a token. Not implemented: pull requests, Xet, multipart
LFS uploads, pagination (listings are returned in one page) and single-segment repo ids.
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import re
import shutil
import tempfile
import threading
import time
from collections.abc import Iterator
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

__all__ = ["HubServer", "HubStore", "HubRequestError"]

API_TYPES = {"models": "model", "datasets": "dataset"}
URL_PREFIX = {"model": "", "dataset": "datasets/"}
GITATTRIBUTES = (
    "*.parquet filter=lfs diff=lfs merge=lfs -text\n*.mp4 filter=lfs diff=lfs merge=lfs -text\n"
    "*.png filter=lfs diff=lfs merge=lfs -text\n*.safetensors filter=lfs diff=lfs merge=lfs -text\n"
    "*.bin filter=lfs diff=lfs merge=lfs -text\n*.pt filter=lfs diff=lfs merge=lfs -text\n"
)
LFS_SUFFIXES = tuple(line.split(" ", 1)[0][1:] for line in GITATTRIBUTES.splitlines())
LFS_MIN_SIZE = 10 * 1024 * 1024  # like the Hub: files of 10 MB or more always go through LFS
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,95}$")
_SHA1_RE = re.compile(r"^[0-9a-f]{40}$")
_SHA256_RE = re.compile(r"^[0-9a-f]{64}$")


class HubRequestError(Exception):
    """An HTTP error answer: status, message and the Hub's ``X-Error-Code`` (if any)."""

    def __init__(self, status: int, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.status, self.message, self.code = status, message, code


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S.000Z", time.gmtime())


def _git_blob_oid(data: bytes) -> str:
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def _lfs_pointer(sha256: str, size: int) -> bytes:
    return (
        f"version https://git-lfs.github.com/spec/v1\noid sha256:{sha256}\nsize {size}\n".encode()
    )


def _write_json(path: Path, obj: Any) -> None:
    """Write JSON atomically (temp file + rename), so a crash never leaves half a manifest."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{threading.get_ident()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1, sort_keys=True))
    os.replace(tmp, path)


def _check_repo_path(path: str) -> None:
    """Refuse a commit path the real Hub refuses: empty, absolute (a leading ``/``) or with a
    ``..`` segment; stored, it would make every download of the repo fail."""
    if not path or path.startswith("/") or ".." in path.split("/"):
        raise HubRequestError(400, f"Invalid path in commit: {path!r} (no leading '/', no '..')")


class HubStore:
    """On-disk repos (JSON manifests) plus a content-addressed blob store; thread-safe."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.blobs = self.root / "blobs"
        self.blobs.mkdir(parents=True, exist_ok=True)
        self.lock = threading.RLock()

    # -- blobs ---------------------------------------------------------------------------------
    def blob_path(self, sha256: str) -> Path:
        """Path of the blob with this sha256 (it may not exist)."""
        return self.blobs / sha256

    def put_blob(self, data: bytes) -> str:
        """Store ``data`` and return its sha256."""
        sha = hashlib.sha256(data).hexdigest()
        if not self.blob_path(sha).exists():
            fd, tmp = tempfile.mkstemp(dir=self.blobs, prefix=".in-")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, self.blob_path(sha))
        return sha

    def put_blob_stream(self, chunks: Iterator[bytes], sha256: str, size: int) -> None:
        """Store a streamed upload after checking it hashes to ``sha256`` and has ``size`` bytes."""
        digest, n = hashlib.sha256(), 0
        fd, tmp = tempfile.mkstemp(dir=self.blobs, prefix=".in-")
        try:
            with os.fdopen(fd, "wb") as f:
                for chunk in chunks:
                    digest.update(chunk)
                    n += len(chunk)
                    f.write(chunk)
            if digest.hexdigest() != sha256 or n != size:
                raise HubRequestError(
                    400, f"uploaded content does not match oid {sha256} / size {size}"
                )
            os.replace(tmp, self.blob_path(sha256))
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    # -- repos ---------------------------------------------------------------------------------
    def _dir(self, repo_type: str, repo_id: str) -> Path:
        return self.root / "repos" / f"{repo_type}s" / repo_id

    def load_repo(self, repo_type: str, repo_id: str) -> dict[str, Any] | None:
        """The repo record (private flag, branches, tags), or None if the repo does not exist."""
        path = self._dir(repo_type, repo_id) / "repo.json"
        return json.loads(path.read_text()) if path.exists() else None

    def save_repo(self, repo_type: str, repo_id: str, repo: dict[str, Any]) -> None:
        """Persist a repo record."""
        _write_json(self._dir(repo_type, repo_id) / "repo.json", repo)

    def delete_repo(self, repo_type: str, repo_id: str) -> None:
        """Remove a repo's record and commits (its blobs stay: other repos may share them)."""
        shutil.rmtree(self._dir(repo_type, repo_id))

    def load_commit(self, repo_type: str, repo_id: str, sha: str) -> dict[str, Any]:
        """A commit manifest by its full sha."""
        return json.loads((self._dir(repo_type, repo_id) / "commits" / f"{sha}.json").read_text())

    def has_commit(self, repo_type: str, repo_id: str, sha: str) -> bool:
        """Whether a commit with this full sha exists in the repo."""
        return (self._dir(repo_type, repo_id) / "commits" / f"{sha}.json").exists()

    def write_commit(
        self,
        repo_type: str,
        repo_id: str,
        parents: list[str],
        files: dict[str, Any],
        title: str,
        message: str = "",
    ) -> str:
        """Write a new commit manifest and return its sha (does not move any branch)."""
        body = {
            "parents": parents,
            "title": title,
            "message": message,
            "date": _now(),
            "files": files,
            "nonce": time.time_ns(),
        }
        sha = hashlib.sha1(json.dumps(body, sort_keys=True).encode()).hexdigest()
        del body["nonce"]
        _write_json(self._dir(repo_type, repo_id) / "commits" / f"{sha}.json", {"id": sha, **body})
        return sha

    def resolve(self, repo_type: str, repo_id: str, repo: dict[str, Any], rev: str) -> str:
        """Resolve a branch, a tag (also as ``refs/heads/X`` / ``refs/tags/X``) or a sha."""
        name = rev.removeprefix("refs/heads/").removeprefix("refs/tags/")
        if name in repo["branches"]:
            return repo["branches"][name]
        if name in repo["tags"]:
            return repo["tags"][name]
        if _SHA1_RE.match(rev) and self.has_commit(repo_type, repo_id, rev):
            return rev
        raise HubRequestError(404, f"Invalid rev id: {rev}", "RevisionNotFound")

    def file_entry(self, data: bytes, lfs: bool) -> dict[str, Any]:
        """Store ``data`` and return its manifest entry."""
        sha = self.put_blob(data)
        return (
            self.lfs_entry(sha, len(data))
            if lfs
            else {"sha256": sha, "size": len(data), "lfs": False, "oid": _git_blob_oid(data)}
        )

    @staticmethod
    def lfs_entry(sha256: str, size: int) -> dict[str, Any]:
        """Manifest entry of an LFS file: its git oid is the one of its pointer file."""
        return {
            "sha256": sha256,
            "size": size,
            "lfs": True,
            "oid": _git_blob_oid(_lfs_pointer(sha256, size)),
        }


def _tree_entry(path: str, entry: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "file", "path": path, "oid": entry["oid"], "size": entry["size"]}
    if entry["lfs"]:
        out["lfs"] = {
            "oid": entry["sha256"],
            "size": entry["size"],
            "pointerSize": len(_lfs_pointer(entry["sha256"], entry["size"])),
        }
    return out


def _folder_entry(path: str, files: dict[str, Any]) -> dict[str, Any]:
    listing = "".join(
        f"{p}:{e['oid']}\n" for p, e in sorted(files.items()) if p.startswith(path + "/")
    )
    return {
        "type": "directory",
        "path": path,
        "oid": hashlib.sha1(listing.encode()).hexdigest(),
        "size": 0,
    }


def _folders(files: dict[str, Any]) -> set[str]:
    return {"/".join(p.split("/")[:i]) for p in files for i in range(1, p.count("/") + 1)}


class _Handler(BaseHTTPRequestHandler):
    """Routes one request; every handler returns (status, json body) or writes a file itself."""

    server: HubServer
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - stdlib signature
        """Keep test output clean: requests are recorded in :attr:`HubServer.hits` instead."""

    # -- plumbing ------------------------------------------------------------------------------
    def do_GET(self) -> None:  # noqa: N802 - stdlib naming
        self._dispatch()

    do_HEAD = do_POST = do_PUT = do_DELETE = do_GET

    def _dispatch(self) -> None:
        self._body_read = False
        url = urlsplit(self.path)
        self.query = parse_qs(url.query)
        self.segs = url.path.strip("/").split("/")  # still %-encoded: revisions may contain "/"
        try:
            try:
                route, result = self._route()
            except (KeyError, TypeError, ValueError) as err:
                raise HubRequestError(400, f"malformed request: {err!r}") from err
            self.server.hits.append((self.command, route))
            if result is not None:
                self._send_json(*result)
        except HubRequestError as err:
            self.server.hits.append((self.command, f"error {err.status}"))
            if not self._body_read:  # unread bytes would make the socket close with a reset
                try:
                    for _ in self._body_chunks():
                        pass
                except HubRequestError:
                    self.close_connection = True
            self._send_json(err.status, {"error": err.message}, err.code)

    def _send_json(self, status: int, body: Any, error_code: str | None = None) -> None:
        data = json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        if error_code:
            self.send_header("X-Error-Code", error_code)
        if status >= 400:
            self.send_header("X-Error-Message", body["error"])
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(data)

    def _body_chunks(self) -> Iterator[bytes]:
        """The request body, streamed (Content-Length or chunked transfer encoding)."""
        self._body_read = True
        if self.headers.get("Transfer-Encoding", "").lower() == "chunked":
            while (size := int(self.rfile.readline().split(b";")[0].strip() or b"0", 16)) > 0:
                yield self.rfile.read(size)
                self.rfile.readline()
            while self.rfile.readline() not in (b"\r\n", b"\n", b""):
                pass
            return
        left = int(self.headers.get("Content-Length") or 0)
        while left > 0:
            chunk = self.rfile.read(min(left, 1 << 20))
            if not chunk:
                raise HubRequestError(400, "truncated request body")
            left -= len(chunk)
            yield chunk

    def _body(self) -> bytes:
        return b"".join(self._body_chunks())

    def _json_body(self) -> dict[str, Any]:
        try:
            obj = json.loads(self._body() or b"{}")
        except json.JSONDecodeError as err:
            raise HubRequestError(400, f"invalid JSON body: {err}") from err
        if not isinstance(obj, dict):
            raise HubRequestError(400, "JSON body must be an object")
        return obj

    def _has_token(self) -> bool:
        auth = self.headers.get("Authorization", "")
        return auth.lower().startswith("bearer ") and bool(auth[7:].strip())

    def _require_token(self) -> None:
        if not self._has_token():
            raise HubRequestError(401, "Authentication required: pass a token to write to this Hub")

    def _repo(self, repo_type: str, repo_id: str, write: bool = False) -> dict[str, Any]:
        if write:
            self._require_token()
        repo = self.server.store.load_repo(repo_type, repo_id)
        if repo is None or (repo["private"] and not self._has_token()):
            status = 401 if repo is not None else 404
            raise HubRequestError(status, "Repository not found", "RepoNotFound")
        return repo

    def _repo_url(self, repo_type: str, repo_id: str) -> str:
        return f"{self.server.url}/{URL_PREFIX[repo_type]}{repo_id}"

    # -- routing -------------------------------------------------------------------------------
    def _route(self) -> tuple[str, tuple[int, Any] | None]:
        s, m = self.segs, self.command
        if s[:2] == ["api", "validate-yaml"] and m == "POST":
            return "/api/validate-yaml", self._validate_yaml()
        if s[:3] == ["api", "repos", "create"] and m == "POST":
            return "/api/repos/create", self._create_repo()
        if s[:3] == ["api", "repos", "delete"] and m == "DELETE":
            return "/api/repos/delete", self._delete_repo()
        if s[0] == "api" and len(s) >= 4 and s[1] in API_TYPES:
            return self._route_api(API_TYPES[s[1]], f"{unquote(s[2])}/{unquote(s[3])}", s[4:])
        if s[0] == "lfs-upload" and len(s) == 2 and m == "PUT":
            return "/lfs-upload/{oid}", self._lfs_put(s[1])
        repo_type, rest = ("dataset", s[1:]) if s[0] == "datasets" else ("model", s)
        if len(rest) >= 2:
            repo_id = f"{unquote(rest[0])}/{unquote(rest[1]).removesuffix('.git')}"
            prefix = "/" + URL_PREFIX[repo_type] + "{id}"
            if rest[1].endswith(".git") and rest[2:] == ["info", "lfs", "objects", "batch"]:
                if m == "POST":
                    return prefix + ".git/info/lfs/objects/batch", self._lfs_batch(
                        repo_type, repo_id
                    )
            elif len(rest) >= 5 and rest[2] == "resolve" and m in ("GET", "HEAD"):
                path = "/".join(unquote(p) for p in rest[4:])
                self._resolve(repo_type, repo_id, unquote(rest[3]), path)
                return prefix + "/resolve/{rev}/{path}", None
        raise HubRequestError(404, f"no route for {m} /{'/'.join(s)}")

    def _route_api(
        self, repo_type: str, repo_id: str, rest: list[str]
    ) -> tuple[str, tuple[int, Any] | None]:
        m, name = self.command, rest[0] if rest else ""
        route = f"/api/{repo_type}s/{{id}}" + (f"/{name}" if name else "")
        rev = unquote(rest[1]) if len(rest) >= 2 else "main"
        if not rest and m == "GET":
            return route, self._info(repo_type, repo_id, "main")
        if name == "revision" and len(rest) == 2 and m == "GET":
            return route + "/{rev}", self._info(repo_type, repo_id, rev)
        handlers = {
            ("POST", "preupload"): self._preupload,
            ("POST", "commit"): self._commit,
            ("POST", "tag"): self._create_tag,
            ("DELETE", "tag"): self._delete_tag,
            ("POST", "branch"): self._create_branch,
            ("DELETE", "branch"): self._delete_branch,
            ("GET", "commits"): self._commits,
            ("POST", "paths-info"): self._paths_info,
        }
        if (m, name) in handlers and len(rest) == 2:
            return route + "/{rev}", handlers[(m, name)](repo_type, repo_id, rev)
        if name == "tree" and len(rest) >= 2 and m == "GET":
            path = "/".join(unquote(p) for p in rest[2:])
            return route + "/{rev}[/{path}]", self._tree(repo_type, repo_id, rev, path)
        if name == "refs" and len(rest) == 1 and m == "GET":
            return route, self._refs(repo_type, repo_id)
        if name == "settings" and len(rest) == 1 and m == "PUT":
            return route, self._settings(repo_type, repo_id)
        raise HubRequestError(404, f"no route for {m} {route}")

    # -- repos ---------------------------------------------------------------------------------
    def _repo_id_from_body(self, body: dict[str, Any]) -> tuple[str, str]:
        repo_type = body.get("type") or "model"
        name, namespace = body.get("name") or "", body.get("organization") or ""
        if repo_type not in URL_PREFIX:
            raise HubRequestError(400, f"unsupported repo type {repo_type!r}")
        if not (_NAME_RE.match(name) and _NAME_RE.match(namespace)):
            raise HubRequestError(400, f"invalid repo id {namespace}/{name}: use namespace/name")
        return repo_type, f"{namespace}/{name}"

    def _create_repo(self) -> tuple[int, Any]:
        self._require_token()
        body = self._json_body()
        repo_type, repo_id = self._repo_id_from_body(body)
        url = self._repo_url(repo_type, repo_id)
        store = self.server.store
        with store.lock:
            if store.load_repo(repo_type, repo_id) is not None:
                return 409, {"error": "You already created this repo", "url": url}
            private = body.get("visibility") == "private" or bool(body.get("private"))
            files = {".gitattributes": store.file_entry(GITATTRIBUTES.encode(), lfs=False)}
            sha = store.write_commit(repo_type, repo_id, [], files, "initial commit")
            store.save_repo(
                repo_type,
                repo_id,
                {"private": private, "createdAt": _now(), "branches": {"main": sha}, "tags": {}},
            )
        return 200, {"url": url, "name": repo_id, "id": repo_id}

    def _delete_repo(self) -> tuple[int, Any]:
        repo_type, repo_id = self._repo_id_from_body(self._json_body())
        store = self.server.store
        with store.lock:
            self._repo(repo_type, repo_id, write=True)  # 401 / 404 as the Hub answers
            store.delete_repo(repo_type, repo_id)
        return 200, {}

    def _settings(self, repo_type: str, repo_id: str) -> tuple[int, Any]:
        body = self._json_body()
        with self.server.store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if "visibility" in body or "private" in body:
                repo["private"] = body.get("visibility") == "private" or bool(body.get("private"))
            self.server.store.save_repo(repo_type, repo_id, repo)
        return 200, {"private": repo["private"]}

    def _manifest(self, repo_type: str, repo_id: str, rev: str) -> tuple[str, dict[str, Any]]:
        repo = self._repo(repo_type, repo_id)
        sha = self.server.store.resolve(repo_type, repo_id, repo, rev)
        return sha, self.server.store.load_commit(repo_type, repo_id, sha)["files"]

    def _info(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        repo = self._repo(repo_type, repo_id)
        sha, files = self._manifest(repo_type, repo_id, rev)
        blobs = self.query.get("blobs", [""])[0].lower() in ("1", "true")
        siblings = []
        for path, entry in sorted(files.items()):
            sibling: dict[str, Any] = {"rfilename": path}
            if blobs:
                sibling.update(size=entry["size"], blobId=entry["oid"])
                if lfs := _tree_entry(path, entry).get("lfs"):
                    sibling["lfs"] = {
                        "size": lfs["size"],
                        "sha256": lfs["oid"],
                        "pointerSize": lfs["pointerSize"],
                    }
            siblings.append(sibling)
        commit = self.server.store.load_commit(repo_type, repo_id, sha)
        info = {
            "_id": hashlib.sha1(repo_id.encode()).hexdigest()[:24],
            "id": repo_id,
            "author": repo_id.split("/")[0],
            "sha": sha,
            "private": repo["private"],
            "gated": False,
            "disabled": False,
            "downloads": 0,
            "likes": 0,
            "tags": [],
            "createdAt": repo["createdAt"],
            "lastModified": commit["date"],
            "siblings": siblings,
            "usedStorage": sum(e["size"] for e in files.values()),
        }
        if repo_type == "model":
            info["modelId"] = repo_id
        return 200, info

    # -- uploads -------------------------------------------------------------------------------
    def _preupload(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        body = self._json_body()
        self._repo(repo_type, repo_id, write=True)
        _, files = self._manifest(repo_type, repo_id, rev)
        out = []
        for f in body.get("files", []):
            path, size = f["path"], int(f["size"])
            sample = base64.b64decode(f.get("sample", ""))
            lfs = size >= LFS_MIN_SIZE or path.endswith(LFS_SUFFIXES) or b"\0" in sample
            old = files.get(path)
            oid = old and (old["sha256"] if old["lfs"] else old["oid"])
            out.append(
                {
                    "path": path,
                    "uploadMode": "lfs" if lfs else "regular",
                    "shouldIgnore": False,
                    "oid": oid,
                }
            )
        return 200, {"files": out}

    def _lfs_batch(self, repo_type: str, repo_id: str) -> tuple[int, Any]:
        body = self._json_body()
        self._repo(repo_type, repo_id, write=True)
        if body.get("operation") != "upload":
            raise HubRequestError(400, "only the LFS 'upload' operation is supported")
        objects = []
        for obj in body.get("objects", []):
            oid, size = str(obj.get("oid")), int(obj.get("size", -1))
            if not _SHA256_RE.match(oid) or size < 0:
                objects.append(
                    {
                        "oid": oid,
                        "size": size,
                        "error": {"code": 422, "message": "invalid oid or size"},
                    }
                )
            elif self.server.store.blob_path(oid).exists():
                objects.append({"oid": oid, "size": size})  # already stored: no action
            else:
                self.server.pending_uploads[oid] = size
                href = f"{self.server.url}/lfs-upload/{oid}"
                objects.append(
                    {
                        "oid": oid,
                        "size": size,
                        "authenticated": True,
                        "actions": {"upload": {"href": href, "expires_in": 3600}},
                    }
                )
        return 200, {"transfer": "basic", "objects": objects, "hash_algo": "sha256"}

    def _lfs_put(self, oid: str) -> tuple[int, Any]:
        """The 'presigned' upload URL handed out by the batch API (no token, like S3)."""
        size = self.server.pending_uploads.get(oid)
        if size is None:
            raise HubRequestError(403, f"no pending LFS upload for oid {oid}")
        self.server.store.put_blob_stream(self._body_chunks(), oid, size)
        self.server.pending_uploads.pop(oid, None)
        return 200, {}

    def _commit(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        raw = self._body()
        for line in raw.splitlines():  # every path first: a refused commit changes nothing
            item = json.loads(line) if line.strip() else {}
            if item.get("key") in ("file", "lfsFile", "deletedFile", "deletedFolder"):
                _check_repo_path(str(item["value"].get("path", "")))
        store = self.server.store
        if self.query.get("create_pr", ["0"])[0] not in ("0", ""):
            raise HubRequestError(400, "pull requests are not supported by this Hub")
        with store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if rev not in repo["branches"]:
                store.resolve(repo_type, repo_id, repo, rev)  # 404 if it is nothing at all
                raise HubRequestError(400, f"cannot commit to {rev!r}: not a branch")
            parent = repo["branches"][rev]
            files = dict(store.load_commit(repo_type, repo_id, parent)["files"])
            header: dict[str, Any] = {}
            for line in raw.splitlines():
                if not line.strip():
                    continue
                item = json.loads(line)
                key, value = item["key"], item["value"]
                if key == "header":
                    header = value
                    if value.get("parentCommit") not in (None, parent):
                        raise HubRequestError(412, f"parent commit is not the head of {rev!r}")
                elif key == "file":
                    files[value["path"]] = store.file_entry(
                        base64.b64decode(value["content"]), False
                    )
                elif key == "lfsFile":
                    sha = value["oid"]
                    if not (_SHA256_RE.match(sha) and store.blob_path(sha).exists()):
                        raise HubRequestError(400, f"LFS object {sha} was not uploaded")
                    files[value["path"]] = store.lfs_entry(sha, store.blob_path(sha).stat().st_size)
                elif key == "deletedFile":
                    if files.pop(value["path"], None) is None:
                        raise HubRequestError(
                            404,
                            f"A file with this name doesn't exist: {value['path']}",
                            "EntryNotFound",
                        )
                elif key == "deletedFolder":
                    folder = value["path"].rstrip("/") + "/"
                    for path in [p for p in files if p.startswith(folder)]:
                        del files[path]
                else:
                    raise HubRequestError(400, f"unsupported commit operation {key!r}")
            sha = store.write_commit(
                repo_type,
                repo_id,
                [parent],
                files,
                header.get("summary") or "update",
                header.get("description", ""),
            )
            repo["branches"][rev] = sha
            store.save_repo(repo_type, repo_id, repo)
        return 200, {
            "success": True,
            "commitOid": sha,
            "hookOutput": "",
            "commitUrl": f"{self._repo_url(repo_type, repo_id)}/commit/{sha}",
        }

    # -- refs ----------------------------------------------------------------------------------
    def _create_tag(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        tag = str(self._json_body().get("tag", ""))
        with self.server.store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if not tag:
                raise HubRequestError(400, "missing tag name")
            if tag in repo["tags"]:
                raise HubRequestError(409, f"Tag {tag} already exists")
            repo["tags"][tag] = self.server.store.resolve(repo_type, repo_id, repo, rev)
            self.server.store.save_repo(repo_type, repo_id, repo)
        return 200, {}

    def _delete_tag(self, repo_type: str, repo_id: str, tag: str) -> tuple[int, Any]:
        with self.server.store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if repo["tags"].pop(tag, None) is None:
                raise HubRequestError(404, f"Invalid rev id: {tag}", "RevisionNotFound")
            self.server.store.save_repo(repo_type, repo_id, repo)
        return 200, {}

    def _create_branch(self, repo_type: str, repo_id: str, branch: str) -> tuple[int, Any]:
        start = self._json_body().get("startingPoint") or "main"
        with self.server.store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if branch in repo["branches"]:
                raise HubRequestError(409, f"Reference already exists: refs/heads/{branch}")
            repo["branches"][branch] = self.server.store.resolve(repo_type, repo_id, repo, start)
            self.server.store.save_repo(repo_type, repo_id, repo)
        return 200, {}

    def _delete_branch(self, repo_type: str, repo_id: str, branch: str) -> tuple[int, Any]:
        with self.server.store.lock:
            repo = self._repo(repo_type, repo_id, write=True)
            if branch == "main":
                raise HubRequestError(403, "Cannot delete the default branch")
            if repo["branches"].pop(branch, None) is None:
                raise HubRequestError(404, f"Invalid rev id: {branch}", "RevisionNotFound")
            self.server.store.save_repo(repo_type, repo_id, repo)
        return 200, {}

    def _refs(self, repo_type: str, repo_id: str) -> tuple[int, Any]:
        repo = self._repo(repo_type, repo_id)

        def refs(kind: str, ref: str) -> list[dict[str, str]]:
            return [
                {"name": n, "ref": f"refs/{ref}/{n}", "targetCommit": sha}
                for n, sha in sorted(repo[kind].items())
            ]

        return 200, {
            "branches": refs("branches", "heads"),
            "tags": refs("tags", "tags"),
            "converts": [],
            "pullRequests": [],
        }

    def _commits(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        sha, _ = self._manifest(repo_type, repo_id, rev)
        out = []
        while sha:
            c = self.server.store.load_commit(repo_type, repo_id, sha)
            out.append(
                {
                    "id": c["id"],
                    "title": c["title"],
                    "message": c["message"],
                    "date": c["date"],
                    "authors": [{"user": "user"}],
                }
            )
            sha = c["parents"][0] if c["parents"] else ""
        return 200, out

    # -- reads ---------------------------------------------------------------------------------
    def _tree(self, repo_type: str, repo_id: str, rev: str, path: str) -> tuple[int, Any]:
        _, files = self._manifest(repo_type, repo_id, rev)
        folders = _folders(files)
        if path and path not in folders:
            raise HubRequestError(404, f"Entry not found: {path}", "EntryNotFound")
        recursive = self.query.get("recursive", [""])[0].lower() in ("1", "true")
        base = path + "/" if path else ""

        def wanted(p: str) -> bool:
            return p.startswith(base) and (recursive or "/" not in p[len(base) :])

        out = [_folder_entry(p, files) for p in sorted(folders) if wanted(p)]
        out += [_tree_entry(p, e) for p, e in sorted(files.items()) if wanted(p)]
        return 200, out

    def _paths_info(self, repo_type: str, repo_id: str, rev: str) -> tuple[int, Any]:
        form = parse_qs(self._body().decode())
        _, files = self._manifest(repo_type, repo_id, rev)
        folders, out = _folders(files), []
        for path in form.get("paths", []):
            path = path.strip("/")
            if path in files:
                out.append(_tree_entry(path, files[path]))
            elif path in folders:
                out.append(_folder_entry(path, files))
        return 200, out

    def _resolve(self, repo_type: str, repo_id: str, rev: str, path: str) -> None:
        sha, files = self._manifest(repo_type, repo_id, rev)
        entry = files.get(path)
        if entry is None:
            raise HubRequestError(404, f"Entry not found: {path}", "EntryNotFound")
        size = entry["size"]
        start, end = 0, size - 1
        status = HTTPStatus.OK
        if rng := self.headers.get("Range"):
            match = re.fullmatch(r"bytes=(\d*)-(\d*)", rng.strip())
            if match and match.group(1):
                start = int(match.group(1))
                end = min(int(match.group(2)), size - 1) if match.group(2) else size - 1
            elif match and match.group(2):
                start = max(size - int(match.group(2)), 0)
            if not match or start >= size or start > end:
                self.send_response(416)
                self.send_header("Content-Range", f"bytes */{size}")
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            status = HTTPStatus.PARTIAL_CONTENT
        etag = entry["sha256"] if entry["lfs"] else entry["oid"]
        self.send_response(status)
        self.send_header("Content-Type", "application/octet-stream")
        self.send_header("Content-Length", str(end - start + 1))
        self.send_header("Accept-Ranges", "bytes")
        self.send_header("ETag", f'"{etag}"')
        self.send_header("X-Repo-Commit", sha)
        if entry["lfs"]:
            self.send_header("X-Linked-Etag", f'"{etag}"')
            self.send_header("X-Linked-Size", str(size))
        if status == HTTPStatus.PARTIAL_CONTENT:
            self.send_header("Content-Range", f"bytes {start}-{end}/{size}")
        self.end_headers()
        if self.command == "GET":
            with open(self.server.store.blob_path(entry["sha256"]), "rb") as f:
                f.seek(start)
                left = end - start + 1
                while left > 0 and (chunk := f.read(min(left, 1 << 20))):
                    self.wfile.write(chunk)
                    left -= len(chunk)

    def _validate_yaml(self) -> tuple[int, Any]:
        """Check the README front matter is delimited (a full YAML check needs a YAML parser)."""
        content = str(self._json_body().get("content", ""))
        lines = content.splitlines()
        if lines and lines[0].strip() == "---" and "---" not in (ln.strip() for ln in lines[1:]):
            raise HubRequestError(400, "README.md metadata block is not closed by '---'")
        return 200, {"errors": [], "warnings": []}


class HubServer(ThreadingHTTPServer):
    """The loopback Hub: ``with HubServer(tmp) as hub: ... hub.url ...``.

    Args:
        data_dir: where repos and blobs are stored (created if missing; reused across restarts).
        port: TCP port on 127.0.0.1; 0 picks a free one.
    """

    daemon_threads = True

    def __init__(self, data_dir: Path, port: int = 0) -> None:
        if not 0 <= port <= 65535:
            raise ValueError(f"port must be in 0..65535 (0: any free one), got {port}")
        super().__init__(("127.0.0.1", port), _Handler)  # first: a taken port creates nothing
        self.store = HubStore(Path(data_dir))
        self.pending_uploads: dict[str, int] = {}
        self.hits: list[tuple[str, str]] = []
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """Base URL to use as ``HF_ENDPOINT``."""
        return f"http://127.0.0.1:{self.server_address[1]}"

    def start(self) -> HubServer:
        """Serve in a background daemon thread."""
        self._thread = threading.Thread(target=self.serve_forever, name="hub-server", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the socket."""
        if self._thread is not None:
            self.shutdown()
            self._thread.join()
            self._thread = None
        self.server_close()

    def __enter__(self) -> HubServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(data_dir: Path, port: int) -> None:
    """Run the server in the foreground until interrupted (Ctrl-C)."""
    with HubServer(data_dir, port) as hub:
        print(
            f"Hub serving {Path(data_dir).resolve()} at {hub.url} (HF_ENDPOINT={hub.url})",
            flush=True,
        )
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass


def main(argv: list[str] | None = None) -> None:
    """``python -m uav_lerobot.testing.hub --port P --data DIR``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=0, help="TCP port on 127.0.0.1 (0: any free)")
    parser.add_argument("--data", type=Path, required=True, help="storage directory")
    args = parser.parse_args(argv)
    serve(args.data, args.port)


if __name__ == "__main__":
    main()
