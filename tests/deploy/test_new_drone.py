"""k8s/new_drone.py and k8s/pin_digests.py: 20 drones' overlays rendered and validated offline.

Strict validation here is what can run without a cluster: `kubectl apply --dry-run=client
--validate=strict` fetches the schema from an API server (none here), so every object goes through
kubernetes-validate's strict OpenAPI schemas (unknown fields, types, required fields) of the oldest
and the newest Kubernetes it ships, plus the name, label and NodePort rules the API server applies
beyond the schema (manifests.name_violations) and the restricted pod security profile. Not covered:
admission webhooks, quota, and whether a NodePort is free on a given cluster.
"""
import os
import subprocess
import sys

import manifests as m
import pytest
import yaml

pytestmark = pytest.mark.skipif(m.kubectl() is None, reason="kubectl is not installed (it renders the kustomizations)")
sys.path.insert(0, m.K8S)
import new_drone  # noqa: E402
import pin_digests  # noqa: E402

DRONES = 20
SCRIPT = os.path.join(m.K8S, "new_drone.py")
PIN = os.path.join(m.K8S, "pin_digests.py")


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """{n: rendered objects} of drones 1..20, each written by new_drone.py into a scratch root."""
    root = str(tmp_path_factory.mktemp("overlays"))
    out = {}
    for n in range(1, DRONES + 1):
        res = subprocess.run([sys.executable, SCRIPT, str(n), "--root", root], capture_output=True, text=True, timeout=60)
        assert res.returncode == 0, res.stderr
        out[n] = m.render(os.path.join(root, "drone%d" % n))
    return root, out


def test_the_committed_overlays_are_the_scripts_output():
    for n in (1, 2):
        path = os.path.join(m.K8S, "overlays", "drone%d" % n, "kustomization.yaml")
        with open(path) as f:
            assert f.read() == new_drone.overlay_text(n), "%s differs from `k8s/new_drone.py %d`" % (path, n)


def test_twenty_drones_render_as_disjoint_stacks(fleet):
    _root, out = fleet
    committed = {k: m.render(k) for k in m.kustomizations() if k.startswith("k8s/overlays/")}
    namespaces, ports = {}, {}
    for where, objs in list(committed.items()) + [("new %d" % n, o) for n, o in out.items()]:
        (ns,) = m.of_kind(objs, "Namespace")
        name = ns["metadata"]["name"]
        assert all(o["metadata"]["namespace"] == name for o in objs if o["kind"] != "Namespace"), where
        (public,) = [s for s in m.of_kind(objs, "Service") if s["spec"].get("type") == "NodePort"]
        port = public["spec"]["ports"][0]["nodePort"]
        if where.startswith("new "):
            n = int(where.split()[1])
            assert (name, port) == ("paced5g-drone%d" % n, 30469 + n), where
            labels = {o["metadata"]["labels"]["paced5g.io/drone"] for o in objs}
            assert labels == {"drone%d" % n}, where
            if n <= 2:  # the script's drone1 and drone2 are the committed ones
                assert objs == committed["k8s/overlays/drone%d" % n], where
                continue
        assert name not in namespaces and port not in ports, (where, namespaces.get(name), ports.get(port))
        namespaces[name], ports[port] = where, where
    assert len(namespaces) == len(ports) == DRONES
    for n, objs in out.items():
        kinds = [o["kind"] for o in objs]
        assert kinds.count("Deployment") == 6 and kinds.count("PodDisruptionBudget") == 1, n
        assert "PriorityClass" not in kinds, n
        tunnel = m.by_name(objs, "Deployment")["udp-tunnel"]
        (key,) = [v for v in m.pod_spec(tunnel)["volumes"] if "secret" in v]
        assert key["secret"]["secretName"] == new_drone.SECRET, n


