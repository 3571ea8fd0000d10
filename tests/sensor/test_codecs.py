import numpy as np
import pytest

from services.sensor.codecs import (
    COLOR_CODECS,
    DEFAULT_DEPTH_CODEC,
    DEPTH_CODECS,
    decode_color,
    decode_depth,
    encode_color,
    encode_depth,
    rvl_decode,
    rvl_encode,
)
from services.sensor.world import SyntheticWorld


def _cases():
    rng = np.random.default_rng(1)
    sparse = rng.integers(1, 4000, (30, 40)).astype(np.uint16)
    sparse[rng.random((30, 40)) < 0.4] = 0
    edge = np.zeros((4, 5), np.uint16)
    edge[-1, -1] = 7
    start = np.zeros((4, 5), np.uint16)
    start[0, 0] = 65535
    return {
        "random": rng.integers(0, 65536, (24, 32)).astype(np.uint16),
        "sparse": sparse,
        "zeros": np.zeros((6, 9), np.uint16),
        "full": np.full((3, 7), 65535, np.uint16),
        "end_nonzero": edge,
        "start_nonzero": start,
    }


@pytest.fixture(scope="module")
def synthetic_depth():
    return SyntheticWorld(seed=5, fps=10, seconds=1).render(3).depth_mm


@pytest.mark.parametrize("codec", DEPTH_CODECS)
def test_depth_codecs_are_lossless(codec, synthetic_depth):
    for name, d in {**_cases(), "synthetic": synthetic_depth}.items():
        out = decode_depth(encode_depth(d, codec), codec, d.shape)
        assert out.dtype == np.uint16 and np.array_equal(out, d), name


def test_rvl_round_trip_and_compresses(synthetic_depth):
    for d in _cases().values():
        assert np.array_equal(rvl_decode(rvl_encode(d), d.shape), d)
    assert len(rvl_encode(synthetic_depth)) < synthetic_depth.nbytes / 2


def test_rvl_matches_reference_nibbles():
    # [0, 0, 5, 6]: zeros=2, nonzeros=2, deltas 5 -> zigzag 10, 1 -> 2
    # VLE: 2 -> 0x2; 2 -> 0x2; 10 -> 0xA (2 | more), 0x1; 2 -> 0x2; padded to 8 nibbles
    data = rvl_encode(np.array([[0, 0, 5, 6]], np.uint16))
    assert data == (0x22A12000).to_bytes(4, "little")


def test_default_and_errors(synthetic_depth):
    assert DEFAULT_DEPTH_CODEC in DEPTH_CODECS and COLOR_CODECS == ("jpeg", "png")
    with pytest.raises(ValueError, match="codec"):
        encode_depth(synthetic_depth, "lz77")
    with pytest.raises(ValueError, match="depth"):
        encode_depth(synthetic_depth.astype(np.int32), "zstd")
    with pytest.raises(ValueError):
        decode_depth(b"garbage", "zstd", synthetic_depth.shape)


def test_colour_codecs():
    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    assert np.array_equal(decode_color(encode_color(img, "png")), img)
    smooth = np.repeat(np.linspace(0, 255, 32, dtype=np.uint8)[None, :, None], 24, 0).repeat(3, 2)
    back = decode_color(encode_color(np.ascontiguousarray(smooth), "jpeg", quality=95))
    assert np.abs(back.astype(int) - smooth).mean() < 3
    with pytest.raises(ValueError):
        decode_color(b"nope")


def test_codecs_are_thread_safe():
    """Frame loop and background replies compress at once in the sensor service."""
    import threading

    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 4000, (120, 160), dtype=np.uint16) for _ in range(4)]
    errors: list[BaseException] = []

    def work(depth):
        try:
            for _ in range(50):
                for codec in ("zstd", "zstd_delta", "rvl_zstd"):
                    data = encode_depth(depth, codec)
                    assert np.array_equal(decode_depth(data, codec, depth.shape), depth)
        except BaseException as exc:  # surfaced below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(f,)) for f in frames]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors


def test_image_size_reads_png_and_jpeg_headers():
    from services.sensor.codecs import image_size

    img = np.zeros((37, 53, 3), np.uint8)
    for codec in COLOR_CODECS:
        assert image_size(encode_color(img, codec)) == (53, 37)
    for bad in (b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff", b"GIF89a" + bytes(30), bytes(100)):
        with pytest.raises(ValueError):
            image_size(bad)


def test_a_png_bomb_is_refused_from_its_header():
    from tests.fuzz.hostile import png_bomb

    bomb = png_bomb(10_000, 10_000)
    assert len(bomb) < 200_000  # for 300 MB of decoded colour
    with pytest.raises(ValueError, match="exceeds the cap"):
        decode_color(bomb)
    small = png_bomb(40, 30)
    assert decode_color(small).shape == (30, 40, 3)  # a real PNG, decodable when small
    with pytest.raises(ValueError, match="exceeds the cap"):
        decode_color(small, max_pixels=40 * 30 - 1)


def test_depth_decode_is_capped_before_allocating(synthetic_depth):
    from services.sensor.codecs import decode_depth as dd

    h, w = synthetic_depth.shape
    for codec in DEPTH_CODECS:
        data = encode_depth(synthetic_depth, codec)
        with pytest.raises(ValueError, match="cap"):
            dd(data, codec, (h, w), max_pixels=h * w - 1)
    # a tiny zstd stream that claims an 8192 x 8192 frame
    import zstandard

    zeros = zstandard.ZstdCompressor().compress(bytes(2 * 4096 * 4096))
    with pytest.raises(ValueError, match="cap"):
        dd(zeros, "zstd", (8192, 8192))
    # a 16-bit PNG whose header disagrees with the announced shape
    with pytest.raises(ValueError):
        dd(encode_depth(synthetic_depth, "png16"), "png16", (h + 1, w))
