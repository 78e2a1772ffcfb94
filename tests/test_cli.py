"""The ``yarn-margin`` command as a user runs it: a real process, real JPEG files through OpenCV."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.core.vision.camera import load_calibration, save_calibration


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "app.cli", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def files(tmp_path_factory, demo_render, estimated_calibration) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cli")
    _, render = demo_render
    out = {
        "calib": d / "calib.yaml", "frame": d / "frame.jpg", "left": d / "left.jpg", "right": d / "right.jpg",
        "small": d / "small.jpg", "narrow": d / "narrow.jpg", "corrupt": d / "corrupt.jpg",
        "truncated": d / "truncated.jpg", "blank": d / "blank.jpg", "text": d / "notes.jpg",
    }
    save_calibration(estimated_calibration, out["calib"])
    cv2.imwrite(str(out["frame"]), render.side_by_side(), [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(str(out["left"]), render.left, [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(str(out["right"]), render.right, [cv2.IMWRITE_JPEG_QUALITY, 90])
    cv2.imwrite(str(out["small"]), cv2.resize(render.left, (960, 540)))
    cv2.imwrite(str(out["narrow"]), render.right[:, :1800])
    good = out["left"].read_bytes()
    out["truncated"].write_bytes(good[: len(good) // 2])
    corrupt = bytearray(good)
    corrupt[600:20000] = bytes(np.random.default_rng(1).integers(0, 256, 19400, dtype=np.uint8))
    out["corrupt"].write_bytes(bytes(corrupt))
    cv2.imwrite(str(out["blank"]), np.full((1080, 3840, 3), 110, np.uint8))
    out["text"].write_text("this is not an image")
    return out


def _json_error(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, proc.stdout
    body = json.loads(lines[0])
    assert set(body) == {"error"}
    return str(body["error"])


def test_measure_side_by_side_json(files) -> None:
    proc = run("measure", "--calibration", str(files["calib"]), "--frame", str(files["frame"]), "--json")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    body = json.loads(lines[0])
    assert set(body) == {"bobbins", "method", "elapsed_ms", "unmeasured"} and body["unmeasured"] == []
    assert body["method"] == "geometric" and len(body["bobbins"]) >= 2
    keys = {"radius_mm", "core_radius_mm", "core_source", "margin_mm", "distance_mm", "center_mm",
            "uncertainty_mm", "roi", "match_score", "flags", "shape", "shape_residual", "shape_reason",
            "half_angle_deg", "radius_profile_mm", "package_height_mm", "yarn_volume_cm3"}
    for b in body["bobbins"]:
        assert set(b) == keys
        assert len(b["center_mm"]) == 3 and len(b["roi"]) == 4
        assert b["radius_mm"] > 0 and b["uncertainty_mm"] > 0


def test_measure_left_right_with_roi_and_method(files, demo_render) -> None:
    scene, _ = demo_render
    proc = run("measure", "--calibration", str(files["calib"]), "--left", str(files["left"]), "--right",
               str(files["right"]), "--roi", "760,560,480,480", "--method", "lsq", "--core-radius-mm", "19",
               "--json")
    assert proc.returncode == 0, proc.stderr
    body = json.loads(proc.stdout)
    assert body["method"] == "lsq" and len(body["bobbins"]) == 1
    assert abs(body["bobbins"][0]["radius_mm"] - scene.bobbins[1].package_radius_mm) < 0.5


def test_measure_table_output(files) -> None:
    proc = run("measure", "--calibration", str(files["calib"]), "--frame", str(files["frame"]))
    assert proc.returncode == 0, proc.stderr
    assert "bobbin(s), method geometric" in proc.stdout and "radius mm" in proc.stdout


_WRONG_SHAPE = "%YAML:1.0\n" + "".join(
    f"{k}: !!opencv-matrix\n  rows: {r}\n  cols: {c}\n  dt: d\n  data: [{', '.join(['1.0'] * (r * c))}]\n"
    for k, r, c in (("M1", 2, 2), ("D1", 1, 5), ("M2", 3, 3), ("D2", 1, 5), ("R", 3, 3), ("T", 3, 1)))


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(("case", "expected"), [
    ("missing", "cannot read image"),
    ("text", "not a JPEG or PNG"),
    ("truncated", "truncated JPEG"),
    ("corrupt", "corrupt"),
    ("mismatched", "differ in size"),
    ("resolution", "calibration is for 1920x1080"),
    ("roi", "outside the 1920x1080 image"),
    ("blank", "no bobbin found"),
    ("bad-roi", "X,Y,W,H"),
    ("no-calibration", "calibration file not found"),
    ("calibration-not-yaml", "is not OpenCV FileStorage YAML"),
    ("calibration-wrong-shape", "M1 is 2x2, needs 3x3"),
])
def test_bad_input_is_a_clear_json_error(files, tmp_path, case, expected) -> None:
    cal = str(files["calib"])
    args = {
        "missing": ["--calibration", cal, "--frame", str(tmp_path / "nope.jpg")],
        "text": ["--calibration", cal, "--frame", str(files["text"])],
        "truncated": ["--calibration", cal, "--left", str(files["truncated"]), "--right", str(files["right"])],
        "corrupt": ["--calibration", cal, "--left", str(files["corrupt"]), "--right", str(files["right"])],
        "mismatched": ["--calibration", cal, "--left", str(files["left"]), "--right", str(files["narrow"])],
        "resolution": ["--calibration", cal, "--left", str(files["small"]), "--right", str(files["small"])],
        "roi": ["--calibration", cal, "--frame", str(files["frame"]), "--roi", "1800,900,400,400"],
        "blank": ["--calibration", cal, "--frame", str(files["blank"])],
        "bad-roi": ["--calibration", cal, "--frame", str(files["frame"]), "--roi", "12,abc"],
        "no-calibration": ["--calibration", str(tmp_path / "none.yaml"), "--frame", str(files["frame"])],
        "calibration-not-yaml": ["--calibration", str(_write(tmp_path / "c.yaml", "hello, world\n")),
                                 "--frame", str(files["frame"])],
        "calibration-wrong-shape": ["--calibration", str(_write(tmp_path / "shape.yaml", _WRONG_SHAPE)),
                                    "--frame", str(files["frame"])],
    }[case]
    message = _json_error(run("measure", *args, "--json"))
    assert expected in message


def test_bad_input_without_json_goes_to_stderr(files, tmp_path) -> None:
    proc = run("measure", "--calibration", str(files["calib"]), "--frame", str(tmp_path / "nope.jpg"))
    assert proc.returncode == 1 and proc.stdout == ""
    assert "error: cannot read image" in proc.stderr and "Traceback" not in proc.stderr


def test_calibrate_real_pairs(opencv_calib_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "calib.yaml"
    proc = run("calibrate", "--pairs", str(opencv_calib_dir), "--board", "9x6", "--square-mm", "1", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("board found") == 13
    assert "overall stereo RMS" in proc.stdout and "dropped" in proc.stdout
    cal = load_calibration(out)
    assert cal.image_size == (640, 480) and abs(np.linalg.norm(cal.T) - 3.3427) < 0.035


def test_calibrate_side_by_side_frames(tmp_path: Path, true_calibration) -> None:
    from app.simulation.synth import chessboard_poses, render_chessboard_pair

    folder = tmp_path / "frames"
    folder.mkdir()
    for i, (R, origin) in enumerate(chessboard_poses(8, seed=3)):
        left, right = render_chessboard_pair(true_calibration, R, origin, seed=i)
        cv2.imwrite(str(folder / f"frame{i:02d}.png"), np.hstack([left, right]))
    out = tmp_path / "hbvcam.yaml"
    proc = run("calibrate", "--pairs", str(folder), "--square-mm", "25", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    cal = load_calibration(out)
    assert cal.image_size == (1920, 1080)
    assert abs(cal.baseline_mm - true_calibration.baseline_mm) < 0.5


def test_calibrate_errors(tmp_path: Path) -> None:
    sq = ("--square-mm", "25")
    proc = run("calibrate", "--pairs", str(tmp_path / "none"), *sq, "--out", str(tmp_path / "c.yaml"))
    assert proc.returncode == 1 and "is not a folder" in proc.stderr
    proc = run("calibrate", "--pairs", str(tmp_path), "--board", "nine", *sq, "--out", str(tmp_path / "c.yaml"))
    assert proc.returncode == 2 and "COLSxROWS" in proc.stderr
    # The square size sets the scale of every measurement: it has no silent default (it was 25 mm).
    proc = run("calibrate", "--pairs", str(tmp_path), "--out", str(tmp_path / "c.yaml"))
    assert proc.returncode == 2 and "--square-mm" in proc.stderr
    # An --out that cannot be written fails before the calibration runs (it failed after, with a traceback).
    proc = run("calibrate", "--pairs", str(tmp_path), *sq, "--out", "/no/such/dir/c.yaml")
    assert proc.returncode == 1 and "/no/such/dir" in proc.stderr and "Traceback" not in proc.stderr
    (tmp_path / "left1.png").write_bytes(b"")
    proc = run("calibrate", "--pairs", str(tmp_path), *sq, "--out", str(tmp_path / "c.yaml"))
    assert proc.returncode == 1 and "no matching right" in proc.stderr
    assert not (tmp_path / "c.yaml").exists()


def test_template_from_reference_image(tmp_path: Path, true_calibration) -> None:
    from app.core.vision.localise import load_template, match_score
    from app.simulation.synth import bench_scene, render_stereo

    scene, imaging = bench_scene("lab", 60.0, 600.0, seed=4)
    ref = tmp_path / "ref.png"
    cv2.imwrite(str(ref), render_stereo(true_calibration, scene, imaging).left)
    out = tmp_path / "t.json"
    proc = run("template", "--image", str(ref), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    built = load_template(out)
    assert match_score(built, load_template()) > 0.9


def test_measure_debug_pictures(files, tmp_path: Path) -> None:
    """--debug writes one picture per ROI, for the measured spindle and for the empty box alike, and the
    failure's reason is the one in the JSON error."""
    out = tmp_path / "debug"
    ok = run("measure", "--calibration", str(files["calib"]), "--left", str(files["left"]), "--right",
             str(files["right"]), "--roi", "760,560,480,480", "--json", "--debug", str(out))
    assert ok.returncode == 0, ok.stderr
    picture = cv2.imread(str(out / "roi-1.png"))
    assert picture is not None and picture.shape[1] == 1920 and picture.shape[0] > 540  # both eyes at half size
    failed = run("measure", "--calibration", str(files["calib"]), "--left", str(files["left"]), "--right",
                 str(files["right"]), "--roi", "20,20,200,200", "--json", "--debug", str(out))
    assert "no measurable bobbin in ROI 20,20,200,200" in _json_error(failed)
    assert cv2.imread(str(out / "roi-1.png")) is not None
    assert f"debug picture: {out / 'roi-1.png'}" in failed.stderr


def test_measure_debug_folder_cannot_be_made(files, tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = run("measure", "--calibration", str(files["calib"]), "--frame", str(files["frame"]), "--json",
               "--debug", str(blocker / "sub"))
    assert "--debug" in _json_error(proc) and "cannot create the folder" in _json_error(proc)
