"""A lean single-threaded executor for the TRMS nodes: the same callbacks as rclpy's, less Python per message.

rclpy's :class:`~rclpy.executors.SingleThreadedExecutor` gathers every entity of every node, enters
each handle, builds a new wait set and wraps each ready callback in a coroutine task, on every
wake-up. A TRMS node has a few subscriptions and a timer but, through its parameter services and QoS
event handlers, some twenty entities, so that bookkeeping dominates a lock-step period.
:class:`LeanExecutor` lists the entities (and holds their handles, so none is destroyed under a
wait) until a node creates or destroys one (rclpy then wakes the executor), refills one wait set,
and calls subscription, timer and service callbacks directly, in the calling thread. Services and
QoS events are waited on every :data:`SLOW_PERIOD_S` of wall time rather than on every wake-up: a
parameter request waits at most that long. Clients, waitables (QoS events, actions) and ``async``
callbacks go through rclpy's own task machinery, so everything a node can create still works.
"""

from __future__ import annotations

import inspect
import time
from typing import Any

from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    Executor,
    ExternalShutdownException,
    ShutdownException,
    TimeoutException,
    TimeoutObject,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.utilities import timeout_sec_to_nsec
from rclpy.waitable import NumberOfEntities

__all__ = ["LeanExecutor"]


#: Services (parameter services, resets) and QoS events are waited on at most this often, s of wall
#: time, not on every wake-up: they are rare, and each costs Python calls per wait. A request or an
#: event waits at most this long.
SLOW_PERIOD_S = 0.02


class _Entities:
    """The executor's nodes' entities at one moment, and the wait sets that hold them."""

    def __init__(self, nodes: list[Any], guards: list[Any], context_handle: Any) -> None:
        self.subs = [s for n in nodes for s in n.subscriptions]
        self.timers = [t for n in nodes for t in n.timers]
        self.services = [s for n in nodes for s in n.services]
        self.clients = [(c, n) for n in nodes for c in n.clients]
        self.node_guards = [g for n in nodes for g in n.guards]
        self.guards = self.node_guards + guards
        waitables = [(w, n) for n in nodes for w in n.waitables]
        self.events = [(w, n) for w, n in waitables if isinstance(w, EventHandler)]
        self.waitables = [(w, n) for w, n in waitables if not isinstance(w, EventHandler)]
        self.sub_of = {s.handle.pointer: s for s in self.subs}
        self.timer_of = {t.handle.pointer: t for t in self.timers}
        self.service_of = {s.handle.pointer: s for s in self.services}
        self.client_of = {c.handle.pointer: (c, n) for c, n in self.clients}
        self.guard_of = {g.handle.pointer: g for g in self.node_guards}
        # held (entered) from here until the next rebuild or shutdown, so that nothing in a wait set is
        # destroyed under it; a node that destroys an entity wakes the executor, which then lets go
        self.in_use = [e.handle for e in (*self.subs, *self.timers, *self.services, *(c for c, _ in self.clients),
                                          *self.guards)]
        self.in_use += [w for w, _ in (*self.waitables, *self.events)]
        self.in_use.append(context_handle)
        self._held: list[Any] = []
        self._wait_sets: dict[bool, Any] = {}
        self._context_handle = context_handle

    def acquire(self) -> bool:
        """Hold every entity; False (holding none) if one was destroyed meanwhile."""
        try:
            for h in self.in_use:
                h.__enter__()
                self._held.append(h)
        except InvalidHandle:
            self.release()
            return False
        return True

    def release(self) -> None:
        """Let go of every entity (a deferred destruction happens now)."""
        while self._held:
            self._held.pop().__exit__(None, None, None)

    def wait_set(self, slow: bool) -> Any:
        """The wait set for a wait with (``slow``) or without services and QoS events, filled."""
        ws = self._wait_sets.get(slow)
        waitables = self.waitables + self.events if slow else self.waitables
        if ws is None:
            n = sum((w.get_num_entities() for w, _ in waitables), start=NumberOfEntities())
            ws = self._wait_sets[slow] = _rclpy.WaitSet(
                len(self.subs) + n.num_subscriptions, len(self.guards) + n.num_guard_conditions,
                len(self.timers) + n.num_timers, len(self.clients) + n.num_clients,
                (len(self.services) if slow else 0) + n.num_services, n.num_events, self._context_handle)
        ws.clear_entities()
        for e in self.subs:
            ws.add_subscription(e.handle)
        for e in self.timers:
            ws.add_timer(e.handle)
        for e, _ in self.clients:
            ws.add_client(e.handle)
        for e in self.guards:
            ws.add_guard_condition(e.handle)
        if slow:
            for e in self.services:
                ws.add_service(e.handle)
        for w, _ in waitables:
            w.add_to_wait_set(ws)
        return ws


