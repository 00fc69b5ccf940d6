"""Policy export without pickle: weights, observation normalisation and action scaling.

An :class:`ExportedPolicy` is a plain multilayer perceptron (layers of ``W``, ``b`` and
an activation), the observation normalisation of SB3's ``VecNormalize`` (if used) and
the post-processing of SB3's deterministic ``predict`` (``clip`` for PPO/A2C,
``squash`` = tanh + unscale for SAC, ``unscale`` after TD3's final tanh), plus the
environment metadata (measurement names, offsets, scales, command nominal/span/limits)
a controller needs to run the policy on raw measurements.

Files:

- ``policy.npz`` (arrays only, loaded with ``allow_pickle=False``) and ``policy.json``
  (metadata, layer list), written by :meth:`ExportedPolicy.save`;
- ``policy.h``: a C header with static arrays and ``mtb_policy_forward`` (raw
  normalised observation in, normalised action out), written by :meth:`to_c_header`.

Reading an SB3 ``.zip`` (pickle inside) is done only by :func:`from_sb3`, for the
user's own trained models; deployments load the ``.npz``/``.json``.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.c_source import c_comment, c_double, c_ident
from plant.atomic_io import atomic_target, atomic_write_json, atomic_write_text
from plant.errors import ModelError, MtbError

__all__ = ["ExportedPolicy", "from_sb3", "load_policy"]

_ACTS = ("tanh", "relu", "identity")
_POSTS = ("clip", "squash", "unscale")
FORMAT_VERSION = 1


@dataclass
class ExportedPolicy:
    """A deterministic MLP policy in numpy.

    Attributes
    ----------
    weights, biases : list of numpy.ndarray
        Layer ``k`` computes ``act_k(W_k @ h + b_k)`` (``W_k`` of shape (out, in)).
    activations : list of str
        ``tanh``, ``relu`` or ``identity`` per layer.
    post : {"clip", "squash", "unscale"}
        Post-processing of the last layer into an action in ``[low, high]``.
    low, high : numpy.ndarray
        Action-space bounds.
    obs_mean, obs_var : numpy.ndarray or None
        VecNormalize running statistics (None: observations used as they are).
    obs_eps, obs_clip : float
        VecNormalize epsilon and clip.
    meta : dict
        Algorithm, env id and kwargs, measurement names, offsets/scales, command scaling.
    """

    weights: list[np.ndarray]
    biases: list[np.ndarray]
    activations: list[str]
    post: str
    low: np.ndarray
    high: np.ndarray
    obs_mean: np.ndarray | None = None
    obs_var: np.ndarray | None = None
    obs_eps: float = 1e-8
    obs_clip: float = 10.0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check the policy completely (layer count and shapes, activations, post-processing,
        bounds, normalisation); raise :class:`~plant.errors.ModelError` naming the fault."""
        n = len(self.weights)
        if n == 0:
            raise ModelError("policy has no layers")
        if len(self.biases) != n or len(self.activations) != n:
            raise ModelError(f"policy has {n} weight matrices, {len(self.biases)} bias "
                             f"vectors and {len(self.activations)} activations; each layer "
                             "needs one of each")
        bad = [a for a in self.activations if a not in _ACTS]
        if bad:
            raise ModelError(f"unknown activation(s) {bad}; expected one of {', '.join(_ACTS)}")
        if self.post not in _POSTS:
            raise ModelError(f"unknown post-processing post = {self.post!r}; expected one of "
                             f"{', '.join(_POSTS)}")
        n_in = None
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            W, b = np.asarray(W), np.asarray(b)
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise ModelError(f"layer {k}: weights of shape {W.shape} and bias of shape "
                                 f"{b.shape} do not fit")
            if n_in is not None and W.shape[1] != n_in:
                raise ModelError(f"layer {k} takes {W.shape[1]} inputs but layer {k - 1} "
                                 f"gives {n_in}")
            if not (np.isfinite(W).all() and np.isfinite(b).all()):
                raise ModelError(f"layer {k}: weights or bias are not finite")
            n_in = W.shape[0]
        low, high = np.asarray(self.low, float), np.asarray(self.high, float)
        if low.shape != (n_in,) or high.shape != (n_in,):
            raise ModelError(f"action bounds of shape {low.shape}/{high.shape}; the last "
                             f"layer gives {n_in} actions")
        if not (np.isfinite(low).all() and np.isfinite(high).all() and (low < high).all()):
            raise ModelError(f"action bounds must be finite with low < high, got {low}, {high}")
        if (self.obs_mean is None) != (self.obs_var is None):
            raise ModelError("observation normalisation needs both obs_mean and obs_var")
        if self.obs_mean is not None:
            shape = (int(np.asarray(self.weights[0]).shape[1]),)
            mean, var = np.asarray(self.obs_mean), np.asarray(self.obs_var)
            if mean.shape != shape or var.shape != shape:
                raise ModelError(f"obs_mean/obs_var of shape {mean.shape}/{var.shape}; the "
                                 f"policy takes {shape[0]} observations")
            if not (np.isfinite(mean).all() and np.isfinite(var).all() and (var >= 0).all()):
                raise ModelError("obs_mean/obs_var must be finite with obs_var >= 0")
        if not (np.isfinite(self.obs_eps) and self.obs_eps > 0
                and np.isfinite(self.obs_clip) and self.obs_clip > 0):
            raise ModelError(f"obs_eps = {self.obs_eps} and obs_clip = {self.obs_clip} must "
                             "be finite and > 0")

    def to_dict(self) -> dict[str, Any]:
        """Every number and name as JSON-ready lists (exact: doubles round-trip)."""
        return {
            "weights": [np.asarray(W).tolist() for W in self.weights],
            "biases": [np.asarray(b).tolist() for b in self.biases],
            "activations": list(self.activations), "post": self.post,
            "low": np.asarray(self.low).tolist(), "high": np.asarray(self.high).tolist(),
            "obs_mean": None if self.obs_mean is None else np.asarray(self.obs_mean).tolist(),
            "obs_var": None if self.obs_var is None else np.asarray(self.obs_var).tolist(),
            "obs_eps": self.obs_eps, "obs_clip": self.obs_clip, "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, q: dict[str, Any]) -> ExportedPolicy:
        """Rebuild (and validate) from :meth:`to_dict` output."""
        def arr(v):
            return None if v is None else np.asarray(v, dtype=float)

        return cls([arr(W) for W in q["weights"]], [arr(b) for b in q["biases"]],
                   list(q["activations"]), str(q["post"]), arr(q["low"]), arr(q["high"]),
                   arr(q.get("obs_mean")), arr(q.get("obs_var")), float(q["obs_eps"]),
                   float(q["obs_clip"]), dict(q.get("meta", {})))

    @property
    def n_obs(self) -> int:
        """Observation size."""
        return int(self.weights[0].shape[1])

    @property
    def n_act(self) -> int:
        """Action size."""
        return int(self.weights[-1].shape[0])

    def forward(self, obs, dtype=np.float32) -> np.ndarray:
        """Deterministic action for observations ``obs`` ((n_obs,) or (batch, n_obs)).

        Computed in ``dtype``: float32 (default) like torch, so that it equals
        ``model.predict(obs, deterministic=True)[0]`` of the SB3 model it was exported
        from to float32 rounding (~1e-7); float64 for a reference.
        """
        x = np.asarray(obs, dtype=dtype)
        single = x.ndim == 1
        h = np.atleast_2d(x)
        if h.shape[1] != self.n_obs:
            raise ValueError(f"observation has {h.shape[1]} entries; expected {self.n_obs}")
        if self.obs_mean is not None and self.obs_var is not None:
            mean, var = self.obs_mean.astype(dtype), self.obs_var.astype(dtype)
            h = np.clip((h - mean) / np.sqrt(var + dtype(self.obs_eps)),
                        -self.obs_clip, self.obs_clip).astype(dtype)
        for W, b, act in zip(self.weights, self.biases, self.activations):
            h = h @ W.T.astype(dtype) + b.astype(dtype)
            if act == "tanh":
                h = np.tanh(h)
            elif act == "relu":
                h = np.maximum(h, dtype(0))
        low, high = self.low.astype(dtype), self.high.astype(dtype)
        if self.post == "squash":
            h = np.tanh(h)
        if self.post in ("squash", "unscale"):
            h = low + dtype(0.5) * (h + dtype(1)) * (high - low)
        else:
            h = np.clip(h, low, high)
        h = h.astype(np.float64)
        return h[0] if single else h

    __call__ = forward

    # --- files --------------------------------------------------------------------------
    def save(self, directory: str | Path, stem: str = "policy") -> tuple[Path, Path]:
        """Write ``stem.npz`` (arrays) and ``stem.json`` (metadata) atomically."""
        directory = Path(directory)
        arrays: dict[str, Any] = {"low": self.low, "high": self.high}
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            arrays[f"W{k}"] = W
            arrays[f"b{k}"] = b
        if self.obs_mean is not None and self.obs_var is not None:
            arrays["obs_mean"], arrays["obs_var"] = self.obs_mean, self.obs_var
        npz = directory / f"{stem}.npz"
        with atomic_target(npz) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        meta = {
            "format": "mtbctl-policy", "format_version": FORMAT_VERSION,
            "activations": self.activations, "post": self.post,
            "obs_eps": self.obs_eps, "obs_clip": self.obs_clip,
            "layers": [list(W.shape) for W in self.weights], "meta": self.meta,
        }
        js = atomic_write_json(directory / f"{stem}.json", meta)
        return npz, js

    def to_c_header(self, path: str | Path, prefix: str = "mtb_policy",
                    real: str = "float") -> Path:
        """Write a C header: static weight arrays and ``{prefix}_forward(obs, act)``.

        ``obs`` is the environment observation (normalised measurements, length
        ``n_obs``), ``act`` receives the normalised action (length ``n_act``) as
        :meth:`forward` computes it; ``real`` is the C type (``float`` like torch and
        the default forward pass, or ``double``). Header-only, C99, needs ``-lm``.
        """
        if real not in ("float", "double"):
            raise ValueError(f"real = {real!r}; expected 'float' or 'double'")
        fx = "f" if real == "float" else ""
        self.validate()
        prefix = c_ident(prefix)
        lines = [
            f"/* Exported by mtbctl: deterministic policy "
            f"({c_comment(self.meta.get('algo', '?'))}), "
            f"env {c_comment(self.meta.get('env_id', '?'))}. */",
            f"#ifndef {prefix.upper()}_H", f"#define {prefix.upper()}_H", "#include <math.h>",
            f"#define {prefix.upper()}_N_OBS {self.n_obs}",
            f"#define {prefix.upper()}_N_ACT {self.n_act}",
            f"typedef {real} {prefix}_real;",
        ]

        def arr(name: str, values: np.ndarray) -> str:
            if real == "float":
                body = ", ".join(f"{float(np.float32(v)):.9e}f" for v in np.ravel(values))
            else:
                body = ", ".join(f"{float(v):.17e}" for v in np.ravel(values))
            return f"static const {real} {prefix}_{name}[{max(values.size, 1)}] = {{{body}}};"

        width = max(max(W.shape) for W in self.weights)
        for k, (W, b) in enumerate(zip(self.weights, self.biases)):
            lines.append(arr(f"W{k}", W))
            lines.append(arr(f"b{k}", b))
        lines.append(arr("low", self.low))
        lines.append(arr("high", self.high))
        if self.obs_mean is not None and self.obs_var is not None:
            lines.append(arr("obs_mean", self.obs_mean))
            lines.append(arr("obs_var", self.obs_var))
        R = real
        lines.append(f"static void {prefix}_forward(const {R} *obs, {R} *act) {{")
        lines.append(f"  {R} h0[{width}], h1[{width}];")
        lines.append(f"  {R} *in = h0, *out = h1, *tmp; int i, j;")
        if self.obs_mean is not None:
            lines.append(f"  for (i = 0; i < {self.n_obs}; ++i) {{")
            lines.append(f"    {R} z = (obs[i] - {prefix}_obs_mean[i]) / "
                         f"sqrt{fx}({prefix}_obs_var[i] + ({R}){c_double(self.obs_eps)});")
            cl = c_double(self.obs_clip)
            lines.append(f"    in[i] = z > {cl} ? {cl} : (z < -{cl} ? -{cl} : z);")
            lines.append("  }")
        else:
            lines.append(f"  for (i = 0; i < {self.n_obs}; ++i) in[i] = obs[i];")
        for k, (W, act) in enumerate(zip(self.weights, self.activations)):
            n_out, n_in = W.shape
            lines.append(f"  for (i = 0; i < {n_out}; ++i) {{")
            lines.append(f"    {R} s = {prefix}_b{k}[i];")
            lines.append(f"    for (j = 0; j < {n_in}; ++j) s += {prefix}_W{k}[i * {n_in} + j]"
                         " * in[j];")
            if act == "tanh":
                lines.append(f"    out[i] = tanh{fx}(s);")
            elif act == "relu":
                lines.append(f"    out[i] = s > ({R})0 ? s : ({R})0;")
            else:
                lines.append("    out[i] = s;")
            lines.append("  }")
            lines.append("  tmp = in; in = out; out = tmp;")
        lines.append(f"  for (i = 0; i < {self.n_act}; ++i) {{")
        lines.append(f"    {R} a = in[i];")
        lo, hi = f"{prefix}_low[i]", f"{prefix}_high[i]"
        if self.post == "squash":
            lines.append(f"    a = tanh{fx}(a);")
        if self.post in ("squash", "unscale"):
            lines.append(f"    a = {lo} + ({R})0.5 * (a + ({R})1) * ({hi} - {lo});")
        else:
            lines.append(f"    a = a < {lo} ? {lo} : (a > {hi} ? {hi} : a);")
        lines.append("    act[i] = a;")
        lines.append("  }")
        lines.append("}")
        lines.append(f"#endif /* {prefix.upper()}_H */")
        return atomic_write_text(path, "\n".join(lines) + "\n")


def load_policy(path: str | Path) -> ExportedPolicy:
    """Load ``policy.json`` + ``policy.npz`` (either path, or their common stem).

    Raises
    ------
    ValueError
        If the files are not an mtbctl policy export or their shapes disagree.
    """
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    try:
        return _load_policy(stem)
    except MtbError as exc:
        raise ModelError(f"policy {stem}.json/.npz: {exc}") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError, zipfile.BadZipFile) as exc:
        raise ModelError(f"policy {stem}.json/.npz cannot be loaded: "
                         f"{type(exc).__name__}: {exc}") from None


