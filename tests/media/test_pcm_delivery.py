"""PCM delivery carries an integer PCM stem bit for bit: depth, channels and layout kept, from any sample."""

from __future__ import annotations

import av
import numpy as np
import pytest

from vdub_studio.media import AudioSource, VideoWriter
from vdub_studio.media.encode import pcm_codec_for, pcm_layout_for

RATE = 48000


def _wav(path, ints: np.ndarray, codec: str, fmt: str, layout: str) -> None:
    with av.open(str(path), "w", format="wav") as c:
        st = c.add_stream(codec, rate=RATE)
        st.layout = layout
        frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(ints).reshape(1, -1), format=fmt, layout=layout)
        frame.sample_rate, frame.pts = RATE, 0
        for p in st.encode(frame):
            c.mux(p)
        for p in st.encode(None):
            c.mux(p)


def _decoded(path) -> tuple[np.ndarray, str, str]:
    with av.open(str(path)) as c:
        st = c.streams.audio[0]
        out = np.concatenate([f.to_ndarray().reshape(-1, st.channels) for f in c.decode(st)])
        # a plain WAV names no layout for mono and stereo ("2 channels"): those are told by their count
        name = st.layout.name if st.channels > 2 else ("mono" if st.channels == 1 else "stereo")
        return out, st.codec_context.name, name


def _write(out, fmt, source, frames=25):
    with VideoWriter(out, fps=25, width=64, height=48, format=fmt, audio=source) as w:
        for _ in range(frames):
            w.write(np.zeros((48, 64, 3), np.uint8))
    return out / "audio.wav" if fmt == "png" else out


def _stem(rng, n, channels, bits):
    top = 2 ** (bits - 1)
    x = np.clip(np.round(rng.standard_normal((n, channels)) * 0.25 * top), -top, top - 1)
    x[:2] = [[top - 1], [-top]]                  # full scale both ways
    return x.astype(np.int16 if bits == 16 else np.int32)


@pytest.mark.parametrize("fmt", ["prores", "png"])
@pytest.mark.parametrize("bits, channels, layout", [(16, 2, "stereo"), (16, 1, "mono"), (24, 6, "5.1")])
def test_pcm_stem_comes_out_bit_for_bit(tmp_path, fmt, bits, channels, layout):
    rng = np.random.default_rng(bits + channels)
    x = _stem(rng, RATE, channels, bits)
    if bits == 24:
        x = x * 256        # 24-bit samples in the top of 32-bit words, as FFmpeg decodes them
    src = tmp_path / "stem.wav"
    _wav(src, x, "pcm_s16le" if bits == 16 else "pcm_s24le", "s16" if bits == 16 else "s32", layout)
    out, codec, out_layout = _decoded(_write(tmp_path / ("o.mov" if fmt == "prores" else "o"), fmt,
                                             AudioSource.from_file(src)))
    assert codec == ("pcm_s16le" if bits == 16 else "pcm_s24le") and out_layout == layout
    assert np.array_equal(out, x[:len(out)]) and len(out) == RATE     # one second: 25 frames


def test_a_stem_streamed_from_a_later_sample_is_the_same_samples(tmp_path):
    x = _stem(np.random.default_rng(1), 2 * RATE, 2, 16)
    src = tmp_path / "stem.wav"
    _wav(src, x, "pcm_s16le", "s16", "stereo")
    out, _, _ = _decoded(_write(tmp_path / "late", "png", AudioSource.from_file(src, skip_s=12345 / RATE)))
    assert np.array_equal(out, x[12345:12345 + RATE])
    out, _, _ = _decoded(_write(tmp_path / "early", "png", AudioSource.from_file(src, skip_s=-100 / RATE)))
    assert not out[:100].any() and np.array_equal(out[100:], x[:RATE - 100])


def test_samples_in_memory_and_aac_keep_their_old_shape(tmp_path):
    samples = AudioSource.from_samples(np.zeros((100, 2), np.float32), RATE)
    assert pcm_codec_for(samples) == ("pcm_s16le", "s16") and pcm_layout_for(samples) == (2, "stereo")
    x = _stem(np.random.default_rng(2), RATE, 6, 24) * 256
    src = tmp_path / "s51.wav"
    _wav(src, x, "pcm_s24le", "s32", "5.1")
    with av.open(str(_write(tmp_path / "o.mp4", "mp4", AudioSource.from_file(src)))) as c:
        assert c.streams.audio[0].layout.name == "stereo"
