"""Training of RL damping policies (stable-baselines3 PPO, SAC, TD3) on the envs.

:func:`train` builds the batched env (:func:`envs.vector.make_sb3_vec_env`, N plants per
compiled call), the algorithm with the hyper-parameters of ``defaults.toml`` (overridable
by a TOML file), and trains with

- progress reports (plant/progress.py protocol) with the last evaluation return,
- a deterministic evaluation on fixed scenario seeds every ``eval_every`` steps, using
  the exported numpy policy (so the evaluated policy is exactly the deployed one),
- the learning curve as CSV and PNG (rewritten after every evaluation),
- checkpoints (SB3 zip) every ``checkpoint_every`` steps,
- the final and the best policy exported without pickle (``policy.npz``/``.json``,
  ``policy.h``) and a ``summary.json``.
"""

from __future__ import annotations

import csv
import io
import math
import shutil
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)
from controllers.rl.evaluate import EvalResult, evaluate_policy
from controllers.rl.export import ExportedPolicy, from_sb3
from controllers.rl.offpolicy import WarmConfig, warm_class
from controllers.rl.policy import env_metadata
from envs.vector import make_sb3_vec_env
from plant.atomic_io import (
    atomic_target,
    atomic_write_json,
    atomic_write_text,
    overwrite_policy,
)
from plant.errors import InputFileError, ParameterError, unknown_choice
from plant.progress import ProgressFn, report

__all__ = ["ALGOS", "DEFAULTS_PATH", "TrainResult", "load_actor", "load_hyperparams", "train"]

ALGOS = ("ppo", "sac", "td3")
DEFAULTS_PATH = Path(__file__).with_name("defaults.toml")
CURVE_FIELDS = ("timesteps", "wall_time_s", "mean_return", "std_return", "r_vib", "r_def",
                "r_u", "F_B_mean", "F_B_ref", "F_B_osc_rms")


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputFileError(path, "does not exist", "--config") from None
    except IsADirectoryError:
        raise InputFileError(path, "is a folder; expected a TOML file", "--config") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"is not valid TOML: {exc}", "--config") from None


def load_hyperparams(algo: str, config: str | Path | dict | None = None) -> dict[str, Any]:
    """Hyper-parameters of ``algo``: ``defaults.toml`` updated by ``config``.

    Returns a dict with the ``[train]`` keys and the ``[algo]`` keys (the latter win for
    ``n_envs``).

    Raises
    ------
    ParameterError
        For an unknown algorithm, table or key.
    """
    if algo not in ALGOS:
        raise unknown_choice("algorithm", algo, ALGOS, error=ParameterError)
    base = _read_toml(DEFAULTS_PATH)
    user = config if isinstance(config, dict) else (_read_toml(Path(config)) if config else {})
    for table, values in user.items():
        if table not in base:
            raise unknown_choice("hyper-parameter table", table, base, error=ParameterError)
        unknown = sorted(set(values) - set(base[table]))
        if unknown:
            raise ParameterError(
                f"unknown key(s) {unknown} in [{table}]; valid: {', '.join(base[table])}"
            )
        base[table].update(values)
    hp = dict(base["train"])
    hp.update(base[algo])
    return hp


@dataclass
class TrainResult:
    """What :func:`train` wrote and measured.

    Attributes
    ----------
    out : Path
        Output directory.
    evals : list of dict
        Learning-curve rows (see ``CURVE_FIELDS``).
    train_time_s : float
        Wall time of ``learn`` (s), evaluations excluded.
    steps : int
        Environment steps trained.
    policy : ExportedPolicy
        The final policy.
    best_return : float
        Best evaluation return seen.
    files : dict of str to Path
        ``model`` (SB3 zip), ``policy`` (json), ``best_policy``, ``header``, ``curve_csv``,
        ``curve_png``, ``summary``.
    """

    out: Path
    evals: list[dict]
    train_time_s: float
    steps: int
    policy: ExportedPolicy
    best_return: float
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def untrained(self) -> dict:
        """Evaluation before training."""
        return self.evals[0]

    @property
    def final(self) -> dict:
        """Evaluation after training."""
        return self.evals[-1]

    def as_dict(self) -> dict:
        """JSON-ready summary."""
        return {
            "out": str(self.out), "steps": self.steps, "train_time_s": self.train_time_s,
            "steps_per_s": self.steps / self.train_time_s if self.train_time_s else None,
            "untrained": self.untrained, "final": self.final,
            "best_return": self.best_return, "evals": self.evals,
            "files": {k: str(v) for k, v in self.files.items()},
        }


