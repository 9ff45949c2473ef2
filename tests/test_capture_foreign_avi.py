"""Clip folders whose video another program wrote (issue 24): OpenCV's ``VideoWriter`` and FFmpeg
add ordinary RIFF chunks (``JUNK``, ``LIST INFO``, ``LIST odml``, ``RIFF AVIX`` past 1 GiB) that
our own writer never does. Such a file is well formed: the library takes the folder as a clip and
``replay:DIR`` plays every frame. Only a file whose structure is really broken is refused."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import cv2
import numpy as np
import pytest

from capture import ClipError, ClipLibrary, EndOfStream, open_source
from capture.avi import check
from capture.depth_frames import DepthWriter
from capture.library import read_clip
from installation.cli import main
from test_capture_support import H, W, close_to, frame_image

FPS = 30.0


# --- clip folders ----------------------------------------------------------------------------
def clip_folder(folder: Path, frames: int, video: bytes | None = None, depth: bool = False) -> Path:
    """A library clip folder: ``meta.json`` for ``frames`` frames beside ``video.avi`` (given as
    bytes, or already written there), and ``depth/NNNNNN.png`` when ``depth``."""
    folder.mkdir(parents=True, exist_ok=True)
    if video is not None:
        (folder / "video.avi").write_bytes(video)
    meta = {"source": "elsewhere", "width": W, "height": H, "fps": FPS, "frames": frames,
            "timestamps": [i / FPS for i in range(frames)], "created": "2024-01-01T00:00:00Z"}
    if depth:
        writer = DepthWriter(folder)
        for i in range(frames):
            writer.add(np.full((H, W), 500 + 10 * i, np.uint16))
        writer.sync()
        meta["depth"] = {"units": "mm", "frames": frames}
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder


def opencv_written(folder: Path, fourcc: str, frames: int, api: int = cv2.CAP_ANY) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(folder / "video.avi"), api, cv2.VideoWriter_fourcc(*fourcc),
                             FPS, (W, H))
    if not writer.isOpened():
        pytest.skip(f"this OpenCV cannot write {fourcc} to .avi")
    for i in range(frames):
        writer.write(frame_image(i))
    writer.release()


def replayed(folder: Path) -> list:
    """Every frame ``record --source replay:DIR`` would get from the clip folder."""
    with open_source(f"replay:{folder}", pace=False) as source:
        frames = list(source.frames())
        with pytest.raises(EndOfStream):
            source.read()
    return frames


def accepted(folder: Path, frames: int, exact: bool = True) -> None:
    """The folder is a clip of ``frames`` frames everywhere a clip folder is opened, and they
    decode as recorded (JPEG-close; ``exact=False`` for lossy codecs only checks the count)."""
    assert check(str(folder / "video.avi"), frames) is None
    assert read_clip(str(folder)).frames == frames
    clips, problems = ClipLibrary(str(folder.parent), recover=False).scan()
    assert problems == [] and [c.name for c in clips] == [folder.name]
    images = [f.image for f in replayed(folder)]
    assert len(images) == frames
    if exact:
        assert all(close_to(image, frame_image(i)) for i, image in enumerate(images))


def refused(folder: Path) -> str:
    with pytest.raises(ClipError) as caught:
        read_clip(str(folder))
    return str(caught.value)


# --- RIFF written by hand, laid out as FFmpeg lays it out ------------------------------------
def chunk(fourcc: bytes, data: bytes) -> bytes:
    return fourcc + struct.pack("<I", len(data)) + data + (b"\0" if len(data) % 2 else b"")


def riff_list(kind: bytes, payload: bytes) -> bytes:
    return b"LIST" + struct.pack("<I", 4 + len(payload)) + kind + payload


def jpegs(frames: int) -> list[bytes]:
    """The frames as JPEG, each of an odd length where a quality gives one, so chunks are
    padded to even sizes as in real files."""
    out = []
    for i in range(frames):
        for quality in range(90, 60, -1):
            data = cv2.imencode(".jpg", frame_image(i), [cv2.IMWRITE_JPEG_QUALITY, quality])[1]
            if len(data) % 2:
                break
        out.append(data.tobytes())
    assert any(len(j) % 2 for j in out)
    return out


AUDIO_RATE = 8000
AUDIO_CHUNK = 2 * round(AUDIO_RATE / FPS)  # 16-bit mono samples per video frame


def ffmpeg_like(frames: int, *, audio: bool = False, idx1: bool = True, movi_junk: bool = False,
                split: int | None = None, indx: bool = True) -> bytes:
    """An MJPEG AVI as FFmpeg writes one: ``LIST odml`` in ``hdrl``, ``LIST INFO`` with ISFT,
    ``JUNK`` before ``movi``, ``idx1``; with ``audio`` a PCM stream 0 before the video (whose
    chunks are then ``01dc``); with ``movi_junk`` padding chunks among the frames. ``split``
    frames go in the RIFF AVI and the rest in a RIFF AVIX continuation (OpenDML, as past
    1 GiB), each ``movi`` closed by its ``ix##`` index and, with ``indx``, a super index in the
    video's ``strl`` pointing at them; ``idx1`` then lists only the first part's frames."""
    images = jpegs(frames)
    split = frames if split is None else split
    video = 1 if audio else 0
    vid = b"%02ddc" % video
    largest = max(map(len, images))
    parts = 1 if split == frames else 2
    avih = struct.pack("<10I16x", round(1e6 / FPS), largest * 30, 0, 0x10 if idx1 else 0,
                       split, 0, 1 + audio, largest, W, H)
    strh = b"vids" + b"MJPG" + struct.pack("<IHHIIIIIIIIhhhh", 0, 0, 0, 0, 1, int(FPS), 0,
                                           frames, largest, 0xFFFFFFFF, 0, 0, 0, W, H)
    strf = struct.pack("<IiiHH4sIiiII", 40, W, H, 1, 24, b"MJPG", W * H * 3, 0, 0, 0, 0)
    # the super index has a fixed size, patched once the ix## chunks' places are known
    super_index = struct.pack("<HBBI4s12x", 4, 0, 0, parts, vid) + bytes(16 * parts)
    strl_video = riff_list(b"strl", chunk(b"strh", strh) + chunk(b"strf", strf)
                           + chunk(b"indx" if indx else b"JUNK", super_index))
    strl_audio = b""
    if audio:
        astrh = b"auds" + bytes(4) + struct.pack("<IHHIIIIIIIIhhhh", 0, 0, 0, 0, 1, AUDIO_RATE,
                                                 0, frames * AUDIO_CHUNK // 2, AUDIO_CHUNK,
                                                 0xFFFFFFFF, 2, 0, 0, 0, 0)
        astrf = struct.pack("<HHIIHHH", 1, 1, AUDIO_RATE, 2 * AUDIO_RATE, 2, 16, 0)
        strl_audio = riff_list(b"strl", chunk(b"strh", astrh) + chunk(b"strf", astrf))
    hdrl = riff_list(b"hdrl", chunk(b"avih", avih) + strl_audio + strl_video
                     + riff_list(b"odml", chunk(b"dmlh", struct.pack("<I244x", frames))))
    info = riff_list(b"INFO", chunk(b"ISFT", b"Lavf61.7.100\0"))
    head = hdrl + info
    head += chunk(b"JUNK", bytes(-(12 + len(head) + 8) % 1024))  # movi at a 1 KiB boundary

    out = bytearray(b"RIFF\0\0\0\0AVI " + head)
    assert len(out) % 1024 == 0
    indx_at = out.find(b"indx" if indx else b"JUNK", out.find(b"strf")) + 8

    def movi(first: int, last: int) -> tuple[list[bytes], tuple[int, int, int]]:
        """Append LIST movi with frames first..last-1 and its ix chunk; (the idx1 entries of
        its chunks, (ix chunk position, its size, frames))."""
        start = len(out)
        out.extend(b"LIST\0\0\0\0movi")
        movi_fourcc = start + 8
        entries, data_at = [], []
        for i in range(first, last):
            if audio:
                entries.append(struct.pack("<4sIII", b"00wb", 0x10, len(out) - movi_fourcc,
                                           AUDIO_CHUNK))
                out.extend(chunk(b"00wb", bytes(AUDIO_CHUNK)))
            if movi_junk and i % 3 == 1:
                out.extend(chunk(b"JUNK", bytes(7)))
            entries.append(struct.pack("<4sIII", vid, 0x10, len(out) - movi_fourcc,
                                       len(images[i])))
            data_at.append(len(out) + 8)
            out.extend(chunk(vid, images[i]))
        ix_at = len(out)
        ix = struct.pack("<HBBI4sQI", 2, 0, 1, len(data_at), vid, movi_fourcc, 0) + b"".join(
            struct.pack("<II", at - movi_fourcc, len(images[first + k]))
            for k, at in enumerate(data_at))
        out.extend(chunk(b"ix%02d" % video, ix))
        struct.pack_into("<I", out, start + 4, len(out) - start - 8)
        return entries, (ix_at, 8 + len(ix), last - first)

    entries, first_ix = movi(0, split)
    if idx1:
        out.extend(chunk(b"idx1", b"".join(entries)))
    struct.pack_into("<I", out, 4, len(out) - 8)
    ixes = [first_ix]
    if parts == 2:
        avix = len(out)
        out.extend(b"RIFF\0\0\0\0AVIX")
        _, second_ix = movi(split, frames)
        struct.pack_into("<I", out, avix + 4, len(out) - avix - 8)
        ixes.append(second_ix)
    for n, (at, size, count) in enumerate(ixes):
        struct.pack_into("<QII", out, indx_at + 24 + 16 * n, at, size, count)
    return bytes(out)


def decoded_count(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    count = 0
    while cap.read()[0]:
        count += 1
    cap.release()
    return count


# --- what OpenCV writes ------------------------------------------------------------------------
def test_opencv_mjpg_clip_folder_is_a_clip(tmp_path):
    """The issue's file: VideoWriter's MJPG (through FFmpeg) has hdrl, INFO, JUNK, movi, idx1."""
    folder = tmp_path / "store" / "opencv"
    opencv_written(folder, "MJPG", 24)
    clip_folder(folder, 24)
    accepted(folder, 24)


def test_opencv_own_mjpeg_writer_clip_folder_is_a_clip(tmp_path):
    """OpenCV's built-in MJPEG writer: LIST odml inside hdrl, then JUNK before movi."""
    folder = tmp_path / "store" / "opencv-mjpeg"
    opencv_written(folder, "MJPG", 24, api=cv2.CAP_OPENCV_MJPEG)
    clip_folder(folder, 24)
    accepted(folder, 24)


