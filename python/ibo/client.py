"""A client of a running ``ibo serve``: read the session, follow its events, answer queries,
export the log. A decision maker in a notebook, or a teleoperation script.

    >>> import ibo
    >>> client = ibo.Client("http://127.0.0.1:8080/")
    >>> query = client.wait_for_query()          # an ibo.Query; blocks until the server asks
    >>> client.answer(ibo.Shaping(query.x_best * 0.9), episode=query)

Only the standard library is used (``urllib``). Every HTTP error raises ``ClientError`` with
the server's own message and the status code (409: the query is closed or was answered
elsewhere; 422: the answer does not fit; 401: a token is needed).
"""

import json
import socket
import urllib.error
import urllib.parse
import urllib.request
from typing import Any, Dict, Iterator, List, Optional, Tuple, Union

import math

from ._ibo import IboError, Mixture, Preference, Query, Shaping, Skip

__all__ = ["Client", "ClientError"]


class ClientError(IboError):
    """An HTTP error of ``ibo serve``: ``status`` is the code, ``message`` the server's text."""

    def __init__(self, status: int, message: str):
        super().__init__(f"{status}: {message}")
        self.status = status
        self.message = message


def _plain(value: Any) -> Any:
    """Numbers and lists a JSON body can carry (numpy arrays and scalars become lists and
    floats); NaN and infinities are refused with what to do."""
    if hasattr(value, "tolist"):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{value} is not a finite number; every value of an answer must be finite")
    return value


def feedback_json(feedback: Any) -> Dict[str, Any]:
    """The web API's form of a feedback object (a dict passes through, its arrays as lists)."""
    if isinstance(feedback, dict):
        return {k: _plain(v) for k, v in feedback.items()}
    if isinstance(feedback, Shaping):
        return {"kind": "shaping", "x_user": _plain([float(v) for v in feedback.x_user])}
    if isinstance(feedback, Preference):
        return {"kind": "preference", "preferred": list(feedback.preferred)}
    if isinstance(feedback, Mixture):
        return {
            "kind": "mixture",
            "x_user": _plain([float(v) for v in feedback.x_user]),
            "preferred": list(feedback.preferred),
        }
    if isinstance(feedback, Skip):
        return {"kind": "skip"}
    raise TypeError(
        "feedback must be ibo.Shaping, ibo.Preference, ibo.Mixture, ibo.Skip or a dict, not "
        + type(feedback).__name__
    )


