"""The tunnel's pre-shared key: generate, store, load (ROS-free).

A key is 32 random bytes written as 64 hex characters (one line), so it can live in a file,
in an environment variable or in a Kubernetes Secret (``kubectl create secret generic
paced5g-tunnel-key --from-file=tunnel.key``) unchanged. No key is ever kept in the repository.

    python3 -m paced5g_tunnel.keyfile PATH          # write a new key (mode 0600), refuse to overwrite
    python3 -m paced5g_tunnel.keyfile --force PATH  # replace it (never through a symbolic link)

Refused at load, with the reason and the fix in the message (README "Key files"):

- a key file that others may read or write, or that its group may write; a group-readable one
  only when root owns it (0640/0440: what a Kubernetes Secret volume with ``defaultMode: 0440``
  gives a non-root container), the rule PostgreSQL applies to its TLS key. Whoever can read the
  file can impersonate either end, so a loud warning would be a warning nobody acts on;
- a key that is not random: all bytes equal (the all-zero key), fewer than 16 distinct byte
  values (a repeated pattern), an arithmetic sequence, or only printable ASCII (a passphrase
  spelled in hex). Each happens to 32 bytes from a good random generator with a probability
  below 2e-14, so a refusal means a key someone typed or a broken generator.
"""
import argparse
import binascii
import errno
import os
import stat
import sys
import tempfile

from paced5g_tunnel.crypto import KEY_LEN

DEFAULT_ENV = "PACED5G_TUNNEL_KEY"
MIN_DISTINCT = 16       # byte values in 32 random bytes: P(fewer) = 3e-17
_MAX_FILE = 4096        # a key file is one line; never read more


class KeyfileError(ValueError):
    """No usable key (missing, unreadable, malformed, weak or exposed); the message says which and where."""


def weakness(key):
    """Why ``key`` (bytes) does not look random, or None."""
    if len(set(key)) == 1:
        return "all its bytes are 0x%02x" % key[0]
    if len({(b - a) & 0xFF for a, b in zip(key, key[1:])}) == 1:
        return "its bytes are an arithmetic sequence"
    if len(set(key)) < MIN_DISTINCT:
        return "it has only %d distinct byte values (a repeated pattern)" % len(set(key))
    if all(0x20 <= b <= 0x7E for b in key):
        return "it is printable ASCII text (a passphrase, not random bytes)"
    return None


def check_key(key, where):
    """``key`` if it is KEY_LEN random-looking bytes; KeyfileError otherwise."""
    if len(key) != KEY_LEN:
        raise KeyfileError("%s: a key is %d bytes, got %d" % (where, KEY_LEN, len(key)))
    why = weakness(key)
    if why is not None:
        raise KeyfileError("%s: refusing a weak key: %s; generate one with `python3 -m paced5g_tunnel.keyfile "
                           "PATH`" % (where, why))
    return key


def generate_key():
    """32 bytes from the OS generator; KeyfileError if they are weak (a broken generator)."""
    return check_key(os.urandom(KEY_LEN), "os.urandom")


def format_key(key):
    return binascii.hexlify(key).decode("ascii") + "\n"


def parse_key(text, where):
    """64 hex characters (surrounding whitespace ignored) -> 32 bytes that pass :func:`check_key`."""
    s = text.strip()
    if len(s) != 2 * KEY_LEN:
        raise KeyfileError("%s: a key is %d hex characters, found %d characters" % (where, 2 * KEY_LEN, len(s)))
    try:
        key = binascii.unhexlify(s)
    except (binascii.Error, ValueError):
        raise KeyfileError("%s: the key is not hexadecimal" % (where,)) from None
    return check_key(key, where)


def exposure(st, euid=None):
    """Why a key file with stat ``st`` is not private enough, or None (the module docstring's rule)."""
    euid = os.geteuid() if euid is None else euid
    mode = stat.S_IMODE(st.st_mode)
    if not stat.S_ISREG(st.st_mode):
        return "it is not a regular file"
    if st.st_uid not in (euid, 0):
        return "it is owned by uid %d, neither this user (%d) nor root" % (st.st_uid, euid)
    if mode & 0o007:
        return "others may access it (mode %04o)" % mode
    group_ok = 0o040 if st.st_uid == 0 else 0
    if mode & 0o070 & ~group_ok:
        return "its group may %s it (mode %04o)" % ("read" if mode & 0o070 == 0o040 else "access", mode)
    return None


