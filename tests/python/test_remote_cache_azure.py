"""The shared remote tube cache's Azure Blob backend against Azurite on loopback.

Azurite (Microsoft's Azure Storage emulator, npm package `azurite`, pinned in
tests/azurite/package-lock.json and installed by .ci/python.sh with `npm ci`) serves the
well-known development account `devstoreaccount1` on a free port of 127.0.0.1. islc reaches it
through object_store's emulator mode (`AZURE_STORAGE_USE_EMULATOR=true`, the endpoint in
`AZURITE_BLOB_STORAGE_URL`, the account's well-known key by default), as `az://container/lib`.
The tests' own requests (creating the container, listing, reading and damaging blobs) are
Shared Key-signed with the standard library: no Azure SDK.

Every run is the release binary with its own local cache directory (a separate machine), all
sharing one container: the second machine solves nothing; a damaged blob never changes a
verdict (W0508); Azurite stopped never fails a run (W0507), and what could not be uploaded is
uploaded, once, when it is back. Nothing here reaches beyond 127.0.0.1 (telemetry is off).
"""

import base64
import email.utils
import hashlib
import hmac
import http.client
import json
import os
import shutil
import socket
import subprocess
import time
import urllib.parse
import uuid
import xml.etree.ElementTree as ET

import pytest

from conftest import ISLC, REPO
from test_remote_cache import COARSE, free_port, passes, verdicts

# The emulator's well-known account and key (public; object_store's default in emulator mode).
ACCOUNT = "devstoreaccount1"
KEY = "Eby8vdM02xNOcqFlqUwJPLlmEtlCDXJ1OUzFT50uSRZ6IFsuFq2UVErCz4I6tq/K1SZFPTOtr/KBHBeksoGMGw=="
API_VERSION = "2023-11-03"

AZURITE = os.environ.get("ISLC_AZURITE") or str(REPO / "tests" / "azurite" / "node_modules" / ".bin" / "azurite-blob")

if not os.environ.get("ISLC_AZURITE") and not os.access(AZURITE, os.X_OK):
    # .ci/python.sh installs it and sets ISLC_AZURITE, so CI never skips; a developer's
    # plain pytest run skips until `npm ci --prefix tests/azurite`.
    pytest.skip(f"no Azurite at {AZURITE} (npm ci --prefix tests/azurite)", allow_module_level=True)


class Azurite:
    """azurite-blob on a loopback port, over a workspace directory, with one container."""

    def __init__(self, location, port=None, container=None):
        self.port = port or free_port()
        self.location = location
        self.endpoint = f"http://127.0.0.1:{self.port}"
        self.container = container or f"tubes-{uuid.uuid4().hex[:12]}"
        self.url = f"az://{self.container}/lib"
        self.proc = None
        self.start()

    def start(self):
        self.location.mkdir(parents=True, exist_ok=True)
        env = {k: v for k, v in os.environ.items() if not k.startswith("AZURITE_")}
        self.proc = subprocess.Popen(
            [AZURITE, "--blobHost", "127.0.0.1", "--blobPort", str(self.port), "--location", str(self.location),
             "--silent", "--skipApiVersionCheck", "--disableTelemetry"],
            env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        deadline = time.time() + 60
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"azurite-blob exited ({self.proc.returncode}): {self.proc.stdout.read()}")
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                return
            except OSError:
                if time.time() > deadline:
                    self.stop()
                    raise RuntimeError("azurite-blob did not listen within 60 s")
                time.sleep(0.05)

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc:
            self.proc.stdout.close()
        self.proc = None

    def request(self, method, path, query=None, body=b"", headers=None):
        """A Shared Key-signed request to `/{account}/{path}`: (status, headers, body)."""
        query = query or {}
        resource = f"/{ACCOUNT}/{path}"
        h = {"x-ms-date": email.utils.formatdate(usegmt=True), "x-ms-version": API_VERSION, **(headers or {})}
        h["Content-Length"] = str(len(body))
        get = lambda name: next((v for k, v in h.items() if k.lower() == name.lower()), "")
        length = get("Content-Length")
        to_sign = "\n".join(
            [method, get("Content-Encoding"), get("Content-Language"), "" if length == "0" else length, get("Content-MD5"),
             get("Content-Type"), get("Date"), get("If-Modified-Since"), get("If-Match"), get("If-None-Match"),
             get("If-Unmodified-Since"), get("Range")]
        ) + "\n"
        to_sign += "".join(f"{k.lower()}:{v}\n" for k, v in sorted(h.items(), key=lambda kv: kv[0].lower()) if k.lower().startswith("x-ms-"))
        to_sign += f"/{ACCOUNT}{resource}" + "".join(f"\n{k.lower()}:{v}" for k, v in sorted(query.items(), key=lambda kv: kv[0].lower()))
        sig = base64.b64encode(hmac.new(base64.b64decode(KEY), to_sign.encode(), hashlib.sha256).digest()).decode()
        h["Authorization"] = f"SharedKey {ACCOUNT}:{sig}"
        url = urllib.parse.quote(resource) + ("?" + urllib.parse.urlencode(query) if query else "")
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        try:
            conn.request(method, url, body=body, headers=h)
            r = conn.getresponse()
            return r.status, dict(r.getheaders()), r.read()
        finally:
            conn.close()

    def create_container(self):
        status, _, body = self.request("PUT", self.container, {"restype": "container"})
        assert status == 201, (status, body)

    def objects(self):
        status, _, body = self.request("GET", self.container, {"restype": "container", "comp": "list", "prefix": "lib/"})
        assert status == 200, (status, body)
        root = ET.fromstring(body)
        return {b.findtext("Name"): int(b.findtext("Properties/Content-Length")) for b in root.iter("Blob")}

    def get(self, name):
        status, _, body = self.request("GET", f"{self.container}/{name}")
        assert status == 200, (status, body)
        return body

    def put(self, name, data, headers=None):
        return self.request("PUT", f"{self.container}/{name}", body=data, headers={"x-ms-blob-type": "BlockBlob", **(headers or {})})[0]


