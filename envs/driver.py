"""One call per control period: the kernel and the step's bookkeeping for N plants.

:class:`PeriodDriver` holds the buffers of N plants of one configuration (N = 1 for the
single environment) and advances all of them one control period with one call. With a
C compiler the call is a hand-written C loop (:data:`DRIVER_C`), compiled into the same
library as the kernel of :mod:`envs.kernel`, that for every row

1. sets the period's speed and demanded force from the episode's tables (braking),
2. points the kernel's noise input at the row's next sensor-noise sample (the blocks
   the environments draw from their seeded generators) and advances the position,
3. evaluates the kernel,

then, only if every action was finite (else nothing is changed but the noise
positions), copies the new states, counts the period and writes everything ``step()``
returns: the observation as float32 (zeros once integrity is lost), the reward with the
termination penalty ``-(remaining periods)`` (the reward terms zeroed when the state is
no longer finite), ``terminated`` (lost integrity, or the end of a stop),
``truncated`` (time limit), ``saturated`` and the info values. The Python ``step`` then
only copies these buffers out, so its cost is a few µs beyond the compiled kernel.

Without a compiler (or with the compiled paths switched off) :meth:`PeriodDriver.drive`
runs the same steps in numpy around the casadi kernel: the same numbers to round-off.

The record ``REC`` (one column per plant) holds, by row, :data:`REC_HEAD` then the
commands and the applied (clipped) commands of every channel.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from envs.kernel import INFO_HEAD, KernelLayout

__all__ = ["DRIVER_C", "NOISE_BLOCK", "REC_HEAD", "PeriodDriver", "driver_source"]

NOISE_BLOCK = 256
"""Sensor-noise samples drawn from an env's generator at a time (per signal), kept
across episodes; the batched env draws the same blocks per plant."""

REC_HEAD = ("reward", "r_term", "intact", "saturated", "terminated", "truncated", "F_B",
            "F_B_mean", "r_vib", "r_def", "r_cmd", "r_u", "t", "F_B_ref")
"""Rows at the head of the record (then ``cmd`` and ``cmd_applied``, n_a rows each)."""

R_ = {name: i for i, name in enumerate(REC_HEAD)}
_I_AOK = INFO_HEAD.index("a_ok")
_I_INTACT = INFO_HEAD.index("intact")
_C_INFO = {"fb": "F_B", "fbm": "F_B_mean", "rv": "r_vib", "rd": "r_def",
           "rc": "r_cmd", "ru": "r_u"}
"""Info entries the C driver reads, by their placeholder in :data:`DRIVER_C`."""

# Return codes of the drive call (>= 0: rows that ended their episode).
KERNEL_FAILED, NEED_NOISE, BAD_ACTION = -1, -2, -3

# The buffer order of the C driver's pointer array.
_BUFFERS = ("X", "A", "P", "Z", "K", "NB", "ZERO", "POS", "Xn", "Zn", "OBS", "R", "INFO",
            "OBS32", "REC", "FLAGS", "KSTEP", "NSTEPS", "VT", "FR", "IW", "W")

DRIVER_C = """
#define DRV_BIG 1.7976931348623157e308
CASADI_SYMBOL_EXPORT int {name}_drive(int n, void** b, const long long* cfg,
                                      const double* prm) {{
  double* X = (double*) b[0];
  const double* A = (const double*) b[1];
  double* P = (double*) b[2];
  double* Z = (double*) b[3];
  double* K = (double*) b[4];
  const double* NB = (const double*) b[5];
  const double* ZERO = (const double*) b[6];
  long long* POS = (long long*) b[7];
  const double* Xn = (const double*) b[8];
  const double* Zn = (const double*) b[9];
  const double* OBS = (const double*) b[10];
  const double* R = (const double*) b[11];
  const double* INFO = (const double*) b[12];
  float* OBS32 = (float*) b[13];
  double* REC = (double*) b[14];
  unsigned char* FLAGS = (unsigned char*) b[15];
  long long* KSTEP = (long long*) b[16];
  const long long* NSTEPS = (const long long*) b[17];
  const double* VT = (const double*) b[18];
  const double* FR = (const double*) b[19];
  casadi_int* iw = (casadi_int*) b[20];
  casadi_real* w = (casadi_real*) b[21];
  const long long noise = cfg[0], braking = cfg[1], tables = cfg[2], block = cfg[3];
  const long long ntab = cfg[4], vi = cfg[5];
  const double dt = prm[0];
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  int i, j, bad = 0, done = 0;
  for (j = 0; j < {sz_arg}; ++j) arg[j] = 0;
  for (j = 0; j < {sz_res}; ++j) res[j] = 0;
  if (noise) for (i = 0; i < n; ++i) if (POS[i] >= block) return -2;
  for (i = 0; i < n; ++i) {{
    if (tables) {{
      long long kc = KSTEP[i] < NSTEPS[i] - 1 ? KSTEP[i] : NSTEPS[i] - 1;
      P[(long long) i * {np} + vi] = VT[(long long) i * ntab + kc];
      K[(long long) i * {nk}] = FR[(long long) i * ntab + kc];
    }}
    arg[0] = X + (long long) i * {nx};
    arg[1] = A + (long long) i * {na};
    arg[2] = P + (long long) i * {np};
    arg[3] = Z + (long long) i * {nz};
    arg[4] = K + (long long) i * {nk};
    if (noise) {{
      arg[5] = NB + ((long long) i * block + POS[i]) * {nm};
      POS[i] += 1;
    }} else {{
      arg[5] = ZERO;
    }}
    res[0] = (casadi_real*) Xn + (long long) i * {nx};
    res[1] = (casadi_real*) Zn + (long long) i * {nz};
    res[2] = (casadi_real*) OBS + (long long) i * {nm};
    res[3] = (casadi_real*) R + i;
    res[4] = (casadi_real*) INFO + (long long) i * {ni};
    if ({name}(arg, res, iw, w, 0)) return -1;
    if (INFO[(long long) i * {ni} + {i_aok}] < 0.5) bad = 1;
  }}
  if (bad) return -3;
  for (i = 0; i < n; ++i) {{
    double* x = X + (long long) i * {nx};
    double* z = Z + (long long) i * {nz};
    const double* xn = Xn + (long long) i * {nx};
    const double* zn = Zn + (long long) i * {nz};
    const double* inf = INFO + (long long) i * {ni};
    const double* obs = OBS + (long long) i * {nm};
    float* o32 = OBS32 + (long long) i * {nm};
    long long k, ns = NSTEPS[i];
    double rv = inf[{i_rv}], rd = inf[{i_rd}], rc = inf[{i_rc}], ru = inf[{i_ru}], rt = 0.0, rew;
    int intact = inf[{i_intact}] > 0.5, term, trunc, sat = 0;
    for (j = 0; j < {nx}; ++j) x[j] = xn[j];
    for (j = 0; j < {nz}; ++j) z[j] = zn[j];
    k = ++KSTEP[i];
    if (intact) {{
      rew = R[i];
      term = braking && k >= ns;
      for (j = 0; j < {nm}; ++j) o32[j] = (float) obs[j];
    }} else {{
      double s = 0.0;
      for (j = 0; j < {nx}; ++j) s += x[j];
      rt = -(double) (ns - k + 1);
      if (!(fabs(inf[{i_fb}]) <= DRV_BIG && fabs(s) <= DRV_BIG)) rv = rd = rc = 0.0;
      rew = rt + rv + rd + rc + ru;
      term = 1;
      for (j = 0; j < {nm}; ++j) o32[j] = 0.0f;
    }}
    trunc = !term && k >= ns;
    for (j = 0; j < {na}; ++j) if (inf[{i_cmd} + {na} + j] != inf[{i_cmd} + j]) sat = 1;
    REC[0 * n + i] = rew;
    REC[1 * n + i] = rt;
    REC[2 * n + i] = intact;
    REC[3 * n + i] = sat;
    REC[4 * n + i] = term;
    REC[5 * n + i] = trunc;
    REC[6 * n + i] = inf[{i_fb}];
    REC[7 * n + i] = inf[{i_fbm}];
    REC[8 * n + i] = rv;
    REC[9 * n + i] = rd;
    REC[10 * n + i] = rc;
    REC[11 * n + i] = ru;
    REC[12 * n + i] = (double) k * dt;
    REC[13 * n + i] = K[(long long) i * {nk}];
    for (j = 0; j < 2 * {na}; ++j) REC[(long long) ({n_head} + j) * n + i] = inf[{i_cmd} + j];
    FLAGS[i] = (unsigned char) term;
    FLAGS[n + i] = (unsigned char) trunc;
    FLAGS[2 * n + i] = (unsigned char) sat;
    done += term || trunc;
  }}
  return done;
}}
"""
"""C source of the driver (formatted per kernel by :func:`driver_source`)."""


def driver_source(fn: ca.Function, lay: KernelLayout) -> str:
    """The driver's C source for the kernel ``fn`` of layout ``lay``."""
    return DRIVER_C.format(
        name=fn.name(), sz_arg=max(int(fn.sz_arg()), 1), sz_res=max(int(fn.sz_res()), 1),
        nx=lay.n_x, na=lay.n_a, np=lay.n_p, nz=lay.n_z, nk=lay.n_k, nm=lay.n_m,
        ni=lay.n_info, i_aok=_I_AOK, i_intact=_I_INTACT, n_head=len(REC_HEAD),
        i_cmd=len(INFO_HEAD), **{f"i_{k}": INFO_HEAD.index(n) for k, n in _C_INFO.items()})


