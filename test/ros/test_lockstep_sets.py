"""When a lock-step set is complete, without DDS: a set a step cut in two, and a set that lost a message.

The Stepper gets the messages as the node hands them over, with their receipt times; steps run
where the node's timer would run them (at 1 kHz, so the set window is half a millisecond).
"""
from __future__ import annotations

from tire_terrain_ros.ros.stepper import SET_WINDOW_SHARE, Stepper

from .test_inputs import NS, RATE_HZ, T0, joint, pose, rover, stepper, twist

DT_NS = round(NS / RATE_HZ)
WINDOW_NS = int(SET_WINDOW_SHARE * DT_NS)


def with_pose() -> Stepper:
    """One wheel that takes a joint state, a twist and a pose: a set of three messages."""
    return stepper(rover(**{"wheel.height_topic": "wheel/hub_pose", "wheel.height_source": "pose"}))


def send(s: Stepper, kinds: tuple[str, ...], at_ns: int) -> None:
    """The wheel's inputs of ``kinds``, received 1 us apart from ``at_ns`` on (stamped with it)."""
    for i, kind in enumerate(kinds):
        now = at_ns + 1000 * i
        if kind == "joint":
            assert s.joint_state(joint(0.0, 1.0, at_ns), now) == []
        elif kind == "twist":
            assert s.twist("wheel", twist(0.1, 0.0, at_ns), now) == []
        else:
            assert s.height("wheel", pose(0.0, 0.3, at_ns), now) == []


def test_a_whole_set_is_complete_and_the_step_closes_it() -> None:
    s = with_pose()
    assert s.by_name["wheel"].kinds == ("joint", "twist", "height")
    send(s, ("joint", "twist"), T0 + 100_000)
    assert not s.inputs_complete(T0 + 200_000)
    send(s, ("height",), T0 + 200_000)
    assert s.inputs_complete(T0 + 200_000)
    s.step()
    assert not s.inputs_complete(T0 + 300_000)
    send(s, ("joint", "twist"), T0 + 300_000)
    assert not s.inputs_complete(T0 + 400_000)


def test_a_set_cut_by_a_timer_step_completes_when_its_rest_comes_within_the_window() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000  # 0.1 ms before step 1 is due
    send(s, ("joint", "twist"), first)
    s.step()  # the timer's step 1, while the set comes in
    assert not s.inputs_complete(first + 150_000)
    send(s, ("height",), first + 150_000)
    assert s.inputs_complete(first + 150_000)  # the rest of the set: step 2 may run at once
    s.step()
    assert not s.inputs_complete(first + 160_000)  # that step closed the set
    send(s, ("height",), first + 170_000)
    assert not s.inputs_complete(first + 170_000)


def test_the_rest_of_a_cut_set_after_the_window_does_not_complete_it() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000
    send(s, ("joint", "twist"), first)
    s.step()
    late = first + WINDOW_NS + 1
    send(s, ("height",), late)
    assert not s.inputs_complete(late)


def test_a_set_that_lost_a_message_does_not_pair_the_next_states_first_message_for_good() -> None:
    """A simulator at the step rate whose pose of one state is lost: that state's step runs on the timer, the
    next state's first message (a pose, a period later) completes nothing, and its whole set runs its step."""
    s = with_pose()
    state = T0 + DT_NS - 100_000
    send(s, ("joint", "twist"), state)  # its pose lost
    s.step()  # on the timer
    nxt = state + DT_NS
    send(s, ("height",), nxt)
    assert not s.inputs_complete(nxt)
    send(s, ("joint", "twist"), nxt + 10_000)
    assert s.inputs_complete(nxt + 11_000)
    s.step()
    assert not s.inputs_complete(nxt + 12_000)


def test_a_clock_jump_back_forgets_a_cut_set() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000
    send(s, ("joint", "twist"), first)
    s.step()
    s.start(first, clock_jumped_back=True)
    send(s, ("height",), first + 50_000)
    assert not s.inputs_complete(first + 50_000)
