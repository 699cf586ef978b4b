"""How the suite is shared out among pytest-xdist workers (`make pytest`, `--dist loadgroup`).

A test file goes to one worker, so its module fixtures are made once and the tests that share a
port or a pty never overlap. The hardware tests go together, as their session fixtures (the CAD
builds of every size) are the slowest to make. Each bench at its smallest size, and each test of
the files in `ONE_GROUP_PER_TEST`, goes to any free worker, as they share nothing.

xdist hands the groups out in collection order (with `--no-loadscope-reorder`, as the Makefile
runs it), and a worker that starts a long group keeps it to its end: so the longest groups
(`LONGEST_S`) are collected first, and the run does not end on one long twin session while the
other workers idle.
"""

from __future__ import annotations

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent

# Files whose tests share no port, pty or module fixture: each runs its own twin session on
# ephemeral ports in its own tmp_path.
ONE_GROUP_PER_TEST = frozenset(
    {
        "identify/test_identify_twin.py",
        "identify/test_measured_joint_speed.py",
        "identify/test_ring_lock_twin.py",
    }
)

# Seconds the longest groups took in one whole `make pytest` at load 10-17, by the start of their
# name (a group, or a test of a file above). Only their order matters; a group not listed goes
# after these, in the order pytest collects it. tests/test_schedule.py checks each still exists.
LONGEST_S: dict[str, float] = {
    "hardware": 470,
    "identify/test_measured_joint_speed.py::test_the_paper_line_at_the_papers_speed": 400,
    "identify/test_identify_twin.py::test_without_the_dummy": 305,
    "identify/test_identify_3d_person.py": 285,
    "test_benches_quick.py::test_bench_runs_to_its_end_at_its_smallest_size[live_view_bench]": 220,
    "test_benches_quick.py::test_bench_runs_to_its_end_at_its_smallest_size[identify_bench]": 200,
    "identify/test_ring_lock_twin.py::test_a_pinned_ring_moves_within_its_play": 190,
    "identify/test_identify_bag.py": 190,
    "identify/test_two_process.py": 175,
    "identify/test_measured_joint_speed.py::test_the_measured_joints_stay_within_the_limit": 170,
    "identify/test_identify_twin.py::test_the_paper_line_stops_a_resisting_patient": 155,
    "capture/test_impossible_samples.py": 130,
    "twin/test_seat.py": 130,
    "identify/test_identify_twin.py::test_a_resisting_patient_stops_the_active_lift": 130,
    "identify/test_identify_twin.py::test_identify_stops_once_determined": 130,
    "identify/test_live_view.py": 130,
    "identify/test_identify_twin.py::test_ctrl_c_mid_lift": 125,
    "twin/test_person.py": 115,
    "twin/test_posture.py": 110,
    "twin/test_wire_paths.py": 105,
    "estimate/test_units.py": 95,
    "firmware/test_firmware_sim.py": 70,
    "test_benches_quick.py::test_bench_runs_to_its_end_at_its_smallest_size[fri_bench]": 70,
    "test_benches_quick.py::test_bench_runs_to_its_end_at_its_smallest_size[estimate_equality]": 65,
    "test_benches_quick.py::test_bench_runs_to_its_end_at_its_smallest_size[estimate_bench]": 55,
    "capture/test_faults.py": 50,
    "capture/test_timestamps.py": 45,
    "estimate/test_equality.py": 45,
    "estimate/test_cli.py": 40,
}


def group_of(item: pytest.Item) -> tuple[str, bool]:
    """(the item's group, whether it is its own): its file's, "hardware", or the test itself."""
    path = Path(str(item.path)).resolve().relative_to(TESTS).as_posix()
    if path == "test_benches_quick.py" or path in ONE_GROUP_PER_TEST:
        return f"{path}::{item.name}", True
    return ("hardware" if path.startswith("hardware/") else path), False


def expected_s(group: str) -> float:
    return max((s for name, s in LONGEST_S.items() if group.startswith(name)), default=0.0)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    groups = {}
    for item in items:
        group, alone = groups[item] = group_of(item)
        if not alone:
            item.add_marker(pytest.mark.xdist_group(group))
    # stable: a group's tests keep their order, and groups not listed keep pytest's
    items.sort(key=lambda item: -expected_s(groups[item][0]))
