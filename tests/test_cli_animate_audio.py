"""`jtongue animate --audio` (a speaker's own recording in the video) and `--mesher`."""

from __future__ import annotations

import json
import os
import subprocess
import wave
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

import jtongue.animation
import jtongue.speech
from jtongue import InputError
from jtongue.animation import (
    AUDIO_MAX_CHANNELS,
    Recording,
    audio_tolerance,
    check_recording,
    read_recording,
)
from jtongue.cli import main

RATE = 16000
TONE_HZ = 440.0
#: "Hi": a 0.5 s utterance, 5 frames at 10 fps.
_PHONES = [("sil", 0.0, 0.05), ("HH", 0.05, 0.15), ("AY1", 0.15, 0.40), ("sil", 0.40, 0.50)]
DURATION = 0.5
FAST = ["--fps", "10", "--size", "160x90", "--no-progress"]


def _textgrid(tmp_path):
    """A Praat TextGrid as an aligner writes it for a 0.5 s recording."""
    rows = "".join(f'        intervals [{k}]:\n            xmin = {a}\n            xmax = {b}\n'
                   f'            text = "{p}"\n' for k, (p, a, b) in enumerate(_PHONES, 1))
    path = tmp_path / "hi.TextGrid"
    path.write_text(
        'File type = "ooTextFile"\nObject class = "TextGrid"\n\n'
        f"xmin = 0\nxmax = {DURATION}\ntiers? <exists>\nsize = 1\nitem []:\n"
        f'    item [1]:\n        class = "IntervalTier"\n        name = "phones"\n'
        f"        xmin = 0\n        xmax = {DURATION}\n"
        f"        intervals: size = {len(_PHONES)}\n{rows}")
    return path


def _sine_wav(path, seconds: float, rate: int = RATE):
    """A 16-bit mono 440 Hz tone of ``seconds``, written with the standard library."""
    t = np.arange(round(seconds * rate)) / rate
    pcm = (0.5 * 32767 * np.sin(2 * np.pi * TONE_HZ * t)).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return path


def _sound_of(video) -> tuple[str, np.ndarray]:
    """ffmpeg's description of the file and its first audio stream decoded (mono, RATE)."""
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    info = subprocess.run([ffmpeg, "-hide_banner", "-i", str(video)], capture_output=True,
                          text=True, check=False).stderr
    if "Audio:" not in info:
        return info, np.zeros(0)
    pcm = subprocess.run([ffmpeg, "-v", "error", "-i", str(video), "-map", "0:a:0", "-f",
                          "s16le", "-ac", "1", "-ar", str(RATE), "-"], capture_output=True,
                         check=True).stdout
    return info, np.frombuffer(pcm, dtype="<i2").astype(float) / 32767


# ---------------------------------------------------------------------- the muxed recording
@pytest.mark.parametrize("seconds", [DURATION + 0.08, DURATION - 0.08])
def test_recording_is_muxed_and_fitted_to_the_video(tmp_path, capsys, seconds):
    rec = _sine_wav(tmp_path / "take.wav", seconds)
    out = tmp_path / "hi.mp4"
    rc = main(["animate", "--textgrid", str(_textgrid(tmp_path)), "--audio", str(rec),
               "--out", str(out), *FAST])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    change = "trimmed" if seconds > DURATION else "padded with silence"
    assert f"take.wav ({seconds:.3f} s) {change} to the video's 0.500 s" in captured.out
    info, sound = _sound_of(out)
    assert "Audio:" in info and "aac" in info
    # AAC works in frames of 1024 samples: the decoded length is the video's within one frame
    assert len(sound) / RATE == pytest.approx(DURATION, abs=1024 / RATE)
    # It is the recording: its tone, loud while the recording lasts and silent after it.
    head = sound[: round(0.3 * RATE)]
    spectrum = np.abs(np.fft.rfft(head * np.hanning(len(head))))
    assert np.fft.rfftfreq(len(head), 1 / RATE)[np.argmax(spectrum)] == \
        pytest.approx(TONE_HZ, abs=5)
    assert np.sqrt(np.mean(head**2)) == pytest.approx(0.5 / np.sqrt(2), rel=0.1)
    if seconds < DURATION:
        tail = sound[round((seconds + 0.03) * RATE):]
        assert len(tail) > 0 and np.sqrt(np.mean(tail**2)) < 0.01


def test_no_audio_still_suppresses_the_recording(tmp_path, capsys):
    rec = _sine_wav(tmp_path / "take.wav", DURATION)
    out = tmp_path / "hi.mp4"
    rc = main(["animate", "--textgrid", str(_textgrid(tmp_path)), "--audio", str(rec),
               "--no-audio", "--out", str(out), *FAST])
    assert rc == 0, capsys.readouterr().err
    info, _ = _sound_of(out)
    assert "Video:" in info and "Audio:" not in info


