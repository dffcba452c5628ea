"""Short, fast error paths (issue 21, class 3), through the `hapc` command as a user runs it:
hostile YAML (an alias bomb, deep nesting, a file too big, a huge value, a non-YAML file named
as a subject) and oversized sweeps are refused in one `hapc: error:` line that names the file
and quotes at most a short form of a value, quickly, without a traceback; an error no check
foresaw still ends in one line naming the command."""

import time

import pytest

from hapc_drake.cli.main import unexpected
from hapc_drake.config.typed_yaml import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    MAX_YAML_STRING,
    SHORT_CHARS,
    clipped,
    parse_yaml,
    short,
)
from tests.helpers import SCENARIO, assert_refused, hapc

LONGEST_LINE = 400  # no error line is longer than this (names of tmp paths included)
FAST_S = 30.0  # a refusal takes the command's start-up and a bounded check; generous for CI


def alias_bomb(levels: int = 9) -> str:
    """A few lines of YAML whose aliases expand to 9**levels strings."""
    lines = ['a0: &a0 ["x","x","x","x","x","x","x","x","x"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def refused_quickly(tmp_path, args, words):
    start = time.perf_counter()
    result = hapc(*args, cwd=tmp_path)
    elapsed = time.perf_counter() - start
    assert_refused(result, words)
    assert max(len(line) for line in result.stderr.splitlines()) <= LONGEST_LINE
    assert elapsed < FAST_S, f"took {elapsed:.1f} s"
    return result


def test_short_quotes_at_most_a_bounded_form_of_a_value():
    assert short(3.5) == "3.5"
    assert short("x" * 10) == repr("x" * 10)
    cut = short("y" * 1000)
    assert cut.startswith("'" + "y" * (SHORT_CHARS - 1)) and "(1002 characters)" in cut
    assert len(cut) < SHORT_CHARS + 30
    assert short(list(range(10_000))) == "<list of 10000 items>"
    assert clipped("a\nb   c") == "a b c"  # one line
    assert clipped("z" * 500).endswith("(500 characters)")


def test_the_yaml_bounds_by_hand(tmp_path):
    # 9 strings, each level of 9 aliases multiplies: 1 + 9·(1 + 9·(...)) nodes
    assert parse_yaml("a: [1, 2]\n", "f.yaml") == {"a": [1, 2]}
    with pytest.raises(ValueError, match="holds more than"):
        parse_yaml(alias_bomb(6), "f.yaml")  # 9**6 = 531441 strings > MAX_YAML_NODES
    assert MAX_YAML_NODES > 9**5  # five levels (59049 strings) stay allowed: anchors work
    assert parse_yaml(alias_bomb(5), "f.yaml")["a4"][0][0][0][0][0] == "x"
    nested = "a: " + "[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH + "\n"
    with pytest.raises(ValueError, match=f"at most {MAX_YAML_DEPTH}"):
        parse_yaml(nested, "f.yaml")
    with pytest.raises(ValueError, match="nested too deeply"):
        parse_yaml("a: " + "[" * 20_000 + "]" * 20_000, "f.yaml")


@pytest.mark.parametrize("case, text, words", [
    ("alias_bomb", alias_bomb(), ["scenario.yaml", "<top>", f"{MAX_YAML_NODES}"]),
    ("deep_nesting", "a: " + "[" * 5000 + "]" * 5000 + "\n",
     ["scenario.yaml", "nested too deeply"]),
    ("too_big", "# " + "x" * (MAX_YAML_BYTES + 10) + "\n", ["scenario.yaml", "bytes"]),
    ("huge_value", SCENARIO.replace("name: high_low_error", "name: " + "n" * 200_000),
     ["scenario.yaml", "name", f"at most {MAX_YAML_STRING}"]),
    ("huge_wrong_type", SCENARIO.replace("seed: 1", "seed: " + "'" + "s" * 200_000 + "'"),
     ["scenario.yaml", "seed", "characters"]),
])
def test_hostile_yaml_is_refused_in_one_short_line(tmp_path, case, text, words):
    (tmp_path / "scenario.yaml").write_text(text)
    refused_quickly(tmp_path, ["simulate", "scenario.yaml", "--out", "out"], words)
    assert not (tmp_path / "out").exists()


def test_a_text_file_named_as_a_subject_is_not_echoed(tmp_path):
    secret = "line of a file that is not a subject " * 2000
    (tmp_path / "notes.txt").write_text(secret)
    result = refused_quickly(tmp_path, ["simulate", "high_low_error", "--subject", "notes.txt",
                                        "--out", "out"], ["notes.txt", "mapping"])
    assert len(result.stderr) < LONGEST_LINE + 1  # one short line, not the file
    assert "line of a file" not in result.stderr and "characters, not YAML fields" in result.stderr


def test_an_oversized_sweep_grid_is_refused_before_any_per_value_work(tmp_path):
    values = ", ".join(f"{0.5 + k * 1e-5:.5f}" for k in range(90_000))  # < the YAML bounds
    spec = ("name: huge\nscenario: high_low_error\nduration_s: 1\n"
            f"grid:\n  controller.phi_e: [{values}]\n  controller.phi_f: [0.9, 0.95]\n")
    (tmp_path / "sweep.yaml").write_text(spec)
    refused_quickly(tmp_path, ["sweep", "sweep.yaml", "--out", "out"],
                    ["sweep.yaml", "180000 cases", "at most"])
    assert not (tmp_path / "out").exists()


def test_a_repeated_value_is_found_in_linear_time(tmp_path):
    values = ", ".join(str(k) for k in range(3000)) + ", 7"  # 3001 seeds: too many cases too
    spec = ("name: repeats\nscenario: high_low_error\nduration_s: 1\n"
            f"seeds: [{values}]\nvariants: [HAPC]\n")
    (tmp_path / "sweep.yaml").write_text(spec)
    refused_quickly(tmp_path, ["sweep", "sweep.yaml", "--out", "out"], ["sweep.yaml", "seeds"])


def test_an_error_no_check_foresaw_ends_in_one_line_naming_the_command():
    import errno

    long_name = "d" * 5000
    line = unexpected("simulate", OSError(errno.ENAMETOOLONG, "File name too long", long_name))
    assert line.startswith("hapc simulate: ") and line.endswith("File name too long")
    assert len(line) < LONGEST_LINE
    line = unexpected("plot", ValueError("bad\nvalue " * 500))
    assert "\n" not in line and "unexpected ValueError" in line and "HAPC_TRACEBACK" in line
    assert len(line) < LONGEST_LINE
    assert "nested too deeply" in unexpected("report", RecursionError())


@pytest.mark.parametrize("address", ["tcp://10.0.0.5:99999", "not an address", "http://h:1"])
def test_a_malformed_scheduler_address_is_refused_at_once(tmp_path, address):
    refused_quickly(tmp_path, ["sweep", "personalise_pilot", "--scheduler", address,
                               "--out", "out"], ["--scheduler", "HOST:PORT"])
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path):
    refused_quickly(tmp_path, ["sweep", "personalise_pilot", "--scheduler", "tcp://127.0.0.1:1",
                               "--out", "out"], ["--scheduler tcp://127.0.0.1:1",
                                                 "no Dask scheduler answered"])
    assert not (tmp_path / "out").exists()
