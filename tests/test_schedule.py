"""The suite's schedule (tests/conftest.py) names only groups and tests that exist, so a renamed
file or test is not silently scheduled last again."""

from __future__ import annotations

import re

from tests import conftest
from tests.bench import run as bench_run


def test_every_group_the_schedule_names_exists():
    for name in conftest.LONGEST_S:
        path, _, test = name.partition("::")
        if path == "hardware":
            assert (conftest.TESTS / "hardware").is_dir()
            continue
        source = (conftest.TESTS / path).read_text()
        function, _, param = test.partition("[")
        if function:
            assert re.search(rf"^def {re.escape(function)}", source, re.M), f"no test {test} in {path}"
        if path == "test_benches_quick.py" and param:
            assert param.rstrip("]") in {p.stem for p in bench_run.benches()}, f"no bench {param}"


def test_the_files_split_into_one_group_a_test_exist():
    for path in conftest.ONE_GROUP_PER_TEST:
        assert (conftest.TESTS / path).is_file(), path
