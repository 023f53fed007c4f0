"""A model file that is missing, not a zip or damaged fails with one line naming it, in ``CoReSAC.load``,
``RADSAC.load`` and the acting tools, on real files damaged the ways the issue found them."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

import test_zoo_toy_env  # noqa: F401  (registers the toy ID)
from pixel_toy_envs import CuePixelEnv, tiny_kwargs
from sb3_core import CoReSAC
from sb3_core.model_file import ModelFileError
from sb3_core.rad_sac import RADSAC
from sb3_core.zoo import evaluate, video
from test_zoo_toy_env import TOY_ID


@pytest.fixture(scope="module")
def saved(tmp_path_factory) -> Path:
    """A real CoReSAC model zip (untrained: only the file matters)."""
    path = tmp_path_factory.mktemp("model") / "model.zip"
    CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(buffer_size=64)).save(path)
    return path


def _damaged(saved: Path, folder: Path, how: str) -> Path:
    data = saved.read_bytes()
    path = folder / f"{how}.zip"
    if how == "corrupt":  # not a zip at all
        path.write_bytes(b"PK\x03\x04 not really a zip" + bytes(range(256)) * 8)
    elif how == "zeroed-end":  # the central directory lost: zipfile finds policy.pth's inner torch archive instead
        path.write_bytes(data[:-4096] + bytes(4096))
    elif how == "truncated-data":  # the 'data' JSON member cut in half, the rest intact
        with zipfile.ZipFile(saved) as source, zipfile.ZipFile(path, "w") as target:
            for name in source.namelist():
                content = source.read(name)
                target.writestr(name, content[: len(content) // 2] if name == "data" else content)
    return path


@pytest.mark.parametrize("how", ["corrupt", "zeroed-end", "truncated-data"])
@pytest.mark.parametrize("algorithm", [CoReSAC, RADSAC])
def test_load_names_a_damaged_file_and_what_is_accepted(saved, tmp_path, how, algorithm):
    path = _damaged(saved, tmp_path, how)
    before = path.read_bytes()
    with pytest.raises(ModelFileError) as error:
        algorithm.load(path, device="cpu")
    message = str(error.value)
    assert len(message.splitlines()) == 1 and str(path) in message
    assert "expected a model .zip written by model.save()" in message
    assert path.read_bytes() == before  # nothing written


def test_load_of_a_missing_file_names_the_file_given(tmp_path):
    with pytest.raises(ModelFileError) as error:
        CoReSAC.load(tmp_path / "nope.zip")
    assert f"{tmp_path / 'nope.zip'}: no such model file" in str(error.value)
    assert "nope.zip.zip" not in str(error.value)
    with pytest.raises(ModelFileError, match=r"no such model file \(nor nope\.zip\)"):
        RADSAC.load(tmp_path / "nope")


def test_load_still_appends_zip_and_loads_a_good_file(saved):
    # SB3's convention: load("model") finds model.zip.
    model = CoReSAC.load(saved.with_suffix(""), device="cpu")
    assert isinstance(model, CoReSAC) and model.num_timesteps == 0


@pytest.mark.parametrize("how", ["corrupt", "zeroed-end", "truncated-data"])
def test_evaluate_and_video_fail_in_one_line_on_a_damaged_model(saved, tmp_path, capsys, how):
    path = _damaged(saved, tmp_path, how)
    for tool, extra in ((evaluate, ["--no-progress"]), (video, ["-o", str(tmp_path / "v.gif")])):
        with pytest.raises(SystemExit) as exit_info:
            tool.run(["--algo", "coresac", "--env", TOY_ID, "--model", str(path), *extra])
        assert exit_info.value.code == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"{tool.PROG}: error: {path}"), lines
    # SB3's own algorithms go through the same check in the tools.
    with pytest.raises(SystemExit):
        evaluate.run(["--algo", "sac", "--env", TOY_ID, "--model", str(path), "--no-progress"])
    assert str(path) in capsys.readouterr().err
