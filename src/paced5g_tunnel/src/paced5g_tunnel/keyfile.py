"""The tunnel's pre-shared key: generate, store, load (ROS-free).

A key is 32 random bytes written as 64 hex characters (one line), so it can live in a file,
in an environment variable or in a Kubernetes Secret (``kubectl create secret generic
paced5g-tunnel-key --from-file=tunnel.key``) unchanged. No key is ever kept in the repository.

    python3 -m paced5g_tunnel.keyfile PATH          # write a new key (mode 0600), refuse to overwrite
    python3 -m paced5g_tunnel.keyfile --force PATH  # replace it
"""
import argparse
import binascii
import os
import sys

from paced5g_tunnel.crypto import KEY_LEN

DEFAULT_ENV = "PACED5G_TUNNEL_KEY"


class KeyfileError(ValueError):
    """No usable key (missing, unreadable or malformed); the message says which and where."""


def generate_key():
    return os.urandom(KEY_LEN)


def format_key(key):
    return binascii.hexlify(key).decode("ascii") + "\n"


def parse_key(text, where):
    """64 hex characters (surrounding whitespace ignored) -> 32 bytes."""
    s = text.strip()
    if len(s) != 2 * KEY_LEN:
        raise KeyfileError("%s: a key is %d hex characters, found %d characters" % (where, 2 * KEY_LEN, len(s)))
    try:
        return binascii.unhexlify(s)
    except (binascii.Error, ValueError):
        raise KeyfileError("%s: the key is not hexadecimal" % (where,)) from None


def write_key_file(path, key=None, force=False):
    """Write a (new) key to ``path`` readable by its owner only; returns the key."""
    key = generate_key() if key is None else key
    flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if force else os.O_EXCL)
    fd = os.open(path, flags, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(format_key(key))
    return key


def load_key(key_file="", key_env=DEFAULT_ENV, environ=None):
    """The key from ``key_file`` if given, else from the environment variable ``key_env``.

    Raises KeyfileError if neither yields a well-formed key (the caller refuses to start).
    """
    environ = os.environ if environ is None else environ
    if key_file:
        try:
            with open(key_file) as f:
                text = f.read(4096)
        except OSError as e:
            raise KeyfileError("cannot read key file %s: %s" % (key_file, e.strerror)) from None
        return parse_key(text, "key file %s" % key_file)
    if key_env and environ.get(key_env):
        return parse_key(environ[key_env], "environment variable %s" % key_env)
    raise KeyfileError("no key: set ~key_file or the environment variable %s (create one with "
                    "`python3 -m paced5g_tunnel.keyfile PATH`), or set ~insecure: true to run "
                    "WITHOUT encryption or authentication" % (key_env or DEFAULT_ENV))


def main(argv=None):
    ap = argparse.ArgumentParser(description="Write a new PACED-5G tunnel pre-shared key file.")
    ap.add_argument("path")
    ap.add_argument("--force", action="store_true", help="replace an existing file")
    args = ap.parse_args(argv)
    try:
        write_key_file(args.path, force=args.force)
    except FileExistsError:
        print("%s exists; use --force to replace it" % args.path, file=sys.stderr)
        return 1
    print("wrote a new tunnel key to %s" % args.path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
