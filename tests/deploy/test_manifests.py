"""Offline checks of the kustomize base and overlays: render, validate, and the wiring rules."""
import glob
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET

import manifests as m
import pytest
import yaml

pytestmark = pytest.mark.skipif(m.kubectl() is None, reason="kubectl is not installed (it renders the kustomizations)")

KDIRS = m.kustomizations()
MASTER_PORT = 11311


@pytest.fixture(scope="module")
def rendered():
    return {k: m.render(k) for k in KDIRS}


@pytest.fixture(scope="module")
def cluster_objs():
    return m.render(m.CLUSTER_KDIR)


def test_base_and_two_drone_overlays_render(rendered):
    assert KDIRS[0] == "k8s/base" and len(KDIRS) >= 3, KDIRS
    for kdir, objs in rendered.items():
        kinds = [o["kind"] for o in objs]
        assert kinds.count("Deployment") == 6, (kdir, kinds)
        assert kinds.count("Namespace") == 1 and kinds.count("ConfigMap") == 1, (kdir, kinds)


@pytest.mark.parametrize("version", ["1.25.0", "latest"])
def test_every_object_validates_strictly(rendered, cluster_objs, version):
    pytest.importorskip("kubernetes_validate", reason="kubernetes-validate is a requirements.txt pin")
    kv = m.kubernetes_validate()
    want = kv.latest_version() if version == "latest" else version
    assert want.startswith("1.") and (version != "latest" or want >= "1.37")
    errors = []
    for kdir, objs in dict(rendered, **{m.CLUSTER_KDIR: cluster_objs}).items():
        for o in objs:
            try:
                kv.validate(o, want, strict=True)
            except kv.ValidationError as e:
                errors.append("%s %s/%s: %s" % (kdir, o["kind"], o["metadata"]["name"], e.message))
            errors += ["%s %s/%s: %s" % (kdir, o["kind"], o["metadata"]["name"], v) for v in m.name_violations(o)]
    assert not errors, "\n".join(errors)


def test_strict_validation_rejects_an_unknown_field(rendered):
    kv = pytest.importorskip("kubernetes_validate")
    deploy = dict(m.of_kind(rendered["k8s/base"], "Deployment")[0])
    deploy["spec"] = dict(deploy["spec"], hostNetwerk=True)
    with pytest.raises(kv.ValidationError):
        kv.validate(deploy, "1.25.0", strict=True)


def test_name_checks_reject_what_the_api_server_refuses():
    bad = {"kind": "Service", "metadata": {"name": "udp.tunnel", "namespace": "Drone1",
                                           "labels": {"a/b/c": "x", "ok": "-x", "p.io/fine": "y"}},
           "spec": {"ports": [{"port": 1, "nodePort": 29999}]}}
    assert m.name_violations(bad) == ["name 'udp.tunnel'", "namespace 'Drone1'", "label a/b/c=x", "label ok=-x",
                                      "nodePort 29999 outside the default range 30000-32767"]


