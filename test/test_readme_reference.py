"""The README and the generated reference (docs/reference/*.md) stay true to the code.

The topic, CLI and schema tables are regenerated in memory from the code and compared with the
files: a topic, verb, flag, estimator kind or schema field changed without
``python -m hawt_bringup.reference --write`` fails here, naming the file. The README stays short
(a newcomer reads it in ten minutes) and its relative links lead somewhere.
"""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

import pytest

from hawt_bringup import reference

REPO = reference.REPO
README_MAX_LINES = 200
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


@pytest.fixture(scope="module")
def generated() -> dict[Path, str]:
    return reference.generated(REPO)


def test_generated_files_equal_what_the_code_gives_now(generated):
    stale = [
        str(rel)
        for rel, text in generated.items()
        if not (REPO / rel).exists() or (REPO / rel).read_text(encoding="utf-8") != text
    ]
    assert not stale, (
        f"{', '.join(stale)}: differ from the code; run python -m hawt_bringup.reference --write"
    )


def test_readme_is_short():
    lines = (REPO / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"


def _relative_links(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8")
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)  # code blocks hold no links
    targets = [a or b for a, b in LINK.findall(text)]
    return [t for t in targets if not re.match(r"[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


@pytest.mark.parametrize(
    "doc",
    ["README.md", *sorted(str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.md"))],
)
def test_relative_links_point_at_existing_files(doc):
    path = REPO / doc
    missing = []
    for target in _relative_links(path):
        file = target.split("#", 1)[0]
        if file and not (path.parent / file).exists():
            missing.append(target)
    assert not missing, f"{doc}: links to missing files {missing}"


def test_the_readme_links_into_docs():
    links = {t.split("#")[0] for t in _relative_links(REPO / "README.md")}
    for rel in (reference.TOPICS_MD, reference.CLI_MD, reference.SCHEMA_MD):
        assert str(rel) in links


def test_the_readme_examples_parse_with_todays_cli():
    import shlex

    from hawt_bringup.cli import build_parser

    parser = build_parser()
    text = (REPO / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```sh\n(.*?)```", text, flags=re.DOTALL)
    commands = [
        shlex.split(line.split("#", 1)[0])
        for block in blocks
        for line in block.splitlines()
        if line.startswith("hawt ")
    ]
    assert commands, "README.md: expected examples of the hawt command"
    for argv in commands:
        try:
            args = parser.parse_args(argv[1:])
        except SystemExit:
            pytest.fail(f"README.md: `{shlex.join(argv)}` is refused by today's hawt")
        assert callable(args.func)


def test_every_contract_and_registered_topic_is_in_the_tables(generated):
    from hawt_fdi_common.registry import kinds

    from hawt_common import topics

    names = [t.name for t in vars(topics).values() if isinstance(t, topics.Topic)]
    names += [t.name for k in kinds() for t in k.topics]
    assert len(names) > len(kinds())
    for rel in (reference.README, reference.TOPICS_MD):
        for name in names:
            assert f"| `{name}` |" in generated[rel], f"{rel}: {name} missing"


def test_every_verb_and_flag_of_the_parser_is_in_the_cli_reference(generated):
    from hawt_bringup.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert sub.choices
    for verb, p in sub.choices.items():
        assert f"`hawt {verb}`" in generated[reference.README]
        assert f"\n## hawt {verb}\n" in generated[reference.CLI_MD]
        for action in p._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help") and action.help is not argparse.SUPPRESS:
                    assert flag in generated[reference.CLI_MD], f"hawt {verb} {flag}"


def test_a_new_verb_and_a_nested_verb_appear_without_an_edit_of_the_generator():
    parser = argparse.ArgumentParser(prog="hawt")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("frobnicate", help="frobnicate a bag | twice")
    p.add_argument("bag")
    p.add_argument("--width", type=float, default=2.5, metavar="W", help="width (%(default)s m)")
    p.add_argument("--hidden", help=argparse.SUPPRESS)
    inner = sub.add_parser("farm", help="farm tools").add_subparsers(dest="farm_command")
    inner.add_parser("list", help="list the turbines")
    verbs = reference.verbs(parser)
    assert [v.words for v in verbs] == [("frobnicate",), ("farm",), ("farm", "list")]
    md = reference.cli_md(verbs)
    assert "| `--width W` | width (2.5 m) |" in md
    assert "--hidden" not in md
    assert "frobnicate a bag \\| twice" in md  # one table cell
    assert "\n## hawt farm list\n" in md
    assert "`hawt farm list`" in reference.readme_cli(verbs)


def test_every_schema_field_is_in_the_schema_reference(generated):
    fields = list(reference.schema_fields())
    assert len(fields) > 100
    text = generated[reference.SCHEMA_MD]
    for path, spec in fields:
        row = next((line for line in text.splitlines() if line.startswith(f"| `{path}` |")), None)
        assert row is not None, f"{path} missing"
        if spec.doc:
            assert reference.cell(spec.doc) in row, f"{path}: its doc is not printed"


def test_check_names_the_drifted_file_and_write_repairs_it(tmp_path, capsys):
    for rel in (reference.README, reference.TOPICS_MD, reference.CLI_MD, reference.SCHEMA_MD):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(REPO / rel, tmp_path / rel)
    readme = tmp_path / reference.README
    text = readme.read_text(encoding="utf-8")
    readme.write_text(text.replace("| `fdi/kf/alarm` |", "| `fdi/kf/alarm_old` |"), "utf-8")
    (tmp_path / reference.SCHEMA_MD).unlink()

    assert reference.main(["--check", "--root", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "README.md" in err and "docs/reference/schema.md" in err
    assert "docs/reference/topics.md" not in err

    assert reference.main(["--write", "--root", str(tmp_path)]) == 0
    assert reference.main(["--check", "--root", str(tmp_path)]) == 0
    assert readme.read_text(encoding="utf-8") == text


def test_a_readme_without_markers_is_refused(tmp_path, capsys):
    (tmp_path / "README.md").write_text("# no tables\n", encoding="utf-8")
    assert reference.main(["--check", "--root", str(tmp_path)]) == 2
    assert "<!-- topics:begin -->" in capsys.readouterr().err


def test_the_generator_docstring_examples_hold():
    import doctest

    result = doctest.testmod(reference, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
