"""Ray scenarios for tests/test_ray.py, run inside a loopback-only network namespace
(scripts/loopback_netns.sh): start a real two-node Ray cluster on 127.0.0.1 (head and
worker as separate `ray start` processes, one CPU each, fixed ports), run database
evaluations on it, write what happened to OUT/report.json, and stop the cluster.

    python tests/ray_scenarios.py OUT DB

OUT receives one run directory per scenario; DB is a grasp database on built-in objects
(the same inputs test_ray.py evaluates in-process for comparison).
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import trimesh
from pfc_rs import graspdb, ray_executor
from pfc_rs.graspdb import Grasp
from pfc_rs.grid import ErrorModel, evaluate, read_run

HEAD = "127.0.0.1:6390"
#: Fixed ports (the namespace has only lo, so nothing else can clash with them).
HEAD_PORTS = [
    "--port",
    "6390",
    "--node-manager-port",
    "6391",
    "--object-manager-port",
    "6392",
    "--dashboard-agent-listen-port",
    "6394",
    "--dashboard-agent-grpc-port",
    "6395",
    "--metrics-export-port",
    "6396",
    "--runtime-env-agent-port",
    "6397",
    "--min-worker-port",
    "6400",
    "--max-worker-port",
    "6499",
]
WORKER_PORTS = [
    "--node-manager-port",
    "6381",
    "--object-manager-port",
    "6382",
    "--dashboard-agent-listen-port",
    "6384",
    "--dashboard-agent-grpc-port",
    "6385",
    "--metrics-export-port",
    "6386",
    "--runtime-env-agent-port",
    "6387",
    "--min-worker-port",
    "6500",
    "--max-worker-port",
    "6599",
]

#: The box database (API scenarios): palm down on a 60 x 60 x 120 mm box, 11 x 11 x 11 poses.
DOWN = [0.0, 1.0, 0.0, 0.0]
BOX_MODEL = ErrorModel.grid(10, 2, 20, 4)
N_BOX_GRASPS = 6


def box():
    b = trimesh.creation.box((0.06, 0.06, 0.12))
    b.apply_translation((0.0, 0.0, -0.06))
    return b


def box_grasps(n: int = N_BOX_GRASPS) -> list[dict]:
    return [
        Grasp.from_pose(
            grasp_id=f"g{k}",
            position_m=[0.003 * k, -0.002 * k, 0.05],
            quaternion_wxyz=DOWN,
            dofs=[0.1 * (k % 3), 0.05 * k, 0.05 * k, 0.0],
        )
        for k in range(n)
    ]


def bad_grasps() -> list:
    """Two grasps, the second with a zero quaternion set after validation (as a record
    corrupted in memory): only the core refuses it, on whichever process runs it."""
    bad = box_grasps(2)
    bad[1].pregrasp_quaternion_wxyz = (0.0, 0.0, 0.0, 0.0)
    return bad


#: The lift scenario: a 8 cm cube, two top-down grasps, two trials each.
LIFT_TRIALS = 2


def lift_items() -> list:
    """``[(object_id, GraspObject, [records])]`` for :func:`pfc_rs.lift.lift_grasps`."""
    import math

    from pfc_rs.pipeline import GraspObject, look_at_grasp

    cube = GraspObject.from_mesh(trimesh.creation.box((0.08, 0.08, 0.08)), "cube", up=[0.0, 0.0, 1.0])
    grasps = []
    for k, roll in enumerate((0.0, math.pi / 2)):
        grasps.append(
            look_at_grasp(
                [0.0, 0.0, 0.04], [0, 0, 1], roll_rad=roll, standoff_m=0.01, grasp_id=f"cube_top{k}", object_id="cube"
            )
        )
    return [("cube", cube, grasps)]


SIGINT_DRIVER = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
import ray_scenarios as sc
sc.evaluate("barrett", sc.box(), sc.box_grasps(), sc.BOX_MODEL, out_dir=sys.argv[1], executor="ray", address=sc.HEAD,
            poses_per_task=300, progress=False)
"""


def _ray_cli() -> str:
    return str(Path(sys.executable).with_name("ray"))


def _in_this_netns(pid: int) -> bool:
    try:
        return os.readlink(f"/proc/{pid}/ns/net") == os.readlink("/proc/self/ns/net")
    except OSError:
        return False