def _walk(obj, path=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield path + "/" + k, k, v
            yield from _walk(v, path + "/" + k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _walk(v, "%s/%d" % (path, i))


def test_no_host_network_and_no_loopback_wiring(rendered):
    for kdir, objs in rendered.items():
        for o in objs:
            for path, key, value in _walk(o):
                assert key not in ("hostNetwork", "hostPID", "hostIPC", "hostPort"), (kdir, path)
                if isinstance(value, str):
                    assert not re.search(r"127\.0\.0\.1|localhost", value), (kdir, o["metadata"]["name"], path, value)


def test_every_container_has_probes_limits_and_runs_unprivileged(rendered):
    for kdir, objs in rendered.items():
        for d in m.of_kind(objs, "Deployment"):
            spec = m.pod_spec(d)
            assert spec["securityContext"]["runAsNonRoot"] is True
            c = m.main_container(d)
            for probe in ("readinessProbe", "livenessProbe"):
                assert c[probe]["exec"]["command"][0] == m.PROBE, (kdir, d["metadata"]["name"], probe)
            for cont in spec["containers"] + spec.get("initContainers", []):
                res = cont["resources"]
                for kind in ("requests", "limits"):
                    assert {"cpu", "memory"} <= set(res[kind]), (kdir, d["metadata"]["name"], cont["name"], kind)
                assert cont["securityContext"]["allowPrivilegeEscalation"] is False


def test_probes_name_the_node_their_pod_runs(rendered):
    for d in m.of_kind(rendered["k8s/base"], "Deployment"):
        c = m.main_container(d)
        inv = m.pod_invocation(c)
        if inv is None:  # the master
            assert c["args"][0] == "roscore"
            assert c["livenessProbe"]["exec"]["command"][1:] == ["master"]
            continue
        node = "/" + inv[2]
        for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
            assert c[probe]["exec"]["command"][1:3] == ["node", node], (d["metadata"]["name"], probe)


def test_ros_environment_points_at_the_master_service(rendered):
    for objs in rendered.values():
        services = m.by_name(objs, "Service")
        deploys = m.by_name(objs, "Deployment")
        for d in deploys.values():
            env = {e["name"]: e for e in m.main_container(d)["env"]}
            uri = re.match(r"^http://([a-z0-9-]+):(\d+)$", env["ROS_MASTER_URI"]["value"])
            assert uri, env["ROS_MASTER_URI"]
            svc = services[uri.group(1)]
            assert svc["spec"]["clusterIP"] == "None"
            assert int(uri.group(2)) in [p["port"] for p in svc["spec"]["ports"]] == [MASTER_PORT]
            (master,) = m.pods_selected(objs, svc["spec"]["selector"])
            assert m.main_container(master)["args"] == ["roscore", "-p", str(MASTER_PORT)]
            assert env["ROS_IP"]["valueFrom"]["fieldRef"]["fieldPath"] == "status.podIP"
            if d is not master:
                (init,) = [c for c in m.pod_spec(d)["initContainers"] if c["command"][:2] == [m.PROBE, "master"]]
                assert {e["name"]: e.get("value") for e in init["env"]}["ROS_MASTER_URI"] == env["ROS_MASTER_URI"]["value"]


def test_each_pod_has_its_own_headless_service(rendered):
    for kdir, objs in rendered.items():
        headless = [s for s in m.of_kind(objs, "Service") if s["spec"].get("clusterIP") == "None"]
        selected = [m.pods_selected(objs, s["spec"]["selector"]) for s in headless]
        assert all(len(p) == 1 for p in selected), kdir
        assert sorted(p[0]["metadata"]["name"] for p in selected) == sorted(m.by_name(objs, "Deployment")), kdir


def test_udp_service_reaches_the_tunnel_port(rendered):
    for kdir, objs in rendered.items():
        public = [s for s in m.of_kind(objs, "Service") if s["spec"].get("type") in ("NodePort", "LoadBalancer")]
        assert len(public) == 1, kdir
        (port,) = public[0]["spec"]["ports"]
        assert port["protocol"] == "UDP" and port["port"] == 47000
        (tunnel,) = m.pods_selected(objs, public[0]["spec"]["selector"])
        inv = m.pod_invocation(m.main_container(tunnel))
        assert inv[1:3] == ("paced5g_tunnel", "udp_tunnel") and "_role:=edge" in inv[3]
        (cport,) = [p for p in m.main_container(tunnel)["ports"] if p["name"] == port["targetPort"]]
        assert (cport["containerPort"], cport["protocol"]) == (47000, "UDP")
        vols = {v["name"]: v for v in m.pod_spec(tunnel)["volumes"]}
        assert any("secret" in v for v in vols.values()), "the tunnel key comes from a Secret"


def test_network_policies_deny_by_default_and_admit_only_the_tunnel_port(rendered):
    for kdir, objs in rendered.items():
        pols = m.of_kind(objs, "NetworkPolicy")
        deny = [p for p in pols if p["spec"]["podSelector"] == {} and "ingress" not in p["spec"] and "egress" not in p["spec"]]
        assert deny and set(deny[0]["spec"]["policyTypes"]) == {"Ingress", "Egress"}, kdir
        same_ns = [p for p in pols if p["spec"]["podSelector"] == {} and p["spec"].get("ingress") == [{"from": [{"podSelector": {}}]}]
                   and p["spec"].get("egress") == [{"to": [{"podSelector": {}}]}]]
        assert same_ns, kdir
        dns = [r for p in pols for r in p["spec"].get("egress", []) if any(q.get("port") == 53 for q in r.get("ports", []))]
        assert dns and {q["protocol"] for q in dns[0]["ports"]} == {"UDP", "TCP"}
        tunnel = m.by_name(objs, "Deployment")["udp-tunnel"]
        for p in pols:
            for rule in p["spec"].get("ingress", []):
                outside = [f for f in rule.get("from", []) if "ipBlock" in f or "namespaceSelector" in f]
                if not outside:
                    continue
                assert rule["ports"] == [{"protocol": "UDP", "port": 47000}], (kdir, p["metadata"]["name"])
                assert m.pods_selected(objs, p["spec"]["podSelector"]["matchLabels"]) == [tunnel]
        for p in pols:
            for rule in p["spec"].get("egress", []):
                assert all("ipBlock" not in t for t in rule.get("to", [])), "no egress to the outside"


def test_overlays_are_independent_stacks(rendered):
    overlays = {k: v for k, v in rendered.items() if k.startswith("k8s/overlays/")}
    namespaces, node_ports = set(), set()
    for kdir, objs in overlays.items():
        (ns,) = m.of_kind(objs, "Namespace")
        name = ns["metadata"]["name"]
        assert name != "paced5g" and name not in namespaces, kdir
        namespaces.add(name)
        assert all(o["metadata"]["namespace"] == name for o in objs if o["kind"] != "Namespace"), kdir
        for s in m.of_kind(objs, "Service"):
            node_ports.update(p["nodePort"] for p in s["spec"].get("ports", []) if "nodePort" in p)
    assert len(node_ports) == len(overlays) >= 2


# ---- pod security: the namespaces enforce `restricted`, and every container meets it ----

def test_namespaces_enforce_audit_and_warn_the_restricted_profile(rendered):
    for kdir, objs in rendered.items():
        (ns,) = m.of_kind(objs, "Namespace")
        labels = ns["metadata"]["labels"]
        for mode in ("enforce", "audit", "warn"):
            assert labels["pod-security.kubernetes.io/" + mode] == "restricted", (kdir, mode)
            assert labels["pod-security.kubernetes.io/%s-version" % mode] == "latest", (kdir, mode)


def test_every_pod_meets_the_restricted_profile(rendered):
    for kdir, objs in rendered.items():
        for d in m.of_kind(objs, "Deployment"):
            t = d["spec"]["template"]
            assert m.restricted_violations(t["metadata"], t["spec"]) == [], (kdir, d["metadata"]["name"])
            # every container is checked: the init containers too
            assert len(m.all_containers(t["spec"])) >= 1 + (d["metadata"]["name"] != "ros-master")


def _mpc_template(rendered):
    import copy
    return copy.deepcopy(m.by_name(rendered["k8s/base"], "Deployment")["mpc"]["spec"]["template"])


def _ros(t):
    return t["spec"]["containers"][0].setdefault("securityContext", {})


def _init(t):
    return t["spec"]["initContainers"][0].setdefault("securityContext", {})


# One breach each of the profile's rules, and the rule the check must name for it.
BREACHES = {
    "add SYS_NICE (what the pods had)": (lambda t: _ros(t)["capabilities"].update(add=["SYS_NICE"]), "capabilities add"),
    "add NET_RAW": (lambda t: _ros(t)["capabilities"].update(add=["NET_RAW"]), "capabilities (baseline)"),
    "no drop ALL": (lambda t: _ros(t)["capabilities"].update(drop=["NET_RAW"]), "capabilities drop ALL"),
    "init container may escalate": (lambda t: _init(t).pop("allowPrivilegeEscalation"), "allowPrivilegeEscalation"),
    "privileged": (lambda t: _ros(t).update(privileged=True), "privileged"),
    "pod runAsNonRoot unset": (lambda t: t["spec"]["securityContext"].pop("runAsNonRoot"), "runAsNonRoot"),
    "container runAsNonRoot false": (lambda t: _ros(t).update(runAsNonRoot=False), "runAsNonRoot"),
    "runAsUser 0": (lambda t: _init(t).update(runAsUser=0), "runAsUser"),
    "seccomp unset": (lambda t: t["spec"]["securityContext"].pop("seccompProfile"), "seccomp"),
    "seccomp Unconfined": (lambda t: _ros(t).update(seccompProfile={"type": "Unconfined"}), "seccomp"),
    "hostNetwork": (lambda t: t["spec"].update(hostNetwork=True), "host namespaces"),
    "hostPath volume": (lambda t: t["spec"]["volumes"].append({"name": "h", "hostPath": {"path": "/"}}), "volume types"),
    "hostPort": (lambda t: t["spec"]["containers"][0].setdefault("ports", []).append({"containerPort": 1, "hostPort": 1}),
                 "hostPort"),
    "unsafe sysctl": (lambda t: t["spec"]["securityContext"].update(sysctls=[{"name": "kernel.msgmax", "value": "1"}]),
                      "sysctls"),
    "SELinux type": (lambda t: _ros(t).update(seLinuxOptions={"type": "spc_t"}), "SELinux"),
    "AppArmor unconfined": (lambda t: _ros(t).update(appArmorProfile={"type": "Unconfined"}), "AppArmor"),
    "procMount": (lambda t: _ros(t).update(procMount="Unmasked"), "procMount"),
    "hostProcess": (lambda t: _ros(t).update(windowsOptions={"hostProcess": True}), "hostProcess"),
    "probe to another host": (lambda t: t["spec"]["containers"][0].update(
        livenessProbe={"tcpSocket": {"host": "10.0.0.1", "port": 22}}), "probe or lifecycle host"),
}


@pytest.mark.parametrize("breach", sorted(BREACHES))
def test_the_restricted_check_catches_each_rule(rendered, breach):
    t = _mpc_template(rendered)
    assert m.restricted_violations(t["metadata"], t["spec"]) == []
    change, rule = BREACHES[breach]
    change(t)
    assert rule in [r for r, _ in m.restricted_violations(t["metadata"], t["spec"])], breach


# ---- resources: Guaranteed QoS with whole CPUs for the 30 Hz path (k8s/README.md, "Resources") ----
LATENCY_CRITICAL = ["mpc", "optimizer", "state-estimator", "udp-tunnel"]


def test_the_latency_critical_pods_are_guaranteed_with_whole_cpus(rendered):
    for kdir, objs in rendered.items():
        for name, d in m.by_name(objs, "Deployment").items():
            spec = m.pod_spec(d)
            res = m.main_container(d)["resources"]
            if name in LATENCY_CRITICAL:
                assert m.qos_class(spec) == "Guaranteed", (kdir, name)
                cpu = m.cpu_millis(res["requests"]["cpu"])
                assert cpu >= 1000 and cpu % 1000 == 0, (kdir, name, res)  # the static CPU manager's condition
            else:  # the master and the trajectory generator share the node's pool (README: why)
                assert m.qos_class(spec) == "Burstable", (kdir, name)
                assert m.cpu_millis(res["limits"]["cpu"]) >= 500, (kdir, name)


def test_qos_class_follows_the_kubelet_rules():
    def pod(main, init=None):
        return {"containers": [{"resources": main}], "initContainers": [{"resources": init}] if init else []}
    same = {"requests": {"cpu": "1", "memory": "256Mi"}, "limits": {"cpu": "1000m", "memory": "256Mi"}}
    assert m.qos_class(pod(same)) == "Guaranteed"
    assert m.qos_class(pod({"limits": {"cpu": "2", "memory": "1Gi"}})) == "Guaranteed"  # requests default to limits
    assert m.qos_class(pod(same, {"requests": {"cpu": "10m", "memory": "32Mi"},
                                  "limits": {"cpu": "100m", "memory": "64Mi"}})) == "Burstable"  # an init container
    assert m.qos_class(pod({"requests": {"cpu": "120m", "memory": "192Mi"},
                            "limits": {"cpu": "1", "memory": "512Mi"}})) == "Burstable"  # the mpc's old resources
    assert m.qos_class(pod({})) == "BestEffort"
    assert (m.cpu_millis("250m"), m.cpu_millis(2), m.cpu_millis("0.5")) == (250, 2000, 500)
    assert (m.mem_bytes("1Gi"), m.mem_bytes("64Mi"), m.mem_bytes("1G")) == (2 ** 30, 64 * 2 ** 20, 10 ** 9)


# ---- placement, priority and disruption (k8s/README.md, "Placement and priority") ----
EDGE_LABEL = "paced5g.io/edge"


def test_every_pod_runs_at_the_control_priority_defined_once_per_cluster(rendered, cluster_objs):
    classes = m.by_name(cluster_objs, "PriorityClass")
    assert all("namespace" not in o["metadata"] for o in cluster_objs), "k8s/cluster holds cluster-wide objects only"
    for kdir, objs in rendered.items():
        assert not m.of_kind(objs, "PriorityClass"), "%s: per-drone copies would fight over it" % kdir
        for d in m.of_kind(objs, "Deployment"):
            pc = classes[m.pod_spec(d)["priorityClassName"]]
            # above any workload's default of 0, below system-cluster-critical (2e9)
            assert 0 < pc["value"] < 2000000000 and pc["globalDefault"] is False, pc
            assert pc.get("preemptionPolicy", "PreemptLowerPriority") == "PreemptLowerPriority"


def test_a_disruption_budget_allows_no_voluntary_eviction_of_the_drones_pods(rendered):
    for kdir, objs in rendered.items():
        (pdb,) = m.of_kind(objs, "PodDisruptionBudget")
        assert pdb["spec"]["maxUnavailable"] == 0 and "minAvailable" not in pdb["spec"], kdir
        sel = pdb["spec"]["selector"]
        assert set(sel) == {"matchLabels"}, kdir
        covered = m.pods_selected(objs, sel["matchLabels"])
        assert sorted(d["metadata"]["name"] for d in covered) == sorted(m.by_name(objs, "Deployment")), kdir


def test_pods_are_pinned_to_edge_nodes_tolerate_their_taint_and_prefer_one_node(rendered):
    for kdir, objs in rendered.items():
        for d in m.of_kind(objs, "Deployment"):
            name, spec = d["metadata"]["name"], m.pod_spec(d)
            terms = spec["affinity"]["nodeAffinity"]["requiredDuringSchedulingIgnoredDuringExecution"]["nodeSelectorTerms"]
            # terms are ORed, expressions within one ANDed: every term must demand the edge label
            for term in terms:
                assert {"key": EDGE_LABEL, "operator": "In", "values": ["true"]} in term["matchExpressions"], (kdir, name)
            tol = [t for t in spec["tolerations"] if t["key"] == EDGE_LABEL]
            assert tol == [{"key": EDGE_LABEL, "operator": "Equal", "value": "true", "effect": "NoSchedule"}], (kdir, name)
            (pref,) = spec["affinity"]["podAffinity"]["preferredDuringSchedulingIgnoredDuringExecution"]
            term = pref["podAffinityTerm"]
            assert term["topologyKey"] == "kubernetes.io/hostname" and "namespaces" not in term \
                and "namespaceSelector" not in term, (kdir, name)  # its own namespace: this drone's pods only
            assert len(m.pods_selected(objs, term["labelSelector"]["matchLabels"])) == 6, (kdir, name)


# ---- images: the overlays run images pinned by digest (k8s/pin_digests.py) ----
DIGEST_REF = re.compile(r"^[^@:]+(:[0-9]+)?(/[^@:]+)*@sha256:[0-9a-f]{64}$")


def test_overlays_run_every_container_from_an_image_pinned_by_digest(rendered):
    sys.path.insert(0, m.K8S)
    import pin_digests
    pins = pin_digests.pinned()
    assert set(pins) == set(pin_digests.base_images()), "k8s/components/pinned-images lacks an image of the base"
    for kdir, objs in rendered.items():
        if not kdir.startswith("k8s/overlays/"):
            continue
        for d in m.of_kind(objs, "Deployment"):
            for c in m.all_containers(m.pod_spec(d)):
                assert DIGEST_REF.match(c["image"]), (kdir, d["metadata"]["name"], c["name"], c["image"])
                assert c["image"].endswith("@" + pins[pin_digests.image_name(c["image"])])
    res = subprocess.run([sys.executable, os.path.join(m.K8S, "pin_digests.py"), "--check"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


# ---- the ConfigMap: the packages' own YAML files, the ones roslaunch loads ----

def _source(name):
    hits = glob.glob(os.path.join(m.ROOT, "src", "*", "config", name))
    return hits[0] if len(hits) == 1 else None


def test_config_copies_are_in_sync_with_the_packages():
    res = subprocess.run([sys.executable, os.path.join(m.K8S, "sync_config.py"), "--check", "--allow-missing"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert res.returncode == 0, res.stdout


def test_configmap_holds_exactly_the_package_files(rendered):
    for kdir, objs in rendered.items():
        data = m.configmap_files(objs)
        assert data, kdir
        for name, text in data.items():
            src = _source(name)
            assert src, "%s: ConfigMap key %s is no package's config file" % (kdir, name)
            with open(src) as f:
                assert f.read() == text, (kdir, name)


def _loaded_by_pods(objs):
    res = {}
    for d in m.of_kind(objs, "Deployment"):
        inv = m.pod_invocation(m.main_container(d))
        if inv:
            mount = m.config_mount(d)
            assert mount and all(p.startswith(mount) for p in inv[0]), d["metadata"]["name"]
            res[inv[2]] = [p[len(mount):] for p in inv[0]]
    return res


@pytest.mark.parametrize("node", ["trajectory_generator", "state_estimator", "mpc", "optimizer", "udp_tunnel"])
def test_each_pod_loads_its_own_parameters(rendered, node):
    objs = rendered["k8s/base"]
    files = _loaded_by_pods(objs)[node]
    data = m.configmap_files(objs)
    missing = [f for f in files if _source(f) is None]
    if missing:
        pytest.skip("contract config file(s) %s not in any package yet" % ", ".join(missing))
    keys = set()
    for f in files:
        assert f in data, "%s is loaded by the %s pod but not in the ConfigMap" % (f, node)
        keys |= set(yaml.safe_load(data[f]) or {})
    assert node in keys, "no file the %s pod loads has its node key (%s)" % (node, sorted(keys))


# Process-wide settings every node of the control path reads by relative name (paced5g_msgs.realtime),
# loaded by every launch file of the edge and so by every node pod.
PROCESS_WIDE = ["realtime.yaml"]


@pytest.mark.parametrize("node", ["trajectory_generator", "state_estimator", "mpc", "optimizer"])
def test_each_control_pod_loads_exactly_the_files_its_node_reads(rendered, node):
    """The sections a control node reads (paced5g_control.config_files.NODE_SECTIONS) decide its
    --params files, with the process-wide ones: none missing (a silent default), none extra (a fact
    read by nobody)."""
    params = pytest.importorskip("paced5g_control.config_files")
    files = _loaded_by_pods(rendered["k8s/base"])[node]
    assert sorted(files) == sorted(params.node_files(node) + PROCESS_WIDE), node


def _launch_loads(path):
    """Basenames of the files a launch file loads with <rosparam command="load" file="$(find pkg)/config/F">."""
    res = []
    for el in ET.parse(path).getroot().iter("rosparam"):
        f = el.get("file", "")
        if el.get("command", "load") == "load" and "/config/" in f:
            res.append(f.rsplit("/config/", 1)[1])
    return res


# Pod arguments that are where this deployment keeps things, not parameters of the graph.
DEPLOYMENT_SPECIFIC = {"/udp_tunnel/key_file"}  # the Secret's mount path (the launch file takes it as an arg)


def _flatten(value, prefix, out):
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(v, "%s/%s" % (prefix, k), out)
    else:
        out[prefix] = value
    return out


def _pod_params(objs):
    """{param: value} the pods put on the master: their --params files, then their _private:=args."""
    files, private = {}, {}
    data = m.configmap_files(objs)
    for d in m.of_kind(objs, "Deployment"):
        inv = m.pod_invocation(m.main_container(d))
        if not inv:
            continue
        params, _pkg, exe, args = inv
        for p in params:
            _flatten(yaml.safe_load(data[os.path.basename(p)]) or {}, "", files)
        for a in args:
            if a.startswith("_") and ":=" in a:
                k, v = a[1:].split(":=", 1)
                private["/%s/%s" % (exe, k)] = yaml.safe_load(v)
    return files, private


def _edge_launch_params():
    roslaunch_config = pytest.importorskip("roslaunch.config", reason="needs ROS's roslaunch to read the launch files")
    edge = sorted(glob.glob(os.path.join(m.ROOT, "src", "*", "launch", "edge.launch")))
    if edge:
        files = [edge[0]]
    else:  # until the lead's edge.launch: what it will include
        files = [os.path.join(m.ROOT, "src/paced5g_control/launch/control.launch"),
                 (os.path.join(m.ROOT, "src/paced5g_tunnel/launch/tunnel.launch"), ["role:=edge"])]
        if not all(os.path.exists(f if isinstance(f, str) else f[0]) for f in files):
            pytest.skip("neither edge.launch nor control.launch + tunnel.launch exist yet")
    cfg = roslaunch_config.load_config_default(files, None)
    return {k: p.value for k, p in cfg.params.items() if not k.startswith(("/roslaunch", "/run_id", "/rosdistro", "/rosversion"))}


def test_pods_put_the_same_parameters_on_the_master_as_the_edge_launch():
    objs = m.render("k8s/base")
    files, private = _pod_params(objs)
    launch = _edge_launch_params()
    missing_config = [n for n, f in _loaded_by_pods(objs).items() for x in f if x not in m.configmap_files(objs)]
    if missing_config:
        pytest.skip("pods whose config is not in any package yet: %s" % ", ".join(missing_config))
    pods = dict(files, **private)
    assert sorted(set(launch) - set(pods)) == [], "the launch files set these, the pods do not"
    assert sorted(set(pods) - set(launch)) == [], "the pods set these, the launch files do not"
    differ = {k: (pods[k], launch[k]) for k in pods if pods[k] != launch[k] and k not in DEPLOYMENT_SPECIFIC}
    assert not differ, differ
    assert set(private) >= DEPLOYMENT_SPECIFIC


# Opt-in extras of the edge launch files that the Kubernetes stack does not run (no pod): loaded only
# under an `if="$(arg X)"` whose default is false. A new one must be added here, or given a pod.
NOT_DEPLOYED = {
    "live_view.yaml": "the rviz live view (control.launch live_view:=true), for a desk, not the edge cluster",
    "aggregator/analyzers_edge.yaml": "diagnostic_aggregator (aggregator:=true; Debian 12 ships none)",
}


def _opt_in_loads(path):
    """{file: arg} of the config files a launch file loads only when an arg that defaults to false is set."""
    root = ET.parse(path).getroot()
    off = {a.get("name") for a in root.iter("arg") if a.get("default") == "false"}
    out = {}

    def walk(el, gate):
        m_if = re.match(r"^\$\(arg (\w+)\)$", el.get("if", ""))
        gate = gate or (m_if.group(1) if m_if and m_if.group(1) in off else None)
        f = el.get("file", "")
        if el.tag == "rosparam" and gate and "/config/" in f:
            out[f.rsplit("/config/", 1)[1]] = gate
        for child in el:
            walk(child, gate)
    walk(root, None)
    return out


def test_launch_files_load_only_files_of_the_configmap_or_the_onboard_side():
    data = m.configmap_files(m.render("k8s/base"))
    launches = glob.glob(os.path.join(m.ROOT, "src", "*", "launch", "*.launch")) + \
        glob.glob(os.path.join(m.ROOT, "src", "paced5g_control", "test", "rostest", "*.test"))
    loads = [(p, f) for p in launches for f in _launch_loads(p)]
    assert loads, "no launch file loads a config file"
    for path, f in loads:
        if "paced5g_control" not in path or not _source(f):
            continue
        if f in NOT_DEPLOYED and (path.endswith(".test") or f in _opt_in_loads(path)):
            continue  # its own rostest, or opt-in in a launch file
        assert f in data, "%s loads %s, which the edge ConfigMap lacks (opt-in extras: NOT_DEPLOYED)" % (path, f)


# ---- recovery (k8s/README.md "Recovery"): what restarts whom, and within what time ----
LIVENESS_WINDOW_S = 30   # a node lost to a restarted master is restarted by liveness within this, watch or not
STARTUP_BUDGET_S = 60    # a restarted node container's startupProbe grant (a respawned optimizer: ~1.5 s, warm cache)


def _window(probe):
    return probe.get("periodSeconds", 10) * probe.get("failureThreshold", 3)


def test_every_container_that_leaves_or_fails_liveness_is_restarted_in_bounded_time(rendered):
    for kdir, objs in rendered.items():
        for d in m.of_kind(objs, "Deployment"):
            name, c = d["metadata"]["name"], m.main_container(d)
            # a Deployment admits only Always: a node leaving by itself (master_watch, EXIT_CODE) comes back
            assert m.pod_spec(d).get("restartPolicy", "Always") == "Always", (kdir, name)
            assert _window(c["livenessProbe"]) <= LIVENESS_WINDOW_S, (kdir, name)
            # the master's readiness gates its Service's DNS name, which every node's watch dials
            assert _window(c["readinessProbe"]) <= 10, (kdir, name)
            if m.pod_invocation(c) is not None:
                assert _window(c["startupProbe"]) >= STARTUP_BUDGET_S, (kdir, name)


def test_no_pod_turns_its_master_watch_off(rendered):
    """The pods rely on both: the in-node watch (seconds) and the liveness probe (its backstop)."""
    objs = rendered["k8s/base"]
    for text in m.configmap_files(objs).values():
        doc = yaml.safe_load(text) or {}
        assert (doc.get("master_watch") or {}).get("enabled", True) is True
    for d in m.of_kind(objs, "Deployment"):
        inv = m.pod_invocation(m.main_container(d))
        assert not inv or not [a for a in inv[3] if "master_watch" in a], d["metadata"]["name"]