@pytest.mark.parametrize("version", ["1.25.0", "latest"])
def test_twenty_drones_validate_strictly(fleet, version):
    pytest.importorskip("kubernetes_validate", reason="kubernetes-validate is a requirements.txt pin")
    kv = m.kubernetes_validate()
    want = kv.latest_version() if version == "latest" else version
    _root, out = fleet
    errors, checked = [], 0
    for n, objs in out.items():
        for o in objs:
            where = "drone%d %s/%s" % (n, o["kind"], o["metadata"]["name"])
            try:
                kv.validate(o, want, strict=True)
            except kv.ValidationError as e:
                errors.append("%s: %s" % (where, e.message))
            errors += ["%s: %s" % (where, v) for v in m.name_violations(o)]
            if o["kind"] == "Deployment":
                t = o["spec"]["template"]
                errors += ["%s: restricted: %s %s" % ((where,) + v) for v in m.restricted_violations(t["metadata"], t["spec"])]
                errors += ["%s: %s not pinned" % (where, c["image"]) for c in m.all_containers(t["spec"])
                           if "@sha256:" not in c["image"]]
            checked += 1
    assert not errors, "\n".join(errors)
    assert checked == DRONES * len(out[1])


@pytest.mark.parametrize("bad", [0, -1, new_drone.MAX_DRONES + 1, True, "3", 2.0])
def test_drone_numbers_out_of_bounds_are_refused(bad):
    with pytest.raises(new_drone.DroneError, match="1..%d" % new_drone.MAX_DRONES):
        new_drone.overlay_text(bad)


def test_the_cli_refuses_with_a_clear_message_and_writes_nothing(tmp_path):
    for args in (["0"], ["1000"], ["3", "--node-port", "29999"], ["3", "--secret", "Key_1"], ["3", "--site", "a b"]):
        res = subprocess.run([sys.executable, SCRIPT] + args + ["--root", str(tmp_path)], capture_output=True, text=True,
                             timeout=60)
        assert res.returncode == 2 and res.stderr.startswith("new_drone: "), (args, res.stderr)
        assert os.listdir(str(tmp_path)) == [], args


def test_a_node_port_or_an_existing_overlay_is_not_taken_over(tmp_path):
    root = str(tmp_path)
    new_drone.write(1, root)
    with pytest.raises(new_drone.DroneError, match="30470 is already drone1's"):
        new_drone.write(3, root, node_port=30470)
    new_drone.write(1, root)  # the same again: a no-op
    with pytest.raises(new_drone.DroneError, match="differs"):
        new_drone.write(1, root, site="north")
    new_drone.write(1, root, site="north", force=True)
    assert new_drone.node_ports_in_use(root) == {30470: "drone1"}


def test_a_radio_site_narrows_every_pod_to_that_sites_edge_nodes(tmp_path):
    new_drone.write(5, str(tmp_path), site="north-1")
    objs = m.render(str(tmp_path / "drone5"))
    for d in m.of_kind(objs, "Deployment"):
        (term,) = m.pod_spec(d)["affinity"]["nodeAffinity"]["requiredDuringSchedulingIgnoredDuringExecution"]["nodeSelectorTerms"]
        assert term["matchExpressions"] == [
            {"key": "paced5g.io/edge", "operator": "In", "values": ["true"]},
            {"key": new_drone.SITE_LABEL, "operator": "In", "values": ["north-1"]}], d["metadata"]["name"]


def test_shared_cpu_makes_only_the_latency_critical_pods_burstable_with_limits_of_one_cpu(tmp_path):
    new_drone.write(6, str(tmp_path), shared_cpu=True)
    shared = m.by_name(m.render(str(tmp_path / "drone6")), "Deployment")
    exclusive = m.by_name(m.render("k8s/overlays/drone1"), "Deployment")
    for name, d in shared.items():
        res, was = m.main_container(d)["resources"], m.main_container(exclusive[name])["resources"]
        assert m.qos_class(m.pod_spec(d)) == "Burstable", name
        if m.qos_class(m.pod_spec(exclusive[name])) == "Guaranteed":
            # about twice the measured mean (k8s/README.md "Resources"), the limit never below one CPU
            assert 100 <= m.cpu_millis(res["requests"]["cpu"]) <= 200 and m.cpu_millis(res["limits"]["cpu"]) == 1000, name
            assert res["limits"] == was["limits"] and res["requests"]["memory"] == was["requests"]["memory"], name
        else:
            assert res == was, name


# ---- pin_digests.py ----
D1 = "sha256:" + "ab" * 32
D2 = "sha256:" + "cd" * 32


def _pin(tmp_path, *args):
    out = str(tmp_path / "pinned" / "kustomization.yaml")
    res = subprocess.run([sys.executable, PIN, "--out", out] + list(args), capture_output=True, text=True, timeout=60)
    return res, out