@pytest.mark.parametrize("fourcc", ["XVID", "FFV1"])
def test_opencv_other_codecs_in_avi_are_clips(tmp_path, fourcc):
    folder = tmp_path / "store" / fourcc.lower()
    opencv_written(folder, fourcc, 24)
    clip_folder(folder, 24)
    accepted(folder, 24, exact=fourcc == "FFV1")


def test_opencv_clip_folder_with_depth_replays_its_depth(tmp_path):
    folder = tmp_path / "store" / "deep"
    opencv_written(folder, "MJPG", 6)
    clip_folder(folder, 6, depth=True)
    assert read_clip(str(folder)).has_depth
    frames = replayed(folder)
    assert len(frames) == 6
    assert [int(f.depth[0, 0]) for f in frames] == [500 + 10 * i for i in range(6)]


def test_record_from_an_opencv_clip_folder(tmp_path, capsys):
    """``installation record --source replay:DIR``, as the issue ran it."""
    folder = tmp_path / "elsewhere" / "opencv"
    opencv_written(folder, "MJPG", 20)
    clip_folder(folder, 20)
    store = tmp_path / "store"
    code = main(["record", "--source", f"replay:{folder}", "--store", str(store),
                 "--name", "again"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "garbled" not in err
    assert ClipLibrary(str(store)).get("again").frames == 20


def test_a_clip_frame_count_that_disagrees_with_an_opencv_file_is_refused(tmp_path):
    folder = tmp_path / "store" / "opencv"
    opencv_written(folder, "MJPG", 12)
    clip_folder(folder, 11)
    assert "video.avi has an index of 12 frames, not the 11 of its clip" in refused(folder)


# --- FFmpeg's layout, written by hand ------------------------------------------------------------
@pytest.mark.parametrize("options", [
    {},
    {"movi_junk": True},
    {"audio": True},
    {"audio": True, "movi_junk": True, "idx1": False},
    {"idx1": False, "indx": False},
    {"split": 7},  # OpenDML: RIFF AVIX, indx super index and ix00 chunks
    {"split": 7, "indx": False},  # AVIX without a super index: the frame lists are walked
    {"split": 7, "audio": True, "movi_junk": True},
], ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "plain")
def test_ffmpeg_layouts_are_clips(tmp_path, options):
    folder = clip_folder(tmp_path / "store" / "ffmpeg", 16, ffmpeg_like(16, **options))
    assert decoded_count(folder / "video.avi") == 16  # the hand-made file is a real AVI
    accepted(folder, 16)


def test_odml_file_missing_frames_in_its_continuation_is_refused(tmp_path):
    folder = clip_folder(tmp_path / "store" / "short", 17, ffmpeg_like(16, split=7))
    assert "video.avi has an index of 16 frames, not the 17 of its clip" in refused(folder)


# --- what stays refused ------------------------------------------------------------------------
def test_truncated_opencv_file_is_refused_with_its_length(tmp_path, capsys):
    folder = tmp_path / "store" / "cut"
    opencv_written(folder, "MJPG", 24)
    video = folder / "video.avi"
    whole = video.read_bytes()
    video.write_bytes(whole[:len(whole) * 2 // 3])
    clip_folder(folder, 24)
    message = refused(folder)
    assert f"video.avi is truncated ({len(whole) * 2 // 3} of {len(whole)} bytes)" in message
    assert message.endswith("remove the clip or restore it from a backup")
    code = main(["record", "--source", f"replay:{folder}", "--store", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1
    assert "is a folder but not a whole clip" in err and "is truncated (" in err


def test_truncated_continuation_is_refused(tmp_path):
    data = ffmpeg_like(16, split=7)
    folder = clip_folder(tmp_path / "store" / "cut", 16, data[:-100])
    assert f"video.avi is truncated ({len(data) - 100} of {len(data)} bytes)" in refused(folder)


def test_chunk_running_past_its_list_is_refused(tmp_path):
    data = bytearray(ffmpeg_like(16))
    junk = data.find(b"JUNK", data.find(b"INFO"))
    struct.pack_into("<I", data, junk + 4, 1 << 20)
    folder = clip_folder(tmp_path / "store" / "garbled", 16, bytes(data))
    message = refused(folder)
    assert f"video.avi has a garbled chunk table at byte {junk} ('JUNK' claims 1048576 bytes" \
        in message


def test_no_movi_list_is_refused(tmp_path):
    data = bytearray(ffmpeg_like(16))
    movi = data.find(b"movi")
    data[movi:movi + 4] = b"mova"
    folder = clip_folder(tmp_path / "store" / "no-movi", 16, bytes(data))
    assert "video.avi has a garbled chunk table (found 'hdrl, INFO, JUNK, mova, idx1': no " \
        "'movi' list)" in refused(folder)


def test_bytes_after_the_end_that_are_no_continuation_are_refused(tmp_path):
    data = ffmpeg_like(16)
    folder = clip_folder(tmp_path / "store" / "tail", 16, data + b"\x5a" * 40)
    assert f"video.avi has 40 bytes of junk after its end ({len(data)} bytes)" in refused(folder)


def test_index_pointing_at_garbage_is_refused(tmp_path):
    data = bytearray(ffmpeg_like(16, movi_junk=True))
    idx1 = data.rfind(b"idx1")
    last = idx1 + 8 + 16 * 15
    struct.pack_into("<I", data, last + 8, struct.unpack_from("<I", data, last + 8)[0] + 2)
    folder = clip_folder(tmp_path / "store" / "bad-index", 16, bytes(data))
    assert "video.avi has garbage where frame 15 should be" in refused(folder)


def test_garbled_odml_index_is_refused(tmp_path):
    data = bytearray(ffmpeg_like(16, split=7))
    ix = data.rfind(b"ix00")
    data[ix:ix + 4] = b"ZZZZ"
    folder = clip_folder(tmp_path / "store" / "bad-ix", 16, bytes(data))
    assert f"video.avi has a garbled OpenDML index (no 'ix' chunk at byte {ix})" \
        in refused(folder)


# --- the commands that take a clip folder ------------------------------------------------------
@pytest.fixture(scope="module")
def opencv_depth_clip(tmp_path_factory):
    """The depth fixture clip with its video written again by OpenCV's VideoWriter (MJPG)."""
    import shutil

    from capture import load_clip
    from depth_clip import generate_depth_clip
    root = tmp_path_factory.mktemp("foreign")
    ours = Path(generate_depth_clip(root / "ours", frames=30, size=(240, 180), seed=5))
    folder = root / "opencv"
    shutil.copytree(ours, folder)
    images = load_clip(str(ours / "video.avi")).frames
    writer = cv2.VideoWriter(str(folder / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), FPS,
                             (240, 180))
    for image in images:
        writer.write(image)
    writer.release()
    assert b"INFO" in (folder / "video.avi").read_bytes()[:8192]  # the layout
    return folder


def test_portrait_of_an_opencv_clip_folder(opencv_depth_clip, tmp_path):
    from helpers import run_cli
    out = tmp_path / "portrait.avi"
    done = run_cli("portrait", str(opencv_depth_clip), "--frames", "6", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert decoded_count(out) == 6


def test_sprite_with_the_depth_matte_of_an_opencv_clip_folder(opencv_depth_clip, tmp_path):
    from helpers import run_cli
    out = tmp_path / "sprite.avi"
    done = run_cli("sprite", str(opencv_depth_clip), "--matte", "depth", "--frames", "6",
                   "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert decoded_count(out) == 6
