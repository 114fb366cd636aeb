"""The shared remote tube cache against a real S3-protocol server on loopback (moto's server).

Every run is the release binary with its own local cache directory (a separate machine), all
sharing one bucket: the second machine solves nothing; a server killed mid-run, a damaged
object, two concurrent writers, a bucket that does not exist and a server that is not there
never fail a run (W0507, W0508), and what could not be uploaded is uploaded when the remote
returns. Nothing here reaches beyond 127.0.0.1.
"""

import json
import os
import socket
import subprocess
import time
import urllib.request
import uuid

import boto3
import pytest
from moto.server import ThreadedMotoServer

from conftest import ISLC, REPO

COARSE = "x=11,y=11,theta=11,delta=5,v=5"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class S3:
    """A moto server on a loopback port, with a boto3 client and one bucket."""

    def __init__(self, port=None, bucket=None):
        self.port = port or free_port()
        self.server = ThreadedMotoServer(ip_address="127.0.0.1", port=self.port, verbose=False)
        self.server.start()
        self.endpoint = f"http://127.0.0.1:{self.port}"
        self.client = boto3.client(
            "s3",
            endpoint_url=self.endpoint,
            aws_access_key_id="testing",
            aws_secret_access_key="testing",
            region_name="us-east-1",
        )
        # moto keeps one state per process: a bucket of its own per test.
        self.bucket = bucket or f"tubes-{uuid.uuid4().hex[:12]}"
        self.url = f"s3://{self.bucket}/lib"
        self.client.create_bucket(Bucket=self.bucket)

    def objects(self):
        r = self.client.list_objects_v2(Bucket=self.bucket, Prefix="lib/")
        return {o["Key"]: o["Size"] for o in r.get("Contents", [])}

    def stop(self):
        self.server.stop()


@pytest.fixture
def s3():
    server = S3()
    yield server
    try:
        server.stop()
    except Exception:
        pass


def env_for(endpoint, local, keys=("testing", "testing")):
    env = dict(os.environ)
    for k in list(env):
        if k.startswith("AWS_") or k in ("ISLC_CACHE_URL",):
            del env[k]
    env.update(
        AWS_ACCESS_KEY_ID=keys[0],
        AWS_SECRET_ACCESS_KEY=keys[1],
        AWS_DEFAULT_REGION="us-east-1",
        AWS_ENDPOINT=endpoint,
        AWS_ALLOW_HTTP="true",
        ISLC_CACHE_DIR=str(local),
        NO_COLOR="1",
    )
    return env


