"""Key files and the environment variable; refusing to start without a key."""
import os
import stat

import pytest

from paced5g_tunnel import keyfile


def test_write_then_load_owner_only(tmp_path):
    path = str(tmp_path / "t.key")
    k = keyfile.write_key_file(path)
    assert len(k) == 32
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    assert keyfile.load_key(path) == k
    with pytest.raises(FileExistsError):
        keyfile.write_key_file(path)
    k2 = keyfile.write_key_file(path, force=True)
    assert k2 != k and keyfile.load_key(path) == k2


def test_env_variable_and_file_precedence(tmp_path):
    k = keyfile.generate_key()
    env = {"MYKEY": "  " + keyfile.format_key(k) + "\n"}
    assert keyfile.load_key("", "MYKEY", env) == k
    path = str(tmp_path / "f.key")
    kf = keyfile.write_key_file(path)
    assert keyfile.load_key(path, "MYKEY", env) == kf


@pytest.mark.parametrize("text", ["", "abc", "zz" * 32, "00" * 31, "00" * 33])
def test_malformed_keys_are_refused(tmp_path, text):
    with pytest.raises(keyfile.KeyfileError):
        keyfile.load_key("", "K", {"K": text or " "})


def test_missing_key_explains_how_to_fix(tmp_path):
    with pytest.raises(keyfile.KeyfileError) as e:
        keyfile.load_key("", "NOPE", {})
    assert "insecure" in str(e.value) and "NOPE" in str(e.value)
    with pytest.raises(keyfile.KeyfileError) as e:
        keyfile.load_key(str(tmp_path / "absent.key"))
    assert "absent.key" in str(e.value)


def test_cli_writes_a_key_and_refuses_to_overwrite(tmp_path, capsys):
    path = str(tmp_path / "cli.key")
    assert keyfile.main([path]) == 0
    k = keyfile.load_key(path)
    assert keyfile.main([path]) == 1
    assert keyfile.load_key(path) == k
    assert keyfile.main(["--force", path]) == 0 and keyfile.load_key(path) != k


# issue #13 item 6: key files others can read, --force through links and old modes, weak keys

def test_a_key_file_others_or_the_group_can_read_is_refused(tmp_path):
    path = str(tmp_path / "open.key")
    k = keyfile.write_key_file(path)
    group_read = () if os.geteuid() == 0 else (0o640,)   # root's own file may be 0640 (see below)
    for mode in (0o644, 0o604, 0o660, 0o620, 0o666) + group_read:
        os.chmod(path, mode)
        with pytest.raises(keyfile.KeyfileError) as e:
            keyfile.load_key(path)
        assert "chmod 600" in str(e.value) and "%04o" % mode in str(e.value)
    for mode in (0o600, 0o400):
        os.chmod(path, mode)
        assert keyfile.load_key(path) == k


def test_group_read_is_allowed_only_on_a_root_owned_file():
    """A Kubernetes Secret volume (defaultMode 0440, root-owned, group = fsGroup) loads; the same
    mode on a file the tunnel's own user owns does not."""
    def st(uid, mode):
        return os.stat_result((stat.S_IFREG | mode, 0, 0, 1, uid, 0, 65, 0, 0, 0))

    assert keyfile.exposure(st(0, 0o440), euid=10001) is None
    assert keyfile.exposure(st(0, 0o640), euid=0) is None
    assert "group may read" in keyfile.exposure(st(10001, 0o440), euid=10001)
    assert "group may access" in keyfile.exposure(st(0, 0o460), euid=10001)
    assert "others" in keyfile.exposure(st(0, 0o444), euid=10001)
    assert "owned by uid 4242" in keyfile.exposure(st(4242, 0o400), euid=10001)
    assert keyfile.exposure(st(10001, 0o400), euid=10001) is None


def test_force_replaces_an_open_file_with_mode_0600(tmp_path):
    path = str(tmp_path / "old.key")
    with open(path, "w") as f:                  # made by hand: umask 022 -> 0644
        f.write(keyfile.format_key(keyfile.generate_key()))
    os.chmod(path, 0o644)
    assert keyfile.main(["--force", path]) == 0
    assert stat.S_IMODE(os.stat(path).st_mode) == 0o600
    keyfile.load_key(path)


