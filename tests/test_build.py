"""`marta report DIR` end to end: a tiny training, then the page, its figures and video."""

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from marta.cli import main


class _Refs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href") and v and not re.match(r"^(#|[a-z]+:)", v):
                self.refs.append(v)


def _gl_available() -> bool:
    from marta.errors import MartaInputError
    from marta.reporting.video import require_gl

    try:
        require_gl()
        return True
    except MartaInputError:
        return False


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("rep") / "run"
    assert (
        main(
            [
                "train",
                "--experiment",
                "EXP-05",
                "--population",
                "6",
                "--generations",
                "2",
                "--trials",
                "1",
                "--seconds",
                "2",
                "--seed",
                "3",
                "--backend",
                "serial",
                "--quiet",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out


@pytest.mark.slow
def test_report_after_tiny_run(run_dir, capsys):
    video = _gl_available()
    args = ["report", str(run_dir), "--json"] + ([] if video else ["--no-video"])
    assert main(args) == 0
    captured = capsys.readouterr()
    page = Path(json.loads(captured.out)["report"])
    # One progress line per stage on stderr: the replay, the figures (and the video).
    assert "report: replaying the best genome" in captured.err
    assert "report: writing the figures" in captured.err
    if video:
        assert "report: rendering best.mp4" in captured.err
    assert page == run_dir / "report.html"
    p = _Refs()
    p.feed(page.read_text())
    for ref in p.refs:
        assert (run_dir / ref).exists(), ref
    figures = list((run_dir / "figures").glob("*.png"))
    assert len(figures) >= 3
    assert (run_dir / "best_trial.npz").is_file()
    if video:
        assert (run_dir / "best.mp4").stat().st_size > 1000
        assert "best.mp4" in p.refs


def test_report_of_non_run_dir(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err


def test_compare_prints_table(run_dir, tmp_path, capsys):
    assert main(["compare", str(run_dir), str(run_dir), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "EXP-05" in out and "|" in out
    assert (tmp_path / "compare.png").is_file()


@pytest.mark.slow
def test_links_at_output_names_are_replaced_not_followed(tmp_path):
    """A symbolic link planted at best_trial.npz or a figure is replaced; its target stays."""
    import os

    from marta.cli import main

    run = tmp_path / "run"
    args = ["train", "--experiment", "EXP-05", "--population", "4", "--generations", "1",
            "--trials", "1", "--seconds", "1", "--backend", "serial", "--quiet",
            "--out", str(run)]  # fmt: skip
    assert main(args) == 0
    victim = tmp_path / "system_file"
    victim.write_text("do not touch")
    (run / "figures").mkdir()
    targets = [run / "best_trial.npz", run / "figures" / "history.png",
               run / "report.html"]  # fmt: skip
    for t in targets:
        os.symlink(victim, t)
    assert main(["report", str(run), "--no-video"]) == 0
    assert victim.read_text() == "do not touch"
    for t in targets:
        assert not t.is_symlink() and t.stat().st_size > 0


def test_walk_video_never_clobbers_a_file_it_did_not_write(tmp_path, capsys):
    """A link (or any foreign file) at the video's log name stops walk before it runs."""
    import os

    victim = tmp_path / "system_file"
    victim.write_text("do not touch")
    os.symlink(victim, tmp_path / "clip.npz")
    argv = ["walk", "--trials", "1", "--seconds", "0.5", "--video", str(tmp_path / "clip.mp4")]
    assert main(argv) == 2
    assert "marta did not write" in capsys.readouterr().err
    assert victim.read_text() == "do not touch" and not (tmp_path / "clip.mp4").exists()
