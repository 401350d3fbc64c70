#!/usr/bin/env python3
"""Pin the images the drones' overlays run to the digests of built images.

A tag can be pushed again; a digest names one image for ever. Every overlay includes the kustomize
component k8s/components/pinned-images, whose `images:` entries this script writes, so one command
pins every drone at once (the base keeps the tag, for kustomize edit and for local builds).

Where the digests come from (any mix; NAME is the image name the base uses, e.g. paced5g-edge):
  --digest NAME=sha256:HEX          as given
  --digest NAME=FILE                the file `skopeo copy --digestfile` / `podman push --digestfile`
                                    writes (one line, sha256:HEX)
  --digests FILE                    lines `NAME sha256:HEX` or `REF@sha256:HEX` (# comments)
  --from-storage REF                `skopeo inspect containers-storage:REF`, e.g.
                                    localhost/paced5g-edge:0.1.0-bookworm (what docker/build.sh builds)
  --from-build [IMAGES_JSON]        the images.json docker/build.sh writes (.paced5g/images/): each
                                    target's image and digest; targets the base does not run are skipped
The digest a cluster pulls is the one of the manifest in its registry: pushing may compress the
layers again and change it, so pin what the push reports (--digestfile) when there is a registry.

  k8s/pin_digests.py --registry REG --digest paced5g-edge=edge.digest
  k8s/pin_digests.py --check        exit 1 unless every image of the base is pinned
"""
import argparse
import json
import os
import re
import subprocess
import sys

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BASE = os.path.join(ROOT, "k8s", "base", "kustomization.yaml")
COMPONENT = os.path.join(ROOT, "k8s", "components", "pinned-images", "kustomization.yaml")
IMAGES_JSON = os.path.join(ROOT, ".paced5g", "images", "images.json")
DIGEST = re.compile(r"^sha256:[0-9a-f]{64}$")
HEADER = """# WRITTEN by k8s/pin_digests.py: the digests of the built images every drone's overlay runs.
# Re-run the script after a build or push; do not edit by hand.
"""


class PinError(Exception):
    """A digest that is missing, malformed or for an image the base does not use."""


def base_images(path=BASE):
    """{name: newName or name} of the base's `images:` entries (the names the containers use)."""
    with open(path) as f:
        doc = yaml.safe_load(f)
    return {e["name"]: e.get("newName", e["name"]) for e in doc.get("images", [])}


def image_name(ref):
    """paced5g-edge of localhost/paced5g-edge:0.1.0, reg:5000/x/paced5g-edge@sha256:..."""
    last = ref.split("@", 1)[0].rsplit("/", 1)[-1]
    return last.split(":", 1)[0]


def checked(name, digest, where):
    digest = digest.strip()
    if not DIGEST.match(digest):
        raise PinError("%s: %r for %s is no sha256:<64 hex> digest" % (where, digest, name))
    return digest


def parse_digest_arg(arg):
    """NAME=sha256:HEX or NAME=FILE -> (name, digest)."""
    name, sep, value = arg.partition("=")
    if not sep or not name:
        raise PinError("--digest %r: want NAME=sha256:HEX or NAME=FILE" % arg)
    if not value.startswith("sha256:"):
        if not os.path.isfile(value):
            raise PinError("--digest %s: %s is neither a digest nor a file" % (name, value))
        with open(value) as f:
            value = f.read()
    return name, checked(name, value, "--digest")