def _load_policy(stem: Path) -> ExportedPolicy:
    meta = json.loads(stem.with_suffix(".json").read_text(encoding="utf-8"))
    if not isinstance(meta, dict) or meta.get("format") != "mtbctl-policy":
        raise ModelError(f"{stem}.json is not an mtbctl policy export (format = "
                         f"{meta.get('format') if isinstance(meta, dict) else None!r})")
    if len(meta["activations"]) != len(meta["layers"]):
        raise ModelError(f"{len(meta['activations'])} activations for "
                         f"{len(meta['layers'])} layers")
    with np.load(stem.with_suffix(".npz"), allow_pickle=False) as data:
        n = len(meta["layers"])
        weights = [np.asarray(data[f"W{k}"], dtype=float) for k in range(n)]
        biases = [np.asarray(data[f"b{k}"], dtype=float) for k in range(n)]
        for k, W in enumerate(weights):
            if list(W.shape) != meta["layers"][k]:
                raise ValueError(f"layer {k}: weights of shape {W.shape}, JSON says "
                                 f"{meta['layers'][k]}")
        obs_mean = np.asarray(data["obs_mean"]) if "obs_mean" in data else None
        obs_var = np.asarray(data["obs_var"]) if "obs_var" in data else None
        low, high = np.asarray(data["low"], float), np.asarray(data["high"], float)
    acts = list(meta["activations"])
    return ExportedPolicy(weights, biases, acts, meta["post"], low, high, obs_mean, obs_var,
                          float(meta["obs_eps"]), float(meta["obs_clip"]), meta["meta"])