def test_pin_digests_writes_a_component_from_a_digest_file(tmp_path):
    listing = tmp_path / "digests.txt"
    listing.write_text("# built by docker/build.sh\nlocalhost/paced5g-edge:0.1.0-bookworm@%s\n" % D1)
    res, out = _pin(tmp_path, "--digests", str(listing), "--registry", "reg.example:5000/paced5g")
    assert res.returncode == 0, res.stderr
    assert pin_digests.pinned(out) == {"paced5g-edge": D1}
    # an overlay that includes it runs every container from exactly that image
    kdir = tmp_path / "drone"
    kdir.mkdir()
    (kdir / "kustomization.yaml").write_text(yaml.safe_dump({
        "apiVersion": "kustomize.config.k8s.io/v1beta1", "kind": "Kustomization",
        "resources": [os.path.relpath(os.path.join(m.K8S, "base"), str(kdir))],
        "components": [os.path.relpath(os.path.dirname(out), str(kdir))]}))
    images = {c["image"] for d in m.of_kind(m.render(str(kdir)), "Deployment") for c in m.all_containers(m.pod_spec(d))}
    assert images == {"reg.example:5000/paced5g/paced5g-edge@" + D1}
    res = subprocess.run([sys.executable, PIN, "--out", out, "--check"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr


def test_pin_digests_reads_a_push_digestfile(tmp_path):
    f = tmp_path / "edge.digest"
    f.write_text(D2)  # what `skopeo copy --digestfile` writes: the digest, no newline
    res, out = _pin(tmp_path, "--digest", "paced5g-edge=%s" % f)
    assert res.returncode == 0, res.stderr
    with open(out) as fh:
        doc = yaml.safe_load(fh)
    assert doc["kind"] == "Component" and doc["images"] == [{"name": "paced5g-edge", "newName": "paced5g-edge", "digest": D2}]


@pytest.mark.parametrize("args, why", [
    (["--digest", "paced5g-edge=sha256:abc"], "no sha256:<64 hex>"),
    (["--digest", "paced5g-edge=/nonexistent"], "neither a digest nor a file"),
    (["--digest", "paced5g-onboard=" + D1], "no image of k8s/base"),
    (["--digest", "paced5g-edge=" + D1, "--digest", "paced5g-edge=" + D2], "two digests"),
    ([], "no digest for paced5g-edge"),
])
def test_pin_digests_refuses_what_would_pin_the_wrong_thing(tmp_path, args, why):
    res, out = _pin(tmp_path, *args)
    assert res.returncode == 2 and why in res.stderr, res.stderr
    assert not os.path.exists(out)
    res = subprocess.run([sys.executable, PIN, "--out", out, "--check"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 1 and "not pinned" in res.stderr


def test_pin_digests_reads_what_docker_build_sh_wrote(tmp_path):
    import json
    built = tmp_path / "images.json"
    built.write_text(json.dumps({  # the shape of docker/build.sh's .paced5g/images/images.json
        "edge": {"image": "localhost/paced5g-edge:0.1.0-bookworm", "id": "1" * 64, "digest": D1, "bytes": 1},
        "onboard": {"image": "localhost/paced5g-onboard:0.1.0-bookworm", "id": "2" * 64, "digest": D2, "bytes": 1},
        "base": {"image": "docker.io/library/debian:bookworm", "id": "3" * 64, "import_s": 1}}))
    res, out = _pin(tmp_path, "--from-build", str(built))
    assert res.returncode == 0, res.stderr
    assert pin_digests.pinned(out) == {"paced5g-edge": D1}  # the onboard image runs on the drone, not here
    built.write_text(json.dumps({"edge": {"image": "localhost/paced5g-edge:0.1.0-bookworm", "digest": ""}}))
    res, _ = _pin(tmp_path, "--from-build", str(built))
    assert res.returncode == 2 and "no sha256" in res.stderr


def test_pin_digests_asks_the_local_storage_with_skopeo():
    calls = []

    class Done:
        returncode, stdout, stderr = 0, D1 + "\n", ""

    def run(argv, **kw):
        calls.append(argv)
        return Done()
    assert pin_digests.storage_digest("localhost/paced5g-edge:0.1.0-bookworm", run=run) == ("paced5g-edge", D1)
    assert calls == [["skopeo", "inspect", "--format", "{{.Digest}}", "containers-storage:localhost/paced5g-edge:0.1.0-bookworm"]]
