"""When a lock-step set is complete, without DDS: a set a step cut in two, and a set that lost a message.

The Stepper gets the messages as the node hands them over, with their receipt times; steps run
where the node's timer would run them (1 kHz).
"""
from __future__ import annotations

from tire_terrain_ros.ros.stepper import Stepper

from .test_inputs import NS, RATE_HZ, T0, joint, pose, rover, stepper, twist

DT_NS = round(NS / RATE_HZ)


def with_pose() -> Stepper:
    """One wheel that takes a joint state, a twist and a pose: a set of three messages."""
    return stepper(rover(**{"wheel.height_topic": "wheel/hub_pose", "wheel.height_source": "pose"}))


def send(s: Stepper, kinds: tuple[str, ...], at_ns: int, stamp_ns: int | None = None) -> None:
    """The wheel's inputs of ``kinds``, received 1 us apart from ``at_ns`` on, stamped ``stamp_ns``
    (default ``at_ns``)."""
    stamp = at_ns if stamp_ns is None else stamp_ns
    for i, kind in enumerate(kinds):
        now = at_ns + 1000 * i
        if kind == "joint":
            assert s.joint_state(joint(0.0, 1.0, stamp), now) == []
        elif kind == "twist":
            assert s.twist("wheel", twist(0.1, 0.0, stamp), now) == []
        else:
            assert s.height("wheel", pose(0.0, 0.3, stamp), now) == []


def test_a_whole_set_is_complete_and_the_step_closes_it() -> None:
    s = with_pose()
    assert s.by_name["wheel"].kinds == ("joint", "twist", "height")
    send(s, ("joint", "twist"), T0 + 100_000)
    assert not s.inputs_complete()
    send(s, ("height",), T0 + 200_000)
    assert s.inputs_complete()
    s.step()
    assert not s.inputs_complete()
    send(s, ("joint", "twist"), T0 + 300_000)
    assert not s.inputs_complete()


def test_a_set_cut_by_a_timer_step_completes_with_the_rest_of_its_stamp() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000  # 0.1 ms before step 1 is due
    send(s, ("joint", "twist"), first)
    s.step()  # the timer's step 1, while the set comes in
    assert not s.inputs_complete()
    send(s, ("height",), first + 800_000, stamp_ns=first)  # its rest, late: the step held the executor
    assert s.inputs_complete()  # step 2 may run at once
    s.step()
    assert not s.inputs_complete()  # that step closed the set
    send(s, ("height",), first + 900_000, stamp_ns=first + 900_000)
    assert not s.inputs_complete()


def test_a_set_that_lost_a_message_does_not_pair_with_the_next_states_messages() -> None:
    """A simulator at the step rate whose pose of one state is lost: that state's step runs on the timer, the
    next state's first message (its pose) completes nothing, and its whole set runs its step."""
    s = with_pose()
    state = T0 + DT_NS - 100_000
    send(s, ("joint", "twist"), state)  # its pose lost
    s.step()  # on the timer
    nxt = state + DT_NS
    send(s, ("height",), nxt)
    assert not s.inputs_complete()
    send(s, ("joint", "twist"), nxt + 10_000, stamp_ns=nxt)
    assert s.inputs_complete()
    s.step()
    assert not s.inputs_complete()


def test_a_cut_set_of_mixed_stamps_stays_closed() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000
    send(s, ("joint",), first)
    send(s, ("twist",), first + 10_000)
    s.step()
    send(s, ("height",), first + 20_000, stamp_ns=first)
    assert not s.inputs_complete()


def test_a_clock_jump_back_forgets_a_cut_set() -> None:
    s = with_pose()
    first = T0 + DT_NS - 100_000
    send(s, ("joint", "twist"), first)
    s.step()
    s.start(first, clock_jumped_back=True)
    send(s, ("height",), first + 50_000, stamp_ns=first)
    assert not s.inputs_complete()
