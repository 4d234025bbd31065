"""cloudrender's sea tile, synthesized again in numpy: the same white noise, spectrum and FFT
as render/src/ocean/ocean.cpp (OceanSurface), so Blender shows the very crests cloudrender and the
POV-Ray export show, not just a sea with the same statistics.

Everything is in cloudbake's y-up metres: sample (i, j) of an N x N tile is the point
(x, z) = (i, j) * L / N, the tile repeats over the plane. The C++ code draws the noise with
SplitMix64 (common/include/cloudbake/rng.h) in a fixed order, filters it with the
Pierson-Moskowitz spectrum spread by cos^2 about the wind, stores the coefficients as
float32 and inverse-transforms them with KissFFT (float, unnormalized). Here the same
coefficients are built bit for bit (the draws are integer arithmetic; the spectrum is the
same double-precision formula) and transformed with numpy's double FFT: the heights and
slopes agree with cloudrender's to float rounding (about 1e-6 of their range; checked by
ocean_cli.blender against the 16-bit height tile of --export-pov).

No bpy here: importable by any Python with numpy.
"""
import math

import numpy as np

GRAVITY = 9.80665
PIERSON_ALPHA = 8.1e-3
PIERSON_BETA = 0.74

_M64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def _mix64(z):
    """SplitMix64's output function on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _next_scalar(state):
    """One Rng::next() on a Python int state: (new state, output)."""
    state = (state + _GOLDEN) & _M64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return state, z ^ (z >> 31)


def mix_seeds(a, b):
    """cloudbake::mixSeeds (rng.h)."""
    a &= _M64
    b &= _M64
    state = ((a * _GOLDEN) & _M64) ^ ((b + 0x632BE59BD9B4E019 + ((a << 6) & _M64) + (a >> 2)) & _M64)
    state, _ = _next_scalar(state)
    _, out = _next_scalar(state)
    return out


def _uniforms(seed, count):
    """The first `count` Rng(seed).uniform(0, 1) values, in [0, 1)."""
    with np.errstate(over="ignore"):
        k = np.arange(1, count + 1, dtype=np.uint64)
        states = np.uint64(seed) + k * np.uint64(_GOLDEN)
        out = _mix64(states)
    return (out >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def patch_size(ocean):
    """oceanPatchSize (ocean.cpp): patch_size, or 30 U^2 / g (at least 1 m)."""
    if float(ocean.get("patch_size", 0) or 0) > 0:
        return float(ocean["patch_size"])
    u = float(ocean["wind_speed"])
    return max(1.0, 30.0 * u * u / GRAVITY)


def coefficients(ocean):
    """The tile's spectral coefficients G (complex128 holding float32 values), N x N, indexed
    [j, i] (z frequency, x frequency), exactly as OceanSurface builds them."""
    n = int(ocean["resolution"])
    u = float(ocean["wind_speed"])
    L = patch_size(ocean)
    dk = 2.0 * math.pi / L
    wxr, wzr = (float(v) for v in ocean["wind_direction"])
    wl = math.hypot(wxr, wzr)
    wx, wz = wxr / wl, wzr / wl

    j, i = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    idx = j * n + i
    partner = ((n - j) % n) * n + (n - i) % n
    drawn = partner >= idx  # row-major order: the pairs the C++ loop draws for
    order = np.cumsum(drawn.ravel()).reshape(n, n) - 1  # the pair's number in drawing order
    seed = mix_seeds(int(ocean["seed"]), 0x6F6365616E)  # "ocean"
    uni = _uniforms(seed, 4 * int(drawn.sum()))
    # gaussian(): u1 = 1 - uniform (in (0, 1]), u2 = uniform; a then b.
    u1a, u2a, u1b, u2b = (uni[q::4] for q in range(4))
    ga = np.sqrt(-2.0 * np.log(1.0 - u1a)) * np.cos(2.0 * math.pi * u2a)
    gb = np.sqrt(-2.0 * np.log(1.0 - u1b)) * np.cos(2.0 * math.pi * u2b)

    freq = np.where(np.arange(n) < n // 2, np.arange(n), np.arange(n) - n).astype(np.float64)
    kx = dk * freq[i]
    kz = dk * freq[j]
    keep = drawn & (partner != idx) & (i != n // 2) & (j != n // 2)
    k = np.hypot(kx, kz)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        omega = np.sqrt(GRAVITY * k)
        w0 = GRAVITY / u
        r = w0 / omega
        pm = PIERSON_ALPHA * GRAVITY * GRAVITY * np.power(omega, -5.0) * np.exp(-PIERSON_BETA * r * r * r * r)
        sk = pm * GRAVITY / (2.0 * omega)
        c = (kx * wx + kz * wz) / k
        psi = sk * (c * c / math.pi) / k
        amp = np.sqrt(psi * dk * dk * 0.5)
    a = np.zeros((n, n))
    b = np.zeros((n, n))
    sel = np.nonzero(keep)
    a[sel] = (ga[order[sel]] * amp[sel]).astype(np.float32)
    b[sel] = (gb[order[sel]] * amp[sel]).astype(np.float32)
    G = np.zeros((n, n), dtype=np.complex128)
    G[sel] = a[sel] + 1j * b[sel]
    pj, pi = (n - sel[0]) % n, (n - sel[1]) % n
    G[pj, pi] = a[sel] - 1j * b[sel]
    return G, kx, kz


def synthesize(ocean):
    """(heights, sx, sz, L): float32 N x N arrays indexed [j, i] at (x, z) = (i, j) * L / N, the
    heights in metres and the slopes dh/dx, dh/dz, as cloudrender's OceanSurface holds them.
    None for a mirror-flat sea (wind_speed 0)."""
    if not float(ocean["wind_speed"]) > 0:
        return None
    n = int(ocean["resolution"])
    G, kx, kz = coefficients(ocean)
    # KissFFT's inverse is unnormalized: sum_k G_k e^{+2 pi i k.x / N}.
    h = np.fft.ifft2(G) * (n * n)
    # Slopes: (i kx - kz) G, rounded to float32 as the C++ code stores it.
    D = ((-kz + 1j * kx) * G).astype(np.complex64).astype(np.complex128)
    s = np.fft.ifft2(D) * (n * n)
    return (h.real.astype(np.float32), s.real.astype(np.float32), s.imag.astype(np.float32), patch_size(ocean))
