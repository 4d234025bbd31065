"""A small PNG decoder (standard library only: zlib, struct) for the crosscheck.

The machine has neither PIL nor imageio nor OIIO's Python bindings, and the checks
only need alpha masks of small images. Supports what cloudrender (OIIO), Blender and
POV-Ray write: 8- or 16-bit grey, grey+alpha, RGB, RGBA, non-interlaced.
"""
import struct
import zlib

_CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}  # colour type -> channels


class PNGError(ValueError):
    pass


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def read_png(path):
    """-> (width, height, channels, rows) with rows[y][x*channels + c] in [0, 1]."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise PNGError("%s: not a PNG file" % path)
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise PNGError("%s: no IHDR chunk" % path)
    width, height, depth, ctype, _comp, _filt, interlace = header
    if ctype not in _CHANNELS or depth not in (8, 16) or interlace != 0:
        raise PNGError("%s: unsupported PNG (colour type %d, depth %d, interlace %d)"
                       % (path, ctype, depth, interlace))
    channels = _CHANNELS[ctype]
    bpp = channels * depth // 8  # bytes per pixel
    stride = width * bpp
    raw = zlib.decompress(b"".join(idat))
    if len(raw) != height * (stride + 1):
        raise PNGError("%s: image data has %d bytes, expected %d"
                       % (path, len(raw), height * (stride + 1)))
    rows, prev = [], bytearray(stride)
    scale = 1.0 / (255.0 if depth == 8 else 65535.0)
    for y in range(height):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        # Undo the PNG filter of this scanline (PNG spec section 9.2).
        if ftype == 1:
            for i in range(bpp, stride):
                line[i] = (line[i] + line[i - bpp]) & 255
        elif ftype == 2:
            for i in range(stride):
                line[i] = (line[i] + prev[i]) & 255
        elif ftype == 3:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif ftype == 4:
            for i in range(stride):
                left = line[i - bpp] if i >= bpp else 0
                upleft = prev[i - bpp] if i >= bpp else 0
                line[i] = (line[i] + _paeth(left, prev[i], upleft)) & 255
        elif ftype != 0:
            raise PNGError("%s: bad filter type %d in row %d" % (path, ftype, y))
        if depth == 8:
            rows.append([v * scale for v in line])
        else:
            rows.append([v * scale for v in struct.unpack(">%dH" % (stride // 2), bytes(line))])
        prev = line
    return width, height, channels, rows

