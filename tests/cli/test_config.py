"""Configuration: TOML overrides, documented defaults, one-line errors for bad files."""

from __future__ import annotations

import dataclasses

import pytest

from pipeline.cli import main
from pipeline.config import config_to_toml, default_config, load_config
from pipeline.errors import UnloaderError


def _first_float_parameter(config):
    """(section, name, value) of the first float parameter of any section."""
    for section, instance in config.sections.items():
        for f in dataclasses.fields(instance):
            value = getattr(instance, f.name)
            if isinstance(value, float) and not isinstance(value, bool):
                return section, f.name, value
    pytest.skip("no stage with float parameters is installed")


def test_every_parameter_documents_its_unit_or_meaning():
    undocumented = []
    for section, instance in default_config().sections.items():
        for f in dataclasses.fields(instance):
            if dataclasses.is_dataclass(getattr(instance, f.name)):
                continue
            if not (f.metadata.get("doc") or f.metadata.get("unit")):
                undocumented.append(f"{section}.{f.name}")
    assert undocumented == []


def test_toml_round_trip_keeps_every_value(tmp_path):
    config = default_config()
    path = tmp_path / "resolved.toml"
    path.write_text(config_to_toml(config))
    assert load_config(path).to_dict() == config.to_dict()


def test_override_changes_one_value_only(tmp_path):
    config = default_config()
    section, name, value = _first_float_parameter(config)
    path = tmp_path / "c.toml"
    path.write_text(f"[{section}]\n{name} = {value * 2 + 1}\n")
    loaded = load_config(path)
    assert getattr(loaded.sections[section], name) == value * 2 + 1
    others = {k: v for k, v in loaded.to_dict().items() if k != section}
    assert others == {k: v for k, v in config.to_dict().items() if k != section}


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("[nosuchsection]\nx = 1\n", "unknown section [nosuchsection]"),
        ("this is = = not toml", "not valid TOML"),
    ],
)
def test_bad_config_is_a_one_line_error_naming_the_file(tmp_path, text, fragment):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(UnloaderError) as info:
        load_config(path)
    message = str(info.value)
    assert message.startswith(str(path)) and fragment in message and "\n" not in message


def test_unknown_parameter_and_wrong_type_are_named(tmp_path):
    config = default_config()
    section, name, _ = _first_float_parameter(config)
    path = tmp_path / "bad.toml"
    path.write_text(f"[{section}]\nno_such_parameter = 1\n")
    with pytest.raises(UnloaderError, match="unknown parameter 'no_such_parameter'"):
        load_config(path)
    path.write_text(f'[{section}]\n{name} = "six"\n')
    with pytest.raises(UnloaderError, match=f"{name} must be float"):
        load_config(path)


def test_cli_reports_a_bad_config_in_one_line_with_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[nosuchsection]\n")
    assert main(["config", "-c", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "bad.toml" in err and "Traceback" not in err


def test_cli_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for command in ("run", "inspect", "config"):
        assert command in text


def test_an_overridden_value_is_not_credited_to_the_defaults_source(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[contact]\noa_fraction = 0.5\n")
    text = config_to_toml(load_config(path))
    block = text[: text.index("oa_fraction = 0.5")].splitlines()[-2:]
    assert block[-1].startswith("#   set by the configuration (default 0.75"), block
    default = config_to_toml(default_config())
    assert "#   source: paper §3, 75 % KOA\noa_fraction = 0.75" in default


def test_a_parameter_left_unset_is_listed():
    """h_s1_m (None: derived from the OA fraction) has no TOML value but is printed with its meaning."""
    text = config_to_toml(default_config())
    assert "# h_s1_m = (unset)" in text
    import tomllib

    assert "h_s1_m" not in tomllib.loads(text)["contact"]
