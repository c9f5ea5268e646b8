"""``fpd_fv movie``: a GIF (Pillow, always available) with one frame per particle
record, particles and force chains over the field; MP4 only where ffmpeg is."""
import io

import pytest


def test_movie_gif_frames_and_progress(tmp_path):
    from PIL import Image
    from test_analysis import _write_run

    from fpd_fv.analysis.movie import make_movie

    case = tmp_path / "case"
    _write_run(case / "output", steps=200, method="fpd")  # 10 particle records
    bar = io.StringIO()
    path = make_movie(case, fmt="gif", max_frames=4, progress=bar)
    assert path == case / "output" / "movie.gif"
    with Image.open(path) as im:
        assert im.n_frames == 4 and im.size[0] > 300
    assert bar.getvalue().rstrip().endswith("frame 4/4 [" + "#" * 30 + "]")


def test_movie_cli_says_what_is_missing(tmp_path, capsys):
    from fpd_fv.cli import main

    assert main(["movie", str(tmp_path)]) == 2
    assert "no probe.nc" in capsys.readouterr().err


def test_mp4_needs_ffmpeg(tmp_path, monkeypatch):
    from fpd_fv.analysis import movie

    monkeypatch.setattr(movie, "ffmpeg_path", lambda: None)
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        movie.make_movie(tmp_path, fmt="mp4")