def parse_digest_file(path):
    """[(name, digest)] of a digest list: `NAME sha256:HEX` or `REF@sha256:HEX` per line."""
    out = []
    with open(path) as f:
        for n, raw in enumerate(f, 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            if "@" in line and len(line.split()) == 1:
                ref, digest = line.split("@", 1)
            else:
                parts = line.split()
                if len(parts) != 2:
                    raise PinError("%s:%d: want `NAME sha256:HEX` or `REF@sha256:HEX`, got %r" % (path, n, line))
                ref, digest = parts
            out.append((image_name(ref), checked(ref, digest, "%s:%d" % (path, n))))
    return out


def storage_digest(ref, run=subprocess.run):
    """The manifest digest of REF in the local containers-storage (buildah/podman's)."""
    try:
        res = run(["skopeo", "inspect", "--format", "{{.Digest}}", "containers-storage:" + ref],
                  capture_output=True, text=True, timeout=120)
    except FileNotFoundError:
        raise PinError("--from-storage needs skopeo (apt-get install skopeo)") from None
    if res.returncode != 0:
        raise PinError("skopeo inspect containers-storage:%s failed: %s" % (ref, res.stderr.strip()))
    return image_name(ref), checked(ref, res.stdout, "containers-storage:" + ref)


def build_digests(path, names):
    """[(name, digest)] of docker/build.sh's images.json for the images the base runs."""
    try:
        with open(path) as f:
            built = json.load(f)
    except (OSError, ValueError) as e:
        raise PinError("cannot read %s (run docker/build.sh): %s" % (path, e)) from None
    out = []
    for target, entry in sorted(built.items()):
        if not isinstance(entry, dict) or "image" not in entry:
            continue
        name = image_name(entry["image"])
        if name in names:
            out.append((name, checked(name, entry.get("digest", ""), "%s (%s)" % (path, target))))
    return out


def component_text(pins, names, registry=None):
    """The component's kustomization: one images: entry per pinned name, sorted."""
    entries = []
    for name in sorted(pins):
        new = "%s/%s" % (registry.rstrip("/"), name) if registry else names[name]
        entries.append({"name": name, "newName": new, "digest": pins[name]})
    doc = {"apiVersion": "kustomize.config.k8s.io/v1alpha1", "kind": "Component", "images": entries}
    return HEADER + yaml.safe_dump(doc, sort_keys=False)


def collect(args, names):
    pins = {}
    found = [parse_digest_arg(a) for a in args.digest]
    for path in args.digests:
        found += parse_digest_file(path)
    found += [storage_digest(ref) for ref in args.from_storage]
    if args.from_build:
        found += build_digests(args.from_build, names)
    for name, digest in found:
        if name not in names:
            raise PinError("%s is no image of k8s/base (it uses %s)" % (name, ", ".join(sorted(names))))
        if pins.get(name, digest) != digest:
            raise PinError("two digests for %s: %s and %s" % (name, pins[name], digest))
        pins[name] = digest
    return pins


def pinned(path=COMPONENT):
    """{name: digest} the component holds now ({} if it does not exist)."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    return {e["name"]: e.get("digest", "") for e in doc.get("images", [])}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--digest", action="append", default=[], metavar="NAME=DIGEST|FILE")
    ap.add_argument("--digests", action="append", default=[], metavar="FILE")
    ap.add_argument("--from-storage", action="append", default=[], metavar="REF")
    ap.add_argument("--from-build", nargs="?", const=IMAGES_JSON, metavar="IMAGES_JSON")
    ap.add_argument("--registry", help="where the cluster pulls from: newName REGISTRY/NAME")
    ap.add_argument("--base", default=BASE, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=COMPONENT, help="the component's kustomization.yaml")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 unless every image is pinned")
    args = ap.parse_args(argv)
    names = base_images(args.base)
    try:
        if args.check:
            have = pinned(args.out)
            bad = [n for n in sorted(names) if not DIGEST.match(have.get(n, ""))]
            for n in bad:
                print("pin_digests: %s is not pinned by digest in %s" % (n, args.out), file=sys.stderr)
            return 1 if bad else 0
        pins = collect(args, names)
        missing = sorted(set(names) - set(pins))
        if missing:  # all at once: a half-pinned stack would run images of two builds
            raise PinError("no digest for %s (see --help)" % ", ".join(missing))
    except PinError as e:
        print("pin_digests: %s" % e, file=sys.stderr)
        return 2
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        f.write(component_text(pins, names, args.registry))
    for name in sorted(pins):
        print("pin_digests: %s -> %s" % (name, pins[name]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
