"""The command line: `--id N [--domain D] [--fault K [--fault-from T]]`, as the Rust agent's."""

import pytest

from formation import agent
from formation.agent import ArgumentError, parse_args


def test_id_and_domain():
    a = parse_args(["--id", "2", "--domain", "pyt-a_B9"])
    assert (a.id, a.domain, a.fault, a.fault_from) == (2, "pyt-a_B9", None, 0)
    assert parse_args(["--id=3"]).domain == "formation"
    assert parse_args(["--domain", "x", "--id", "+7"]).id == 7


def test_fault_injection():
    a = parse_args(["--id", "1", "--fault", "nan", "--fault-from", "100"])
    assert (a.fault, a.fault_from) == ("nan", 100)
    assert parse_args(["--id", "1", "--fault", "impostor"]).fault_from == 0


@pytest.mark.parametrize(
    "argv, says",
    [
        (["--id", "two"], ["--id", "'two'", "robot id"]),
        (["--id", "-1"], ["--id"]),
        (["--id", "2.5"], ["--id", "'2.5'"]),
        (["--id", "4294967296"], ["--id", "'4294967296'", "from 1 to 16"]),
        (["--id", "0"], ["--id", "'0'", "from 1 to 16"]),
        (["--id", "17"], ["--id", "'17'", "from 1 to 16"]),
        (["--id", ""], ["--id"]),
        ([], ["--id"]),
        (["--id"], ["--id"]),
        (["--id", "2", "--domain", "a.b"], ["--domain", "domain `a.b` is not valid", "A-Z a-z 0-9 _ -"]),
        (["--id", "2", "--domain", "x" * 33], ["--domain"]),
        (["--id", "2", "--fault", "late"], ["--fault", "'late'"]),
        (["--id", "2", "--fault-from", "3"], ["--fault-from", "requires --fault"]),
        (["--id", "2", "--speed", "3"], ["--speed"]),
    ],
)
def test_bad_arguments_are_named(argv, says):
    with pytest.raises(ArgumentError) as e:
        parse_args(argv)
    for word in says:
        assert word in str(e.value), (str(e.value), word)


def test_main_says_the_error_and_exits_2(capsys):
    code = agent.main(lambda s: (0.0, 0.0), ["--id", "x", "--domain", "pyt-never"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("error: argument --id: invalid value 'x'"), err
    assert "usage:" in err


def test_run_agent_exits_with_the_code(capsys):
    import formation

    with pytest.raises(SystemExit) as e:
        formation.run_agent(lambda s: (0.0, 0.0), ["--id", "nope"])
    assert e.value.code == 2


def test_params_are_a_json_object_and_reach_the_config():
    a = parse_args(["--id", "2", "--params", '{"damping": 0.3, "mode": "fast"}'])
    assert a.params == {"damping": 0.3, "mode": "fast"}
    assert parse_args(["--id", "2"]).params == {}
    for bad, says in [("[1, 2]", "not a JSON object"), ("{damping", "not JSON"), ("x" * (65 << 10), "at most 65536")]:
        with pytest.raises(ArgumentError) as e:
            parse_args(["--id", "2", "--params", bad])
        assert "--params" in str(e.value) and says in str(e.value), str(e.value)


@pytest.mark.parametrize(
    "value, ok",
    [
        ((0.1, 0.2), (0.1, 0.2)),
        ([1, 2], (1.0, 2.0)),
        ((float("nan"), 0.0), None),
        ("12", False),
        ((0.1, 0.2, 0.3), False),
        ((True, 0.2), False),
        (("0.1", 0.2), False),
        (None, False),
        (0.5, False),
    ],
)
def test_control_must_return_exactly_two_real_numbers(value, ok):
    if ok is False:
        with pytest.raises(agent.CommandError) as e:
            agent.wheel_speeds(value, 7)
        assert "tick 7" in str(e.value) and repr(value)[:20] in str(e.value), str(e.value)
    else:
        got = agent.wheel_speeds(value, 7)
        assert len(got) == 2 and all(isinstance(x, float) for x in got)
        if ok is not None:
            assert got == ok
