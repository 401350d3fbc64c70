"""Key schedule and AEAD: RFC 5869 vectors, key separation, tamper detection."""
import os

import pytest
from cryptography.hazmat.primitives import hashes
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from paced5g_tunnel import crypto


def test_hkdf_rfc5869_test_case_1():
    okm = crypto.hkdf_sha256(b"\x0b" * 22, bytes(range(13)), bytes(range(0xF0, 0xFA)), 42)
    assert okm.hex() == ("3cb25f25faacd57a90434f64d0362f2a2d2d0a90cf1a5a4c5db02d56ecc4c5bf"
                         "34007208d5b887185865")


def test_hkdf_rfc5869_test_case_3_empty_salt_and_info():
    okm = crypto.hkdf_sha256(b"\x0b" * 22, b"", b"", 42)
    assert okm.hex() == ("8da4e775a563c18f715f802a063c5a31b8a11f5c5ee1879ec3454e5f3c738d2d"
                         "9d201395faa4b61a96c8")


def test_hkdf_matches_cryptography_for_random_inputs():
    for _ in range(20):
        ikm, salt, info = os.urandom(32), os.urandom(8), os.urandom(20)
        ref = HKDF(algorithm=hashes.SHA256(), length=32, salt=salt, info=info).derive(ikm)
        assert crypto.hkdf_sha256(ikm, salt, info) == ref


def test_keys_differ_by_session_direction_and_psk():
    psk = os.urandom(32)
    keys = {crypto.session_key(psk, s, d) for s in (1, 2) for d in crypto.DIRECTIONS}
    keys.add(crypto.session_key(os.urandom(32), 1, "up"))
    assert len(keys) == 5
    with pytest.raises(ValueError):
        crypto.session_key(psk, 1, "sideways")


def test_seal_open_and_any_change_is_rejected():
    c = crypto.SessionCipher(os.urandom(32))
    hdr, msg = b"H" * 34, b"payload bytes"
    ct = c.seal(5, hdr, msg)
    assert len(ct) == len(msg) + crypto.TAG_LEN and msg not in ct
    assert c.open(5, hdr, ct) == msg
    for seq, h, body in [(6, hdr, ct), (5, b"h" + hdr[1:], ct), (5, hdr, ct[:-1]),
                         (5, hdr, bytes([ct[0] ^ 1]) + ct[1:]), (5, hdr, b"")]:
        with pytest.raises(crypto.AuthError):
            c.open(seq, h, body)


def test_reflected_datagram_fails_under_the_other_direction():
    psk = os.urandom(32)
    up = crypto.Keyring(psk).cipher(9, "up")
    down = crypto.Keyring(psk).cipher(9, "down")
    ct = up.seal(1, b"hdr", b"x")
    with pytest.raises(crypto.AuthError):
        down.open(1, b"hdr", ct)


def test_keyring_insecure_and_bad_key_length():
    ring = crypto.Keyring(None)
    assert not ring.secure and ring.overhead == 0
    assert ring.cipher(1, "up").seal(1, b"h", b"plain") == b"plain"
    with pytest.raises(ValueError):
        crypto.Keyring(b"short")
