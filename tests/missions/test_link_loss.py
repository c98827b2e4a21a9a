"""The link-loss book-keeping: statuses, gaps and what the mission waits for."""

import pytest

from missions.link_loss import LinkWatch, Status


def test_a_gap_opens_once_counts_skipped_turns_and_closes_with_its_outcome():
    clock = iter([100.0, 107.5]).__next__
    links = LinkWatch(3, "wait", clock=clock)
    heard: list[tuple[int, bool]] = []
    links.listeners.append(lambda gap, ended: heard.append((gap.uav, ended)))
    links.step = 4
    gap = links.lost(1, 3.2, "OFFBOARD", None)
    assert gap is not None and links.lost(1, 3.5, "OFFBOARD", None) is None  # once
    assert links.status == [Status.FLYING, Status.LOST, Status.FLYING]
    assert not links.flying(1) and links.gap(1) is gap
    links.skipped(1)
    links.skipped(1)
    links.step = 6
    links.judged(1, mode="HOLD", armed=True, pose=None, outcome="taken back", rejoins=True)
    assert links.status[1] is Status.BACK and links.gap(1) is None
    assert links.rejoining() == [1] and links.flying(1) and links.rejoining() == []
    (record,) = links.as_dicts()
    assert record["step_lost"] == 4 and record["step_back"] == 6
    assert record["turns_skipped"] == 2 and record["duration_s"] == pytest.approx(7.5 + 3.2)
    assert (record["mode_before"], record["mode_after"]) == ("OFFBOARD", "HOLD")
    assert heard == [(1, False), (1, True)]


def test_the_mission_waits_only_when_every_uav_is_lost_and_stops_when_none_is_left():
    links = LinkWatch(2, "wait")
    links.lost(0, 3.0, "OFFBOARD", None)
    assert not links.waiting_for_all()  # UAV 1 still flies
    links.lost(1, 3.0, "OFFBOARD", None)
    assert links.waiting_for_all() and not links.none_left()
    links.judged(0, mode="RTL", armed=True, pose=None, outcome="left alone", rejoins=False)
    assert links.waiting_for_all()  # UAV 1 may still come back
    links.judged(1, mode="LAND", armed=False, pose=None, outcome="landed", rejoins=False)
    assert not links.waiting_for_all() and links.none_left()


def test_abort_uav_drops_the_uav_for_good():
    links = LinkWatch(2, "abort_uav")
    links.lost(0, 3.0, "GUIDED", None)
    assert links.status[0] is Status.DROPPED and not links.waiting_for_all()
    links.lost(1, 3.0, "GUIDED", None)
    assert links.none_left()  # dropped UAVs never come back
    with pytest.raises(ValueError, match="link loss policy"):
        LinkWatch(1, "pray")
