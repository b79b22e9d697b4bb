# Blender's own OpenImageDenoise, called through its C API with ctypes: the viewport denoiser
# (docs/viewport.md, Denoising). Blender runs no compositor on a custom engine's viewport image,
# so the viewport calls the library directly, as the compositor's Denoise node does (OIDN's
# generic "RT" filter, HDR colour with albedo and normal).
#
# The library is the one Blender itself loads (libOpenImageDenoise.so.2 beside Blender's other
# libraries, or in the bpy wheel's lib/), found by SONAME first, so the process holds one OIDN,
# as it holds one Embree (docs/embree.md). No PyPI binding is used: pyoidn 2.5.1 is an 88 MB wheel
# that brings a second OIDN (2.5.1; Blender 5.0 ships 2.3.3) into Blender's process under the
# same symbol names (docs/viewport.md, Denoising, for what was tried).
#
# C API used (OpenImageDenoise/oidn.h, OIDN 2.x): oidnNewDevice, oidnCommitDevice,
# oidnGetDeviceError, oidnGetDeviceInt, oidnNewFilter, oidnSetSharedFilterImage,
# oidnSetFilterBool, oidnCommitFilter, oidnExecuteFilter, oidnReleaseFilter, oidnReleaseDevice.
import ctypes
import os
import sys
import threading

import numpy as np

# Below this many pixels in either direction OIDN returns meaningless values (docs/settings.md,
# Denoising): such images are passed through, as the F12 compositor group does.
MIN_DENOISE_SIZE = 8

_DEVICE_TYPE_CPU = 1    # OIDN_DEVICE_TYPE_CPU: the viewport stays off the GPU Blender draws with
_FORMAT_FLOAT3 = 3      # OIDN_FORMAT_FLOAT3
_ERROR_NONE = 0

_lock = threading.Lock()
_lib = None
_load_error = None


def _candidates():
    """Library names and paths to try, Blender's own copy first."""
    if sys.platform.startswith("win"):
        names = ["OpenImageDenoise.dll"]
    elif sys.platform == "darwin":
        names = ["libOpenImageDenoise.2.dylib"]
    else:
        names = ["libOpenImageDenoise.so.2"]
    dirs = []
    try:
        import bpy
        binary = getattr(bpy.app, "binary_path", "") or ""
        if binary:
            base = os.path.dirname(binary)
            # Linux: <root>/lib; Windows: blender.shared beside blender.exe; macOS: the bundle's
            # Resources/lib (not tested here: the extension's wheel is Linux-only).
            dirs += [os.path.join(base, "lib"), os.path.join(base, "blender.shared"), base,
                     os.path.join(base, "..", "Resources", "lib")]
        # bpy lives in <root>/<version>/scripts/modules/bpy, and Blender's libraries in
        # <root>/lib, both in a Blender install and in the PyPI bpy wheel.
        here = os.path.dirname(os.path.abspath(bpy.__file__))
        for _ in range(5):
            here = os.path.dirname(here)
            dirs.append(os.path.join(here, "lib"))
    except Exception:  # noqa: BLE001 - outside Blender: the bare name only
        pass
    # The bare name first: the dynamic loader returns the copy already in the process.
    return names + [os.path.join(d, n) for d in dirs for n in names]


def _declare(lib):
    vp, cp, i, b, sz = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_bool, ctypes.c_size_t
    sig = {
        "oidnNewDevice": ([i], vp),
        "oidnCommitDevice": ([vp], None),
        "oidnReleaseDevice": ([vp], None),
        "oidnGetDeviceError": ([vp, ctypes.POINTER(cp)], i),
        "oidnGetDeviceInt": ([vp, cp], i),
        "oidnNewFilter": ([vp, cp], vp),
        "oidnSetSharedFilterImage": ([vp, cp, vp, i, sz, sz, sz, sz, sz], None),
        "oidnSetFilterBool": ([vp, cp, b], None),
        "oidnCommitFilter": ([vp], None),
        "oidnExecuteFilter": ([vp], None),
        "oidnReleaseFilter": ([vp], None),
    }
    for name, (args, res) in sig.items():
        fn = getattr(lib, name)  # AttributeError: not an OIDN 2 library
        fn.argtypes, fn.restype = args, res


def library():
    """The loaded OIDN library (ctypes.CDLL), or None (see load_error())."""
    global _lib, _load_error
    with _lock:
        if _lib is None and _load_error is None:
            errors = []
            for cand in _candidates():
                try:
                    lib = ctypes.CDLL(cand)
                    _declare(lib)
                except (OSError, AttributeError) as exc:
                    errors.append(f"{cand}: {exc}")
                    continue
                _lib = lib
                break
            else:
                _load_error = "Blender's OpenImageDenoise library was not found (" + \
                    "; ".join(errors[:3]) + ")"
        return _lib


