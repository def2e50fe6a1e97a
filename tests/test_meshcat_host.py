"""``--record`` opens no port beyond localhost unless asked (issue 15)."""

import ipaddress
from pathlib import Path

import pytest

import push_servo.simulate as simulate
from push_servo.cli import main, make_parser

LISTEN = "0A"


def listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port``
    (``/proc/net/tcp`` and ``tcp6``)."""
    found = set()
    for name, width in (("tcp", 8), ("tcp6", 32)):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].split(":")
            if fields[3] != LISTEN or int(hex_port, 16) != port:
                continue
            raw = bytes.fromhex(address)
            # The kernel prints each 32-bit word in host (little) order.
            raw = b"".join(
                raw[i : i + 4][::-1] for i in range(0, width // 2, 4)
            )
            found.add(str(ipaddress.ip_address(raw)))
    return found


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    return ip.is_loopback or (
        ip.version == 6
        and ip.ipv4_mapped is not None
        and ip.ipv4_mapped.is_loopback
    )


@pytest.fixture(autouse=True)
def _needs_proc():
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs Linux /proc/net/tcp")


@pytest.mark.parametrize("command", ["scene", "park", "track"])
def test_record_defaults_to_localhost(command):
    args = make_parser().parse_args([command, "--record", "out.html"])
    assert args.meshcat_host == "localhost"
    meshcat = simulate.make_meshcat(host=args.meshcat_host)
    addresses = listening_addresses(meshcat.port())
    assert addresses and all(map(is_loopback, addresses)), addresses
    assert "127.0.0.1" in meshcat.web_url() or "localhost" in (
        meshcat.web_url()
    )


def test_meshcat_host_star_listens_on_every_interface():
    # The check above can fail: Drake's default host "*" is seen as such.
    meshcat = simulate.make_meshcat(host="*")
    addresses = listening_addresses(meshcat.port())
    assert addresses and not all(map(is_loopback, addresses)), addresses


def test_scene_record_listens_on_localhost_only(tmp_path, monkeypatch):
    seen = []
    make = simulate.make_meshcat

    def spy(*, host):
        meshcat = make(host=host)
        seen.append(listening_addresses(meshcat.port()))
        return meshcat

    monkeypatch.setattr("push_servo.jobs.scene_job.make_meshcat", spy)
    html = tmp_path / "scene.html"
    status = main(["scene", "--duration", "0.1", "--record", str(html)])
    assert status == 0 and html.stat().st_size > 0
    assert len(seen) == 1 and seen[0], seen
    assert all(map(is_loopback, seen[0])), seen
