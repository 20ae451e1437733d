"""``onis`` tooling subcommands: the env, the resolved config, dvc.yaml, engine sync, MLflow flush."""

from __future__ import annotations

import logging
import os
import sys

from onis.cli.base import arg, command


@command("env-info", "describe the multi-stage Meta-world env: GL backend, scenes, subtasks, tasks",
         arg("--render", default=None, help="also render the default scene to this PNG"), config=False)
def cmd_env_info(args, cfg):
    import mujoco

    from onis import envs
    from onis.envs.objects import SCENES

    print(f"mujoco {mujoco.__version__}, GL backend MUJOCO_GL={os.environ.get('MUJOCO_GL')}")
    for name, layout in SCENES.items():
        print(f"scene {name}: objects {list(layout['objects'])}")
    print(f"subtasks: {sorted(envs.SUBTASKS)}")
    print(f"cameras: {list(envs.CAMERAS)}; state dim {envs.STATE_DIM}, action dim {envs.ACTION_DIM}")
    print("train tasks:", ", ".join(f"{i}={'/'.join(envs.TASKS[i])}" for i in envs.TRAIN_TASK_IDS))
    print("eval tasks: ", ", ".join(f"{i}={'/'.join(envs.TASKS[i])}" for i in envs.EVAL_TASK_IDS))
    print(f"training m: {list(envs.TRAIN_M_VALUES)}; levels (b): {envs.LEVEL_B_RANGES}")
    if args.render:
        import imageio.v2 as imageio

        env = envs.MultiStageMetaWorld(render_size=224)
        env.reset(seed=0)
        imageio.imwrite(args.render, env.render())
        env.close()
        print(f"wrote {args.render}")
    return 0


@command("config", "print the resolved config (YAML) and its hash",
         arg("--params", default="params.yaml"), arg("--profile", default=None),
         arg("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
             help="override a key after the profile (repeatable)"),
         arg("--hash", action="store_true", help="print only the hash"), config=False)
def cmd_config(args, cfg):
    import yaml

    from onis.config import ConfigError, load_config, parse_overrides

    try:
        c = load_config(args.params, profile=args.profile, overrides=parse_overrides(args.overrides))
    except ConfigError as e:
        print(f"onis config: {e}", file=sys.stderr)
        return 2
    if args.hash:
        print(c.hash)
    else:
        print(f"# profile: {c.profile}  hash: {c.hash}")
        print(yaml.safe_dump(c.to_dict(), sort_keys=False), end="")
    return 0


@command("dvc-yaml", "render dvc.yaml from onis/pipeline.py (stdout, --out, or --check)",
         arg("--params", default="params.yaml"), arg("--profile", default=None,
                                                    help="default: the profile named in params.yaml"),
         arg("--out", default=None, help="write here (atomically) instead of stdout"),
         arg("--check", default=None, metavar="PATH", help="exit 1 if PATH differs from the rendering"),
         config=False)
def cmd_dvc_yaml(args, cfg):
    from onis.config import read_params
    from onis.pipeline import Pipeline, render_dvc_yaml
    from onis.utils.io import atomic_write_text

    raw = read_params(args.params)
    profile = args.profile or raw.get("profile")  # not ONIS_PROFILE: dvc.yaml follows the file
    text = render_dvc_yaml(Pipeline.from_params(args.params, profile=profile), raw)
    if args.check:
        cur = open(args.check).read() if os.path.exists(args.check) else ""
        if cur != text:
            print(f"{args.check} is out of date: run `onis dvc-yaml --out {args.check}`", file=sys.stderr)
            return 1
        return 0
    if args.out:
        atomic_write_text(args.out, text)
    else:
        sys.stdout.write(text)
    return 0


@command("sync", "make DVC and Snakemake agree: `dvc commit -f` then `snakemake all --touch`",
         arg("--params", default="params.yaml"),
         arg("--profile", default=None, help="default: the profile named in params.yaml (the one dvc.yaml is for)"),
         arg("--dvc-yaml", default="dvc.yaml", help="checked to be the rendering for the profile"),
         arg("--cores", type=int, default=1), arg("--dry-run", action="store_true", help="print the commands only"),
         arg("--no-dvc", action="store_true", help="only touch Snakemake's outputs"), config=False)
def cmd_sync(args, cfg):
    """After DVC ran (or ``dvc commit -f`` recorded what Snakemake made), DVC has rewritten
    output mtimes and Snakemake would rerun; ``snakemake all --touch`` marks Snakemake's
    outputs up to date.  Both must describe the same profile: dvc.yaml is checked."""
    import shlex
    import subprocess

    from onis.config import read_params
    from onis.pipeline import Pipeline, render_dvc_yaml

    raw = read_params(args.params)
    profile = args.profile or raw.get("profile")
    if not args.no_dvc:
        want = render_dvc_yaml(Pipeline.from_params(args.params, profile=profile), raw)
        have = open(args.dvc_yaml).read() if os.path.exists(args.dvc_yaml) else ""
        if want != have:
            print(f"onis sync: {args.dvc_yaml} is not the rendering for profile {profile!r}; run "
                  f"`onis dvc-yaml --profile {profile} --out {args.dvc_yaml}` first", file=sys.stderr)
            return 2
    bindir = os.path.dirname(sys.executable)
    exe = lambda name: os.path.join(bindir, name) if os.path.exists(os.path.join(bindir, name)) else name  # noqa: E731
    cmds = []
    if not args.no_dvc:
        cmds.append([exe("dvc"), "commit", "-f"])
    cmds.append([exe("snakemake"), "all", "--touch", "--cores", str(args.cores), "--config", f"profile={profile}"])
    env = dict(os.environ)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    for c in cmds:
        print("+", shlex.join(c), flush=True)
        if not args.dry_run:
            rc = subprocess.call(c, env=env)
            if rc:
                return rc
    if not args.dry_run:   # the outputs now stand for the current params: Snakemake's stamps say so
        Pipeline.from_params(args.params, profile=profile).reset_params_stamps()
    return 0


@command("track-flush", "log the spooled MLflow runs of finished stages now (Snakemake's onsuccess / onerror "
         "run it; `dvc repro` stages start a background flush)",
         arg("--root", default=".", help="the directory holding mlruns/ (default: .)"), config=False)
def cmd_track_flush(args, cfg):
    from onis import tracking

    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    n = tracking.flush(args.root)
    left = tracking.pending(args.root)
    print(f"onis track-flush: {n} run(s) logged to MLflow" + (f", {len(left)} left in the spool" if left else ""))
    return 1 if left else 0