class Client:
    """A client of ``ibo serve`` at ``url`` (the URL it printed; a ``?token=`` in it is used,
    or pass ``token``). ``timeout`` is in seconds per request."""

    def __init__(self, url: str = "http://127.0.0.1:8080/", token: Optional[str] = None,
                 timeout: float = 30.0):
        parts = urllib.parse.urlsplit(url)
        if parts.scheme not in ("http", "https") or not parts.netloc:
            raise ValueError(f"'{url}' is not an http URL; pass the URL `ibo serve` printed")
        query = urllib.parse.parse_qs(parts.query)
        if token is None and "token" in query:
            token = query["token"][0]
        self.base = f"{parts.scheme}://{parts.netloc}"
        self.token = token
        self.timeout = timeout

    def __repr__(self) -> str:
        return f"Client({self.base!r})"

    # -- HTTP ---------------------------------------------------------------------------

    def _request(self, method: str, path: str, body: Optional[Any] = None,
                 timeout: Optional[float] = None, accept: str = "application/json"):
        headers = {"Accept": accept}
        data = None
        if body is not None:
            data = json.dumps(body, allow_nan=False).encode()
            headers["Content-Type"] = "application/json"
        if self.token:
            headers["Authorization"] = f"Bearer {self.token}"
        request = urllib.request.Request(self.base + path, data=data, headers=headers,
                                         method=method)
        try:
            return urllib.request.urlopen(request, timeout=timeout or self.timeout)
        except urllib.error.HTTPError as error:
            text = error.read().decode(errors="replace")
            try:
                message = json.loads(text).get("error", text)
            except ValueError:
                message = text
            raise ClientError(error.code, message) from None
        except urllib.error.URLError as error:
            raise IboError(
                f"cannot reach ibo serve at {self.base} ({error.reason}); is it running?"
            ) from None

    def _json(self, method: str, path: str, body: Optional[Any] = None) -> Any:
        with self._request(method, path, body) as response:
            return json.loads(response.read())

    # -- reading ------------------------------------------------------------------------

    def session(self) -> Dict[str, Any]:
        """The session's settings: task, mode, metric, budget, parameters and their bounds."""
        return self._json("GET", "/api/session")

    def state(self) -> Dict[str, Any]:
        """``{"status": ..., "history": [episode rows]}``."""
        return self._json("GET", "/api/state")

    def status(self) -> Dict[str, Any]:
        """The status: ``phase`` (starting, running, waiting, finished, failed), the episode,
        the open ``query`` while waiting."""
        return self.state()["status"]

    def episodes(self) -> List[Dict[str, Any]]:
        """Every completed episode: source, x, y, best_y, feedback, seed."""
        return self._json("GET", "/api/episodes")

    def episode(self, episode: int) -> Dict[str, Any]:
        """One completed episode (0-based)."""
        return self._json("GET", f"/api/episodes/{int(episode)}")

    def rollout(self, episode: int) -> Dict[str, Any]:
        """One episode's rollout, step by step."""
        return self._json("GET", f"/api/episodes/{int(episode)}/rollout")

    def _query(self, query: Dict[str, Any]) -> Query:
        """The server's query as an ``ibo.Query``, the type ``InteractiveSession.next_step()``
        returns, so that one decision maker (a ``SimulatedDecisionMaker`` or a function) serves
        both."""
        if not hasattr(self, "_parameters"):
            self._parameters = self.session()["parameters"]
        bounds = [(p["lower"], p["upper"]) for p in self._parameters]
        names = [p["name"] for p in self._parameters]
        return Query(query["episode"], query["x_best"], query["best_return"], bounds,
                     allowed=query["allowed"], names=names)

    def query(self) -> Optional[Query]:
        """The open query as an ``ibo.Query`` (episode, x_best, best_return, allowed, bounds,
        names), or ``None``."""
        status = self.status()
        return self._query(status["query"]) if status.get("phase") == "waiting" else None

    def events(self, timeout: Optional[float] = None) -> Iterator[Tuple[str, Any]]:
        """The server's events as ``(name, data)``: first ``state``, then ``status`` and
        ``episode`` as they happen (``resync``: call ``state()``). Ends when the server closes
        the stream; ``timeout`` bounds the wait for each line (``socket.timeout`` after it)."""
        response = self._request("GET", "/api/events", accept="text/event-stream",
                                 timeout=timeout or 3600.0)
        with response:
            name, data = "message", []
            for raw in response:
                line = raw.decode().rstrip("\r\n")
                if line == "":
                    if data:
                        yield name, json.loads("\n".join(data))
                    name, data = "message", []
                elif line.startswith(":"):
                    continue
                elif line.startswith("event:"):
                    name = line[6:].strip()
                elif line.startswith("data:"):
                    data.append(line[5:].lstrip())

    def wait_for_query(self, timeout: Optional[float] = None) -> Optional[Query]:
        """Blocks until the server asks the DM, and returns the query (an ``ibo.Query``); ``None`` once the
        session is finished. A failed session raises ``IboError`` with its message;
        ``timeout`` (seconds without any event) raises ``TimeoutError``."""
        try:
            for name, data in self.events(timeout=timeout):
                if name == "resync":
                    data = self.state()
                status = data.get("status") if isinstance(data, dict) else None
                if not status:
                    continue
                phase = status.get("phase")
                if phase == "waiting" and status.get("query"):
                    return self._query(status["query"])
                if phase == "finished":
                    return None
                if phase == "failed":
                    raise IboError(f"the session failed: {status.get('message', '')}")
        except socket.timeout:
            raise TimeoutError(f"no query within {timeout} s") from None
        return None

    # -- writing ------------------------------------------------------------------------

    def answer(self, feedback: Union[Shaping, Preference, Mixture, Skip, Dict[str, Any]],
               episode: Union[int, Query, None] = None) -> Dict[str, Any]:
        """Answers the query of ``episode`` (its number, or the ``ibo.Query``; default: the
        one open now, whichever it is). Returns the outcome: the evaluated episode's row, or
        ``skipped``. The server commits the answer before it replies; an answer to a query that
        is no longer open raises ``ClientError`` with status 409 and changes nothing."""
        if episode is None:
            open_query = self.query()
            if open_query is None:
                raise ClientError(409, "no query is open; wait_for_query() first")
            episode = open_query.episode
        elif isinstance(episode, Query):
            episode = episode.episode
        body = {"episode": int(episode), "feedback": feedback_json(feedback)}
        return self._json("POST", "/api/answer", body)

    def export(self, format: str = "json", path: Optional[str] = None) -> Union[Dict[str, Any], str]:
        """The session's log as JSON (settings, log, episodes) or CSV (one line per episode);
        written to ``path`` as well when given."""
        if format not in ("json", "csv"):
            raise ValueError("format must be 'json' or 'csv'")
        with self._request("GET", f"/api/export?format={format}") as response:
            text = response.read().decode()
        if path is not None:
            with open(path, "w", encoding="utf-8") as out:
                out.write(text)
        return json.loads(text) if format == "json" else text