def load_error():
    library()
    return _load_error


def available():
    return library() is not None


class OidnError(RuntimeError):
    pass


class Denoiser:
    """One OIDN CPU device and RT filter (HDR colour + albedo + normal), reused while the image
    size stays the same. Not thread-safe: one thread at a time (the viewport's frame worker)."""

    def __init__(self):
        lib = library()
        if lib is None:
            raise OidnError(_load_error)
        self._lib = lib
        self._device = lib.oidnNewDevice(_DEVICE_TYPE_CPU)
        if not self._device:
            raise OidnError("oidnNewDevice failed")
        lib.oidnCommitDevice(self._device)
        self._check("device")
        self.version = int(lib.oidnGetDeviceInt(self._device, b"version"))  # e.g. 20303
        self._filter = None
        self._size = None
        self._buffers = None

    def _check(self, what):
        msg = ctypes.c_char_p()
        code = self._lib.oidnGetDeviceError(self._device, ctypes.byref(msg))
        if code != _ERROR_NONE:
            text = msg.value.decode("utf-8", "replace") if msg.value else ""
            raise OidnError(f"OIDN {what}: error {code} {text}".strip())

    def _setup(self, width, height):
        lib = self._lib
        if self._filter is not None:
            lib.oidnReleaseFilter(self._filter)
            self._filter = None
        n = width * height
        # Contiguous float32 buffers the filter reads and writes in place (shared images).
        color = np.zeros((n, 4), np.float32)   # RGBA: OIDN reads RGB with a 16-byte stride
        albedo = np.zeros((n, 3), np.float32)
        normal = np.zeros((n, 3), np.float32)
        output = np.zeros((n, 4), np.float32)
        f = lib.oidnNewFilter(self._device, b"RT")
        if not f:
            self._check("filter")
            raise OidnError("oidnNewFilter failed")
        row4, row3 = 16 * width, 12 * width
        lib.oidnSetSharedFilterImage(f, b"color", color.ctypes.data, _FORMAT_FLOAT3, width, height,
                                     0, 16, row4)
        lib.oidnSetSharedFilterImage(f, b"albedo", albedo.ctypes.data, _FORMAT_FLOAT3, width,
                                     height, 0, 12, row3)
        lib.oidnSetSharedFilterImage(f, b"normal", normal.ctypes.data, _FORMAT_FLOAT3, width,
                                     height, 0, 12, row3)
        lib.oidnSetSharedFilterImage(f, b"output", output.ctypes.data, _FORMAT_FLOAT3, width,
                                     height, 0, 16, row4)
        lib.oidnSetFilterBool(f, b"hdr", True)
        lib.oidnCommitFilter(f)
        self._filter = f
        self._check("filter setup")
        self._size = (width, height)
        self._buffers = (color, albedo, normal, output)

    def denoise(self, rgba, albedo, normal, width, height):
        """Denoised copy of rgba (float32, width*height*4, scene-linear premultiplied RGBA, any
        row order); albedo and normal: width*height*3 of the same pixels. Alpha is copied.
        Images smaller than MIN_DENOISE_SIZE pixels come back unchanged. Non-finite input is
        zeroed first, and the output is finite."""
        width, height = int(width), int(height)
        src = np.asarray(rgba, dtype=np.float32).reshape(-1, 4)
        if src.shape[0] != width * height:
            raise ValueError(f"rgba has {src.shape[0]} pixels, expected {width}x{height}")
        if min(width, height) < MIN_DENOISE_SIZE:
            return src.reshape(-1).copy()
        if self._size != (width, height):
            self._setup(width, height)
        color, alb, nrm, out = self._buffers
        np.copyto(color, src)
        alb[:] = np.asarray(albedo, dtype=np.float32).reshape(-1, 3)
        nrm[:] = np.asarray(normal, dtype=np.float32).reshape(-1, 3)
        for buf in (color, alb, nrm):
            np.nan_to_num(buf, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        # OIDN expects non-negative colour and albedo in [0, 1]; normals may be unnormalised.
        np.maximum(color, 0.0, out=color)
        np.clip(alb, 0.0, 1.0, out=alb)
        self._lib.oidnExecuteFilter(self._filter)  # ctypes releases the GIL during the call
        self._check("execute")
        out[:, 3] = color[:, 3]
        res = out.reshape(-1).copy()
        np.nan_to_num(res, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        np.maximum(res, 0.0, out=res)
        return res

    def close(self):
        lib = getattr(self, "_lib", None)
        if lib is None:
            return
        if getattr(self, "_filter", None):
            lib.oidnReleaseFilter(self._filter)
            self._filter = None
        if getattr(self, "_device", None):
            lib.oidnReleaseDevice(self._device)
            self._device = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
