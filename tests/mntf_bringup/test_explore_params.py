"""mntf explore --param: the user's overrides go on top of the command's own."""

from __future__ import annotations

import pytest

from mntf_bringup.commands.explore import with_user_params
from mntf_bringup.errors import UsageError


def test_user_params_win_and_add() -> None:
    own = {"explorer": {"max_vx": "0.5", "reference_free_area": "214"}, "trainer": {"seed": "0"}}
    got = with_user_params(own, ["explorer.rank_views:=length", "explorer.max_vx:=0.8", "planner.timeout:=2.0"])
    assert got["explorer"] == {"max_vx": "0.8", "reference_free_area": "214", "rank_views": "length"}
    assert got["planner"] == {"timeout": "2.0"} and got["trainer"] == {"seed": "0"}
    assert own["explorer"]["max_vx"] == "0.5"  # the command's table is not changed


def test_a_malformed_param_is_a_usage_error() -> None:
    with pytest.raises(UsageError, match="NODE.NAME:=VALUE"):
        with_user_params({}, ["explorer.rank_views=length"])
