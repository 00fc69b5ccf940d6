"""``mtbctl train`` and ``mtbctl export-policy``: RL damping policies on the envs.

``mtbctl train --algo ppo --env mtb/SingleVoltage-v0 --steps 100000 --seed 0 --out DIR``
trains with the hyper-parameters of ``controllers/rl/defaults.toml`` (override with
``--config FILE.toml``), shows a progress bar, evaluates on fixed scenario seeds and
writes to DIR: ``learning_curve.csv``/``.png``, ``policy.json``/``.npz`` (no pickle),
``policy.h``, ``best_policy.*``, ``model.zip`` (SB3, pickle inside), ``checkpoints/``,
``summary.json``.

JSON output (``--json``), stable keys: ``algo``, ``env_id``, ``seed``, ``steps``,
``train_time_s``, ``steps_per_s``, ``untrained`` and ``final`` (evaluation rows:
``timesteps``, ``mean_return``, ``std_return``, ``r_vib``, ``r_def``, ``r_u``,
``F_B_mean``, ``F_B_ref``, ``F_B_osc_rms``), ``best_return``, ``files``.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from mtbctl.common import console, emit
from mtbctl.validate import ForceOpt, check_earlier_run, count, input_file, output_dir
from plant.atomic_io import overwrite_policy
from plant.errors import InputFileError, ParameterError, unknown_choice

__all__ = ["register"]


def _parse_env_args(items: list[str] | None) -> dict:
    out = {}
    for item in items or ():
        if "=" not in item:
            raise ParameterError(f"--env-arg {item!r}: expected NAME=VALUE")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def _check_env(env: str, kwargs: dict) -> None:
    """Refuse an unregistered env id before any work."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the mtb/ ids)

    if env not in gym.registry:
        mtb = [k for k in gym.registry if k.startswith("mtb/")]
        raise unknown_choice("--env", env, mtb, error=ParameterError)


def _check_sb3_zip(path: Path, algo: str) -> None:
    """Refuse a file that is not an SB3 zip archive, or one saved by another algorithm."""
    try:
        with zipfile.ZipFile(path) as z:
            if "data" not in z.namelist():
                raise InputFileError(path, "is a zip file but not a stable-baselines3 model "
                                     "(no 'data' entry)")
            data = json.loads(z.read("data").decode("utf-8"))
    except zipfile.BadZipFile:
        raise InputFileError(path, "is not a zip file (expected a stable-baselines3 model "
                             ".zip)") from None
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise InputFileError(path, "has an unreadable 'data' entry; not a "
                             "stable-baselines3 model") from None
    module = str((data.get("policy_class") or {}).get("__module__", "")) \
        if isinstance(data, dict) else ""
    for name in ("ppo", "sac", "td3", "a2c", "dqn", "ddpg"):
        if f"stable_baselines3.{name}." in module and name != algo:
            raise InputFileError(path, f"was saved by {name.upper()}, not {algo.upper()}; "
                                 f"pass --algo {name}", None)


