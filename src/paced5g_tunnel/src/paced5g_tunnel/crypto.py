"""Authenticated encryption of datagrams with per-session, per-direction keys (ROS-free).

Key schedule: both endpoints hold a 32-byte pre-shared key ``psk``. A sender picks a random
64-bit ``session`` id each time it starts, and encrypts with

    K = HKDF-SHA256(ikm=psk, salt=session (8 B, big-endian), info="paced5g-tunnel v1 " + dir)

where ``dir`` is "down" (edge -> onboard) or "up" (onboard -> edge). The ChaCha20-Poly1305
nonce is 4 zero bytes followed by the 64-bit datagram ``seq``, which never repeats within a
session. So a nonce is never reused with one key: a restart draws a new session id (hence a new
key; a collision needs two starts drawing the same 64-bit id), and the direction in ``info``
separates the two senders even if they drew the same id. It also means a datagram reflected back
at its sender fails authentication. The header is the associated data, so every header bit is
authenticated too.

HKDF is written with the standard library's HMAC (RFC 5869, tested against its vectors): a
key for an unseen session id costs two HMACs, which keeps forged packets with random session
ids cheap to reject.
"""
import hmac
import struct

from cryptography.exceptions import InvalidTag
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305

KEY_LEN = 32
TAG_LEN = 16
DIRECTIONS = ("down", "up")
_INFO = b"paced5g-tunnel v1 "
_NONCE_PREFIX = b"\x00\x00\x00\x00"
_SEQ = struct.Struct(">Q")


class AuthError(ValueError):
    """The datagram was not produced with the key (or was altered)."""


def hkdf_sha256(ikm, salt, info, length=KEY_LEN):
    """RFC 5869 HKDF with SHA-256 (extract then expand)."""
    if length > 255 * 32:
        raise ValueError("HKDF output too long")
    prk = hmac.digest(salt if salt else b"\x00" * 32, ikm, "sha256")
    out, block, i = b"", b"", 1
    while len(out) < length:
        block = hmac.digest(prk, block + info + bytes((i,)), "sha256")
        out += block
        i += 1
    return out[:length]


def session_key(psk, session, direction):
    """The key of one sender session in one direction ("down" or "up")."""
    if direction not in DIRECTIONS:
        raise ValueError("direction must be 'down' or 'up', got %r" % (direction,))
    return hkdf_sha256(psk, _SEQ.pack(session), _INFO + direction.encode("ascii"))


class SessionCipher:
    """ChaCha20-Poly1305 under one session key; the nonce is derived from ``seq``."""

    overhead = TAG_LEN
    secure = True

    def __init__(self, key):
        self._aead = ChaCha20Poly1305(key)

    def seal(self, seq, header, plaintext):
        return self._aead.encrypt(_NONCE_PREFIX + _SEQ.pack(seq), plaintext, header)

    def open(self, seq, header, ciphertext):
        try:
            return self._aead.decrypt(_NONCE_PREFIX + _SEQ.pack(seq), ciphertext, header)
        except InvalidTag:
            raise AuthError("authentication failed") from None


class PlainCipher:
    """No protection at all: only for the explicit ``insecure`` setting."""

    overhead = 0
    secure = False

    def seal(self, seq, header, plaintext):
        return plaintext

    def open(self, seq, header, ciphertext):
        return ciphertext


class Keyring:
    """Makes the cipher of a (session, direction); ``psk=None`` means insecure mode."""

    def __init__(self, psk):
        if psk is not None and len(psk) != KEY_LEN:
            raise ValueError("the pre-shared key must be %d bytes, got %d" % (KEY_LEN, len(psk)))
        self._psk = psk
        self.secure = psk is not None
        self.overhead = TAG_LEN if self.secure else 0

    def cipher(self, session, direction):
        if not self.secure:
            return PlainCipher()
        return SessionCipher(session_key(self._psk, session, direction))