@pytest.fixture
def azurite(tmp_path):
    server = Azurite(tmp_path / "azurite")
    try:
        server.create_container()
        yield server
    finally:
        server.stop()


def env_for(az, local):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AWS_", "AZURE_", "AZURITE_", "ISLC_CACHE_URL", "IDENTITY_"))}
    env.update(
        AZURE_STORAGE_USE_EMULATOR="true",
        AZURITE_BLOB_STORAGE_URL=az.endpoint,
        ISLC_CACHE_DIR=str(local),
        NO_COLOR="1",
    )
    return env


def verify(tmp_path, az, local, example="crossing_2d.isl", grid=None):
    out = tmp_path / f"out-{local.name}"
    args = [ISLC, "verify", str(REPO / "examples" / example), "--cache", az.url, "--out", str(out), "--quiet", "--format", "json"]
    if grid:
        args += ["--grid", grid]
    p = subprocess.run(args, env=env_for(az, local), capture_output=True, text=True, timeout=600)
    return p.returncode, (json.loads(p.stdout) if p.stdout.strip() else None), p.stderr


def test_a_second_machine_reads_every_tube_from_the_container(tmp_path, azurite):
    code1, r1, err1 = verify(tmp_path, azurite, tmp_path / "machine1")
    assert code1 == 0, err1
    assert any(not p["cached"] for p in passes(r1))
    assert not r1["warnings"], r1["warnings"]
    uploaded = azurite.objects()
    assert uploaded and all(k.endswith(".tube.zst") for k in uploaded)
    assert r1["cache"]["remote"]["uploads"] == len(uploaded)
    code2, r2, err2 = verify(tmp_path, azurite, tmp_path / "machine2")
    assert code2 == 0, err2
    assert all(p["cached"] for p in passes(r2)), "the second machine solves nothing"
    assert verdicts(r2) == verdicts(r1)
    remote = r2["cache"]["remote"]
    assert remote["url"] == azurite.url and remote["hits"] == len(uploaded) and remote["uploads"] == 0, remote
    assert remote["downloaded_bytes"] == sum(uploaded.values())
    assert r1["cache"]["remote"]["uploaded_raw_bytes"] > r1["cache"]["remote"]["uploaded_bytes"], "compressed"
    assert not r2["warnings"]
    assert azurite.objects() == uploaded, "nothing uploaded twice"