def _build(algo: str, venv, hp: dict, seed: int):
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.noise import NormalActionNoise

    arch = list(hp["net_arch"])
    common = {"seed": seed, "device": "cpu", "verbose": 0, "gamma": hp["gamma"],
              "learning_rate": hp["learning_rate"]}
    if algo == "ppo":
        return PPO("MlpPolicy", venv, n_steps=hp["n_steps"], batch_size=hp["batch_size"],
                   n_epochs=hp["n_epochs"], gae_lambda=hp["gae_lambda"],
                   clip_range=hp["clip_range"], ent_coef=hp["ent_coef"],
                   policy_kwargs={"log_std_init": hp["log_std_init"],
                                  "net_arch": {"pi": arch, "vf": arch}}, **common)
    off = {"buffer_size": hp["buffer_size"], "learning_starts": hp["learning_starts"],
           "batch_size": hp["batch_size"], "tau": hp["tau"], "train_freq": hp["train_freq"],
           "gradient_steps": hp["gradient_steps"]}
    if algo == "sac":
        model = warm_class("sac")("MlpPolicy", venv, ent_coef=hp["ent_coef"],
                                  policy_kwargs={"log_std_init": hp["log_std_init"],
                                                 "net_arch": arch}, **off, **common)
        head = model.actor.log_std
        if isinstance(head, torch.nn.Linear):
            # SB3 uses log_std_init only with gSDE; without it the log std is a linear
            # head of the latent: start it at log_std_init everywhere
            with torch.no_grad():
                head.weight.zero_()
                head.bias.fill_(float(hp["log_std_init"]))
        return model
    n_act = venv.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(n_act), hp["action_noise_std"] * np.ones(n_act))
    return warm_class("td3")("MlpPolicy", venv, action_noise=noise,
                             policy_kwargs={"net_arch": arch}, **off, **common)


def load_actor(model, policy: ExportedPolicy) -> None:
    """Copy ``policy``'s layers into an SB3 PPO actor (mlp_extractor.policy_net and
    action_net), so that the PPO's deterministic action equals ``policy.forward``.

    Raises
    ------
    ParameterError
        If the algorithm is not PPO or the architecture differs.
    """
    import torch
    from stable_baselines3.common.policies import ActorCriticPolicy

    pol = model.policy
    if not isinstance(pol, ActorCriticPolicy) or pol.squash_output:
        raise ParameterError("init_policy needs PPO (an actor-critic policy without squash)")
    lin = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    head = pol.action_net
    if not isinstance(head, torch.nn.Linear):
        raise ParameterError("init_policy needs a linear PPO action layer")
    lin.append(head)
    acts = [type(m).__name__ for m in pol.mlp_extractor.policy_net
            if not isinstance(m, torch.nn.Linear)]
    shapes = [tuple(m.weight.shape) for m in lin]
    want = [tuple(np.shape(W)) for W in policy.weights]
    if (shapes != want or policy.post != "clip" or policy.obs_mean is not None
            or policy.activations != ["tanh"] * len(acts) + ["identity"]
            or any(a != "Tanh" for a in acts)):
        raise ParameterError(f"init_policy layers {want} ({policy.activations}, post "
                             f"{policy.post!r}) do not match the PPO actor {shapes}")
    with torch.no_grad():
        for m, W, b in zip(lin, policy.weights, policy.biases, strict=True):
            m.weight.copy_(torch.as_tensor(np.asarray(W), dtype=m.weight.dtype))
            m.bias.copy_(torch.as_tensor(np.asarray(b), dtype=m.bias.dtype))


def actor_parameters(model) -> list:
    """The torch parameters of a PPO actor (hidden layers, action layer, log-std)."""
    pol = model.policy
    return [*pol.mlp_extractor.policy_net.parameters(), *pol.action_net.parameters(),
            pol.log_std]


def _plot_curve(rows: list[dict], path: Path, title: str) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111)
    t = [r["timesteps"] for r in rows]
    ax.plot(t, [r["mean_return"] for r in rows], "o-", label="return")
    ax.fill_between(t, [r["mean_return"] - r["std_return"] for r in rows],
                    [r["mean_return"] + r["std_return"] for r in rows], alpha=0.2)
    ax.plot(t, [r["r_vib"] for r in rows], "s--", label="vibration term")
    ax.plot(t, [r["r_def"] for r in rows], "^--", label="deficit term")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation (sum per episode)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    with atomic_target(path) as tmp:
        fig.savefig(tmp, format="png")