class LeanExecutor(Executor):
    """Single-threaded executor with cached entity lists and direct callbacks."""

    def __init__(self, *, context: Any = None) -> None:
        super().__init__(context=context)
        self._entities: _Entities | None = None
        self._rebuild = True
        self._slow_due = 0.0

    def wake(self) -> None:
        """Rebuild the entity lists on the next wait (rclpy calls this when a node creates or destroys one)."""
        self._rebuild = True
        super().wake()

    def add_node(self, node: Any) -> bool:
        """Add a node (its entities join the next wait)."""
        self._rebuild = True
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        """Remove a node (its entities leave the next wait)."""
        self._rebuild = True
        super().remove_node(node)

    def _current(self) -> _Entities | None:
        if self._rebuild or self._entities is None:
            self._release()
            self._rebuild = False
            ent = _Entities(self.get_nodes(), [self._guard, self._sigint_gc], self._context.handle)
            if not ent.acquire():  # an entity went away while listing: list again next time
                self._rebuild = True
                return None
            self._entities = ent
            self._slow_due = 0.0
        return self._entities

    def _release(self) -> None:
        if self._entities is not None:
            self._entities.release()
            self._entities = None

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Stop, and let go of the entities (so that destroying the nodes destroys them)."""
        self._release()
        return super().shutdown(timeout_sec)

    def _run_tasks(self) -> bool:
        """Resume the pending tasks (client responses, waitables, coroutines); True if any ran."""
        with self._tasks_lock:
            tasks = list(self._tasks)
        ran = False
        for task, _entity, _node in tasks:
            if not task.executing() and not task.done():
                task()
                ran = True
                if task.exception() is not None:
                    raise task.exception()
        if tasks:
            with self._tasks_lock:
                self._tasks = [t for t in self._tasks if not t[0].done() and not t[0].cancelled()]
        return ran

    def _call(self, result: Any) -> None:
        if inspect.iscoroutine(result):  # an async callback: run it as a task
            self.create_task(result)

    def _spin_once_impl(self, timeout_sec: float | None = None, wait_condition: Any = lambda: False) -> None:
        if self._is_shutdown or wait_condition():
            return
        if self._run_tasks():
            timeout_sec = 0.0  # a task may have produced work: look without blocking
        ent = self._current()
        timeout_nsec = timeout_sec_to_nsec(timeout_sec)
        now = time.monotonic()
        slow = now >= self._slow_due
        if slow:
            self._slow_due = now + SLOW_PERIOD_S
        else:  # do not sleep past the next look at services and events
            due_nsec = max(0, int((self._slow_due - now) * 1e9))
            timeout_nsec = due_nsec if timeout_nsec < 0 else min(timeout_nsec, due_nsec)
        if ent is None:
            return
        wait_set = ent.wait_set(slow)
        wait_set.wait(timeout_nsec)
        if self._is_shutdown:
            return
        if not self._context.ok():
            raise ExternalShutdownException()
        subs_ready = wait_set.get_ready_entities("subscription")
        timers_ready = wait_set.get_ready_entities("timer")
        clients_ready = wait_set.get_ready_entities("client")
        guards_ready = wait_set.get_ready_entities("guard_condition")
        services_ready = wait_set.get_ready_entities("service") if slow else ()
        ready_waitables = [(w, n) for w, n in (ent.waitables + ent.events if slow else ent.waitables) if w.is_ready(wait_set)]
        if self._guard is not None and self._guard.handle.pointer in guards_ready:
            self._rebuild = True
        for w, n in ready_waitables:
            self._make_handler(w, n, self._take_waitable)()
        for ptr in timers_ready:
            t = ent.timer_of.get(ptr)
            if t is not None and t.handle.is_timer_ready():
                with t.handle:
                    t.handle.call_timer()
                self._call(t.callback())
        for ptr in subs_ready:
            s = ent.sub_of.get(ptr)
            if s is None:
                continue
            with s.handle:
                taken = s.handle.take_message(s.msg_type, s.raw)
            if taken is not None:
                args = (taken[0],) if s._callback_type is Subscription.CallbackType.MessageOnly else taken
                self._call(s.callback(*args))
        for ptr in guards_ready:
            g = ent.guard_of.get(ptr)
            if g is not None and g.callback is not None:
                self._call(g.callback())
        for ptr in clients_ready:
            if ptr in ent.client_of:
                c, n = ent.client_of[ptr]
                self._make_handler(c, n, self._take_client)()
        for ptr in services_ready:
            s = ent.service_of.get(ptr)
            if s is None:
                continue
            with s.handle:
                request, header = s.handle.service_take_request(s.srv_type.Request)
            if header is not None:
                response = s.callback(request, s.srv_type.Response())
                if inspect.iscoroutine(response):
                    self.create_task(_respond(s, response, header))
                else:
                    s.send_response(response, header)
        self._run_tasks()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` (None: forever) and run every callback that is ready."""
        try:
            self._spin_once_impl(timeout_sec)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            pass

    def spin_once_until_future_complete(self, future: Any, timeout_sec: Any = None) -> None:
        """One :meth:`spin_once` that returns early when ``future`` completes.

        (:meth:`spin_until_future_complete` has already asked the future to wake the executor.)
        """
        if isinstance(timeout_sec, TimeoutObject):
            timeout_sec = timeout_sec.timeout
        try:
            self._spin_once_impl(timeout_sec, future.done)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            pass


async def _respond(srv: Any, pending: Any, header: Any) -> None:
    srv.send_response(await pending, header)