def _act_name(module) -> str:
    import torch.nn as nn

    if isinstance(module, nn.Tanh):
        return "tanh"
    if isinstance(module, nn.ReLU):
        return "relu"
    raise ValueError(f"activation {type(module).__name__} is not supported by the export")


def _sequential(seq) -> tuple[list, list, list]:
    import torch.nn as nn

    Ws, bs, acts = [], [], []
    for m in seq:
        if isinstance(m, nn.Linear):
            Ws.append(m.weight.detach().cpu().double().numpy().copy())
            bs.append(m.bias.detach().cpu().double().numpy().copy())
            acts.append("identity")
        else:
            if not acts:
                raise ValueError("activation before the first linear layer")
            acts[-1] = _act_name(m)
    return Ws, bs, acts


def from_sb3(model, vec_normalize=None, meta: dict | None = None) -> ExportedPolicy:
    """Export an SB3 PPO/A2C (continuous, MLP), SAC or TD3 model.

    Parameters
    ----------
    model : stable_baselines3 model
        The trained model (load the user's own ``.zip`` with ``PPO.load``; pickle).
    vec_normalize : VecNormalize, optional
        Observation normalisation used in training.
    meta : dict, optional
        Extra metadata (env id and kwargs ...).
    """
    from stable_baselines3.common.policies import ActorCriticPolicy

    pol = model.policy
    space = model.action_space
    low, high = np.asarray(space.low, float), np.asarray(space.high, float)
    if isinstance(pol, ActorCriticPolicy):
        Ws, bs, acts = _sequential(pol.mlp_extractor.policy_net)
        W, b, _ = _sequential([pol.action_net])
        Ws, bs, acts = Ws + W, bs + b, [*acts, "identity"]
        post = "squash" if pol.squash_output else "clip"
        algo = type(model).__name__
    elif hasattr(pol, "actor") and hasattr(pol.actor, "latent_pi"):  # SAC
        Ws, bs, acts = _sequential(pol.actor.latent_pi)
        W, b, _ = _sequential([pol.actor.mu])
        Ws, bs, acts = Ws + W, bs + b, [*acts, "identity"]
        post = "squash"
        algo = "SAC"
    elif hasattr(pol, "actor") and hasattr(pol.actor, "mu"):  # TD3 / DDPG
        Ws, bs, acts = _sequential(pol.actor.mu)
        if acts[-1] != "tanh":
            raise ValueError("TD3 actor does not end in tanh")
        post = "unscale"
        algo = type(model).__name__
    else:
        raise ValueError(f"policy {type(pol).__name__} is not supported by the export")
    obs_mean = obs_var = None
    eps, clip = 1e-8, 10.0
    if vec_normalize is not None and vec_normalize.norm_obs:
        obs_mean = np.asarray(vec_normalize.obs_rms.mean, float)
        obs_var = np.asarray(vec_normalize.obs_rms.var, float)
        eps, clip = float(vec_normalize.epsilon), float(vec_normalize.clip_obs)
    return ExportedPolicy(Ws, bs, acts, post, low, high, obs_mean, obs_var, eps, clip,
                          {"algo": algo, **(meta or {})})