def read_key_file(path):
    """The key in ``path``, after the file's owner and mode passed :func:`exposure` (checked on
    the opened file, so a swap between check and read cannot slip through)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)   # NONBLOCK: a FIFO must not hang the start
    except OSError as e:
        raise KeyfileError("cannot read key file %s: %s" % (path, e.strerror)) from None
    with os.fdopen(fd, "rb") as f:
        why = exposure(os.fstat(fd))
        if why is not None:
            raise KeyfileError("key file %s: refusing it: %s; `chmod 600 %s` (or 0400), owned by the user "
                               "that runs the tunnel" % (path, why, path))
        data = f.read(_MAX_FILE)
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise KeyfileError("key file %s: the key is not hexadecimal" % (path,)) from None
    return parse_key(text, "key file %s" % path)


def _check_target(path, force):
    """Refuse what a key must never replace: anything but one regular file, and an existing file
    unless ``force`` (FileExistsError)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not force:
        raise FileExistsError(errno.EEXIST, "exists; use --force to replace it", path)
    if stat.S_ISLNK(st.st_mode):
        raise KeyfileError("%s is a symbolic link: refusing to write a key through it" % path)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        raise KeyfileError("%s is %s: refusing to write a key into it" % (
            path, "not a regular file" if not stat.S_ISREG(st.st_mode) else "a file with other hard links"))


def write_key_file(path, key=None, force=False):
    """Write a (new) key to ``path``, mode 0600 whatever the file had or the umask; returns the key.

    The key goes into a new file (mkstemp: O_EXCL, 0600) in the same directory, is fsynced, and
    only then takes the name: linked to it (never clobbering a file that appeared meanwhile), or
    with ``force`` renamed over the old one. So a process that opened the old file keeps reading
    the old key, never the new one, and a symbolic link, a FIFO or a hard-linked file at ``path``
    is refused before anything is opened (nothing is written through it, nothing can hang).
    """
    key = generate_key() if key is None else check_key(key, "the key to write")
    _check_target(path, force)
    directory = os.path.dirname(os.path.abspath(path))
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".paced5g-key-")
    except OSError as e:
        raise KeyfileError("cannot write key file %s: %s" % (path, e.strerror)) from None
    try:
        with os.fdopen(fd, "w") as f:
            os.fchmod(fd, 0o600)
            f.write(format_key(key))
            f.flush()
            os.fsync(fd)
        if force:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)          # FileExistsError if a file took the name meanwhile
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
    return key


def load_key(key_file="", key_env=DEFAULT_ENV, environ=None):
    """The key from ``key_file`` if given, else from the environment variable ``key_env``.

    Raises KeyfileError if neither yields a well-formed, random-looking key from a private file
    (the caller refuses to start).
    """
    environ = os.environ if environ is None else environ
    if key_file:
        return read_key_file(key_file)
    if key_env and environ.get(key_env):
        return parse_key(environ[key_env], "environment variable %s" % key_env)
    raise KeyfileError("no key: set ~key_file or the environment variable %s (create one with "
                    "`python3 -m paced5g_tunnel.keyfile PATH`), or set ~insecure: true to run "
                    "WITHOUT encryption or authentication" % (key_env or DEFAULT_ENV))


def main(argv=None):
    ap = argparse.ArgumentParser(description="Write a new PACED-5G tunnel pre-shared key file.")
    ap.add_argument("path")
    ap.add_argument("--force", action="store_true", help="replace an existing file (never through a symlink)")
    args = ap.parse_args(argv)
    try:
        write_key_file(args.path, force=args.force)
    except FileExistsError:
        print("%s exists; use --force to replace it" % args.path, file=sys.stderr)
        return 1
    except (KeyfileError, OSError) as e:
        print("cannot write %s: %s" % (args.path, getattr(e, "strerror", None) or e), file=sys.stderr)
        return 1
    print("wrote a new tunnel key to %s" % args.path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