def test_force_never_writes_through_a_symbolic_link(tmp_path, capsys):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    os.chmod(str(victim), 0o644)
    link = str(tmp_path / "link.key")
    os.symlink(str(victim), link)
    assert keyfile.main(["--force", link]) == 1
    assert "symbolic link" in capsys.readouterr().err
    assert victim.read_text() == "precious\n" and stat.S_IMODE(victim.stat().st_mode) == 0o644
    assert os.path.islink(link)
    assert keyfile.main([link]) == 1            # without --force: exists
    assert victim.read_text() == "precious\n"
    dangling = str(tmp_path / "dangling.key")
    os.symlink(str(tmp_path / "nowhere"), dangling)
    assert keyfile.main(["--force", dangling]) == 1 and not (tmp_path / "nowhere").exists()


def test_force_refuses_a_hard_linked_file(tmp_path):
    path = str(tmp_path / "a.key")
    keyfile.write_key_file(path)
    os.link(path, str(tmp_path / "b.key"))
    with pytest.raises(keyfile.KeyfileError, match="hard links"):
        keyfile.write_key_file(path, force=True)


WEAK = {"zero": bytes(32), "ones": b"\xff" * 32, "counting": bytes(range(32)), "from_200": bytes(range(200, 232)),
        "deadbeef": b"\xde\xad\xbe\xef" * 8, "15_values": bytes(range(15)) * 2 + b"\x00\x01",
        "passphrase": b"correct horse battery staple 12!"}


@pytest.mark.parametrize("weak", list(WEAK.values()), ids=list(WEAK))
def test_weak_keys_are_refused_at_load_and_at_generation(tmp_path, weak, monkeypatch):
    assert len(weak) == 32 and keyfile.weakness(weak)
    with pytest.raises(keyfile.KeyfileError, match="weak key"):
        keyfile.load_key("", "K", {"K": keyfile.format_key(weak)})
    path = str(tmp_path / "weak.key")
    with open(path, "w") as f:
        f.write(keyfile.format_key(weak))
    os.chmod(path, 0o600)
    with pytest.raises(keyfile.KeyfileError, match="weak key"):
        keyfile.load_key(path)
    with pytest.raises(keyfile.KeyfileError, match="weak key"):
        keyfile.write_key_file(str(tmp_path / "new.key"), key=weak)
    assert not (tmp_path / "new.key").exists()
    monkeypatch.setattr(os, "urandom", lambda n: weak[:n])   # a broken generator
    with pytest.raises(keyfile.KeyfileError, match="weak key"):
        keyfile.generate_key()
    assert keyfile.main([str(tmp_path / "cli.key")]) == 1 and not (tmp_path / "cli.key").exists()


def test_random_keys_pass_the_weakness_check():
    assert all(keyfile.weakness(os.urandom(32)) is None for _ in range(20000))


def test_force_gives_the_key_a_new_file_an_open_reader_keeps_the_old_key(tmp_path):
    p = str(tmp_path / "k.key")
    old = keyfile.write_key_file(p)
    with open(p) as reader:                       # opened before the rewrite (e.g. while it was 0644)
        new = keyfile.write_key_file(p, force=True)
        assert new != old
        assert keyfile.parse_key(reader.read(), "old fd") == old
    assert keyfile.read_key_file(p) == new
    assert stat.S_IMODE(os.stat(p).st_mode) == 0o600
    assert [f for f in os.listdir(str(tmp_path)) if f != "k.key"] == []   # no temporary file left


def test_a_fifo_is_refused_at_once_not_opened(tmp_path):
    p = str(tmp_path / "fifo")
    os.mkfifo(p)
    with pytest.raises(FileExistsError):
        keyfile.write_key_file(p)
    with pytest.raises(keyfile.KeyfileError, match="not a regular file"):
        keyfile.write_key_file(p, force=True)
    assert stat.S_ISFIFO(os.lstat(p).st_mode)
