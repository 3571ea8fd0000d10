"""`accessibot import KIND SRC OUT`: real RGB-D recordings -> "accessibot-rgbd/1" sessions.

Kinds:
- xtion: a folder of imagesNNNNNNNN.jpg + imagesNNNNNNNN.mat (`depth_array`, uint16 mm) with
  cameraparametersAsus.mat (Kdepth, Krgb, R, T: depth -> colour; T in metres, or mm when its
  length exceeds 1) beside or above it. Depth is registered to colour (registration.py); the
  first frame (the empty room) also becomes background/.
- pcl: an organised PCD file (x y z rgba, metres, NaN = no reading; ascii, binary or
  binary_compressed) -> one frame; intrinsics are fitted to the points; *_depth.tiff files
  beside it (uint16 mm, empty room) become background/.
Neither carries gravity: the vertical must be estimated
(services.geometry.vertical.estimate_gravity).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from services.geometry.units import depth_to_mm

from .registration import register_depth
from .session_format import SessionWriter

IMPORT_KINDS: tuple[str, ...] = ("xtion", "pcl")


class ImportError_(ValueError):
    """A source recording cannot be read (one-line message naming the file)."""


# --- LZF and PCD ---------------------------------------------------------------------------


def lzf_decompress(data: bytes, out_size: int) -> bytes:
    """Decompress a raw LZF block (liblzf format, as PCL's binary_compressed uses)."""
    out = bytearray()
    ip, n = 0, len(data)
    while ip < n:
        ctrl = data[ip]
        ip += 1
        if ctrl < 32:  # literal run of ctrl + 1 bytes
            out += data[ip : ip + ctrl + 1]
            ip += ctrl + 1
        else:  # back reference
            length = ctrl >> 5
            if length == 7:
                length += data[ip]
                ip += 1
            ref = len(out) - ((ctrl & 0x1F) << 8) - data[ip] - 1
            ip += 1
            length += 2
            if ref < 0:
                raise ValueError("data: LZF back reference before the start")
            dist = len(out) - ref
            if length <= dist:
                out += out[ref : ref + length]
            else:  # overlapping copy repeats the last `dist` bytes
                pat = out[ref:]
                out += (pat * (length // dist + 1))[:length]
    if len(out) != out_size:
        raise ValueError(f"data: LZF gave {len(out)} bytes, header says {out_size}")
    return bytes(out)


_PCD_TYPES = {
    ("F", 4): "<f4",
    ("F", 8): "<f8",
    ("U", 1): "u1",
    ("U", 2): "<u2",
    ("U", 4): "<u4",
    ("I", 1): "i1",
    ("I", 2): "<i2",
    ("I", 4): "<i4",
}


def read_pcd(path: str | Path) -> tuple[dict, dict[str, np.ndarray]]:
    """(header dict, field -> (N,) or (N, count) array) of a PCD v0.7 file."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ImportError_(f"{path}: cannot read ({exc.strerror})") from None
    hdr: dict = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise ImportError_(f"{path}: PCD header has no DATA line")
        line = raw[pos:end].decode("ascii", "replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        hdr[key.upper()] = vals
        if key.upper() == "DATA":
            break
    try:
        names = hdr["FIELDS"]
        sizes = [int(s) for s in hdr["SIZE"]]
        types = hdr["TYPE"]
        counts = [int(c) for c in hdr.get("COUNT", ["1"] * len(names))]
        n = (
            int(hdr["POINTS"][0])
            if "POINTS" in hdr
            else int(hdr["WIDTH"][0]) * int(hdr["HEIGHT"][0])
        )
        dts = [np.dtype(_PCD_TYPES[(t, s)]) for t, s in zip(types, sizes, strict=False)]
    except (KeyError, ValueError, IndexError) as exc:
        raise ImportError_(f"{path}: bad PCD header ({exc})") from None
    mode = hdr["DATA"][0]
    fields: dict[str, np.ndarray] = {}
    if mode == "binary_compressed":
        csize, usize = np.frombuffer(raw[pos : pos + 8], "<u4")
        try:
            buf = lzf_decompress(raw[pos + 8 : pos + 8 + int(csize)], int(usize))
        except (ValueError, IndexError) as exc:
            raise ImportError_(f"{path}: corrupt compressed data ({exc})") from None
        off = 0  # columns: all values of a field, then the next field
        for name, dt, c in zip(names, dts, counts, strict=False):
            nb = dt.itemsize * c * n
            fields[name] = (
                np.frombuffer(buf[off : off + nb], dt).reshape(n, c).squeeze(1)
                if c == 1
                else np.frombuffer(buf[off : off + nb], dt).reshape(n, c)
            )
            off += nb
    elif mode == "binary":
        rec = np.dtype(
            [
                (nm, dt, (c,)) if c > 1 else (nm, dt)
                for nm, dt, c in zip(names, dts, counts, strict=False)
            ]
        )
        arr = np.frombuffer(raw[pos : pos + rec.itemsize * n], rec)
        fields = {nm: arr[nm] for nm in names}
    elif mode == "ascii":
        cols = np.loadtxt(raw[pos:].decode().splitlines(), ndmin=2)
        k = 0
        for nm, dt, c in zip(names, dts, counts, strict=False):
            fields[nm] = cols[:, k : k + c].astype(dt).squeeze()
            k += c
    else:
        raise ImportError_(f"{path}: unsupported PCD DATA {mode!r}")
    return hdr, fields


def fit_intrinsics(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> dict:
    """fx, fy, cx, cy fitted to an organised (H, W) cloud (metres, NaN = missing)."""
    h, w = z.shape
    v, u = np.mgrid[0:h, 0:w]
    ok = np.isfinite(z) & (z > 0)
    if ok.sum() < 100:
        raise ValueError("cloud: too few valid points to fit intrinsics")
    fx, cx = np.polyfit((x[ok] / z[ok]), u[ok], 1)
    fy, cy = np.polyfit((y[ok] / z[ok]), v[ok], 1)
    return {"fx": float(fx), "fy": float(fy), "cx": float(cx), "cy": float(cy)}


# --- importers ---------------------------------------------------------------------------


def _meta(width: int, height: int, intr: dict, fps: float, source: str) -> dict:
    return {
        "format": "accessibot-rgbd/1",
        "fps": fps,
        "width": width,
        "height": height,
        **{k: round(intr[k], 6) for k in ("fx", "fy", "cx", "cy")},
        "depth_scale": 0.001,
        "source": source,
    }


def _xtion_params(src: Path) -> dict:
    import scipy.io

    for cand in (src / "cameraparametersAsus.mat", src.parent / "cameraparametersAsus.mat"):
        if cand.exists():
            try:
                cp = scipy.io.loadmat(str(cand))["cam_params"][0, 0]
                return {k: np.asarray(cp[k], float) for k in ("Kdepth", "Krgb", "R", "T")}
            except (KeyError, ValueError, IndexError) as exc:
                raise ImportError_(f"{cand}: no cam_params Kdepth/Krgb/R/T ({exc})") from None
    raise ImportError_(f"{src}: cameraparametersAsus.mat not found here or one folder up")


def import_xtion(
    src: str | Path,
    out: str | Path,
    *,
    fps: float = 10.0,
    overwrite: bool = False,
    register: bool = True,
    max_frames: int | None = None,
) -> Path:
    """Import the Xtion jpg + .mat sequence in `src` (see module docstring), at most
    `max_frames` frames."""
    import scipy.io

    src, out = Path(src), Path(out)
    imgs = sorted(src.glob("images*.jpg"))[:max_frames]
    if not imgs:
        raise ImportError_(f"{src}: no images*.jpg frames")
    cp = _xtion_params(src)
    first = cv2.imread(str(imgs[0]))
    if first is None:
        raise ImportError_(f"{imgs[0]}: cannot be decoded")
    h, w = first.shape[:2]
    k = cp["Krgb"]
    meta = _meta(
        w, h, {"fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2]}, fps, f"xtion {src.name}"
    )
    with SessionWriter(out, meta, overwrite=overwrite) as wr:
        for i, jpg in enumerate(imgs):
            mat = jpg.with_suffix(".mat")
            colour = cv2.imread(str(jpg))
            if colour is None:
                raise ImportError_(f"{jpg} (frame {i}): cannot be decoded")
            try:
                depth = np.asarray(scipy.io.loadmat(str(mat))["depth_array"])
            except (OSError, KeyError, ValueError) as exc:
                raise ImportError_(f"{mat} (frame {i}): no depth_array ({exc})") from None
            depth = depth.astype(np.uint16)
            if register:
                depth = register_depth(depth, cp["Kdepth"], cp["Krgb"], cp["R"], cp["T"], (h, w))
            if i == 0:
                wr.write_background(depth)
            wr.write_frame(colour, depth, timestamp_s=i / fps, index=i)
    return out


def import_pcl(src: str | Path, out: str | Path, *, overwrite: bool = False) -> Path:
    """Import an organised PCD cloud (+ *_depth.tiff backgrounds beside it)."""
    src, out = Path(src), Path(out)
    hdr, f = read_pcd(src)
    w, h = int(hdr["WIDTH"][0]), int(hdr["HEIGHT"][0])
    if h <= 1 or not {"x", "y", "z"} <= set(f):
        raise ImportError_(f"{src}: not an organised x y z cloud")
    x, y, z = (f[c].astype(np.float64).reshape(h, w) for c in "xyz")
    try:
        intr = fit_intrinsics(x, y, z)
    except ValueError as exc:
        raise ImportError_(f"{src}: {exc}") from None
    depth = depth_to_mm(z, 1.0)  # the cloud's z in metres; NaN = no return
    rgb = f.get("rgba", f.get("rgb"))
    if rgb is None:
        colour = np.zeros((h, w, 3), np.uint8)
    else:
        v = rgb.view(np.uint32).reshape(h, w)
        colour = np.stack([v & 255, (v >> 8) & 255, (v >> 16) & 255], axis=-1).astype(np.uint8)
    with SessionWriter(out, _meta(w, h, intr, 30.0, f"pcl {src.name}"), overwrite=overwrite) as wr:
        for t in sorted(src.parent.glob("*_depth.tif*")):
            d = cv2.imread(str(t), cv2.IMREAD_UNCHANGED)
            if d is None or d.dtype != np.uint16 or d.shape != (h, w):
                raise ImportError_(f"{t}: expected {w}x{h} uint16 depth")
            wr.write_background(d)
        wr.write_frame(colour, depth, timestamp_s=0.0, index=0)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="accessibot import", description=__doc__.splitlines()[0])
    p.add_argument("kind", help=f"one of {', '.join(IMPORT_KINDS)}")
    p.add_argument("src", type=Path, help="source folder (xtion) or .pcd file (pcl)")
    p.add_argument("out", type=Path, help="session folder to write")
    p.add_argument(
        "--fps", type=float, default=10.0, help="frame rate to record (xtion; default 10)"
    )
    p.add_argument("--overwrite", action="store_true")
    p.add_argument("--no-register", action="store_true", help="keep xtion depth unregistered")
    p.add_argument("--max-frames", type=int, default=None, help="import at most this many frames")
    try:
        a = p.parse_args(argv)
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        if a.kind not in IMPORT_KINDS:
            raise ValueError(f"KIND must be one of {', '.join(IMPORT_KINDS)}, got {a.kind!r}")
        if a.fps <= 0:
            raise ValueError("--fps must be positive")
        if a.kind == "xtion":
            import_xtion(
                a.src,
                a.out,
                fps=a.fps,
                overwrite=a.overwrite,
                register=not a.no_register,
                max_frames=a.max_frames,
            )
        else:
            import_pcl(a.src, a.out, overwrite=a.overwrite)
    except (ValueError, OSError) as exc:
        print(f"accessibot import: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
