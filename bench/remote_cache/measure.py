#!/usr/bin/env python3
"""The shared remote cache and sharded batches, measured against a real S3-protocol server on
loopback (moto's server; boto3 and moto from .ci/requirements-python.txt).

1. The reference scenario (examples/t_intersection.isl, its own grid unless --grid-scale):
   - cold, local directory only (no remote);
   - cold against an empty bucket (the same solves, plus compressing and uploading);
   - a local hit (the same local directory again);
   - a second machine's first run: an empty local directory against the warm bucket.
   Wall times, bytes down and up, the compression ratio.
2. A 20-file rule library generated from examples/crossing_2d.isl and examples/dubins_merge.isl
   (other priorities, departure windows, speeds) verified as `--shard I/4` for I = 1..4, each
   shard with its own local directory, all sharing one bucket: offline solves in total against
   the distinct offline tubes (an unsharded run with one cache), and the merged summary.

    python3 bench/remote_cache/measure.py [--islc target/release/islc] [--grid-scale F] [--json OUT]
"""

import argparse
import itertools
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import boto3
from moto.server import ThreadedMotoServer

REPO = pathlib.Path(__file__).resolve().parents[2]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env_for(endpoint, local):
    env = {k: v for k, v in os.environ.items() if not k.startswith("AWS_") and k != "ISLC_CACHE_URL"}
    env.update(
        AWS_ACCESS_KEY_ID="testing",
        AWS_SECRET_ACCESS_KEY="testing",
        AWS_DEFAULT_REGION="us-east-1",
        AWS_ENDPOINT=endpoint,
        AWS_ALLOW_HTTP="true",
        ISLC_CACHE_DIR=str(local),
        NO_COLOR="1",
    )
    return env


