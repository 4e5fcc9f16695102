"""``uav-demo``: the whole pipeline on a small built-in default (``make demo``).

Seven stages, each the project's real CLI in a child process (the console scripts next to this
interpreter), each command printed before it runs:

1. ``uav-record``: frontier-expert trajectories in a training scene into a LeRobot dataset;
2. ``uav-augment``: its left-right mirror images (and optional action noise) as a new dataset;
3. ``lerobot-edit-dataset`` (a copy without the images O4 does not read) + ``lerobot-train
   --policy.type=uav_bc``: behaviour cloning;
4. ``uav-finetune``: a short SAC fine-tune of the BC checkpoint;
5. ``uav-hub serve`` on 127.0.0.1, ``uav-hub push``/``pull`` of the dataset and a push/pull of
   the fine-tuned policy, with both pulled copies compared file by file with what was pushed;
6. ``uav-eval``: the pulled policy and the frontier baseline on a few starts of a test scene;
7. ``uav-viz``: an ``.rrd`` of one rollout of the pulled policy.

Everything goes under ``--output_dir`` (Hugging Face caches included); a rerun starts clean.
Only the Hub stage is online, and only against the loopback server. See ``docs/demo.md``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

from uav_lerobot.cli_args import parse_config
from uav_lerobot.data.features import OBSERVATION_FEATURES
from uav_lerobot.envs.observations import DEPTH, SEMANTIC, resolve_observation_keys
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.pipeline.helpers import (
    OutputDirError,
    child_env,
    dataset_size,
    display_command,
    eval_headlines,
    last_log_line,
    parse_train_losses,
    prepare_output_dir,
    tree_differences,
    tree_digest,
)

BIN = Path(sys.executable).parent
DATASET_REPO = "local/uav_expert"
HUB_DATASET_REPO = "demo/uav_expert_aug"
HUB_POLICY_REPO = "demo/uav_bc_sac"
#: Files of a local dataset that ``LeRobotDataset.push_to_hub`` does not upload.
DATASET_NOT_PUSHED = ("images/", ".cache/")


@dataclass
class DemoConfig:
    """uav-demo: record -> augment -> BC (lerobot-train) -> SAC fine-tune -> loopback Hub
    push/pull -> evaluation -> Rerun recording, on a small default (about 8 minutes on 2 CPU
    cores). Every stage is the real CLI, printed before it runs; outputs, logs and Hugging Face
    caches all go under --output_dir, which a rerun wipes (only if uav-demo wrote it). Dashes
    work too (--output-dir). See docs/demo.md."""

    output_dir: Path = Path("outputs/demo")  # everything the demo writes
    seed: int = 0  # seed of every stage (recording, training, fine-tuning, evaluation)
    scene: str = "train_1"  # training scene: recording and fine-tuning
    episodes: int = 3  # frontier-expert episodes to record
    action_noise: float = 0.05  # uav-augment --action-noise (0: mirror images only)
    observations: str = "O4"  # observation set of the BC policy (O1..O8)
    bc_steps: int = 600  # lerobot-train --steps
    bc_batch_size: int = 128  # lerobot-train --batch_size
    slim_copy: bool = True  # train on a copy without the image features the set does not read
    finetune_steps: int = 3000  # uav-finetune --steps (env steps, prefill included)
    finetune_prefill: int = 1000  # uav-finetune --prefill
    updates_per_step: float = 0.02  # uav-finetune --updates_per_step
    finetune_batch_size: int = 256  # uav-finetune --batch_size
    finetune_time_limit_s: float = 300.0  # episode time limit while fine-tuning (s)
    eval_scene: str = "test_A"  # evaluation scene (unseen in training)
    eval_starts: int = 3  # evaluation starts (evenly spread over the scene's 60)
    eval_time_limit_s: float = 300.0  # evaluation episode time limit (s of sim time)
    # The footprint shield that fine-tuning, evaluation and the rollout fly through
    # (docs/shield.md; off unless --shield.margin).
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    viz_seconds: float = 120.0  # length of the Rerun rollout (s of sim time)
    workers: int = 2  # uav-eval worker processes
    hub_port: int = 0  # loopback Hub port on 127.0.0.1 (0: any free one)
    verbose: bool = False  # stream every child's output instead of one progress line per stage


def _say(text: str) -> None:
    print(text, flush=True)  # flushed: children write to the same terminal with --verbose


class StageError(Exception):
    """A stage failed; the message names it."""


@dataclass
class Paths:
    """Where each stage writes, under the output directory."""

    root: Path

    def __post_init__(self) -> None:
        r = self.root
        self.logs = r / "logs"
        self.dataset = r / "datasets" / "uav_expert"
        self.dataset_aug = r / "datasets" / "uav_expert_aug"
        self.dataset_slim = r / "datasets" / "uav_expert_aug_slim"
        self.train = r / "train" / "uav_bc"
        self.bc_model = self.train / "checkpoints" / "last" / "pretrained_model"
        self.finetune = r / "finetune" / "bc_sac"
        self.sac_model = self.finetune / "checkpoints" / "last" / "pretrained_model"
        self.hub_data = r / "hub" / "server"
        self.pulled_dataset = r / "hub" / "pulled" / "uav_expert_aug"
        self.pulled_policy = r / "hub" / "pulled" / "uav_bc_sac"
        self.eval = r / "eval"
        self.rrd = r / "rollout.rrd"
        self.rerun_home = r / "rerun_home"
        self.summary_md = r / "summary.md"
        self.summary_json = r / "summary.json"


class Demo:
    """Runs the stages of one ``uav-demo`` call."""

    def __init__(self, cfg: DemoConfig, out: Callable[[str], None] | None = None) -> None:
        self.cfg = cfg
        self.root = Path(cfg.output_dir).absolute()
        self.p = Paths(self.root)
        self.cwd = Path.cwd()
        self.say = out or _say
        self.offline_env = child_env(os.environ, self.root)
        self.timings: dict[str, float] = {}
        self.stage_no = 0
        self.stage_name = ""
        self.tty = sys.stdout.isatty() and not cfg.verbose

    # -- running commands ---------------------------------------------------------------------
    def _log(self, name: str) -> Path:
        return self.p.logs / f"{self.stage_no}_{name}.log"

    def run(
        self,
        cmd: list[str],
        log_name: str,
        env: dict[str, str] | None = None,
        shown_env: dict[str, str] | None = None,
    ) -> str:
        """Run one command of the current stage; its output goes to a log (and the terminal with
        ``--verbose``). Raises :class:`StageError` on a non-zero exit."""
        self.say(f"  $ {display_command(cmd, self.cwd, shown_env)}")
        log = self._log(log_name)
        start = time.monotonic()
        with open(log, "ab") as fh:
            proc = subprocess.Popen(
                cmd,
                cwd=self.cwd,
                env=env or self.offline_env,
                stdin=subprocess.DEVNULL,
                stdout=None if self.cfg.verbose else fh,
                stderr=subprocess.STDOUT if not self.cfg.verbose else None,
            )
            try:
                while proc.poll() is None:
                    time.sleep(0.5)
                    if self.tty:
                        line = last_log_line(log, 70)
                        sys.stdout.write(f"\r\x1b[K  ... {time.monotonic() - start:5.0f} s  {line}")
                        sys.stdout.flush()
            except BaseException:
                proc.terminate()
                proc.wait()
                raise
            finally:
                if self.tty:
                    sys.stdout.write("\r\x1b[K")
                    sys.stdout.flush()
        if proc.returncode != 0:
            tail = "" if self.cfg.verbose else log.read_text(errors="replace")[-3000:]
            raise StageError(
                f"{log_name} exited with status {proc.returncode} "
                f"(log: {self._rel(log)})\n--- last lines of the log ---\n{tail}"
            )
        return log.read_text(errors="replace") if log.exists() else ""

    def _rel(self, path: Path) -> str:
        return display_command([str(path)], self.cwd)

    def stage(self, number: int, total: int, name: str, body: Callable[[], str]) -> None:
        """Run a stage: header, body (returns a one-line result), timing; failures name it."""
        self.stage_no, self.stage_name = number, name
        self.say(f"\n[{number}/{total}] {name}")
        start = time.monotonic()
        try:
            result = body()
        except StageError as err:
            raise StageError(f"stage {number}/{total} ({name}) failed: {err}") from None
        except Exception as err:
            raise StageError(
                f"stage {number}/{total} ({name}) failed: {type(err).__name__}: {err}"
            ) from err
        seconds = time.monotonic() - start
        self.timings[name] = seconds
        self.say(f"[{number}/{total}] {name}: done in {seconds:.0f} s. {result}")

    # -- stages ---------------------------------------------------------------------------------
    def record(self) -> str:
        c = self.cfg
        self.run(
            [
                str(BIN / "uav-record"),
                "--expert=frontier",
                f"--scene={c.scene}",
                f"--episodes={c.episodes}",
                f"--seed={c.seed}",
                f"--repo-id={DATASET_REPO}",
                f"--root={self.p.dataset}",
            ],
            "uav-record",
        )
        return dataset_size(self.p.dataset)

    def augment(self) -> str:
        self.run(
            [
                str(BIN / "uav-augment"),
                f"--repo-id={DATASET_REPO}",
                f"--root={self.p.dataset}",
                "--flip=true",
                f"--action-noise={self.cfg.action_noise}",
                f"--out-repo-id={DATASET_REPO}_aug",
                f"--out-root={self.p.dataset_aug}",
            ],
            "uav-augment",
        )
        return dataset_size(self.p.dataset_aug)

    def _require_checkpoint(self, model: Path) -> None:
        if not (model / "model.safetensors").is_file():
            raise StageError(f"no checkpoint at {self._rel(model)}")

    def train_bc(self) -> str:
        c = self.cfg
        repo, root = f"{DATASET_REPO}_aug", self.p.dataset_aug
        if c.slim_copy:
            read = resolve_observation_keys(c.observations)
            drop = [OBSERVATION_FEATURES[k] for k in (DEPTH, SEMANTIC) if k not in read]
            self.run(
                [
                    str(BIN / "lerobot-edit-dataset"),
                    f"--repo_id={repo}",
                    f"--root={root}",
                    f"--new_repo_id={repo}_slim",
                    f"--new_root={self.p.dataset_slim}",
                    "--operation.type=remove_feature",
                    f"--operation.feature_names={json.dumps(drop)}",
                ],
                "lerobot-edit-dataset",
            )
            repo, root = f"{repo}_slim", self.p.dataset_slim
        env = dict(self.offline_env, OMP_NUM_THREADS="1")
        log = self.run(
            [
                str(BIN / "lerobot-train"),
                "--policy.type=uav_bc",
                f"--policy.observations={c.observations}",
                f"--dataset.repo_id={repo}",
                f"--dataset.root={root}",
                "--dataset.use_imagenet_stats=false",
                f"--batch_size={c.bc_batch_size}",
                f"--steps={c.bc_steps}",
                f"--seed={c.seed}",
                "--policy.device=cpu",
                "--policy.push_to_hub=false",
                "--env_eval_freq=0",
                "--wandb.enable=false",
                "--num_workers=2",
                f"--log_freq={max(1, c.bc_steps // 10)}",
                f"--save_freq={c.bc_steps}",
                f"--output_dir={self.p.train}",
            ],
            "lerobot-train",
            env=env,
            shown_env={"OMP_NUM_THREADS": "1"},
        )
        self._require_checkpoint(self.p.bc_model)
        losses = parse_train_losses(log)
        self.bc_losses = losses
        loss = (
            f"L1 loss {losses[0][1]:.3f} (step {losses[0][0]}) -> {losses[-1][1]:.3f} "
            f"(step {losses[-1][0]}); "
            if losses
            else ""
        )
        return f"{loss}checkpoint {self._rel(self.p.bc_model)}"

    def finetune(self) -> str:
        c = self.cfg
        self.run(
            [
                str(BIN / "uav-finetune"),
                f"--policy.path={self.p.bc_model}",
                f"--env.scene={c.scene}",
                f"--env.time_limit_s={c.finetune_time_limit_s}",
                f"--steps={c.finetune_steps}",
                f"--prefill={c.finetune_prefill}",
                f"--updates_per_step={c.updates_per_step}",
                f"--batch_size={c.finetune_batch_size}",
                f"--buffer_size={max(c.finetune_steps, 1000)}",
                f"--log_freq={max(100, c.finetune_steps // 10)}",
                f"--save_freq={c.finetune_steps}",
                "--save_buffer=false",
                "--eval.freq=0",
                f"--seed={c.seed}",
                f"--output_dir={self.p.finetune}",
                *c.shield.flags(),
            ],
            "uav-finetune",
        )
        self._require_checkpoint(self.p.sac_model)
        curves = self._rel(self.p.finetune / "curves.png")
        return f"checkpoint {self._rel(self.p.sac_model)}, curves {curves}"

    def hub(self) -> str:
        self.p.hub_data.mkdir(parents=True, exist_ok=True)
        serve = [
            str(BIN / "uav-hub"),
            "serve",
            f"--port={self.cfg.hub_port}",
            f"--data={self.p.hub_data}",
        ]
        self.say(f"  $ {display_command(serve, self.cwd)} &")
        log = self._log("uav-hub-serve")
        with open(log, "w") as fh:
            server = subprocess.Popen(
                serve,
                cwd=self.cwd,
                env=self.offline_env,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=fh,
                text=True,
                start_new_session=True,  # Ctrl-C reaches the demo, which then stops the server
            )
        try:
            url = self._hub_url(server, log)
            env = child_env(os.environ, self.root, hub_url=url)
            shown = {"HF_ENDPOINT": url, "HF_TOKEN": "dummy", "HF_HUB_DISABLE_XET": "1"}
            py = [sys.executable, "-m", "uav_lerobot.pipeline.policy_hub"]
            self.run(
                [str(BIN / "uav-hub"), "push", f"--repo-id={HUB_DATASET_REPO}",
                 f"--root={self.p.dataset_aug}"],
                "uav-hub-push", env, shown,
            )  # fmt: skip
            self.run(
                [*py, "push", f"--repo-id={HUB_POLICY_REPO}", f"--folder={self.p.sac_model}"],
                "policy-push", env, shown,
            )  # fmt: skip
            self.run(
                [str(BIN / "uav-hub"), "pull", f"--repo-id={HUB_DATASET_REPO}",
                 f"--root={self.p.pulled_dataset}"],
                "uav-hub-pull", env, shown,
            )  # fmt: skip
            self.run(
                [*py, "pull", f"--repo-id={HUB_POLICY_REPO}",
                 f"--local-dir={self.p.pulled_policy}"],
                "policy-pull", env, shown,
            )  # fmt: skip
        finally:
            self._stop(server)
        checks = {
            "dataset": (self.p.dataset_aug, self.p.pulled_dataset, DATASET_NOT_PUSHED),
            "policy": (self.p.sac_model, self.p.pulled_policy, (".cache/",)),
        }
        counts = []
        self.hub_check: dict[str, int] = {}
        for what, (pushed, pulled, ignore) in checks.items():
            a, b = tree_digest(pushed, ignore), tree_digest(pulled)
            problems = tree_differences(a, b)
            if problems:
                raise StageError(
                    f"the pulled {what} differs from the pushed one: " + "; ".join(problems[:5])
                )
            self.hub_check[what] = len(a)
            counts.append(f"{what} {len(a)} files")
        return f"pulled copies equal the pushed ones ({', '.join(counts)}, sha256)"

    def _hub_url(self, server: subprocess.Popen, log: Path) -> str:
        assert server.stdout is not None
        line = server.stdout.readline()  # "Hub serving DIR at http://127.0.0.1:PORT (...)"
        marker = " at http://127.0.0.1:"
        if marker not in line:
            server.wait(timeout=10)
            raise StageError(
                f"uav-hub serve did not start (status {server.returncode}): "
                f"{line.strip() or log.read_text()[-2000:]}"
            )
        url = "http://127.0.0.1:" + line.split(marker, 1)[1].split()[0]
        self.say(f"  (loopback Hub listening on {url} only)")
        return url

    @staticmethod
    def _stop(server: subprocess.Popen) -> None:
        if server.poll() is None:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(timeout=10)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()
        if server.stdout is not None:
            server.stdout.close()

    def evaluate(self) -> str:
        c = self.cfg
        self.run(
            [
                str(BIN / "uav-eval"),
                "--policy=frontier",
                f"--policy.path={self.p.pulled_policy}",
                f"--scene={c.eval_scene}",
                f"--starts={c.eval_starts}",
                f"--time-limit-s={c.eval_time_limit_s}",
                f"--workers={c.workers}",
                f"--seed={c.seed}",
                f"--output-dir={self.p.eval}",
                *c.shield.flags(),
            ],
            "uav-eval",
        )
        results = json.loads((self.p.eval / "results.json").read_text())
        self.headlines = eval_headlines(results, c.eval_scene)
        return "; ".join(
            f"{r['policy']}: coverage {r['coverage_mean']:.1f} %, success {r['success_rate']:.0f} %"
            for r in self.headlines
        )

    def visualise(self) -> str:
        c = self.cfg
        env = dict(
            self.offline_env,
            XDG_CONFIG_HOME=str(self.p.rerun_home / "config"),
            XDG_DATA_HOME=str(self.p.rerun_home / "data"),
        )
        shown = {k: env[k] for k in ("XDG_CONFIG_HOME", "XDG_DATA_HOME")}
        self.run([str(BIN / "rerun"), "analytics", "disable"], "rerun-analytics", env, shown)
        self.run(
            [
                str(BIN / "uav-viz"),
                f"--policy.path={self.p.pulled_policy}",
                f"--scene={c.eval_scene}",
                "--start=0",
                f"--seconds={c.viz_seconds}",
                f"--seed={c.seed}",
                f"--save={self.p.rrd}",
                *c.shield.flags(),
            ],
            "uav-viz",
            env,
            shown,
        )
        if not self.p.rrd.is_file():
            raise StageError(f"uav-viz wrote no {self._rel(self.p.rrd)}")
        return f"{self._rel(self.p.rrd)} ({self.p.rrd.stat().st_size / 1024:.0f} KiB)"

    # -- whole run ------------------------------------------------------------------------------
    def main(self) -> dict:
        prepare_output_dir(self.root)
        self.p.logs.mkdir()
        load = os.getloadavg()[0]
        self.say(
            f"uav-demo: the whole pipeline into {self._rel(self.root)} "
            f"(1-min load average {load:.1f} on {os.cpu_count()} CPUs)"
        )
        stages = [
            ("record expert data (uav-record)", self.record),
            ("augment (uav-augment)", self.augment),
            ("behaviour cloning (lerobot-train --policy.type=uav_bc)", self.train_bc),
            ("SAC fine-tuning (uav-finetune)", self.finetune),
            ("loopback Hub push + pull (uav-hub)", self.hub),
            (f"evaluation on {self.cfg.eval_scene} (uav-eval)", self.evaluate),
            ("Rerun recording (uav-viz)", self.visualise),
        ]
        start = time.monotonic()
        for i, (name, body) in enumerate(stages, 1):
            self.stage(i, len(stages), name, body)
        total = time.monotonic() - start
        return self.summary(total, load)

    def summary(self, total: float, load_start: float) -> dict:
        p = self.p
        rel = self._rel
        load_end = os.getloadavg()[0]
        where = {
            "recorded dataset": p.dataset,
            "augmented dataset": p.dataset_aug,
            "BC checkpoint": p.bc_model,
            "fine-tuned checkpoint": p.sac_model,
            "fine-tuning curves": p.finetune / "curves.png",
            "pulled dataset": p.pulled_dataset,
            "pulled policy": p.pulled_policy,
            "evaluation tables": p.eval / "results.md",
            "evaluation results": p.eval / "results.json",
            "coverage plot": p.eval / "coverage_by_scene.png",
            "visitation maps": p.eval / "visitation",
            "Rerun recording": p.rrd,
            "logs": p.logs,
        }
        data = {
            "format": "uav-demo/1",
            "config": {k: str(v) for k, v in asdict(self.cfg).items()},
            "wall_time_s": round(total, 1),
            "stage_wall_time_s": {k: round(v, 1) for k, v in self.timings.items()},
            "load_average_1min": {"start": round(load_start, 2), "end": round(load_end, 2)},
            "bc_losses": getattr(self, "bc_losses", []),
            "hub_files_checked": getattr(self, "hub_check", {}),
            "evaluation": {"scene": self.cfg.eval_scene, "policies": self.headlines},
            "paths": {k: str(v) for k, v in where.items()},
        }
        p.summary_json.write_text(json.dumps(data, indent=2) + "\n")
        lines = [
            f"# uav-demo summary\n\nTotal wall time {total:.0f} s "
            f"(1-min load average {load_start:.1f} at the start, {load_end:.1f} at the end).\n",
            "| stage | wall time s |",
            "|---|---|",
            *(f"| {k} | {v:.0f} |" for k, v in self.timings.items()),
            "",
            f"Evaluation on {self.cfg.eval_scene}, {self.cfg.eval_starts} starts, "
            f"time limit {self.cfg.eval_time_limit_s:.0f} s:\n",
            "| policy | coverage % | time s | collision % | success % |",
            "|---|---|---|---|---|",
            *(
                f"| {r['policy']} | {r['coverage_mean']:.1f} ± {r['coverage_std']:.1f} | "
                f"{r['time_mean']:.1f} | {r['collision_rate']:.0f} | {r['success_rate']:.0f} |"
                for r in self.headlines
            ),
            "",
            "| what | where |",
            "|---|---|",
            *(f"| {k} | `{rel(v)}` |" for k, v in where.items()),
        ]
        p.summary_md.write_text("\n".join(lines) + "\n")
        say = self.say
        say(
            f"\nuav-demo finished in {total:.0f} s ({total / 60:.1f} min; 1-min load average "
            f"{load_start:.1f} at the start, {load_end:.1f} at the end).\n"
        )
        say("\n".join(lines[1:]))
        say(f"\nsummary: {rel(p.summary_md)} and {rel(p.summary_json)}")
        say(f"open the rollout with: {rel(BIN / 'rerun')} {rel(p.rrd)}")
        return data


def run_demo(cfg: DemoConfig) -> dict:
    """Run the whole pipeline; returns the summary (also in ``OUTPUT/summary.json``)."""
    return Demo(cfg).main()


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``uav-demo``."""
    cfg = parse_config(DemoConfig, sys.argv[1:] if argv is None else argv, prog="uav-demo")
    try:
        run_demo(cfg)
    except (StageError, OutputDirError) as err:
        print(f"\nuav-demo: {err}", file=sys.stderr, flush=True)
        raise SystemExit(1) from None
    except KeyboardInterrupt:
        print("\nuav-demo: interrupted", file=sys.stderr)
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
