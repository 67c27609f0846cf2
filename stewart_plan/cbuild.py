"""Compile CasADi functions to a shared library with a batched, multi-threaded loop.

CasADi's ``map`` called from Python converts numpy arrays to ``DM`` and back, which
costs more than the arithmetic (docs/design.md §8).  Here the CasADi-generated C of a
per-sample function is wrapped in an OpenMP loop over samples that reads and writes
numpy buffers in place (row ``k`` of each (N, n) C-contiguous array is sample ``k``),
compiled once with the system C compiler and cached by a hash of the source.  A
function whose generated body is plain arithmetic, maths calls, comparisons and
selections (the planner's knot model, the inverse kinematics) also gets a twin that runs
4 samples at once in vector lanes (2 without AVX2), with the same bits
(:func:`lane_body`), unless its maths calls take libmvec's vector functions
(``vector_maths``, its own bits).  A function's last ``shared`` inputs (the platform's parameters)
are one row for all samples: the C reads them in place (broadcast to every lane), so
the generated source, and its compiled library, is the same whatever their values.

Used by :mod:`stewart_plan.kinematics` and the planner's knot model
(:mod:`stewart_plan.planner.rows`); the package's own C files go through
:func:`package_library`.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import platform as _platform
import re
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

# -fno-semantic-interposition lets gcc inline CasADi's small global helpers (casadi_sq ...)
# instead of calling them through the PLT; it changes no arithmetic.  -ffp-contract=off:
# no a * b + c is fused into one rounding, so a kernel gives the same bits whatever vector
# instructions it is built for (and on arm64, where gcc fuses by default, as on x86-64).
_CFLAGS = ["-O3", "-fPIC", "-shared", "-fno-math-errno", "-fno-semantic-interposition",
           "-ffp-contract=off"]


def host_vector_flags() -> list[str]:
    """["-mavx2"] on an x86-64 Linux CPU that has AVX2, else [].

    The compiler then emits VEX-encoded code and vectorises loops 4 lanes wide: the
    banded QP solver takes 0.91 of the time (its solves of the worst corpus case,
    replayed).  With fusing off the
    results are bit for bit those of the plain build.  The flag is part of a library's
    cache key, so a cache shared with a CPU without AVX2 holds that CPU's own build."""
    if _platform.machine() not in ("x86_64", "AMD64") or not sys.platform.startswith("linux"):
        return []
    global HOST_FLAGS
    if HOST_FLAGS is None:
        try:
            text = Path("/proc/cpuinfo").read_text(errors="replace")
        except OSError:
            text = ""
        flags = next((line.split(":", 1)[1].split() for line in text.splitlines()
                      if line.startswith("flags") and ":" in line), [])
        HOST_FLAGS = ["-mavx2"] if "avx2" in flags else []
    return list(HOST_FLAGS)


HOST_FLAGS: list[str] | None = None


