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