def register(app: typer.Typer) -> None:
    """Add ``train`` and ``export-policy`` to ``app``."""

    @app.command("train")
    def train_cmd(
        algo: Annotated[str, typer.Option("--algo", help="ppo, sac or td3.")] = "ppo",
        env: Annotated[str, typer.Option("--env", help="Env id.")] = "mtb/SingleVoltage-v0",
        steps: Annotated[int, typer.Option("--steps", help="Environment steps.",
                                           callback=count(1))] = 100_000,
        seed: Annotated[int, typer.Option("--seed", help="Seed.", callback=count(0))] = 0,
        out: Annotated[Path, typer.Option("--out", help="Output directory.",
                                          callback=output_dir)] = Path("rl_run"),
        config: Annotated[Path | None, typer.Option(
            "--config", help="TOML overrides (tables train, ppo, sac, td3).",
            callback=input_file)] = None,
        env_arg: Annotated[list[str] | None, typer.Option(
            "--env-arg", help="Env argument NAME=VALUE (JSON value), repeatable.")] = None,
        eval_every: Annotated[int | None, typer.Option(
            "--eval-every", help="Evaluate every N steps.", callback=count(1))] = None,
        init_policy: Annotated[Path | None, typer.Option(
            "--init-policy", help="Start from this exported policy.json (e.g. a "
            "behaviour-cloned one): PPO copies it, SAC/TD3 warm-start from it.",
            callback=input_file)] = None,
        no_progress: Annotated[bool, typer.Option("--no-progress")] = False,
        force: ForceOpt = False,
        json_: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Train an RL damping policy and export it (no pickle at the deployment end)."""
        from controllers.rl.train import ALGOS, load_hyperparams, train

        if algo not in ALGOS:
            raise unknown_choice("--algo", algo, ALGOS, error=ParameterError)
        env_kwargs = _parse_env_args(env_arg)
        _check_env(env, env_kwargs)
        load_hyperparams(algo, config)
        init = None
        if init_policy is not None:
            from controllers.rl.export import load_policy

            init = load_policy(init_policy)
        check_earlier_run(out, ("policy.json", "policy.npz", "summary.json",
                                "learning_curve.csv", "best_policy.json"))
        from mtbctl.progress import progress_bar

        # the run rewrites its own curve and checkpoints (checked above)
        with overwrite_policy(True), progress_bar(
                f"{algo} {env}", enabled=not (no_progress or json_)) as cb:
            res = train(algo, env, steps, seed, out, config=config,
                        env_kwargs=env_kwargs, progress=cb, eval_every=eval_every,
                        init_policy=init)
        data = {"algo": algo, "env_id": env, "seed": seed, **res.as_dict()}
        data.pop("evals")

        def show(d):
            t = Table(title=f"{algo.upper()} on {env}: {d['steps']} steps in "
                            f"{d['train_time_s']:.1f} s ({d['steps_per_s']:.0f} steps/s)")
            for col in ("policy", "return", "vibration", "deficit", "effort",
                        "mean F_B (N)", "F_B osc RMS (N)"):
                t.add_column(col)
            for name in ("untrained", "final"):
                r = d[name]
                shown = "initial" if name == "untrained" and init is not None else name
                t.add_row(shown, f"{r['mean_return']:.1f}", f"{r['r_vib']:.1f}",
                          f"{r['r_def']:.1f}", f"{r['r_u']:.2f}", f"{r['F_B_mean']:.0f}",
                          f"{r['F_B_osc_rms']:.0f}")
            console.print(t)
            console.print(f"steady F_B {d['final']['F_B_ref']:.0f} N: the mean over the "
                          "evaluation plants, whose mu_G and k_mu are drawn by the env's "
                          "domain randomisation (the harness' steady F_B is the nominal "
                          f"plant's, 2897 N on Table 4.1); files in {d['out']}")

        emit(data, json_, show)

    @app.command("export-policy")
    def export_cmd(
        model_zip: Annotated[Path, typer.Argument(
            help="Your own SB3 .zip (pickle inside: load only files you trust).",
            callback=input_file)],
        algo: Annotated[str, typer.Option("--algo", help="ppo, sac or td3.")] = "ppo",
        env: Annotated[str, typer.Option("--env", help="Env id it was trained on.")] =
            "mtb/SingleVoltage-v0",
        out: Annotated[Path, typer.Option("--out", help="Output directory.",
                                          callback=output_dir)] = Path("."),
        env_arg: Annotated[list[str] | None, typer.Option(
            "--env-arg", help="Env argument used in training, NAME=VALUE.")] = None,
        force: ForceOpt = False,
        json_: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
    ) -> None:
        """Export an SB3 model to policy.npz/.json and policy.h."""
        if algo not in ("ppo", "sac", "td3"):
            raise unknown_choice("--algo", algo, ("ppo", "sac", "td3"), error=ParameterError)
        extra = _parse_env_args(env_arg)
        _check_env(env, extra)
        _check_sb3_zip(model_zip, algo)
        import gymnasium as gym
        from stable_baselines3 import PPO, SAC, TD3
        from stable_baselines3.common.base_class import BaseAlgorithm

        from controllers.rl.export import from_sb3
        from controllers.rl.policy import env_metadata

        classes: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
        try:
            model = classes[algo].load(model_zip, device="cpu")
        except Exception as exc:  # SB3 raises anything from pickle, zip, torch and asserts
            raise InputFileError(model_zip, f"cannot be loaded as a stable-baselines3 "
                                 f"{algo.upper()} model: {type(exc).__name__}: {exc}") from None
        kwargs = {**gym.spec(env).kwargs, **extra}
        pol = from_sb3(model, meta=env_metadata(env, kwargs))
        n_env = len(pol.meta["obs_scale"]) * pol.meta["obs_stack"]
        if pol.n_obs != n_env:
            raise ParameterError(
                f"the model takes {pol.n_obs} observations, env {env} with {kwargs} gives "
                f"{n_env}; pass the env arguments used in training (--env-arg obs_stack=4)"
            )
        npz, js = pol.save(out)
        h = pol.to_c_header(out / "policy.h")
        emit({"npz": str(npz), "json": str(js), "header": str(h)}, json_,
             lambda d: console.print(f"wrote {d['json']}, {d['npz']}, {d['header']}"))
