"""The README's and the docs' Python examples run as written; the own-recordings recipe
(Python and shell) runs on a folder of recordings the test writes itself."""

import json
import re
import shlex
from pathlib import Path

import pytest

from jaxintent import cli, data
from jaxintent.config import load_config
from jaxintent.scenario import Scenario
from tests.data.test_import import write_recordings
from tests.helpers import SMALLEST

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TEXT = README.read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)
DOCS = sorted((ROOT / "docs").glob("*.md"))
DOC_BLOCKS = [(page, block) for page in DOCS
              for block in re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S)]
SHELL = [line for block in re.findall(r"```bash\n(.*?)```", TEXT, flags=re.S)
         for line in block.splitlines()]
IMPORT_COMMANDS = [line for line in SHELL if line.startswith("jaxintent data import")]
RECIPE_RUN = [line for line in SHELL if line.startswith("jaxintent reproduce --data")]


def test_the_readme_is_short_and_links_pages_that_exist():
    assert len(TEXT.splitlines()) <= 350
    for target in re.findall(r"\]\(((?:docs|results|benchmarks)/[^)#]+)", TEXT):
        assert (ROOT / target).is_file(), target
    for page in DOCS:
        for target in re.findall(r"\]\(([^)#:]+\.md)", page.read_text()):
            assert (page.parent / target).is_file(), (page.name, target)


def test_the_readme_has_python_examples():
    assert len(BLOCKS) >= 3 and len(DOC_BLOCKS) >= 3
    assert sum("my_recordings" in b for b in BLOCKS) == 1
    assert len(IMPORT_COMMANDS) == 1 and len(RECIPE_RUN) == 1


@pytest.fixture
def recordings(tmp_path, monkeypatch):
    """``my_recordings/`` in the working directory: every intention, stand_up included."""
    write_recordings(tmp_path / "my_recordings",
                     Scenario.from_dict(load_config("default").scenario))
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_python_example_runs(block, request):
    if "my_recordings" in block:
        request.getfixturevalue("recordings")
    exec(compile(block, str(README), "exec"), {})
    if "my_recordings" in block:
        mine = data.load("data/mine")
        assert "stand_up" in {mine.scenario.intention_names[i] for i in mine.gesture.labels}
        assert mine.provenance["recorded"] == "our lab, 2026"


def test_the_import_command_runs(recordings, capsys):
    program, *args = shlex.split(IMPORT_COMMANDS[0])
    assert program == "jaxintent"
    assert cli.main(args) == 0
    assert "gesture: 18 reaches with robot demonstrations" in capsys.readouterr().out
    assert len(data.load("data/mine").keywords.noise_kinds) == 3


@pytest.mark.slow
def test_the_recipe_runs_from_a_folder_of_recordings_to_the_report(tmp_path, monkeypatch,
                                                                    capsys):
    """The README's two commands, import then the main job, on the smoke world written as
    a folder of recordings (the smoke config keeps it small)."""
    from jaxintent import world

    monkeypatch.chdir(tmp_path)
    written = data.to_folders(world.generate(load_config("smoke", SMALLEST), progress=False),
                              "my_recordings")
    assert written["test episodes"] == written["calibration episodes"] == 18
    assert cli.main(shlex.split(IMPORT_COMMANDS[0])[1:]) == 0
    assert "next: jaxintent reproduce --data data/mine" in capsys.readouterr().out
    program, *args = shlex.split(RECIPE_RUN[0])
    assert cli.main([*args, "--config", "smoke", "--quiet",
                     *(a for s in SMALLEST for a in ("--set", s))]) == 0
    out = Path(args[args.index("--out") + 1])
    results = json.loads((out / "results.json").read_text())
    fused = next(s for s in results["subsets"] if len(s["modalities"]) == 4)
    assert fused["accuracy"] > 3 / 9  # the recordings carry the world's cues through
    assert list(results["early_intention"]) == ["recorded"]  # the episodes' own clock
    report = (out / "report.md").read_text()
    assert "### recorded timeline" in report and (out / "subsets.png").is_file()


@pytest.mark.parametrize("page, block", DOC_BLOCKS,
                         ids=[f"{p.stem}{i}" for i, (p, _) in enumerate(DOC_BLOCKS)])
def test_docs_example_runs(page, block, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an example may write files
    exec(compile(block, str(page), "exec"), {})


def test_every_module_the_readme_and_docs_name_exists():
    import importlib

    pages = [README, *DOCS]
    named = {m for page in pages
             for m in re.findall(r"`(jaxintent(?:\.[A-Za-z_]+)+)", page.read_text())}
    assert named
    for dotted in sorted(named):
        parts = dotted.split(".")
        for cut in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ModuleNotFoundError:
                continue
            for attr in parts[cut:]:
                assert hasattr(obj, attr), dotted
                obj = getattr(obj, attr)
            break
        else:
            raise AssertionError(dotted)