def busy_workers() -> list[int]:
    """Ray worker processes of this namespace's cluster that are executing a grid task
    (Ray titles a worker `ray::<function>` while it runs one)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
        except OSError:
            continue
        if cmd.startswith("ray::_grid_task") and _in_this_netns(int(d.name)):
            out.append(int(d.name))
    return sorted(out)


def namespace_processes() -> list[int]:
    """Every other process in this network namespace: the cluster's."""
    me = os.getpid()
    return [
        int(d.name)
        for d in Path("/proc").iterdir()
        if d.name.isdigit() and int(d.name) != me and _in_this_netns(int(d.name))
    ]


def stop_cluster() -> None:
    """Stops this namespace's cluster (not `ray stop`, which stops every Ray on the machine)."""
    for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 2.0)):
        for pid in namespace_processes():
            try:
                os.kill(pid, sig)
            except OSError:
                pass
        deadline = time.time() + wait_s
        while time.time() < deadline and namespace_processes():
            time.sleep(0.05)
            for pid in namespace_processes():  # reap our own children
                try:
                    os.waitpid(pid, os.WNOHANG)
                except ChildProcessError:
                    pass


def start_cluster(temp_dir: str) -> None:
    common = [
        "--num-cpus",
        "1",
        "--node-ip-address",
        "127.0.0.1",
        "--disable-usage-stats",
        "--object-store-memory",
        str(100 * 2**20),
    ]
    subprocess.run(
        [_ray_cli(), "start", "--head", "--include-dashboard", "false", "--temp-dir", temp_dir, *common, *HEAD_PORTS],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    subprocess.run(
        [_ray_cli(), "start", "--address", HEAD, *common, *WORKER_PORTS], check=True, stdout=subprocess.DEVNULL
    )


def main() -> None:
    out, db = Path(sys.argv[1]), Path(sys.argv[2])
    # Token authentication (Ray's default) with a throwaway token for this cluster only.
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    temp_dir = tempfile.mkdtemp(prefix="pfcray", dir="/tmp")  # short: Ray's socket paths must fit 107 bytes
    report: dict = {}
    try:
        start_cluster(temp_dir)
        import ray

        ray.init(address=HEAD, logging_level="ERROR")
        nodes = [n for n in ray.nodes() if n["Alive"]]
        report["nodes"] = [{"ip": n["NodeManagerAddress"], "cpus": n["Resources"].get("CPU")} for n in nodes]

        # 1. A plain run, one task per grasp.
        t = time.perf_counter()
        evaluate("barrett", box(), box_grasps(), BOX_MODEL, out_dir=out / "plain", executor="ray", progress=False)
        report["plain_s"] = time.perf_counter() - t
        report["plain_stats"] = {k: (len(v) if isinstance(v, set) else v) for k, v in ray_executor.last_run.items()}

        # 2. A worker process killed mid-task (SIGKILL) as soon as the first chunk is back;
        # grids in two chunks per grasp, so the kill also hits a half-finished grasp.
        killed: list[int] = []

        def kill_one(done: int, total: int) -> None:
            if killed:
                return
            deadline = time.time() + 10
            while time.time() < deadline:
                pids = busy_workers()
                if pids:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                    return
                time.sleep(0.01)

        evaluate(
            "barrett",
            box(),
            box_grasps(),
            BOX_MODEL,
            out_dir=out / "killed",
            executor="ray",
            poses_per_task=700,
            progress=kill_one,
        )
        report["killed_pids"] = killed

        # 3. Interrupted after two grasps (an exception from the progress callback, as from
        # Ctrl-C), then resumed on the cluster.
        class Stop(Exception):
            pass

        def stop_after_two(done: int, total: int) -> None:
            if done >= 2 * len(BOX_MODEL):
                raise Stop

        try:
            evaluate(
                "barrett",
                box(),
                box_grasps(),
                BOX_MODEL,
                out_dir=out / "resumed",
                executor="ray",
                progress=stop_after_two,
            )
            report["interrupted"] = False
        except Stop:
            report["interrupted"] = True
        report["done_before_resume"] = read_run(out / "resumed")[0].height
        evaluate("barrett", box(), box_grasps(), BOX_MODEL, out_dir=out / "resumed", executor="ray", progress=False)

        # 3c. A real Ctrl-C (SIGINT) of a driver in another process: it stops, the cluster's
        # workers are freed (no task left running), and a resumed run completes.
        ray.shutdown()
        driver = subprocess.Popen(
            [sys.executable, "-c", SIGINT_DRIVER, str(out / "sigint")], stderr=subprocess.PIPE, text=True
        )
        manifest = out / "sigint" / "manifest.jsonl"
        deadline = time.time() + 120
        while time.time() < deadline and not (manifest.exists() and manifest.read_text().strip()):
            time.sleep(0.02)
        driver.send_signal(signal.SIGINT)
        _, err = driver.communicate(timeout=60)
        report["sigint_rc"] = driver.returncode
        report["sigint_keyboard_interrupt"] = "KeyboardInterrupt" in err
        # Ray's own C++ core can abort while it processes replies of tasks cancelled at the
        # interrupt (seen about 1 run in 20 with Ray 2.61: a fatal stack in _raylet.so from
        # ClientCallImpl<PushTaskReply>::OnReplyReceived; cf. ray-project/ray#63663).
        report["sigint_ray_core_abort"] = "_raylet.so" in err
        report["sigint_stderr_tail"] = err[-1500:]
        (out / "sigint_stderr.txt").write_text(err)
        report["sigint_done"] = read_run(out / "sigint")[0].height
        deadline = time.time() + 20
        while time.time() < deadline and busy_workers():
            time.sleep(0.1)
        report["sigint_busy_after"] = len(busy_workers())
        ray.init(address=HEAD, logging_level="ERROR")
        evaluate("barrett", box(), box_grasps(), BOX_MODEL, out_dir=out / "sigint", executor="ray", progress=False)

        # 3b. Started in-process (half the grasps), finished on the cluster.
        evaluate("barrett", box(), box_grasps()[: N_BOX_GRASPS // 2], BOX_MODEL, out_dir=out / "mixed", progress=False)
        evaluate("barrett", box(), box_grasps(), BOX_MODEL, out_dir=out / "mixed", executor="ray", progress=False)
        report["mixed_ray_tasks"] = ray_executor.last_run["tasks"]

        # 4. A bad grasp (zero quaternion): the worker's error reaches the driver as the
        # same exception a local run raises, and the run stops.
        bad = bad_grasps()
        try:
            evaluate("barrett", box(), bad, BOX_MODEL, out_dir=out / "bad", executor="ray", progress=False)
            report["bad_grasp_error"] = None
        except Exception as e:  # noqa: BLE001 - the test checks the type and message
            report["bad_grasp_error"] = [type(e).__name__, str(e)]
        ray.shutdown()

        # 5. The command line: two objects of a database, through `pfc evaluate --ray`.
        t = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pfc_rs",
                "evaluate",
                str(db),
                "--out",
                str(out / "cli"),
                "--grid",
                "10",
                "5",
                "20",
                "10",
                "--ray",
                HEAD,
                "-q",
            ],
            check=True,
        )
        report["cli_s"] = time.perf_counter() - t
        # Again with a bare --ray (the address from RAY_ADDRESS): resumes, recomputes nothing.
        manifests = {p: p.read_text() for p in (out / "cli" / "grid").glob("*/manifest.jsonl")}
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pfc_rs",
                "evaluate",
                str(db),
                "--out",
                str(out / "cli"),
                "--grid",
                "10",
                "5",
                "20",
                "10",
                "--ray",
                "-q",
            ],
            check=True,
            env=dict(os.environ, RAY_ADDRESS=HEAD),
        )
        report["cli_rerun_unchanged"] = len(manifests) == 2 and all(p.read_text() == t for p, t in manifests.items())
        report["n_grasps_db"] = len(graspdb.read_database(db))

        # 6. The lift test in MuJoCo, one grasp per task (skipped without MuJoCo).
        try:
            from pfc_rs import lift

            ray.init(address=HEAD, logging_level="ERROR")
            t = time.perf_counter()
            lift.lift_grasps(
                lift_items(),
                n_trials=LIFT_TRIALS,
                out_dir=out / "lift",
                executor="ray",
                progress=False,
                cache=out / "lift_cache",
            )
            report["lift_s"] = time.perf_counter() - t
            ray.shutdown()
        except ImportError as e:
            report["lift_skipped"] = str(e)
    finally:
        (out / "report.json").write_text(json.dumps(report, indent=2))
        stop_cluster()
        shutil.rmtree(temp_dir, ignore_errors=True)


if __name__ == "__main__":
    main()
