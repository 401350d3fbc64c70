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


def test_traffic_keys_depend_on_both_instances_both_challenges_direction_and_psk():
    """A recording of one pairing is useless to any other: change any input, get another key and id."""
    psk = os.urandom(32)
    base = (1, 2, 3, 4)
    variants = [base, (9, 2, 3, 4), (1, 9, 3, 4), (1, 2, 9, 4), (1, 2, 3, 9)]
    out = {crypto.traffic_key(psk, *v, d) for v in variants for d in crypto.DIRECTIONS}
    out.add(crypto.traffic_key(os.urandom(32), *base, "up"))
    assert len(out) == 11 and len({sid for sid, _ in out}) == 11
    assert crypto.traffic_key(psk, *base, "up") == crypto.traffic_key(psk, *base, "up")   # both ends agree
    assert len({crypto.control_key(psk, d) for d in crypto.DIRECTIONS}) == 2
    with pytest.raises(ValueError):
        crypto.traffic_key(psk, *base, "sideways")
    with pytest.raises(ValueError):
        crypto.control_key(psk, "sideways")


def test_a_link_name_separates_every_key_and_the_default_is_the_unnamed_schedule():
    """Review H2: pairs sharing one pre-shared key but not a link name cannot open each other's
    records. The default (no name) keeps the info strings of the unnamed schedule."""
    psk, base = os.urandom(32), (1, 2, 3, 4)
    for d in crypto.DIRECTIONS:
        keys = {crypto.control_key(psk, d, link) for link in ("", "drone-a", "drone-b")}
        sids = {crypto.traffic_key(psk, *base, d, link) for link in ("", "drone-a", "drone-b")}
        assert len(keys) == 3 and len(sids) == 3
        assert crypto.control_key(psk, d) == crypto.hkdf_sha256(psk, b"", b"paced5g-tunnel v2 control " + d.encode())
        named = crypto.hkdf_sha256(psk, b"", b"paced5g-tunnel v2 control " + d.encode() + b"\x00drone-a")
        assert crypto.control_key(psk, d, "drone-a") == named
    a, b = crypto.Keyring(psk, "drone-a").control("up"), crypto.Keyring(psk, "drone-b").control("up")
    hdr = b"H" * 34
    with pytest.raises(crypto.AuthError):
        b.open(1, hdr, a.seal(1, hdr, b"ping"))


def test_control_nonce_includes_the_instance_id():
    """Two instances' control records with the same seq never share a nonce under the control key."""
    c = crypto.ControlCipher(os.urandom(32))
    h1, h2 = b"H" * 10 + b"\x01" * 8 + b"T" * 16, b"H" * 10 + b"\x02" * 8 + b"T" * 16
    a, b = c.seal(1, h1, b"same"), c.seal(1, h2, b"same")
    assert a != b and c.open(1, h1, a) == b"same"
    with pytest.raises(crypto.AuthError):
        c.open(1, h2, a)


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
    _, up = crypto.Keyring(psk).traffic(1, 2, 3, 4, "up")
    _, down = crypto.Keyring(psk).traffic(1, 2, 3, 4, "down")
    ct = up.seal(1, b"hdr", b"x")
    with pytest.raises(crypto.AuthError):
        down.open(1, b"hdr", ct)


def test_keyring_insecure_and_bad_key_length():
    ring = crypto.Keyring(None)
    assert not ring.secure and ring.overhead == 0
    assert ring.traffic(1, 2, 3, 4, "up")[1].seal(1, b"h", b"plain") == b"plain"
    assert ring.control("up").seal(1, b"h", b"plain") == b"plain"
    with pytest.raises(ValueError):
        crypto.Keyring(b"short")