def cache_dir() -> Path:
    """Where compiled kernels are kept (``$STEWART_PLAN_CACHE`` or ``~/.cache/stewart_plan``)."""
    root = os.environ.get("STEWART_PLAN_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return Path(xdg or Path.home() / ".cache") / "stewart_plan"


def find_compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


# -- lanes: a CasADi function's generated body run on several samples at once

#: pure scalar functions of one and two arguments a generated body may call: in lanes
#: each lane calls the same function
_LANE_F1 = ("sin", "cos", "tan", "asin", "acos", "atan", "sqrt", "exp", "log", "fabs",
            "casadi_sq", "casadi_fabs")
_LANE_F2 = ("atan2", "copysign", "pow", "casadi_fmin", "casadi_fmax")
_A = r"a\d+"
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
#: the statements a generated body may hold to be run in vector lanes: declarations of
#: its temporaries, arithmetic on them, the functions above, comparisons and selections
#: (lane by lane), reads of the inputs and writes of the outputs.  Anything else (work
#: arrays, calls of other functions) keeps the function on the one-sample loop.
_LANE_LINE = re.compile(
    rf"\s*(?:casadi_real(?: {_A},?)+;"
    rf"|{_A}=arg\[\d+\]\? arg\[\d+\]\[\d+\] : 0;"
    rf"|{_A}={_NUM};"
    rf"|{_A}=\((?:-?{_A}|{_NUM})[-+*/]{_A}\);"
    rf"|{_A}=\(-?{_A}[-+*/]{_NUM}\);"
    rf"|{_A}=\(-{_A}\);"
    rf"|{_A}=(?:{'|'.join(_LANE_F1)})\({_A}\);"
    rf"|{_A}=(?:{'|'.join(_LANE_F2)})\({_A},{_A}\);"
    rf"|{_A}=\({_A}(?:<=|<|>=|>|==|!=|&&|\|\|){_A}\);"
    rf"|{_A}=\(!{_A}\);"
    rf"|{_A}=\({_A}\?(?:{_A}|{_NUM}):(?:{_A}|{_NUM})\);"
    rf"|if \(res\[\d+\]!=0\) res\[\d+\]\[\d+\]={_A};"
    rf"|return 0;)\s*$")

_LANE_PRELUDE = """
/* lanes: SP_VW samples per vector, every operation of the one-sample code in its order
   and no multiply-add fused, so each lane's results are that code's bits; calls,
   comparisons and selections lane by lane with the one-sample code's own scalars */
#ifdef __AVX2__
#define SP_VW 4
#else
#define SP_VW 2
#endif
typedef double sp_vd __attribute__((vector_size(8 * SP_VW)));
#define SP_LANES(expr) ({ sp_vd r_; for (int l = 0; l < SP_VW; ++l) r_[l] = (expr); r_; })
/* vector maths: glibc's libmvec computes a whole vector at once (its own bits, within
   4 ulp of the scalar function's); without it, lane by lane */
#if defined(SP_LIBMVEC) && defined(__AVX2__)
sp_vd _ZGVdN4v_sin(sp_vd); sp_vd _ZGVdN4v_cos(sp_vd); sp_vd _ZGVdN4v_asin(sp_vd);
#define SP_VM(f, x) _ZGVdN4v_##f(x)
#else
#define SP_VM(f, x) SP_LANES(f(x[l]))
#endif
"""

#: the functions a body's lanes may take from libmvec (:func:`vector_maths_flags`)
_LANE_VM = ("sin", "cos", "asin")


def vector_maths_flags() -> list[str]:
    """The flags that give the lanes' :data:`_LANE_VM` functions from glibc's vector
    maths library (libmvec, its AVX2 variants), or [] when this host lacks AVX2 or a
    libmvec that has them.  libmvec's sine, cosine and arcsine of 4 lanes took 0.09,
    0.09 and 0.7 of the scalar functions' time (measured here); their results are within
    4 ulp of the scalar ones, not the same bits."""
    global VM_FLAGS
    if VM_FLAGS is None:
        VM_FLAGS = []
        if host_vector_flags() == ["-mavx2"]:
            import ctypes.util
            name = ctypes.util.find_library("mvec")
            try:
                lib = ctypes.CDLL(name) if name else None
            except OSError:
                lib = None
            if lib is not None and all(hasattr(lib, f"_ZGVdN4v_{f}") for f in _LANE_VM):
                VM_FLAGS = ["-DSP_LIBMVEC", "-lmvec"]
    return list(VM_FLAGS)


VM_FLAGS: list[str] | None = None


def lane_body(src: str, name: str, vector_maths: bool = False) -> str | None:
    """The vector-lane twin (``sp_lanes_<name>``) of the generated function ``name``, or
    None when its body holds a statement that :data:`_LANE_LINE` does not allow.  With
    ``vector_maths`` its :data:`_LANE_VM` calls take a whole vector (``SP_VM``)."""
    m = re.search(r"int " + re.escape(name) + r"\(const casadi_real\*\* arg[^{]*\{\s*"
                  r"return (casadi_f\d+)\(arg, res, iw, w, mem\);", src)
    if m is None:
        return None
    b = re.search(r"static int " + m.group(1) + r"\(const casadi_real\*\* arg, casadi_real\*\* "
                  r"res, casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)\n\}\n", src, re.S)
    if b is None:
        return None
    lines = b.group(1).splitlines()
    if not all(_LANE_LINE.match(line) for line in lines):
        return None
    body = "\n".join(lines).replace("casadi_real a", "sp_vd a")
    lane = rf"({_A})"            # a temporary, read in lane l
    num = rf"({_NUM})"
    rules = [(rf"=({'|'.join(_LANE_VM)})\({lane}\);", r"=SP_VM(\1, \2);")] \
        if vector_maths else []
    rules += [
        (r"(arg\[\d+\]\? arg\[\d+\]\[\d+\] : )0;", r"\1SP_LANES(0.);"),
        (rf"=({_NUM});", r"=SP_LANES(\1);"),
        (rf"=({'|'.join(_LANE_F1)})\({lane}\);", r"=SP_LANES(\1(\2[l]));"),
        (rf"=({'|'.join(_LANE_F2)})\({lane},{lane}\);", r"=SP_LANES(\1(\2[l],\3[l]));"),
        (rf"=\({lane}(<=|<|>=|>|==|!=|&&|\|\|){lane}\);", r"=SP_LANES(\1[l]\2\3[l]);"),
        (rf"=\(!{lane}\);", r"=SP_LANES(!\1[l]);"),
        (rf"=\({lane}\?{lane}:{lane}\);", r"=SP_LANES(\1[l]?\2[l]:\3[l]);"),
        (rf"=\({lane}\?{lane}:{num}\);", r"=SP_LANES(\1[l]?\2[l]:\3);"),
        (rf"=\({lane}\?{num}:{lane}\);", r"=SP_LANES(\1[l]?\2:\3[l]);"),
        (rf"=\({lane}\?{num}:{num}\);", r"=SP_LANES(\1[l]?\2:\3);"),
    ]
    for pat, rep in rules:
        body = re.sub(pat, rep, body)
    return f"static int sp_lanes_{name}(const sp_vd** arg, sp_vd** res) {{\n{body}\n}}\n"


def _wrapper_source(name: str, n_in: int, n_out: int, sizes_in, sizes_out, sz_w: int,
                    sz_iw: int, lanes: bool = False, shared: int = 0,
                    padded: bool = False) -> str:
    """``<name>_batch(n, threads, in..., out...)``: the per-sample loop (and the lanes'
    loop) over row-major (n, size) buffers; the last ``shared`` inputs are one row read
    by every sample.  ``padded`` (lanes whose bits are their own, vector maths): every
    sample runs in lanes, a last partial block filled up with copies of the last
    sample, so that a sample's bits do not depend on where it stands in the batch."""
    padded = padded and lanes
    per = n_in - shared                    # inputs with a row per sample
    args = ", ".join([f"const casadi_real* in{i}" for i in range(n_in)]
                     + [f"casadi_real* out{j}" for j in range(n_out)])
    arg_set = "\n".join(f"    arg[{i}] = in{i} + k * {sizes_in[i]};" if i < per else
                        f"    arg[{i}] = in{i};" for i in range(n_in))
    res_set = "\n".join(f"    res[{j}] = out{j} + k * {sizes_out[j]};" for j in range(n_out))
    lane_loop = ""
    if lanes:   # whole blocks of SP_VW samples in lanes; the last few above, one by one
                # and on one thread (padded: in one more block)
        # a shared input in every lane, once for the whole batch (read only)
        splat = "\n".join(
            f"  sp_vd v{i}[{sizes_in[i]}];\n"
            f"  for (int e = 0; e < {sizes_in[i]}; ++e) for (int l = 0; l < SP_VW; ++l) "
            f"v{i}[e][l] = in{i}[e];" for i in range(per, n_in))
        decl = "\n".join([f"    sp_vd v{i}[{sizes_in[i]}];" for i in range(per)]
                         + [f"    sp_vd r{j}[{sizes_out[j]}];" for j in range(n_out)])
        src = "(b * SP_VW + l < n ? b * SP_VW + l : n - 1)" if padded else "(b * SP_VW + l)"
        gather = "\n".join(
            f"    for (int e = 0; e < {sizes_in[i]}; ++e) for (int l = 0; l < SP_VW; ++l) "
            f"v{i}[e][l] = in{i}[{src} * {sizes_in[i]} + e];" for i in range(per))
        kept = " if (b * SP_VW + l < n)" if padded else ""
        scatter = "\n".join(
            f"    for (int e = 0; e < {sizes_out[j]}; ++e) for (int l = 0; l < SP_VW; ++l)"
            f"{kept} out{j}[(b * SP_VW + l) * {sizes_out[j]} + e] = r{j}[e][l];"
            for j in range(n_out))
        blocks = "(n + SP_VW - 1) / SP_VW" if padded else "n / SP_VW"
        lane_loop = f"""  long long nb = {blocks}, b;
{splat}
#ifdef _OPENMP
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads) if (n > 4096)
#endif
  for (b = 0; b < nb; ++b) {{
{decl}
{gather}
    const sp_vd* arg[{max(n_in, 1)}] = {{{", ".join(f"v{i}" for i in range(n_in))}}};
    sp_vd* res[{max(n_out, 1)}] = {{{", ".join(f"r{j}" for j in range(n_out))}}};
    sp_lanes_{name}(arg, res);
{scatter}
  }}
"""
    one_by_one = "" if padded else f"""  long long k;
#ifdef _OPENMP
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads) if ({"0" if lanes else "n > 4096"}) reduction(|:fail)
#endif
  for (k = {"n / SP_VW * SP_VW" if lanes else "0"}; k < n; ++k) {{
    const casadi_real* arg[{max(n_in, 1)}];
    casadi_real* res[{max(n_out, 1)}];
    casadi_real w[{max(sz_w, 1)}];
    casadi_int iw[{max(sz_iw, 1)}];
{arg_set}
{res_set}
    fail |= {name}(arg, res, iw, w, 0);
  }}
"""
    return f"""
#include <stdint.h>
#ifdef _OPENMP
#include <omp.h>
#endif
int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);

int {name}_batch(long long n, int threads, {args}) {{
  int fail = 0;
#ifdef _OPENMP
  if (threads < 1) threads = omp_get_max_threads();
#endif
{one_by_one}{lane_loop}  return fail;
}}
"""


class BatchKernel:
    """A compiled per-sample CasADi function evaluated over (N, n) numpy arrays.

    ``kernel(a0, a1, ...)`` with C-contiguous float64 arrays of shape (N, n_i)
    returns a list of (N, m_j) arrays; the last ``shared`` inputs are one row, (n_i,)
    or (1, n_i), read by every sample.  All inputs and outputs must be dense
    column vectors (use ``reshape`` for matrices; CasADi is column-major).
    """

    def __init__(self, fn: ca.Function, lib: ctypes.CDLL, name: str, lanes: bool = False,
                 shared: int = 0):
        self.fn = fn
        self.name = name
        #: whole blocks of samples run in vector lanes (:func:`lane_body`)
        self.lanes = lanes
        #: the last ``shared`` inputs are one row for all samples
        self.shared = shared
        self.n_in = fn.n_in()
        self.n_out = fn.n_out()
        self.sizes_in = [fn.size1_in(i) * fn.size2_in(i) for i in range(self.n_in)]
        self.sizes_out = [fn.size1_out(j) * fn.size2_out(j) for j in range(self.n_out)]
        self._c = getattr(lib, name + "_batch")
        # plain addresses: building a ctypes pointer per array cost more than a
        # 100-knot kernel call (the causal controller calls four per tick)
        self._c.argtypes = [ctypes.c_longlong, ctypes.c_int] + \
            [ctypes.c_void_p] * (self.n_in + self.n_out)
        self._c.restype = ctypes.c_int
        self._lib = lib
        self.threads = 0  # 0 = all cores

    def __call__(self, *inputs: np.ndarray) -> list[np.ndarray]:
        if len(inputs) != self.n_in:
            raise ValueError(f"{self.name}: expected {self.n_in} inputs, got {len(inputs)}")
        per = self.n_in - self.shared
        n = inputs[0].shape[0] if per else 1
        arrs = []
        for i, (a, m) in enumerate(zip(inputs, self.sizes_in)):
            a = np.ascontiguousarray(a, dtype=np.float64)
            if i >= per:
                if a.shape not in ((m,), (1, m)):
                    raise ValueError(f"{self.name}: shared input {i} of shape {a.shape}, "
                                     f"expected ({m},)")
            elif a.shape != (n, m):
                raise ValueError(f"{self.name}: input of shape {a.shape}, expected ({n}, {m})")
            arrs.append(a)
        outs = [np.empty((n, m)) for m in self.sizes_out]
        if n:
            self._c(n, self.threads, *[a.ctypes.data for a in arrs + outs])
        return outs

    def bind(self, n: int, *shared: np.ndarray) -> "BoundKernel":
        """The kernel on ``n`` samples with its buffers allocated once (the shared
        inputs ``shared`` copied in): a control loop's call without a per-call
        allocation or check (:class:`BoundKernel`)."""
        if len(shared) != self.shared or n < 1:
            raise ValueError(f"{self.name}: bind(n >= 1, {self.shared} shared inputs)")
        per = self.n_in - self.shared
        ins = [np.zeros((n, m)) for m in self.sizes_in[:per]]
        rows = []
        for a, m in zip(shared, self.sizes_in[per:]):
            rows.append(np.array(a, dtype=np.float64).reshape(m))
        outs = [np.empty((n, m)) for m in self.sizes_out]
        return BoundKernel(self._c, n, ins, rows, outs)


class BoundKernel:
    """A :class:`BatchKernel` bound to buffers: write the per-sample inputs into
    ``inputs`` ((n, n_i) arrays, in place), call, read ``outputs`` ((n, m_j) arrays,
    overwritten by the next call: copy what is kept).  A call is the C function's own
    time and a few microseconds."""

    def __init__(self, c_fn, n: int, inputs, shared, outputs):
        self.inputs = inputs
        self.outputs = outputs
        self._keep = (inputs, shared, outputs)      # the addresses below stay valid
        self._c = c_fn
        self._args = (n, 1, *[a.ctypes.data for a in inputs + shared + outputs])

    def __call__(self) -> list[np.ndarray]:
        self._c(*self._args)          # (its status ignored, as BatchKernel's call does)
        return self.outputs


def build_library(src: str, tag: str, openmp: bool = False,
                  extra_flags: list[str] | None = None) -> ctypes.CDLL | None:
    """Compile C source to a shared library, cached by a hash of source and flags.

    Returns None (with a warning) when no compiler works or the cache folder cannot be
    written (the warning says which).  The library is written to a temporary name and
    renamed, so a half-written file is never loaded; a cached library that fails to load
    (truncated, corrupted) is removed and built again, once.
    """
    cc = find_compiler()
    if cc is None:
        return None
    flags = _CFLAGS + host_vector_flags() + (["-fopenmp"] if openmp else []) \
        + list(extra_flags or [])
    key = hashlib.sha1((src + " ".join(flags) + cc + _platform.machine()
                        + sys.platform).encode()).hexdigest()[:16]
    cdir = cache_dir()
    lib_path = cdir / f"{tag}_{key}.so"
    for attempt in range(2):
        if not _intact(lib_path):
            built = compile_library(cc, flags, src, tag, cdir, lib_path, openmp)
            if not built:
                return None
        try:
            return ctypes.CDLL(str(lib_path))
        except OSError as exc:
            # a truncated or foreign file under our name: remove it and build once more
            if attempt == 1:
                warnings.warn(f"stewart_plan: cannot load the compiled kernel {lib_path} "
                              f"({exc}); using slower fallbacks", RuntimeWarning, stacklevel=3)
                return None
            try:
                lib_path.unlink()
            except OSError as exc2:
                warnings.warn(f"stewart_plan: the cached kernel {lib_path} is broken and cannot "
                              f"be removed ({exc2.strerror or exc2}); using slower fallbacks",
                              RuntimeWarning, stacklevel=3)
                return None
    return None  # pragma: no cover


PACKAGE_LIBS: dict[str, ctypes.CDLL | None] = {}


def package_library(filename: str, tag: str, signatures: dict,
                    extra_flags: list[str] | None = None) -> ctypes.CDLL | None:
    """A C file of this package (``stewart_plan/<filename>``), built once per process
    (:func:`build_library`, with ``extra_flags``) with its functions' ctypes
    ``signatures`` ({name: (argtypes, restype)}); None without a C compiler (the
    callers' numpy paths take over)."""
    if filename not in PACKAGE_LIBS:
        src = (Path(__file__).resolve().parent / filename).read_text()
        lib = build_library(src, tag, extra_flags=extra_flags)
        if lib is not None:
            for name, (argtypes, restype) in signatures.items():
                f = getattr(lib, name)
                f.argtypes, f.restype = argtypes, restype
        PACKAGE_LIBS[filename] = lib
    return PACKAGE_LIBS[filename]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _intact(lib_path: Path) -> bool:
    """True when ``lib_path`` exists and matches the digest recorded when it was built.

    Loading a truncated shared library is not an error but a SIGBUS (the loader maps
    pages past the end of the file), so a library is only loaded after this check; one
    without its digest file, or with a different digest, is built again."""
    sums = lib_path.with_name(lib_path.name + ".sha256")
    try:
        return lib_path.is_file() and sums.read_text().strip() == _digest(lib_path)
    except (OSError, UnicodeDecodeError):
        return False


def compile_library(cc, flags, src, tag, cdir: Path, lib_path: Path, openmp: bool) -> bool:
    """Compile ``src`` into ``lib_path`` (via a temporary folder in ``cdir``)."""
    try:
        cdir.mkdir(parents=True, exist_ok=True)
        if not os.access(cdir, os.W_OK | os.X_OK):
            raise PermissionError(13, "Permission denied", str(cdir))
    except OSError as exc:
        warnings.warn(f"stewart_plan: the kernel cache folder {cdir} is not writable "
                      f"({exc.strerror or exc}); set STEWART_PLAN_CACHE to a writable folder. "
                      "Using slower fallbacks", RuntimeWarning, stacklevel=4)
        return False
    try:
        with tempfile.TemporaryDirectory(dir=cdir) as tmp:
            c_path = Path(tmp, f"{tag}.c")
            c_path.write_text(src)
            out = Path(tmp, lib_path.name)
            # libraries after the source: the linker resolves in command-line order
            libs = [f for f in flags if f.startswith("-l")]
            opts = [f for f in flags if not f.startswith("-l")]
            proc = subprocess.run([cc, *opts, str(c_path), "-o", str(out), *libs, "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                if not openmp:
                    warnings.warn(f"stewart_plan: C compiler failed "
                                  f"({proc.stderr.strip()[:200]}); using slower fallbacks",
                                  RuntimeWarning, stacklevel=4)
                return False
            sums = Path(tmp, lib_path.name + ".sha256")
            sums.write_text(_digest(out) + "\n")
            os.replace(out, lib_path)       # the library first, then its digest: a reader
            os.replace(sums, lib_path.with_name(sums.name))  # never trusts a partial file
    except OSError as exc:
        warnings.warn(f"stewart_plan: cannot build compiled code in the kernel cache {cdir} "
                      f"({exc.strerror or exc}); using slower fallbacks", RuntimeWarning,
                      stacklevel=4)
        return False
    return True


#: the libraries of compile_kernels' shared-input builds by its arguments and the build's
#: settings: a second platform with the same kernels (the geometry a parameter) generates
#: no source again
KERNEL_LIBS: dict[tuple, tuple] = {}


def compile_kernels(functions: list[ca.Function], tag: str, openmp: bool = True,
                    shared: int = 0, extra_flags: tuple[str, ...] = (),
                    vector_maths: tuple[str, ...] = ()) -> dict[str, BatchKernel] | None:
    """Generate, compile (cached) and load batched kernels; None if no compiler works.

    The last ``shared`` inputs of every function are one row for all samples
    (:class:`BatchKernel`).  Each call returns new :class:`BatchKernel` objects (their
    ``threads`` are the caller's own); with shared inputs, the same functions again (the
    same objects: every platform's) load the library built for them without generating
    its source again.  ``extra_flags`` follow the compiler's default flags (``("-O1",)``
    for a kernel whose source is too large to optimise fully in reasonable time).
    ``vector_maths``: the names of the functions whose lanes take their sines, cosines
    and arcsines from libmvec where this host has it (:func:`vector_maths_flags`), every
    sample in lanes (``padded`` in :func:`_wrapper_source`): a kernel for throughput,
    whose bits are its own and the same for a sample wherever it stands in a batch."""
    if isinstance(vector_maths, str):
        raise TypeError("vector_maths: a tuple of function names")
    vm_flags = vector_maths_flags() if vector_maths else []
    memo = (tuple(id(f) for f in functions), tag, openmp, shared, tuple(extra_flags),
            find_compiler(), tuple(vector_maths), tuple(vm_flags),
            tuple(host_vector_flags()), str(cache_dir()))
    got = KERNEL_LIBS.get(memo)
    if got is not None and all(a is b for a, b in zip(got[0], functions)):
        lib, lanes = got[1], got[2]
        return {f.name(): BatchKernel(f, lib, f.name(), lanes[f.name()], shared)
                for f in functions}
    for f in functions:  # the batch loop reads and writes dense buffers
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense():
                raise ValueError(f"{f.name()}: input {i} must be dense")
        for j in range(f.n_out()):
            if not f.sparsity_out(j).is_dense():
                raise ValueError(f"{f.name()}: output {j} must be dense (use casadi.densify)")
    cc = find_compiler()
    if cc is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{tag}.c", {"with_header": False, "casadi_real": "double",
                                           "casadi_int": "long long"})
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        src = Path(tmp, f"{tag}.c").read_text()
    lanes = {f.name(): lane_body(src, f.name(), f.name() in vector_maths) for f in functions}
    if any(lanes.values()):
        src += _LANE_PRELUDE + "".join(b for b in lanes.values() if b)
    for f in functions:
        src += _wrapper_source(f.name(), f.n_in(), f.n_out(),
                               [f.size1_in(i) * f.size2_in(i) for i in range(f.n_in())],
                               [f.size1_out(j) * f.size2_out(j) for j in range(f.n_out())],
                               f.sz_w(), f.sz_iw(), lanes=lanes[f.name()] is not None,
                               shared=shared,
                               padded=lanes[f.name()] is not None and f.name() in vector_maths)
    if not any(lanes[name] for name in vector_maths if name in lanes):
        vm_flags = []
    # libmvec on one try (a compiler that cannot link it, e.g. $CC for another libc,
    # builds the same source without: its lanes then call the scalar functions)
    lib = build_library(src, tag, True, list(extra_flags) + vm_flags) \
        if vm_flags and openmp else None
    if lib is None:
        lib = build_library(src, tag, openmp, list(extra_flags))
    if lib is None and openmp:
        lib = build_library(src, tag, False, list(extra_flags))
    if lib is None:
        return None
    has_lanes = {k: v is not None for k, v in lanes.items()}
    if shared:              # the functions are kept with it: their ids stay theirs
        KERNEL_LIBS[memo] = (tuple(functions), lib, has_lanes)
    return {f.name(): BatchKernel(f, lib, f.name(), has_lanes[f.name()], shared)
            for f in functions}
