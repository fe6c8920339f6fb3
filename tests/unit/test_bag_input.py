"""``detect-container --bag``: a real frame written into ROS 2 bags (MCAP and sqlite3, raw and
compressed encodings) gives the same detection as the frame's PNG files."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from rich.console import Console

from kittingbot import cli
from kittingbot.cli import main
from kittingbot.core.records import CameraInfo
from kittingbot.io import ros_msgs as rm
from kittingbot.io.bag_reader import read_bag_frame
from kittingbot.io.bag_writer import BagWriter
from kittingbot.perception.detect_cli import detect_container_files
from kittingbot.sensors.frame_io import read_depth, read_rgb

REALDATA = Path(__file__).resolve().parents[2].parent / "shared" / "realdata"
FRAME = REALDATA / "sdui40binpick_zivid_bins" / "testcloud_2024-04-30"
SIZE = "0.1873,0.1048,0.0762"  # the bin's CAD (container_gt.json: 187.3 × 104.8 × 76.2 mm)
DEPTH_SCALE = 1e-4  # its depth PNG is in 0.1 mm

pytestmark = pytest.mark.skipif(
    not FRAME.is_dir(), reason=f"real frames not found at {FRAME} (shared/ beside the checkout)"
)


def _info() -> CameraInfo:
    d = json.loads((FRAME / "info.json").read_text())
    return CameraInfo(d["width"], d["height"], d["fx"], d["fy"], d["cx"], d["cy"])


def _write_bag(path: Path, storage: str, encoding: str) -> None:
    """The frame as three topics: colour (``rgb8`` Image, or JPEG/PNG CompressedImage), depth
    (``16UC1`` in the PNG's raw 0.1 mm units, or ``32FC1`` m) and camera info, a second later
    a second colour image (index 1), and an unrelated frame's info stamped far away."""
    color = read_rgb(FRAME / "rgb.png")
    raw = cv2.imread(str(FRAME / "depth.png"), cv2.IMREAD_UNCHANGED)
    bag = BagWriter(path, storage)
    t, f = 5.0, "zivid_optical_frame"

    def color_msg(img: np.ndarray, t: float) -> rm.Msg:
        if encoding == "raw":
            return rm.color_image_msg(img, t, f)
        ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        assert ok
        msg = rm.color_jpeg_msg(img, t, f, 95)
        msg.format, msg.data = "png", buf.ravel()
        return msg

    bag.write("/zivid/color", color_msg(color, t), t)
    if encoding == "png":  # 32FC1 in m: exactly what the PNG reader makes of the raw units
        z = read_depth(FRAME / "depth.png", DEPTH_SCALE)
        h, w = z.shape
        dmsg = rm.color_image_msg(np.zeros((h, w, 3), np.uint8), t, f)
        dmsg.encoding, dmsg.step, dmsg.data = "32FC1", 4 * w, z.astype("<f4").view(np.uint8).ravel()
    else:
        dmsg = rm.depth_image_msg(raw.astype(np.float64) * 1e-3, t, f)  # raw units as "mm"
        assert np.array_equal(rm.depth_mm(raw.astype(np.float64) * 1e-3), raw)
    bag.write("/zivid/depth", dmsg, t)
    bag.write("/zivid/info", rm.camera_info_msg(_info(), t, f), t)
    far = CameraInfo(64, 48, 1.0, 1.0, 1.0, 1.0)
    bag.write("/zivid/info", rm.camera_info_msg(far, 100.0, f), 100.0)
    bag.write("/zivid/color", color_msg(color[::2, ::2].copy(), 101.0), 101.0)
    bag.close()


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if not ln.startswith("wrote ")]


@pytest.fixture(scope="module")
def png_detection(tmp_path_factory) -> list[str]:
    buf = io.StringIO()
    info = tmp_path_factory.mktemp("png") / "info.json"
    info.write_text((FRAME / "info.json").read_text())
    code = detect_container_files(
        FRAME / "rgb.png", FRAME / "depth.png", info, None, [float(v) for v in SIZE.split(",")],
        DEPTH_SCALE, info.parent, Console(file=buf, width=300, color_system=None),
    )  # fmt: skip
    assert code == 0, buf.getvalue()
    return _lines(buf.getvalue())