def verify(tmp_path, s3, local, example="crossing_2d.isl", grid=None, url=None, endpoint=None, wait=True, keys=("testing", "testing")):
    endpoint = endpoint or s3.endpoint
    url = url or s3.url
    out = tmp_path / f"out-{local.name}"
    args = [ISLC, "verify", str(REPO / "examples" / example), "--cache", url, "--out", str(out), "--quiet", "--format", "json"]
    if grid:
        args += ["--grid", grid]
    p = subprocess.Popen(args, env=env_for(endpoint, local, keys), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not wait:
        return p
    stdout, stderr = p.communicate(timeout=600)
    return p.returncode, (json.loads(stdout) if stdout.strip() else None), stderr


def passes(report):
    return [p for v in report["vehicles"] for p in v["passes"]]


def verdicts(report):
    return [(v["name"], v["feasible"], v["entry_fraction"]) for v in report["vehicles"]]


def test_a_second_machine_reads_every_tube_from_the_bucket(tmp_path, s3):
    code1, r1, err1 = verify(tmp_path, s3, tmp_path / "machine1")
    assert code1 == 0, err1
    assert any(not p["cached"] for p in passes(r1))
    uploaded = s3.objects()
    assert uploaded and all(k.endswith(".tube.zst") for k in uploaded)
    code2, r2, err2 = verify(tmp_path, s3, tmp_path / "machine2")
    assert code2 == 0, err2
    assert all(p["cached"] for p in passes(r2)), "the second machine solves nothing"
    assert verdicts(r2) == verdicts(r1)
    remote = r2["cache"]["remote"]
    assert remote["url"] == s3.url and remote["hits"] == len(uploaded) and remote["uploads"] == 0, remote
    assert remote["downloaded_bytes"] == sum(uploaded.values())
    assert r1["cache"]["remote"]["uploaded_raw_bytes"] > r1["cache"]["remote"]["uploaded_bytes"], "compressed"
    assert not r2["warnings"]
    assert s3.objects() == uploaded, "nothing uploaded twice"


def test_the_server_killed_mid_run_is_a_warning_and_the_uploads_follow_when_it_returns(tmp_path, s3):
    local = tmp_path / "machine"
    p = verify(tmp_path, s3, local, example="t_intersection.isl", grid=COARSE, wait=False)
    deadline = time.time() + 300
    while not s3.objects() and time.time() < deadline and p.poll() is None:
        time.sleep(0.05)
    assert s3.objects(), "an upload happened before the kill"
    s3.stop()
    stdout, stderr = p.communicate(timeout=600)
    report = json.loads(stdout)
    assert p.returncode in (0, 3), stderr
    assert any(w.startswith("W0507") for w in report["warnings"]), report["warnings"]
    assert report["cache"]["remote"]["unavailable"]
    pending = sorted(os.listdir(local / ".pending-upload"))
    assert pending, "entries written after the kill are remembered"

    # The remote returns (a fresh, empty server on the same port): the next run uploads them.
    back = S3(port=s3.port, bucket=s3.bucket + "-back")
    try:
        code, again, err = verify(tmp_path, back, local, example="t_intersection.isl", grid=COARSE)
        assert code == p.returncode, err
        assert verdicts(again) == verdicts(report)
        assert not any(w.startswith("W0507") for w in again["warnings"]), again["warnings"]
        names = {k.split("/")[-1] for k in back.objects()}
        assert {f"{e}.zst" for e in pending} <= names
        assert not os.listdir(local / ".pending-upload")
    finally:
        back.stop()


def test_damaged_objects_are_replaced_and_never_read_as_tubes(tmp_path, s3):
    code1, r1, _ = verify(tmp_path, s3, tmp_path / "m1")
    assert code1 == 0
    keys = sorted(s3.objects())
    assert len(keys) >= 3
    good = {k: s3.client.get_object(Bucket=s3.bucket, Key=k)["Body"].read() for k in keys}
    # Garbage; a truncated frame; one flipped byte in the middle (the frame's checksum fails).
    s3.client.put_object(Bucket=s3.bucket, Key=keys[0], Body=b"not a tube")
    s3.client.put_object(Bucket=s3.bucket, Key=keys[1], Body=good[keys[1]][: len(good[keys[1]]) // 2])
    flipped = bytearray(good[keys[2]])
    flipped[len(flipped) // 2] ^= 0x40
    s3.client.put_object(Bucket=s3.bucket, Key=keys[2], Body=bytes(flipped))

    code2, r2, err2 = verify(tmp_path, s3, tmp_path / "m2")
    assert code2 == 0, err2
    assert verdicts(r2) == verdicts(r1), "a damaged object never changes a verdict"
    damaged = [w for w in r2["warnings"] if w.startswith("W0508")]
    assert len(damaged) == 3, r2["warnings"]
    # Each was deleted and, its tube recomputed, uploaded again: a third machine reads all.
    code3, r3, _ = verify(tmp_path, s3, tmp_path / "m3")
    assert code3 == 0
    assert all(p["cached"] for p in passes(r3))
    assert not r3["warnings"]


def test_two_concurrent_writers_of_the_same_tubes(tmp_path, s3):
    procs = [verify(tmp_path, s3, tmp_path / f"w{i}", example="dubins_merge.isl", wait=False) for i in (1, 2)]
    results = [p.communicate(timeout=600) for p in procs]
    codes = [p.returncode for p in procs]
    assert codes[0] == codes[1] and codes[0] in (0, 3), [r[1] for r in results]
    reports = [json.loads(r[0]) for r in results]
    assert verdicts(reports[0]) == verdicts(reports[1])
    assert all(not w.startswith(("W0507", "W0508")) for r in reports for w in r["warnings"]), [r["warnings"] for r in reports]
    code, r3, _ = verify(tmp_path, s3, tmp_path / "reader", example="dubins_merge.isl")
    assert code == codes[0]
    assert all(p["cached"] for p in passes(r3)), "one complete object per key"
    assert not r3["warnings"]


@pytest.mark.parametrize("where", ["no such bucket", "no server"])
def test_an_unusable_remote_never_fails_a_run(tmp_path, s3, where):
    if where == "no such bucket":
        endpoint, url = s3.endpoint, "s3://no-such-bucket/lib"
    else:
        endpoint, url = f"http://127.0.0.1:{free_port()}", s3.url
    started = time.time()
    code, r, err = verify(tmp_path, s3, tmp_path / "m", url=url, endpoint=endpoint)
    assert code == 0, err
    assert [w for w in r["warnings"] if w.startswith("W0507")], r["warnings"]
    assert time.time() - started < 60, "an unreachable remote costs seconds, not minutes"
    # The local directory still works: the next run with the same one solves nothing.
    code, again, _ = verify(tmp_path, s3, tmp_path / "m", url=url, endpoint=endpoint)
    assert all(p["cached"] for p in passes(again))


def test_a_bucket_without_permission_never_fails_a_run(tmp_path, s3):
    """Credentials that may list the bucket but not read or write it (moto enforcing IAM)."""
    iam = boto3.client(
        "iam", endpoint_url=s3.endpoint, aws_access_key_id="testing", aws_secret_access_key="testing", region_name="us-east-1"
    )

    def auth(count):
        # moto's server: the next `count` requests unauthenticated, then IAM is enforced.
        req = urllib.request.Request(f"{s3.endpoint}/moto-api/reset-auth", data=count, method="POST", headers={"Content-Type": "text/plain"})
        urllib.request.urlopen(req)

    auth(b"4")
    try:
        iam.create_user(UserName="ci")
        policy = {"Version": "2012-10-17", "Statement": [{"Effect": "Allow", "Action": ["s3:ListBucket"], "Resource": "*"}]}
        iam.put_user_policy(UserName="ci", PolicyName="list-only", PolicyDocument=json.dumps(policy))
        k = iam.create_access_key(UserName="ci")["AccessKey"]
        keys = (k["AccessKeyId"], k["SecretAccessKey"])
        code, r, err = verify(tmp_path, s3, tmp_path / "m", keys=keys)
        assert code == 0, err
        w = [w for w in r["warnings"] if w.startswith("W0507")]
        assert w and ("Access Denied" in w[0] or "403" in w[0]), r["warnings"]
        assert r["cache"]["remote"]["unavailable"]
    finally:
        auth(b"inf")
    assert s3.objects() == {}, "nothing was written"


def run_test_store(env, cache):
    p = subprocess.run([ISLC, "cache", "test-store", "--cache", cache, "--format", "json"], env=env, capture_output=True, text=True, timeout=120)
    return p.returncode, json.loads(p.stdout), p.stderr


def test_the_bucket_passes_the_store_suite_and_a_read_only_one_does_not(tmp_path, s3):
    """`islc cache test-store`: the suite every backend passes in the Rust tests, against moto."""
    code, doc, err = run_test_store(env_for(s3.endpoint, tmp_path / "m"), s3.url)
    assert code == 0 and doc["ok"] and doc["error"] is None, (doc, err)
    assert s3.objects() == {}, "the scratch prefix is cleaned up"
    # A local directory passes the same suite.
    code, doc, _ = run_test_store(env_for(s3.endpoint, tmp_path / "m"), str(tmp_path / "dir-store"))
    assert code == 0 and doc["ok"], doc
    # A bucket that is not there fails it, with the reason.
    code, doc, _ = run_test_store(env_for(s3.endpoint, tmp_path / "m"), "s3://no-such-bucket/p")
    assert code == 1 and not doc["ok"] and "fail" in doc["error"], doc
