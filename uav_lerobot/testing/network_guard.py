"""Keep ``huggingface_hub`` on loopback: refuse every other host, route the card validator home.

``huggingface_hub`` sends all its HTTP traffic through one shared ``httpx`` client made by a
factory (``set_client_factory``). :func:`install_loopback_only_client` swaps in a client whose
transport refuses any host that is not loopback *before* any DNS lookup or connection, and that
sends the one URL the library hard-codes, ``https://huggingface.co/api/validate-yaml`` (used by
``RepoCard.validate`` inside ``DatasetCard.push_to_hub``), to the configured endpoint instead.
"""

from __future__ import annotations

import ipaddress

import httpx
from huggingface_hub import constants, set_async_client_factory, set_client_factory
from huggingface_hub.utils._http import (
    async_hf_request_event_hook,
    async_hf_response_event_hook,
    hf_request_event_hook,
)

__all__ = [
    "NonLoopbackRequestError",
    "install_loopback_only_client",
    "is_loopback_url",
]

_HARDCODED_VALIDATOR = ("huggingface.co", "/api/validate-yaml")


class NonLoopbackRequestError(httpx.TransportError):
    """A request to a non-loopback host was refused (nothing was sent).

    A ``TransportError`` but not a ``NetworkError``: ``huggingface_hub`` does not retry it and
    does not mistake it for "offline, use the cache".
    """


def _is_loopback_host(host: str) -> bool:
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def is_loopback_url(url: str) -> bool:
    """Whether ``url`` points at a loopback host (127.0.0.0/8, ::1 or localhost)."""
    return _is_loopback_host(httpx.URL(url).host)


def _checked(request: httpx.Request, endpoint: str | None) -> httpx.Request:
    url = request.url
    if (url.host, url.path) == _HARDCODED_VALIDATOR:
        target = httpx.URL((endpoint or constants.ENDPOINT).rstrip("/") + url.path)
        headers = [(k, v) for k, v in request.headers.multi_items() if k.lower() != "host"]
        headers.insert(0, ("Host", target.netloc.decode()))
        request = httpx.Request(
            request.method,
            target,
            headers=headers,
            stream=request.stream,
            extensions=request.extensions,
        )
    if not _is_loopback_host(request.url.host):
        raise NonLoopbackRequestError(
            f"refused {request.method} {request.url}: only loopback hosts may be contacted "
            "(uav_lerobot's loopback-only Hub client is installed)",
            request=request,
        )
    return request


class LoopbackOnlyTransport(httpx.BaseTransport):
    """An ``httpx`` transport that only talks to loopback hosts."""

    def __init__(self, endpoint: str | None = None) -> None:
        self._endpoint = endpoint
        self._inner = httpx.HTTPTransport()

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        """Check (and maybe re-target) the request, then send it."""
        return self._inner.handle_request(_checked(request, self._endpoint))

    def close(self) -> None:
        """Close the pooled connections."""
        self._inner.close()


class AsyncLoopbackOnlyTransport(httpx.AsyncBaseTransport):
    """The asynchronous twin of :class:`LoopbackOnlyTransport`."""

    def __init__(self, endpoint: str | None = None) -> None:
        self._endpoint = endpoint
        self._inner = httpx.AsyncHTTPTransport()

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        """Check (and maybe re-target) the request, then send it."""
        return await self._inner.handle_async_request(_checked(request, self._endpoint))

    async def aclose(self) -> None:
        """Close the pooled connections."""
        await self._inner.aclose()


def install_loopback_only_client(endpoint: str | None = None) -> None:
    """Make every ``huggingface_hub`` request loopback-only (sync and async clients).

    Args:
        endpoint: where the hard-coded ``huggingface.co/api/validate-yaml`` goes; None means
            ``huggingface_hub.constants.ENDPOINT`` at request time (so tests may repoint it).

    Also disables Xet uploads/downloads (``constants.HF_HUB_DISABLE_XET``): the Xet client opens
    its own connections outside ``httpx``, where this guard could not see them.
    """
    if endpoint is not None and not is_loopback_url(endpoint):
        raise ValueError(f"endpoint {endpoint!r} is not a loopback URL")
    constants.HF_HUB_DISABLE_XET = True

    def client() -> httpx.Client:
        return httpx.Client(
            transport=LoopbackOnlyTransport(endpoint),
            follow_redirects=True,
            timeout=None,
            event_hooks={"request": [hf_request_event_hook]},
        )

    def async_client() -> httpx.AsyncClient:
        return httpx.AsyncClient(
            transport=AsyncLoopbackOnlyTransport(endpoint),
            follow_redirects=True,
            timeout=None,
            event_hooks={
                "request": [async_hf_request_event_hook],
                "response": [async_hf_response_event_hook],
            },
        )

    set_client_factory(client)
    set_async_client_factory(async_client)