@pytest.mark.parametrize(("storage", "encoding"), [("mcap", "raw"), ("sqlite3", "png")])
def test_the_bag_gives_the_detection_of_the_png_files(
    png_detection, tmp_path, monkeypatch, storage, encoding
) -> None:
    bag = tmp_path / "bag"
    _write_bag(bag, storage, encoding)
    scale = "0.0001" if encoding == "raw" else "0.001"
    argv = ["detect-container", "--bag", str(bag), "--rgb-topic", "/zivid/color",
            "--depth-topic", "/zivid/depth", "--info-topic", "/zivid/info", "--size", SIZE,
            "--depth-scale", scale, "--out", str(tmp_path / "out")]  # fmt: skip
    buf = io.StringIO()
    monkeypatch.setattr(cli, "console", Console(file=buf, width=300, color_system=None))
    assert main(argv) == 0
    assert _lines(buf.getvalue()) == png_detection
    assert any(ln.startswith("container 1:") for ln in png_detection)
    # the storage file alone opens too
    storage_file = next(bag.glob("bag.*"))
    frame = read_bag_frame(storage_file, "/zivid/color", "/zivid/depth", "/zivid/info", 0, 1e-4)
    assert np.array_equal(frame.color, read_rgb(FRAME / "rgb.png"))


def test_bag_input_errors_are_one_sentence(tmp_path, capsys) -> None:
    bag = tmp_path / "bag"
    _write_bag(bag, "mcap", "raw")
    base = ["detect-container", "--bag", str(bag), "--depth-topic", "/zivid/depth",
            "--info-topic", "/zivid/info", "--size", SIZE]  # fmt: skip
    assert main([*base, "--rgb-topic", "/nope"]) == 2
    err = capsys.readouterr().err
    assert "no topic '/nope'" in err and "/zivid/color" in err and "Traceback" not in err
    assert main([*base, "--rgb-topic", "/zivid/info"]) == 2
    assert "carries sensor_msgs/msg/CameraInfo" in capsys.readouterr().err
    assert main([*base, "--rgb-topic", "/zivid/color", "--frame-index", "1"]) == 2
    assert "must be registered" in capsys.readouterr().err  # index 1: the half-size image
    assert main([*base, "--rgb-topic", "/zivid/color", "--frame-index", "2"]) == 2
    assert "has 2 message(s), no index 2" in capsys.readouterr().err
    assert main([*base[:3], "--size", SIZE]) == 2
    assert "--bag needs --rgb-topic" in capsys.readouterr().err


def test_segment_reads_the_bag_as_it_reads_the_png_files(tmp_path, monkeypatch) -> None:
    """``segment`` on the bag and on the PNG files: the same container, parts (here clusters of
    pins that fit no support, with their reasons) and grasps."""
    bag = tmp_path / "bag"
    _write_bag(bag, "mcap", "raw")
    info = tmp_path / "info.json"
    info.write_text((FRAME / "info.json").read_text())
    common = ["--size", SIZE, "--depth-scale", "0.0001", "--kind", "support"]
    outputs = []
    for source in (
        ["--rgb", str(FRAME / "rgb.png"), "--depth", str(FRAME / "depth.png"),
         "--camera-info", str(info)],
        ["--bag", str(bag), "--rgb-topic", "/zivid/color", "--depth-topic", "/zivid/depth",
         "--info-topic", "/zivid/info"],
    ):  # fmt: skip
        buf = io.StringIO()
        monkeypatch.setattr(cli, "console", Console(file=buf, width=300, color_system=None))
        code = main(["segment", *source, *common, "--out", str(tmp_path / "out")])
        outputs.append((code, _lines(buf.getvalue())))
    assert outputs[0] == outputs[1]
    code, lines = outputs[0]
    assert lines[0].startswith("container: box") and "camera optical frame" in lines[0]
    assert any(ln.startswith(("part 1:", "not a part 1:")) for ln in lines), lines
    assert (tmp_path / "out" / "segments_overlay.png").is_file()
