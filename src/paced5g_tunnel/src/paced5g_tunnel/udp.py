"""The endpoint's UDP socket plumbing, without ROS: addresses, resolving, binding.

Kept apart from :mod:`paced5g_tunnel.endpoint` because none of it is protocol: it is what any
non-blocking UDP user on a drone's PC needs (large buffers where the kernel allows them, the
peer's address family for the wildcard bind, an address printed the way it is configured).
"""
import socket


def format_address(addr):
    """(host, port) -> "host:port" or "[v6]:port" (the form ``config.parse_address`` reads)."""
    if not addr:
        return ""
    host, port = addr[0], addr[1]
    return ("[%s]:%d" if ":" in host else "%s:%d") % (host, port)


def resolve(hostport):
    """(host, port) -> (socket address, address family) of the first datagram address. The socket
    address is in the form ``recvfrom`` gives a datagram from it ((address, port), or the 4-tuple of
    IPv6), so the two compare equal."""
    host, port = hostport
    info = socket.getaddrinfo(host, port, 0, socket.SOCK_DGRAM)[0]
    return tuple(info[4]), info[0]


def open_socket(listen, family, buffer_bytes):
    """A bound, non-blocking UDP socket on ``listen`` (host, port), of ``family`` (0: any).

    The wildcard "0.0.0.0" becomes "::" when the peer is IPv6, so the socket can reach it.
    Receive and send buffers are asked for ``buffer_bytes``; the *FORCE variants pass
    net.core.rmem_max where permitted (CAP_NET_ADMIN), the plain ones are the fallback.
    """
    host, port = listen
    if family == socket.AF_INET6 and host in ("0.0.0.0", ""):
        host = "::"
    fam, _, _, _, sockaddr = socket.getaddrinfo(host or None, port, family, socket.SOCK_DGRAM, 0,
                                                socket.AI_PASSIVE)[0]
    sock = socket.socket(fam, socket.SOCK_DGRAM)
    for opts in ((getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF),
                 (getattr(socket, "SO_SNDBUFFORCE", None), socket.SO_SNDBUF)):
        for opt in opts:
            try:
                if opt is not None:
                    sock.setsockopt(socket.SOL_SOCKET, opt, buffer_bytes)
                    break
            except OSError:
                pass
    try:
        sock.bind(sockaddr)
    except OSError:
        sock.close()
        raise
    sock.setblocking(False)
    return sock