def _write_curve(rows: list[dict], path: Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CURVE_FIELDS, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_text(path, buf.getvalue())


def train(*args, **kwargs) -> TrainResult:
    """Train and export a policy into ``out`` (see :func:`_train` for the parameters).

    A run rewrites its own files as it goes (learning curve, best policy, checkpoints),
    so it runs with the overwrite policy on for its folder; the command line checks
    before the run that ``--out`` holds no earlier run unless ``--force``. A run that
    fails removes ``out`` again if it created it (everything in it is its own).
    """
    out = Path(kwargs["out"] if "out" in kwargs else args[4])
    created = not out.exists()
    try:
        with overwrite_policy(True):
            return _train(*args, **kwargs)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise


def _train(algo: str, env_id: str, steps: int, seed: int, out: str | Path,
          config: str | Path | dict | None = None, env_kwargs: dict | None = None,
          progress: ProgressFn | None = None, eval_every: int | None = None,
          eval_seeds: list[int] | None = None,
          init_policy: ExportedPolicy | None = None) -> TrainResult:
    """Train ``algo`` on ``env_id`` for ``steps`` env steps and write the results to ``out``.

    Parameters
    ----------
    algo : {"ppo", "sac", "td3"}
        Algorithm.
    env_id : str
        Registered env id (``mtb/SingleVoltage-v0`` ...).
    steps : int
        Environment steps.
    seed : int
        Seed of the algorithm and of the training plants (plant i: ``seed + i``).
    out : path
        Output directory (created).
    config : path or dict, optional
        TOML hyper-parameter overrides (tables ``[train]``, ``[ppo]`` ...).
    env_kwargs : dict, optional
        Env arguments on top of the registered ones.
    progress : callable, optional
        ``progress(done_steps, steps, label)`` (plant/progress.py); the label carries the
        last evaluation return.
    eval_every : int, optional
        Overrides ``[train].eval_every``.
    eval_seeds : list of int, optional
        Overrides ``[train].eval_seeds``.
    init_policy : ExportedPolicy, optional
        Start from this policy (e.g. behaviour cloning, :mod:`controllers.rl.imitation`).
        PPO: its actor is copied (same hidden sizes as ``net_arch``, tanh hidden layers,
        linear output, ``clip`` post-processing, no observation normalisation); the
        critic starts untrained; the log-std is ``log_std_init``; for the first
        ``[ppo].critic_warmup`` steps only the critic learns (the actor is frozen), so
        the first policy updates use a fitted value function. SAC/TD3: any policy with
        the env's observation and action sizes; the warm start of
        :mod:`controllers.rl.offpolicy` (teacher warm-up, actor pre-training, critic
        warm-up, BC-regularised actor loss; keys ``bc_*``, ``critic_warmup``,
        ``warmup_noise_std``, ``q_filter`` of ``[sac]``/``[td3]``). The learning
        curve's first row (step 0) is then ``init_policy`` itself.

    Returns
    -------
    TrainResult
    """
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure as configure_sb3_logger
    from stable_baselines3.common.vec_env import VecMonitor

    if int(steps) != steps or steps < 1:
        raise ParameterError(f"steps = {steps!r} must be a positive integer")
    if env_id not in gym.registry:
        mtb = [k for k in gym.registry if k.startswith("mtb/")]
        raise ParameterError(f"env {env_id!r} is not registered; mtb ids: {', '.join(mtb)}")
    hp = load_hyperparams(algo, config)
    if eval_every is not None:
        hp["eval_every"] = int(eval_every)
    if eval_seeds is not None:
        hp["eval_seeds"] = list(eval_seeds)
    torch.set_num_threads(int(hp["torch_threads"]))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs = {**gym.spec(env_id).kwargs, **(env_kwargs or {})}
    venv = VecMonitor(make_sb3_vec_env(int(hp["n_envs"]), seed=int(seed), **kwargs))
    model = _build(algo, venv, hp, int(seed))
    if algo == "ppo":
        if init_policy is not None:
            load_actor(model, init_policy)
    else:
        model.set_warm_start(init_policy, WarmConfig.from_hyperparams(hp), int(seed))
    # SB3's own training statistics (losses, entropy, ...) go to out/sb3/progress.csv
    # instead of a fresh SB3-<date> folder in the system temp directory per run.
    model.set_logger(configure_sb3_logger(str(out / "sb3"), ["csv"]))
    meta = {**env_metadata(env_id, kwargs), "seed": int(seed), "algo_key": algo}

    rows: list[dict] = []
    best = {"ret": -math.inf}
    t_eval = [0.0]
    t_start = time.perf_counter()
    files = {"curve_csv": out / "learning_curve.csv", "curve_png": out / "learning_curve.png",
             "policy": out / "policy.json", "best_policy": out / "best_policy.json",
             "header": out / "policy.h", "model": out / "model.zip",
             "summary": out / "summary.json", "sb3_log": out / "sb3" / "progress.csv"}

    def do_eval(n: int, pol: ExportedPolicy | None = None) -> EvalResult:
        t0 = time.perf_counter()
        if pol is None:
            pol = from_sb3(model, meta=meta)
        res = evaluate_policy(pol.forward, env_id, hp["eval_seeds"], env_kwargs)
        row = {"timesteps": n, "wall_time_s": time.perf_counter() - t_start,
               **{k: v for k, v in res.as_dict().items() if k != "returns"}}
        rows.append(row)
        _write_curve(rows, files["curve_csv"])
        _plot_curve(rows, files["curve_png"], f"{algo.upper()} on {env_id} (seed {seed})")
        if res.mean_return > best["ret"]:
            best["ret"] = res.mean_return
            pol.save(out, "best_policy")
        t_eval[0] += time.perf_counter() - t0
        return res

    class _Loop(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.label = ""
            self.next_eval = hp["eval_every"] or math.inf
            self.next_ckpt = hp["checkpoint_every"] or math.inf
            self.last = 0

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if n - self.last >= 256 or n >= steps:
                report(progress, min(n, steps), steps, self.label)
                self.last = n
            if n >= self.next_eval and n < steps:
                res = do_eval(n)
                self.next_eval += hp["eval_every"]
                self.label = f"eval return {res.mean_return:.1f}"
            if n >= self.next_ckpt:
                with atomic_target(Path(out) / "checkpoints" / f"step_{n}.zip") as tmp:
                    model.save(tmp)
                self.next_ckpt += hp["checkpoint_every"]
            return True

        def _on_training_end(self) -> None:
            report(progress, steps, steps, self.label)

    # the start: the initial policy itself (PPO's actor equals it; SAC/TD3 reach it by
    # pre-training after the warm-up)
    do_eval(0, init_policy if algo != "ppo" else None)
    t_eval[0] = 0.0
    t0 = time.perf_counter()
    loop = _Loop()
    warm = (min(int(hp.get("critic_warmup", 0)), int(steps))
            if init_policy is not None and algo == "ppo" else 0)
    if warm > 0:
        # fine-tuning: fit the critic to the initial actor before the actor moves
        actor = actor_parameters(model)
        for prm in actor:
            prm.requires_grad_(False)
        model.learn(total_timesteps=warm, callback=loop)
        for prm in actor:
            prm.requires_grad_(True)
    if int(steps) > warm:
        model.learn(total_timesteps=int(steps) - warm, callback=loop,
                    reset_num_timesteps=warm == 0)
    train_time = time.perf_counter() - t0 - t_eval[0]
    do_eval(int(model.num_timesteps))
    policy = from_sb3(model, meta=meta)
    policy.save(out, "policy")
    policy.to_c_header(files["header"])
    with atomic_target(files["model"]) as tmp:
        model.save(tmp)
    result = TrainResult(out=out, evals=rows, train_time_s=train_time,
                         steps=int(model.num_timesteps), policy=policy,
                         best_return=best["ret"], files=files)
    warm_log = getattr(model, "warm_log", None) if init_policy is not None else None
    atomic_write_json(files["summary"], {
        "algo": algo, "env_id": env_id, "seed": seed, "hyperparams": hp,
        "env_kwargs": kwargs, "init_policy": None if init_policy is None else {
            "algo": init_policy.meta.get("algo"), "name": init_policy.meta.get("name")},
        "warm_start": None if not warm_log else {
            "pretrain_mse": warm_log["pretrain_mse"],
            "bc_share_mean": (float(np.mean(warm_log["bc_share"]))
                              if warm_log["bc_share"] else None)},
        **result.as_dict()})
    model.logger.close()  # SB3's progress.csv
    venv.close()
    return result