def run(args, env):
    t = time.perf_counter()
    p = subprocess.run(args, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if p.returncode not in (0, 3):
        sys.exit(f"{' '.join(args)} failed ({p.returncode}):\n{p.stderr}")
    return wall, json.loads(p.stdout)


def offline_solves(reports):
    return sum(
        1
        for r in reports
        for v in r["vehicles"]
        for p in v["passes"]
        if p["kind"] == "offline" and not p["cached"]
    )


def library(dir):
    """20 variants: crossing_2d (priority, B's window, speed: 8) and dubins_merge (the six
    priority orders, two departure windows of M: 12)."""
    files = []
    base = (REPO / "examples" / "crossing_2d.isl").read_text()
    for (speed, s), (order, o), (window, w) in itertools.product(
        [("1.5", "fast"), ("1.2", "slow")], [("A > B", "ab"), ("B > A", "ba")], [("3 s", "w3"), ("2 s", "w2")]
    ):
        text = (
            base.replace("priority A > B;", f"priority {order};")
            .replace("depart in [0 s, 3 s]", f"depart in [0 s, {window}]")
            .replace("max_speed = 1.5 m/s", f"max_speed = {speed} m/s")
        )
        if order == "B > A":
            text = text.replace(
                "spec eventually exit_a and always horizontal;",
                "spec eventually exit_a and always horizontal and always not conflict(higher);",
            ).replace("spec ◇ exit_b ∧ □ vertical ∧ □ ¬conflict(higher);", "spec ◇ exit_b ∧ □ vertical;")
        files.append((dir / f"crossing_{s}_{o}_{w}.isl", text))
    base = (REPO / "examples" / "dubins_merge.isl").read_text()
    for order, (window, w) in itertools.product(
        itertools.permutations(["M", "R", "S"]), [("0.4 s", "w04"), ("0.8 s", "w08")]
    ):
        avoid = {v: "" if v == order[0] else " and always not conflict(higher)" for v in order}
        text = (
            base.replace("priority M > R > S;", f"priority {' > '.join(order)};")
            .replace("depart in [0 s, 0.4 s]", f"depart in [0 s, {window}]")
            .replace("spec eventually[0 s, 5 s] goal and always roads;", f"spec eventually[0 s, 5 s] goal and always roads{avoid['M']};")
            .replace("spec eventually goal and always roads and always not conflict(M);", f"spec eventually goal and always roads{avoid['R']};")
            .replace("spec eventually goal and always roads and always not conflict(higher);", f"spec eventually goal and always roads{avoid['S']};")
        )
        files.append((dir / f"merge_{''.join(order).lower()}_{w}.isl", text))
    for path, text in files:
        path.write_text(text)
    return [p for p, _ in files]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--islc", default=str(REPO / "target" / "release" / "islc"))
    ap.add_argument("--grid-scale", type=float)
    ap.add_argument("--json")
    ap.add_argument("--library-only", action="store_true", help="skip the reference scenario")
    ap.add_argument("--repeat", type=int, default=1, help="local hits and warm-remote first runs (fresh machines) to measure; the median is reported")
    a = ap.parse_args()
    port = free_port()
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    endpoint = f"http://127.0.0.1:{port}"
    s3 = boto3.client(
        "s3", endpoint_url=endpoint, aws_access_key_id="testing", aws_secret_access_key="testing", region_name="us-east-1"
    )
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        # 1. The reference scenario.
        s3.create_bucket(Bucket="ref")
        example = str(REPO / "examples" / "t_intersection.isl")
        extra = ["--grid-scale", str(a.grid_scale)] if a.grid_scale else []

        def ref(local, cache, name):
            args = [a.islc, "verify", example, "--cache", cache, "--out", str(tmp / name), "--quiet", "--format", "json"]
            wall, report = run(args + extra, env_for(endpoint, local))
            print(f"  {name:<24} {wall:8.1f} s  {json.dumps(report['cache'].get('remote', {}))}", flush=True)
            # The results (3.9 GB on the full grid) are not what is measured.
            shutil.rmtree(tmp / name, ignore_errors=True)
            return wall, report

        if not a.library_only:
            print("reference scenario:", flush=True)
            cold_local, _ = ref(tmp / "only-local", str(tmp / "only-local"), "cold-local-only")
            cold, r_cold = ref(tmp / "machine1", "s3://ref/islc", "cold-with-remote")
            hits, warms = [], []
            for i in range(a.repeat):
                hits.append(ref(tmp / "machine1", "s3://ref/islc", f"local-hit-{i + 1}"))
                warms.append(ref(tmp / f"machine{i + 2}", "s3://ref/islc", f"warm-remote-first-run-{i + 1}"))
            median = lambda runs: sorted(runs, key=lambda r: r[0])[len(runs) // 2]
            hit, r_hit = median(hits)
            warm, r_warm = median(warms)
            up = r_cold["cache"]["remote"]
            down = r_warm["cache"]["remote"]
            out["reference"] = {
                "cold_local_only_s": cold_local,
                "cold_with_remote_s": cold,
                "local_hit_s": hit,
                "local_hit_runs_s": [w for w, _ in hits],
                "warm_remote_first_run_s": warm,
                "warm_remote_runs_s": [w for w, _ in warms],
                "warm_over_local_hit": warm / hit,
                "warm_over_cold": warm / cold_local,
                "uploaded_raw_bytes": up["uploaded_raw_bytes"],
                "uploaded_bytes": up["uploaded_bytes"],
                "compression_ratio": up["uploaded_raw_bytes"] / max(up["uploaded_bytes"], 1),
                "downloaded_bytes": down["downloaded_bytes"],
                "downloads": down["hits"],
                "prefetched": down.get("prefetched", 0),
                "warm_run_solves": offline_solves([r_warm]),
                # What a second run still computes (not from any cache).
                "local_hit_uncached_passes": [
                    (v["name"], p["kind"], round(p["seconds"], 1)) for v in r_hit["vehicles"] for p in v["passes"] if not p["cached"]
                ],
            }
        # 2. The rule library in four shards against one bucket.
        lib = tmp / "lib"
        lib.mkdir()
        files = library(lib)
        pattern = str(lib / "*.isl")
        wall, whole = run(
            [a.islc, "verify", pattern, "--cache", str(tmp / "one-cache"), "--out", str(tmp / "whole"), "--quiet", "--format", "json"],
            env_for(endpoint, tmp / "one-cache"),
        )
        distinct = offline_solves([f["report"] for f in whole["files"] if f.get("report")])
        s3.create_bucket(Bucket="lib")
        solves, summaries, shard_walls = 0, [], []
        for i in range(1, 5):
            w, s = run(
                [a.islc, "verify", pattern, "--shard", f"{i}/4", "--cache", "s3://lib/islc", "--out", str(tmp / "sharded"), "--quiet", "--format", "json"],
                env_for(endpoint, tmp / f"runner{i}"),
            )
            shard_walls.append(w)
            solves += offline_solves([f["report"] for f in s["files"] if f.get("report")])
            path = tmp / f"shard-{i}.json"
            path.write_text(json.dumps(s))
            summaries.append(str(path))
        merged = subprocess.run([a.islc, "merge-summaries", *summaries], capture_output=True, text=True)
        m = json.loads(merged.stdout)
        out["library"] = {
            "files": len(files),
            "shards": 4,
            "files_per_shard": [sum(1 for p in m["partition"] if p == i) for i in range(1, 5)],
            "distinct_offline_tubes": distinct,
            "offline_solves_over_shards": solves,
            "shard_wall_s": shard_walls,
            "unsharded_wall_s": wall,
            "merged_exit_code": m["exit_code"],
            "merged_matches_unsharded": [(f["input"].split("/")[-1], f["exit_code"]) for f in m["files"]]
            == [(f["input"].split("/")[-1], f["exit_code"]) for f in whole["files"]],
        }
    server.stop()
    print(json.dumps(out, indent=2))
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