def test_damaged_blobs_are_replaced_and_never_read_as_tubes(tmp_path, azurite):
    code1, r1, _ = verify(tmp_path, azurite, tmp_path / "m1")
    assert code1 == 0
    keys = sorted(azurite.objects())
    assert len(keys) >= 3
    good = {k: azurite.get(k) for k in keys}
    # Garbage; a truncated frame; one flipped byte in the middle (the frame's checksum fails).
    flipped = bytearray(good[keys[2]])
    flipped[len(flipped) // 2] ^= 0x40
    for k, data in zip(keys, [b"not a tube", good[keys[1]][: len(good[keys[1]]) // 2], bytes(flipped)]):
        assert azurite.put(k, data) == 201

    code2, r2, err2 = verify(tmp_path, azurite, tmp_path / "m2")
    assert code2 == 0, err2
    assert verdicts(r2) == verdicts(r1), "a damaged blob never changes a verdict"
    damaged = [w for w in r2["warnings"] if w.startswith("W0508")]
    assert len(damaged) == 3, r2["warnings"]
    # Each was deleted and, its tube recomputed, uploaded again: a third machine reads all.
    assert {k: azurite.get(k) for k in keys} == good
    code3, r3, _ = verify(tmp_path, azurite, tmp_path / "m3")
    assert code3 == 0
    assert all(p["cached"] for p in passes(r3))
    assert not r3["warnings"]


def test_azurite_stopped_is_a_warning_and_the_uploads_follow_once_when_it_returns(tmp_path, azurite):
    local = tmp_path / "machine"
    azurite.stop()
    started = time.time()
    code, down, err = verify(tmp_path, azurite, local, example="t_intersection.isl", grid=COARSE)
    assert code in (0, 3), err
    assert time.time() - started < 60, "an unreachable remote costs seconds, not minutes"
    assert any(w.startswith("W0507") for w in down["warnings"]), down["warnings"]
    assert down["cache"]["remote"]["unavailable"]
    pending = sorted(os.listdir(local / ".pending-upload"))
    assert pending, "entries written while Azurite was down are remembered"
    # A second machine that had computed (and failed to upload) the same entries.
    twin = tmp_path / "twin"
    shutil.copytree(local, twin)

    azurite.start()  # the same port and workspace: the container is still there, empty
    assert azurite.objects() == {}
    code2, again, err2 = verify(tmp_path, azurite, local, example="t_intersection.isl", grid=COARSE)
    assert code2 == code, err2
    assert verdicts(again) == verdicts(down)
    assert not again["warnings"], again["warnings"]
    assert again["cache"]["remote"]["uploads"] == len(pending)
    objects = azurite.objects()
    assert {k.split("/")[-1] for k in objects} == {f"{e}.zst" for e in pending}
    assert not os.listdir(local / ".pending-upload")
    before = {k: azurite.get(k) for k in objects}

    # The twin's uploads find every blob there (Put Blob with If-None-Match: *): none rewritten.
    code3, r3, err3 = verify(tmp_path, azurite, twin, example="t_intersection.isl", grid=COARSE)
    assert code3 == code, err3
    remote = r3["cache"]["remote"]
    assert remote["uploads"] == 0 and remote["already_there"] == len(pending), remote
    assert not r3["warnings"], r3["warnings"]
    assert not os.listdir(twin / ".pending-upload")
    assert {k: azurite.get(k) for k in objects} == before

    # A fresh machine reads every tube from the container.
    code4, r4, err4 = verify(tmp_path, azurite, tmp_path / "fresh", example="t_intersection.isl", grid=COARSE)
    assert code4 == code, err4
    assert all(p["cached"] for p in passes(r4))
    assert r4["cache"]["remote"]["hits"] == len(objects)
    assert verdicts(r4) == verdicts(down)


def test_the_container_passes_the_store_suite(tmp_path, azurite):
    """`islc cache test-store` against Azurite: the suite every backend passes (conditional
    writes are Azure's `If-None-Match: *`)."""
    p = subprocess.run(
        [ISLC, "cache", "test-store", "--cache", azurite.url, "--format", "json"],
        env=env_for(azurite, tmp_path / "m"), capture_output=True, text=True, timeout=120,
    )
    doc = json.loads(p.stdout)
    assert p.returncode == 0 and doc["ok"], (doc, p.stderr)
    assert azurite.objects() == {}, "the scratch prefix is cleaned up"
