#!/usr/bin/env python3
"""Checks docker/k8s/study-job.yaml, the Kubernetes recipe of a sharded study,
and runs its pods' commands without Kubernetes: each shard's command with
JOB_COMPLETION_INDEX = 0..K-1 (cas_sim of the build on PATH, the image's paths
mapped to the source tree and a temporary folder, --steps 3 added), then the
merge Job's command; the merged tables must be those of the same study run at
once.

    tests/tools/k8s_manifest.py BUILD_DIR

Exit 0 passed, 1 failed, 77 skipped (no python3-yaml).
"""
import os
import re
import shutil
import subprocess
import sys
import tempfile

try:
    import yaml
except ImportError:
    print("k8s_manifest: python3-yaml missing: skipped")
    sys.exit(77)

HERE = os.path.dirname(os.path.realpath(__file__))
SRC = os.path.realpath(os.path.join(HERE, "..", ".."))


def fail(msg):
    print("k8s_manifest: FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def main():
    build = os.path.realpath(sys.argv[1])
    with open(os.path.join(SRC, "docker", "k8s", "study-job.yaml"), encoding="utf-8") as f:
        docs = [d for d in yaml.safe_load_all(f) if d]
    jobs = {d["metadata"]["name"]: d for d in docs if d.get("kind") == "Job"}
    shard, merge = jobs.get("cas-study"), jobs.get("cas-study-merge")
    if not shard or not merge:
        fail("expected the Jobs cas-study and cas-study-merge, found %s" % sorted(jobs))
    spec = shard["spec"]
    if spec.get("completionMode") != "Indexed":
        fail("cas-study is not an Indexed Job")
    k = spec["completions"]
    pod = spec["template"]["spec"]["containers"][0]
    cmd = " ".join(pod["args"])
    m = re.search(r"--shard auto/(\d+)", cmd)
    if not m or int(m.group(1)) != k:
        fail("--shard auto/K must match completions = %d: %s" % (k, cmd))
    mcmd = " ".join(merge["spec"]["template"]["spec"]["containers"][0]["args"])
    want = " ".join("/results/study/shard-%d" % i for i in range(k))
    if not mcmd.rstrip().endswith(want):
        fail("the merge must list the %d shard folders: %s" % (k, mcmd))
    claims = {d["metadata"]["name"] for d in docs if d.get("kind") == "PersistentVolumeClaim"}
    for j in (shard, merge):
        for v in j["spec"]["template"]["spec"]["volumes"]:
            if v["persistentVolumeClaim"]["claimName"] not in claims:
                fail("volume %s: no such claim in the file" % v["name"])
        if j["spec"]["template"]["spec"]["containers"][0]["image"] != "cas-surveillance:latest":
            fail("the image must be the project's (cas-surveillance:latest, docker/Dockerfile)")

    tmp = tempfile.mkdtemp(prefix="cas_k8s_")
    try:
        def local(c):
            return (c.replace("/opt/cas/scenarios", os.path.join(SRC, "scenarios"))
                    .replace("/results", tmp))
        env = dict(os.environ, PATH=os.path.join(build, "apps") + os.pathsep + os.environ["PATH"],
                   CAS_TOOLS_DIR="/nonexistent")
        short = re.sub(r"--runs \d+", "--runs 5", local(cmd)).replace("--shard", "--steps 3 --quiet --shard")
        for i in range(k):
            r = subprocess.run(["sh", "-c", short], env=dict(env, JOB_COMPLETION_INDEX=str(i)),
                               capture_output=True, text=True)
            if r.returncode != 0:
                fail("shard %d: %s\n%s" % (i, short, r.stderr))
        r = subprocess.run(["sh", "-c", local(mcmd) + " --quiet"], env=env, capture_output=True, text=True)
        if r.returncode != 0:
            fail("merge: %s\n%s" % (local(mcmd), r.stderr))
        whole = re.sub(r"--shard auto/\d+", "", short).replace("/study/shard-$JOB_COMPLETION_INDEX", "/whole")
        r = subprocess.run(["sh", "-c", whole], env=env, capture_output=True, text=True)
        if r.returncode != 0:
            fail("the whole study: %s\n%s" % (whole, r.stderr))
        for f in ("aggregate.csv", "aggregate.md"):
            with open(os.path.join(tmp, "study", f), "rb") as a, open(os.path.join(tmp, "whole", f), "rb") as b:
                if a.read() != b.read():
                    fail("%s of the merged shards differs from the whole study's" % f)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print("k8s_manifest: PASS (%d shards and the merge, as the pods run them)" % k)
    return 0


if __name__ == "__main__":
    sys.exit(main())
