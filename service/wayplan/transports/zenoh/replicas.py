"""The set of live replicas, kept from their liveliness tokens.

Used by the service (robot-channel ownership), by ``ZenohClient`` (round robin and
failover) and by the tests and benchmarks that wait for a replica to come or go.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterable

import zenoh

from wayplan.transports.zenoh.protocol import Keys


class LiveReplicas:
    """Replica ids whose ``<ns>/alive/<id>`` token is up.

    ``changed`` is the condition every update notifies (callers may hold it to read
    several things at once); ``on_change(replica, alive)`` runs under it on each token
    that appears or goes. Ids in ``always`` (the service's own) stay in the set.
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        *,
        always: Iterable[str] = (),
        on_change: Callable[[str, bool], None] | None = None,
    ) -> None:
        self.keys = keys
        self.changed = threading.Condition()
        self._always = frozenset(always)
        self._alive: set[str] = set(self._always)
        self._on_change = on_change
        self._subscriber = session.liveliness().declare_subscriber(
            keys.alive_any, self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        replica = self.keys.replica_of_alive(str(sample.key_expr))
        if replica is None or replica in self._always:
            return
        alive = sample.kind == zenoh.SampleKind.PUT
        with self.changed:
            if alive:
                self._alive.add(replica)
            else:
                self._alive.discard(replica)
            if self._on_change is not None:
                self._on_change(replica, alive)
            self.changed.notify_all()

    @property
    def alive(self) -> set[str]:
        """The live set itself: read it while holding ``changed``, or use ``sorted()``."""
        return self._alive

    def sorted(self) -> list[str]:
        with self.changed:
            return sorted(self._alive)

    def wait_for(self, predicate: Callable[[set[str]], bool], timeout_s: float) -> bool:
        """Wait until ``predicate(live set)`` holds; False on timeout."""
        with self.changed:
            return self.changed.wait_for(lambda: predicate(self._alive), timeout_s)

    def close(self) -> None:
        with contextlib.suppress(zenoh.ZError):  # the session is closed already
            self._subscriber.undeclare()