class PeriodDriver:
    """Buffers of N plants of one configuration and the call that advances them.

    Parameters
    ----------
    setup : envs.config.PlantSetup
        The configuration (kernel, layout, nominal vectors).
    n : int
        Number of plants (rows).
    kernel_noise : bool
        The kernel adds the sensor noise (the rows' noise blocks); else zeros.
    braking : bool
        Episodes end at standstill (``terminated`` at the last period).
    tables : bool
        The driver sets each period's speed and demanded force from ``VT`` and ``FR``
        (braking; the frame's Python step sets them itself before its implicit step).
    n_tab : int
        Columns of the tables (the longest episode).

    Attributes
    ----------
    X, A, P, Z, K : numpy.ndarray
        Per row: state, normalised action, parameters, kernel filter states and
        accumulators, kernel constants.
    NB, POS : numpy.ndarray
        Per row: the sensor-noise block (NOISE_BLOCK, n_m) and the next position in it.
    OBS32, REC, FLAGS : numpy.ndarray
        After :meth:`drive`: observations (N, n_m) float32, the record
        (len(REC_HEAD) + 2 n_a, N), and (3, N) bools ``terminated``, ``truncated``,
        ``saturated``.
    KSTEP, NSTEPS : numpy.ndarray
        Per row: periods done in the episode, periods of the episode.
    VT, FR : numpy.ndarray
        Per row: speed (m/s) and demanded force (N) of each period (braking).
    INFO : numpy.ndarray
        The kernel's info vectors of the last period (N, n_info).
    backend : {"cc", "casadi", "numpy"}
        The compiled driver; the numpy version around the casadi kernel (no compiler);
        the numpy version around the compiled kernel (:meth:`use_numpy`).
    """

    def __init__(self, setup, n: int, kernel_noise: bool, braking: bool, tables: bool,
                 n_tab: int) -> None:
        lay: KernelLayout = setup.layout
        self._setup = setup
        self.n = n
        self.layout = lay
        self.X = np.tile(setup.op.x, (n, 1))
        self.A = np.zeros((n, lay.n_a))
        self.P = np.tile(setup.p_nom, (n, 1))
        self.Z = np.zeros((n, lay.n_z))
        self.K = np.tile(setup.k_nom, (n, 1))
        self.NB = np.zeros((n, NOISE_BLOCK, lay.n_m))
        self.ZERO = np.zeros(lay.n_m)
        self.POS = np.full(n, NOISE_BLOCK, dtype=np.int64)
        self.Xn = np.zeros_like(self.X)
        self.Zn = np.zeros_like(self.Z)
        self.OBS = np.zeros((n, lay.n_m))
        self.R = np.zeros(n)
        self.INFO = np.zeros((n, lay.n_info))
        self.OBS32 = np.zeros((n, lay.n_m), np.float32)
        self.REC = np.zeros((len(REC_HEAD) + 2 * lay.n_a, n))
        self.FLAGS = np.zeros((3, n), np.uint8)
        self.KSTEP = np.zeros(n, dtype=np.int64)
        self.NSTEPS = np.full(n, max(n_tab, 1), dtype=np.int64)
        self.VT = np.zeros((n, max(n_tab, 1)))
        self.FR = np.zeros((n, max(n_tab, 1)))
        self.kernel_noise = bool(kernel_noise)
        self.braking = bool(braking)
        self.tables = bool(tables)
        self.v_index = int(setup.v_index)
        self.dt = float(setup.config.dt)
        self.CFG = np.array([int(kernel_noise), int(braking), int(tables), NOISE_BLOCK,
                             self.VT.shape[1], self.v_index], dtype=np.int64)
        self.PRM = np.array([self.dt])
        self.drive: Callable[[], int]
        raw = setup.kernel.driver()
        if raw is not None:
            self.backend = "cc"
            self.IW = np.zeros(max(setup.kernel.sz_iw, 1), dtype=np.int64)
            self.W = np.zeros(max(setup.kernel.sz_w, 1))
            self.drive = self._bind_cc(raw)
        else:
            self.use_numpy()

    def use_numpy(self) -> None:
        """Switch to the numpy version of the driver (the path without a compiler; with
        a compiled kernel it gives the compiled driver's results bit for bit)."""
        self.backend = "casadi" if self._setup.kernel.backend == "casadi" else "numpy"
        self._NS = np.zeros((self.n, self.layout.n_m))
        self._kernel = self._setup.kernel.bind(self.X, self.A, self.P, self.Z, self.K,
                                               self._NS, self.Xn, self.Zn, self.OBS,
                                               self.R.reshape(self.n, 1), self.INFO)
        self.drive = self._drive_numpy

    def _bind_cc(self, raw) -> Callable[[], int]:
        import ctypes

        bufs = [getattr(self, name) for name in _BUFFERS]
        for a in bufs:
            if not a.flags.c_contiguous:  # pragma: no cover - built contiguous above
                raise ValueError("driver buffers must be C-contiguous")
        ptrs = (ctypes.c_void_p * len(bufs))(*(a.ctypes.data for a in bufs))
        keep = (ptrs, bufs, self.CFG, self.PRM)
        n = self.n
        b_p = ctypes.cast(ptrs, ctypes.c_void_p)
        c_p = ctypes.c_void_p(self.CFG.ctypes.data)
        p_p = ctypes.c_void_p(self.PRM.ctypes.data)

        def drive() -> int:
            _ = keep
            return raw(n, b_p, c_p, p_p)

        return drive

    def _drive_numpy(self) -> int:
        """The driver's steps in numpy around the casadi kernel (no compiler)."""
        n, lay = self.n, self.layout
        rows = np.arange(n)
        if self.kernel_noise:
            if (self.POS >= NOISE_BLOCK).any():
                return NEED_NOISE
            self._NS[...] = self.NB[rows, self.POS]
            self.POS += 1
        else:
            self._NS[...] = 0.0
        if self.tables:
            kc = np.minimum(self.KSTEP, self.NSTEPS - 1)
            self.P[:, self.v_index] = self.VT[rows, kc]
            self.K[:, 0] = self.FR[rows, kc]
        self._kernel()
        info = self.INFO
        if (info[:, _I_AOK] < 0.5).any():
            return BAD_ACTION
        self.X[...] = self.Xn
        self.Z[...] = self.Zn
        self.KSTEP += 1
        k, ns = self.KSTEP, self.NSTEPS
        intact = info[:, _I_INTACT] > 0.5
        r_vib, r_def, r_cmd, r_u = (info[:, INFO_HEAD.index(name)].copy()
                                    for name in ("r_vib", "r_def", "r_cmd", "r_u"))
        r_term = np.where(intact, 0.0, -(ns - k + 1).astype(float))
        f_b, f_b_mean = info[:, INFO_HEAD.index("F_B")], info[:, INFO_HEAD.index("F_B_mean")]
        finite = np.isfinite(self.X.sum(axis=1)) & np.isfinite(f_b)
        lost = ~intact & ~finite
        r_vib[lost] = r_def[lost] = r_cmd[lost] = 0.0
        reward = np.where(intact, self.R,
                          r_term + r_vib + r_def + r_cmd + r_u)
        term = ~intact | (self.braking & (k >= ns))
        trunc = ~term & (k >= ns)
        na = lay.n_a
        i0 = len(INFO_HEAD)
        sat = np.any(info[:, i0 + na:i0 + 2 * na] != info[:, i0:i0 + na], axis=1)
        self.OBS32[...] = np.where(intact[:, None], self.OBS, 0.0).astype(np.float32)
        head = (reward, r_term, intact, sat, term, trunc, f_b, f_b_mean, r_vib,
                r_def, r_cmd, r_u, k * self.dt, self.K[:, 0])
        for j, v in enumerate(head):
            self.REC[j] = v
        self.REC[len(REC_HEAD):] = info[:, i0:i0 + 2 * na].T
        self.FLAGS[0], self.FLAGS[1], self.FLAGS[2] = term, trunc, sat
        return int(np.count_nonzero(term | trunc))

    def bad_rows(self) -> list[int]:
        """Rows whose action was not finite in the last :meth:`drive`."""
        return np.flatnonzero(self.INFO[:, _I_AOK] < 0.5).tolist()
