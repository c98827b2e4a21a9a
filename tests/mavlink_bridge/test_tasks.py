"""Waits end on the update that makes them true, at their deadline, or on a lost link;
a background task that dies is reported."""

import asyncio
import time

import pytest

from mavlink_bridge.errors import LinkLost
from mavlink_bridge.tasks import BackgroundTasks, Updates


def test_a_wait_ends_at_the_update_that_makes_it_true():
    async def main():
        updates, state = Updates(), {"armed": False}

        async def arm_later():
            await asyncio.sleep(0.05)
            state["armed"] = True
            updates.notify()

        task = asyncio.create_task(arm_later())
        t0 = time.monotonic()
        ok = await updates.until(lambda: state["armed"], 5.0)
        await task
        return ok, time.monotonic() - t0

    ok, waited = asyncio.run(main())
    assert ok and 0.04 < waited < 0.15  # woken by the update, not the 0.2 s poll


def test_a_wait_is_false_at_its_deadline_and_checks_the_link_meanwhile():
    async def main():
        updates, checks = Updates(), []
        t0 = time.monotonic()
        ok = await updates.until(lambda: False, 0.5, check=lambda: checks.append(1))
        return ok, time.monotonic() - t0, len(checks)

    ok, waited, checks = asyncio.run(main())
    assert not ok and 0.5 <= waited < 0.7
    assert checks >= 3  # every 0.2 s at least

    def lost() -> None:
        raise LinkLost("udpin://x:1", 4.0)

    with pytest.raises(LinkLost):
        asyncio.run(Updates().until(lambda: False, 5.0, check=lost))


def test_a_failed_background_task_is_kept_and_wakes_the_waiters():
    async def main():
        updates = Updates()
        tasks = BackgroundTasks("udpin://x:1", on_failure=updates.notify)
        failed = []

        async def stream():
            await asyncio.sleep(0.05)
            raise OSError("socket gone")

        async def forever():
            await asyncio.sleep(3600)

        endless = tasks.start(forever())
        tasks.start(stream())
        woken = await updates.until(lambda: tasks.failure is not None, 5.0)
        failed.append(tasks.failure)
        await tasks.stop()
        return woken, failed[0], tasks, endless

    woken, failure, tasks, endless = asyncio.run(main())
    assert woken and isinstance(failure, OSError) and str(failure) == "socket gone"
    assert endless.cancelled()  # stopped, not failed: the failure is still the stream's
    assert tasks.failure is failure


def test_stopping_cancels_without_a_failure():
    async def main():
        calls = []
        tasks = BackgroundTasks("udpin://x:1", on_failure=lambda: calls.append(1))
        task = tasks.start(asyncio.sleep(3600))
        await asyncio.sleep(0)
        await tasks.stop()
        return task, calls, tasks.failure

    task, calls, failure = asyncio.run(main())
    assert task.cancelled() and calls == [] and failure is None


def test_a_cancellation_that_arrives_with_an_update_is_never_lost():
    """Python 3.11's wait_for returned the update instead: Ctrl-C was lost now and
    then while telemetry woke the waiters (50 of 50 times in this timing)."""
    from mavlink_bridge.tasks import Updates

    async def trial() -> bool:
        updates = Updates()

        async def waiter() -> None:
            while True:  # as every wait of the bridge: re-check at each update
                updates.clear()
                await updates.next(10.0)

        task = asyncio.create_task(waiter())
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        updates.notify()
        task.cancel()  # in the same loop turn as the update
        done, _ = await asyncio.wait([task], timeout=0.5)
        if not done:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
        return bool(done) and task.cancelled()

    async def trials() -> list[bool]:
        return [await trial() for _ in range(20)]

    assert all(asyncio.run(trials()))
