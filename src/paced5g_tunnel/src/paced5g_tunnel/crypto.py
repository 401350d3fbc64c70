"""Authenticated encryption of datagrams: the key schedule of wire format v2 (ROS-free).

Both endpoints hold a 32-byte pre-shared key ``psk``; ``dir`` below is "down" (edge -> onboard)
or "up" (onboard -> edge), so the two senders' keys differ and a datagram reflected at its
sender fails authentication. The header is always the associated data: every header bit is
authenticated. There is no Diffie-Hellman: whoever learns ``psk`` can read recordings of every
past session (no forward secrecy; README "Security").

- **Control records** (handshake, keepalives) are sealed under one key per direction,
  ``K_c = HKDF-SHA256(ikm=psk, salt="", info="paced5g-tunnel v2 control " + dir + L)``, with the nonce
  ``instance id (8 B) | seq (4 B)``: the sender's random 64-bit instance id (new at every start)
  and its control sequence number (< 2^32). A receiver therefore never derives a key to look at a
  control record, whatever instance id it claims: a forgery costs one failed AEAD open.
- **Data** is sealed under the traffic key of one pairing of two live instances,
  ``HKDF-SHA256(ikm=psk, salt=h_O | h_E | c_O | c_E, info="paced5g-tunnel v2 traffic " + dir + L)``
  (40 bytes: the traffic session id, then the 32-byte key), where h_O, h_E are the onboard and
  edge instance ids and c_O, c_E the handshake's challenges (session.py), all drawn fresh by the
  two processes. The nonce is ``0x00000000 | seq``. A recording from any earlier pairing was made
  under another key, so it fails to open in a new one (and its session id is unknown there: it is
  dropped before any cryptography). A new pairing starts its sequence numbers at 1 under a new
  key, so no nonce repeats under a key (unless two pairings draw the same 256 random bits).

- ``L`` binds the keys to one link: empty for the default link name "", else a zero byte and the
  configured ``link`` name (UTF-8). Pairs of endpoints that share one pre-shared key (a fleet with
  one Secret) but not a link name cannot open each other's records, so an attacker cannot relay
  one pair's handshake into another (README "Security"). Without link names: one key per pair.

HKDF is written with the standard library's HMAC (RFC 5869, tested against its vectors).
"""
import hmac
import struct

from cryptography.exceptions import InvalidTag
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305

KEY_LEN = 32
TAG_LEN = 16
DIRECTIONS = ("down", "up")
_INFO_CONTROL = b"paced5g-tunnel v2 control "
_INFO_TRAFFIC = b"paced5g-tunnel v2 traffic "
_NONCE_PREFIX = b"\x00\x00\x00\x00"
_SEQ = struct.Struct(">Q")
_SEQ32 = struct.Struct(">I")
_PAIRING = struct.Struct(">QQQQ")
_NO_KEY = b"\x00" * KEY_LEN   # insecure mode: traffic session ids are still derived, with this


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


def _check_direction(direction):
    if direction not in DIRECTIONS:
        raise ValueError("direction must be 'down' or 'up', got %r" % (direction,))


def _info(prefix, direction, link):
    _check_direction(direction)
    return prefix + direction.encode("ascii") + (b"\x00" + link.encode("utf-8") if link else b"")


def control_key(psk, direction, link=""):
    """The key of every control record sent in ``direction`` on the link named ``link``."""
    return hkdf_sha256(psk, b"", _info(_INFO_CONTROL, direction, link))


def traffic_key(psk, h_onboard, h_edge, c_onboard, c_edge, direction, link=""):
    """(traffic session id, key) of one pairing in ``direction``: depends on both instances'
    random ids and both challenges of the handshake that paired them (and the link name)."""
    okm = hkdf_sha256(psk, _PAIRING.pack(h_onboard, h_edge, c_onboard, c_edge),
                      _info(_INFO_TRAFFIC, direction, link), 8 + KEY_LEN)
    return _SEQ.unpack(okm[:8])[0] or 1, okm[8:]


class SessionCipher:
    """ChaCha20-Poly1305 under one traffic key; the nonce is ``0x00000000 | seq``."""

    overhead = TAG_LEN
    secure = True

    def __init__(self, key):
        self._aead = ChaCha20Poly1305(key)

    def _nonce(self, seq, header):
        return _NONCE_PREFIX + _SEQ.pack(seq)

    def seal(self, seq, header, plaintext):
        return self._aead.encrypt(self._nonce(seq, header), plaintext, header)

    def open(self, seq, header, ciphertext):
        try:
            return self._aead.decrypt(self._nonce(seq, header), ciphertext, header)
        except InvalidTag:
            raise AuthError("authentication failed") from None


class ControlCipher(SessionCipher):
    """The control key; the nonce is the header's instance id (bytes 10..18) | seq (u32)."""

    def _nonce(self, seq, header):
        return header[10:18] + _SEQ32.pack(seq)


class PlainCipher:
    """No protection at all: only for the explicit ``insecure`` setting."""

    overhead = 0
    secure = False

    def seal(self, seq, header, plaintext):
        return plaintext

    def open(self, seq, header, ciphertext):
        return ciphertext


class Keyring:
    """Makes the ciphers of the key schedule; ``psk=None`` means insecure mode; ``link``: the
    link name both endpoints of this pair are configured with (module docstring)."""

    def __init__(self, psk, link=""):
        if psk is not None and len(psk) != KEY_LEN:
            raise ValueError("the pre-shared key must be %d bytes, got %d" % (KEY_LEN, len(psk)))
        self._psk = psk
        self.link = link
        self.secure = psk is not None
        self.overhead = TAG_LEN if self.secure else 0

    def control(self, direction):
        """The cipher of the control records sent in ``direction``."""
        if not self.secure:
            _check_direction(direction)
            return PlainCipher()
        return ControlCipher(control_key(self._psk, direction, self.link))

    def traffic(self, h_onboard, h_edge, c_onboard, c_edge, direction):
        """(traffic session id, cipher) of a pairing in ``direction`` (see the module docstring)."""
        sid, key = traffic_key(self._psk if self.secure else _NO_KEY, h_onboard, h_edge, c_onboard, c_edge,
                               direction, self.link)
        return sid, (SessionCipher(key) if self.secure else PlainCipher())