def test_float_stereo_recording_names_the_mouth_cues(tmp_path, capsys):
    from scipy.io import wavfile

    t = np.arange(round(DURATION * 22050)) / 22050
    tone = (0.3 * np.sin(2 * np.pi * TONE_HZ * t)).astype(np.float32)
    rec = tmp_path / "take.wav"
    wavfile.write(rec, 22050, np.column_stack([tone, tone]))
    cues = tmp_path / "cues.json"
    rc = main(["animate", "--textgrid", str(_textgrid(tmp_path)), "--audio", str(rec),
               "--no-video", "--rhubarb", str(cues), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    assert json.loads(cues.read_text())["metadata"]["soundFile"] == str(rec.resolve())


# ---------------------------------------------------------------------- refused recordings
@pytest.mark.parametrize("seconds", [DURATION + 0.3, DURATION - 0.2])
def test_recording_of_another_length_exits_2_and_writes_nothing(tmp_path, capsys, seconds):
    rec = _sine_wav(tmp_path / "other.wav", seconds)
    grid = _textgrid(tmp_path)
    before = sorted(os.listdir(tmp_path))
    assert main(["animate", "--textgrid", str(grid), "--audio", str(rec), "--out",
                 str(tmp_path / "hi.mp4"), "--meshes", str(tmp_path / "m"), *FAST]) == 2
    err = capsys.readouterr().err
    assert str(rec) in err and f"lasts {seconds:.3f} s" in err and "animation 0.500 s" in err
    assert "0.100 s at most" in err
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize("content, message", [
    (None, "does not exist"),
    (b"", "is not a PCM or float WAV file"),
    (b"phoneme\tstart\tend\nAA\t0\t0.5\n", "is not a PCM or float WAV file"),
    (b"RIFF\x24\x00\x00\x00WAVEfmt ", "is not a PCM or float WAV file"),  # cut in its header
])
def test_unreadable_recording_exits_2_before_any_work(tmp_path, capsys, monkeypatch, content,
                                                     message):
    rec = tmp_path / "take.wav"
    if content is not None:
        rec.write_bytes(content)
    grid = _textgrid(tmp_path)
    before = sorted(os.listdir(tmp_path))

    def no_work(*args, **kwargs):
        raise AssertionError("the timeline was read before the recording was checked")

    monkeypatch.setattr(jtongue.speech, "read_textgrid", no_work)
    assert main(["animate", "--textgrid", str(grid), "--audio", str(rec), "--out",
                 str(tmp_path / "hi.mp4"), *FAST]) == 2
    err = capsys.readouterr().err
    assert f"audio file {rec}" in err and message in err
    assert sorted(os.listdir(tmp_path)) == before


def test_folder_or_too_many_channels_is_refused(tmp_path):
    from scipy.io import wavfile

    with pytest.raises(InputError, match="is a folder"):
        read_recording(tmp_path)
    wavfile.write(tmp_path / "r.wav", 8000, np.zeros((80, AUDIO_MAX_CHANNELS), np.int16))
    assert read_recording(tmp_path / "r.wav").channels == AUDIO_MAX_CHANNELS
    wavfile.write(tmp_path / "r.wav", 8000, np.zeros((80, AUDIO_MAX_CHANNELS + 1), np.int16))
    with pytest.raises(InputError, match="r.wav has 9 channels"):
        read_recording(tmp_path / "r.wav")


# ---------------------------------------------------------------------- the module
def test_tolerance_is_a_tenth_of_a_second_or_two_percent():
    assert audio_tolerance(0.5) == pytest.approx(0.1)
    assert audio_tolerance(5.0) == pytest.approx(0.1)
    assert audio_tolerance(20.0) == pytest.approx(0.4)
    rec = Recording(path=Path("r.wav"), rate=1000,
                    samples=np.zeros(20_390, np.int16))
    check_recording(rec, 20.0)  # 0.39 s short of 20 s: within 2 %
    with pytest.raises(InputError, match="r.wav lasts 20.390 s"):
        check_recording(rec, 20.0 - 0.02)


@pytest.mark.parametrize("dtype, silence", [(np.uint8, 128), (np.int16, 0), (np.float32, 0.0)])
def test_fitted_pads_with_silence_and_trims_the_tail(tmp_path, dtype, silence):
    from scipy.io import wavfile

    samples = np.column_stack([np.arange(1, 11), np.arange(11, 21)]).astype(dtype)
    rec = Recording(path=tmp_path / "r.wav", rate=100, samples=samples)
    (tmp_path / "long.wav").write_bytes(rec.fitted(0.14))
    rate, long = wavfile.read(tmp_path / "long.wav")
    assert rate == 100 and long.dtype == dtype and long.shape == (14, 2)
    np.testing.assert_array_equal(long[:10], samples)
    assert np.all(long[10:] == silence)
    (tmp_path / "short.wav").write_bytes(rec.fitted(0.06))
    np.testing.assert_array_equal(read_recording(tmp_path / "short.wav").samples, samples[:6])


# ---------------------------------------------------------------------- --mesher
@pytest.mark.parametrize("flag, mesher", [([], "marching-cubes"),
                                          (["--mesher", "shrinkwrap"], "shrinkwrap")])
def test_mesher_reaches_the_animation(tmp_path, capsys, monkeypatch, flag, mesher):
    made = []
    original = jtongue.animation.animate

    def spy(*args, **kwargs):
        made.append(original(*args, **kwargs))
        return made[-1]

    monkeypatch.setattr(jtongue.animation, "animate", spy)
    out = tmp_path / "t.json"
    rc = main(["animate", "--textgrid", str(_textgrid(tmp_path)), "--no-video", "--tracks",
               str(out), *flag, "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    assert len(made) == 1 and made[0].mesher == mesher


def test_unknown_mesher_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["animate", "--textgrid", str(_textgrid(tmp_path)), "--out",
              str(tmp_path / "t.mp4"), "--mesher", "delaunay"])
    assert exc.value.code == 2 and "invalid choice: 'delaunay'" in capsys.readouterr().err
